#include "sim/resolved_scene.h"

#include <filesystem>

#include "common/schema.h"

namespace quadland::sim {

std::string ResolvedSceneYaml(const SampledScene& s, std::uint64_t seed) {
  namespace fs = std::filesystem;
  const Scene& scene = s.scene;
  YAML::Node out(YAML::NodeType::Map);
  out["seed"] = std::to_string(seed);
  out["vehicle"] = fs::absolute(scene.vehicle_path).lexically_normal().string();
  out["camera"] = fs::absolute(scene.camera_path).lexically_normal().string();
  out["board"] = fs::absolute(scene.board_path).lexically_normal().string();
  const auto tabled = [&](const std::string& key) -> YAML::Node {
    if (key == "flight") return flight::SceneFlightConfigSchema().Dump(scene.flight);
    if (key == "physics") return PhysicsParamsSchema().Dump(scene.physics);
    if (key == "camera_sim" && scene.camera_sim) {
      return CameraSimParamsSchema().Dump(*scene.camera_sim);
    }
    if (key == "initial") return InitialParamsSchema().Dump(scene.initial);
    if (key == "trial") return TrialParamsSchema().Dump(scene.trial);
    if (key == "faults") return FaultParamsSchema().Dump(scene.faults);
    if (key == "wind") return WindParamsSchema().Dump(scene.wind);
    if (key == "dock") return DockParamsSchema().Dump(scene.dock);
    if (key == "precland") return PrecLandParamsSchema().Dump(scene.precland);
    return YAML::Node();
  };
  for (auto it = s.root.begin(); it != s.root.end(); ++it) {
    std::string key = it->first.Scalar();
    if (key == "controller" || key == "estimator" || key == "fusion") key = "flight";
    if (out[key]) continue;
    const YAML::Node t = tabled(key);
    out[key] = t.IsNull() ? YAML::Clone(it->second) : t;
  }
  for (const char* key : {"dock", "wind", "flight", "trial", "precland"}) {
    if (!out[key]) out[key] = tabled(key);
  }
  return "# The resolved trial (quadland config): quadland land on this file reruns it.\n" +
         config::EmitYaml(out);
}

std::uint64_t TrialSeedOf(const std::string& path, std::optional<std::uint64_t> given) {
  return given ? *given : LoadScene(path).seed.value_or(1);
}

}  // namespace quadland::sim
