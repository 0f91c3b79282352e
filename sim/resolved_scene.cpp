#include "sim/resolved_scene.h"

#include "common/schema.h"

namespace quadland::sim {

std::string ResolvedSceneYaml(const SampledScene& s, std::uint64_t seed) {
  Scene scene = s.scene;
  scene.seed = seed;
  return "# The resolved trial (quadland config): quadland land on this file reruns it.\n" +
         config::EmitYaml(SceneSchema().Dump(scene));
}

std::uint64_t TrialSeedOf(const std::string& path, std::optional<std::uint64_t> given) {
  return given ? *given : LoadScene(path).seed.value_or(1);
}

}  // namespace quadland::sim
