// Per-trial randomisation of a scene (SPEC §7: "its randomisation ... as distributions, each drawn
// per trial from the trial's own seed").
//
// A scene may carry a `randomize:` mapping from a dotted parameter path to a distribution:
//   randomize:
//     initial.position[0]: {uniform: [-0.5, 0.5]}      # [lo, hi), lo <= hi
//     initial.yaw:         {uniform: [-3.14159, 3.14159]}
//     wind.mean[1]:        {normal: [0.0, 0.5], clip: [-2, 2]}   # mean, sigma >= 0
//     camera_sim.gain:     {loguniform: [0.5, 2.0]}     # 0 < lo <= hi
//     camera_sim.drop_probability: {choice: [0.0, 0.1]}
//     camera_sim.ground.type: {choice: [clouds, grass]}  # words: the drawn word is written,
//                                                         # its index (0, 1, ...) is recorded
//     some.count:          {integer: [1, 4]}            # whole numbers lo..hi inclusive
// A path names a key of the scene (nested mappings with '.', sequence elements with [i]); the
// drawn value replaces the number written there, or is inserted where the key is absent, and then
// the whole scene is parsed strictly as usual, so drawn values meet the same ranges and unknown
// paths are rejected by the same rules (file, line, key).
//
// Determinism: the value for a path is drawn from its own stream, seeded by (trial seed, path),
// so it depends on nothing else: not on the other entries, their order or the worker count.
// Without a seed (single runs such as `quadland render`) the section is checked and dropped and
// the scene's written values are used.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "sim/scene.h"

namespace quadland::sim {

// path -> drawn value (for a choice of words, the drawn word's index)
using SampledValues = std::vector<std::pair<std::string, double>>;

// Removes `randomize` from the scene root (a mapping) and, when seed has a value, writes one draw
// per entry into the tree. Returns the drawn values in file order. Throws config::ConfigError
// naming `file`, the entry's line and its path for a malformed entry or a path that cannot be
// reached (e.g. an index beyond a sequence, a path through a scalar).
SampledValues ApplyRandomization(YAML::Node root, const std::string& file,
                                 std::optional<std::uint64_t> seed);

struct SampledScene {
  Scene scene;
  SampledValues sampled;
  YAML::Node root;  // the scene's tree with the draws written in (randomize removed)
};

// Loads a scene with the draws of trial seed `seed` applied (nullopt: nominal values).
SampledScene LoadSampledScene(const std::string& path, std::optional<std::uint64_t> seed);

}  // namespace quadland::sim
