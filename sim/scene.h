// A scene file (scenes/*.yaml): which assets, the physics and world, the initial condition, wind,
// duration, the camera simulation and the flight code's configuration. Read strictly through
// SceneSchema (keys, units and ranges: docs/config-keys.md); unknown or missing keys, wrong types
// and out-of-range values are config::ConfigErrors naming file, line and key. The top-level
// `estimator:`, `fusion:` and `controller:` of earlier scenes are read as the sections of
// `flight:` (not both places). `randomize:` (sim/randomize.h) is applied before.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "flight/flight_stack.h"
#include "sim/camera_sim.h"
#include "sim/dynamics.h"
#include "sim/error_budget.h"
#include "sim/precland.h"
#include "sim/trial_params.h"
#include "sim/vehicle.h"
#include "sim/wind.h"

namespace quadland::sim {

struct PhysicsParams {
  double rate = 1000.0;   // [Hz] fixed physics step rate
  double gravity = 9.81;  // [m/s^2]
};

struct InitialParams {
  Vec3 position{0, 0, 1};  // [m] CM in G
  Vec3 velocity{0, 0, 0};  // [m/s] in G
  double yaw = 0.0;        // [rad]
};

// Sections `physics:` and `initial:` (scene.cpp).
const config::Schema<PhysicsParams>& PhysicsParamsSchema();
const config::Schema<InitialParams>& InitialParamsSchema();

struct Scene {
  std::string file;          // the scene file itself
  std::string vehicle_path;  // resolved asset paths
  std::string camera_path;
  std::string board_path;
  VehicleParams vehicle;
  PhysicsParams physics;
  DockParams dock;
  InitialParams initial;
  WindParams wind;
  double duration = 10.0;             // [s] simulated time limit
  std::optional<std::uint64_t> seed;  // a resolved scene's trial seed
  std::optional<CameraSimParams> camera_sim;
  // `flight:` (flight::SceneFlightConfigSchema): estimator, fusion, controller and stack; the
  // trial fills in vehicle, pad and the stack's rates (sim/trial.h FlightConfigFor).
  flight::FlightConfig flight;
  TrialParams trial;        // `trial:` (sim/trial_params.h)
  FaultParams faults;       // `faults:` (sim/trial_params.h)
  PrecLandParams precland;  // `precland:` (sim/precland.h)
  ErrorBudget errors;       // `errors:` (sim/error_budget.h)

  // World of VehicleSim for this scene (contact on).
  WorldParams World() const;
  // The initial state: level, at initial.position, yaw initial.yaw, motors off, moving at
  // initial.velocity plus the deck's horizontal velocity under it.
  InitialState Initial() const;
  double dt() const { return 1.0 / physics.rate; }  // [s]
};

// The scene file's table (the vehicle is not in it: `vehicle:` names its file).
const config::Schema<Scene>& SceneSchema();

// Loads and validates a scene and the vehicle asset it names. Throws config::ConfigError.
Scene LoadScene(const std::string& path);

// Reads an already opened scene mapping (file = m.file()).
Scene ParseScene(config::Map& m);

}  // namespace quadland::sim
