// Camera calibration YAML (common/camera_model.h): a CameraModel or a ConfigError.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/camera_model.h"
#include "common/config.h"
#include "common/schema.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace quadland;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    config::Map m(config::ParseYaml(text, "fuzz_camera.yaml"), "fuzz_camera.yaml", "");
    const CameraModel cam = ParseCameraModel(m);
    // A loaded model round-trips its principal point.
    const Eigen::Vector2d c(cam.cx, cam.cy);
    const Eigen::Vector2d xu = cam.Undistort(c);
    if (!xu.allFinite()) __builtin_trap();
    // An accepted calibration dumps to YAML that parses back to the same model.
    const auto& schema = CameraCalibrationSchema();
    config::Map back(config::ParseYaml(config::EmitYaml(schema.Dump(cam)), "dump"), "dump", "");
    if (!schema.Equal(ParseCameraModel(back), cam)) __builtin_trap();
  } catch (const config::ConfigError&) {
  }
  return 0;
}
