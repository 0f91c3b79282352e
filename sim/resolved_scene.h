// The fully resolved scene of one trial: the scene with its randomisation drawn for a seed, as
// YAML that `quadland land` reruns exactly (`quadland config SCENE --seed N`).
//
// The file is SceneSchema's dump: `seed: N` (the trial's seed: `quadland land FILE` uses it unless
// --seed is given), the asset paths made absolute, no `randomize:`, every key at its value (the
// drawn values included).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "sim/randomize.h"

namespace quadland::sim {

std::string ResolvedSceneYaml(const SampledScene& scene, std::uint64_t seed);

// The trial seed of a run of the scene at `path`: `given` (--seed), else the scene's `seed:`,
// else 1.
std::uint64_t TrialSeedOf(const std::string& path, std::optional<std::uint64_t> given);

}  // namespace quadland::sim
