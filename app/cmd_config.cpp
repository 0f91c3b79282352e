// `quadland config SCENE [--seed N]`: the scene resolved for one trial (sim/resolved_scene.h);
// `quadland config --keys`: the key reference of every configuration table (common/schema.h),
// as docs/config-keys.md holds it.
#include <iostream>

#include "app/commands.h"
#include "common/camera_model.h"
#include "common/schema.h"
#include "estimator/board.h"
#include "flight/flight_stack.h"
#include "sim/resolved_scene.h"
#include "sim/scene.h"
#include "sim/vehicle.h"

namespace quadland::app {
namespace {

void WriteKeyReference(std::ostream& os) {
  std::vector<config::ReferenceRow> rows;
  flight::FlightConfigSchema().Rows(flight::FlightConfig{}, "", &rows);
  std::vector<config::ReferenceRow> scene_rows;
  sim::SceneSchema().Rows(sim::Scene{}, "", &scene_rows);
  for (auto& r : scene_rows) {
    if (r.key.rfind("flight.", 0) != 0) rows.push_back(std::move(r));  // the flight file's, above
  }
  std::vector<config::ReferenceRow> vehicle_rows;
  sim::VehicleParamsSchema().Rows(sim::VehicleParams{}, "", &vehicle_rows);
  os << "# Configuration keys\n\n"
        "Generated from the field tables (`common/schema.h`) by `quadland config --keys`;\n"
        "`tests/app/config_cli_test.cpp` checks that this file is current. A flight file\n"
        "(`quadland-onboard --flight FILE`, a replay's `flight.yaml`) holds the sections\n"
        "`estimator`, `fusion`, `controller`, `vehicle`, `pad` and `stack`; a scene holds the\n"
        "same as its section `flight:` without `vehicle` and `pad` (the vehicle asset and the\n"
        "dock give them) and without `stack.control_rate` and `stack.imu_rate` "
        "(`trial.control_rate`\n"
        "and the vehicle's `imu.rate`), and the keys from `seed` on below. A range bound may name\n"
        "another key of the section.\n";
  config::WriteReferenceTable(os, rows);
  os << "\n## Vehicle asset\n\n"
        "Sections of a vehicle file (`assets/vehicles/*.yaml`, sim/vehicle.h).\n";
  config::WriteReferenceTable(os, vehicle_rows);
  std::vector<config::ReferenceRow> camera_rows;
  CameraCalibrationSchema().Rows(CameraModel{}, "", &camera_rows);
  os << "\n## Camera calibration\n\n"
        "The calibration file a scene's `camera:` names (`assets/cameras/*.yaml`, the YAML of ROS\n"
        "camera_calibration and OpenCV; common/camera_model.h). Also checked: fx, fy > 0, skew 0,\n"
        "the principal point inside the image, the distortion invertible over the image.\n";
  config::WriteReferenceTable(os, camera_rows);
  std::vector<config::ReferenceRow> board_rows;
  estimator::BoardFileReference(&board_rows);
  os << "\n## Board file\n\n"
        "The marker board a scene's `board:` names (`assets/boards/*.board`, estimator/board.h):\n"
        "one row a line, `id = size [(x,y,z)]`, `sheet = extent_x x extent_y (x,y,z)`,\n"
        "`dictionary = NAME`; the columns of each row below.\n";
  config::WriteReferenceTable(os, board_rows);
}

}  // namespace

int RunConfig(const ConfigOptions& o) {
  if (o.keys == !o.scene.empty()) throw UsageError("config: give SCENE or --keys");
  if (o.keys) {
    WriteKeyReference(std::cout);
    return 0;
  }
  const std::uint64_t seed = sim::TrialSeedOf(o.scene, o.seed);
  std::cout << sim::ResolvedSceneYaml(sim::LoadSampledScene(o.scene, seed), seed);
  return 0;
}

}  // namespace quadland::app
