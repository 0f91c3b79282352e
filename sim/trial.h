// One closed-loop landing trial (issue 5, build item 2): the function `quadland sweep` runs for
// every trial index (app/cmd_sweep.cpp, through the engine of sim/sweep.h).
//
// Contract for the implementation:
//  - Loads the scene (sim/scene.h) and its assets, draws the trial's randomisation from `seed`
//    only (one common/rng.h stream per random source), then runs physics, autopilot, IMU,
//    camera, estimator, fusion and controller on one simulated clock until the vehicle is at
//    rest after touchdown, the failsafe gives up, or the scene's time limit runs out.
//  - Returns the outcome and figures of sim/trial_result.h (index and seed are filled in by the
//    sweep engine) and, in `sampled`, every randomised parameter as drawn.
//  - Pure function of (scene file contents, seed): no clock, no global state kept between calls
//    (a sweep worker process runs many trials in a row), so that the same scene and seed give
//    bit-identical results whatever the number of workers or shards. Per-process resources
//    (the OSMesa context) may be created on first use and kept, since each worker is a process
//    of its own.
//  - Errors: an invalid scene or randomisation spec throws config::ConfigError (the sweep stops,
//    exit 2); a trial that cannot run at all (e.g. no OSMesa context) throws
//    sim::FatalTrialError (sim/sweep.h; the sweep stops, exit 1); any other exception is
//    recorded as that trial's failure (outcome kCrash with its error text).
// `quadland land SCENE --seed S` must run exactly this function with seed S, so any trial of a
// sweep can be rerun alone from the seed recorded in its trials.jsonl line.
#pragma once

#include <cstdint>
#include <string>

#include "common/camera_model.h"
#include "flight/flight_stack.h"
#include "sim/randomize.h"
#include "sim/trial_result.h"

namespace quadland::sim {

TrialResult RunLandingTrial(const std::string& scene_path, std::uint64_t seed);

// What a single run (`quadland land`) writes besides the result. Files are the edges: the loop
// itself only hands rows and frames to these sinks.
struct TrialOptions {
  std::string trace_csv;   // per control step: truth, estimates, commands, state; "" = none
  std::string video_path;  // camera.mp4 with detections and controller state drawn; "" = none
  // Lossless frames + per-frame sidecar for a quadland-onboard replay (sim/replay_recording.h)
  // into this directory; "" = none.
  std::string replay_dir;
};

// Wall time spent per part of the loop [s] (for throughput figures; never affects results).
struct TrialTiming {
  // Wall-clock seconds per part of the loop; setup: before the first step (assets, the camera
  // simulation's reset or creation, the estimator); total: the whole RunTrial.
  double physics = 0, autopilot = 0, render = 0, estimator = 0, fusion = 0, controller = 0;
  double setup = 0;
  double total = 0;
  double simulated = 0;  // [s] simulated time covered
};

struct TrialRun {
  TrialResult result;
  TrialTiming timing;
  std::string final_state;  // the landing state machine's last state
  std::string end_reason;   // why the trial ended, for humans
  // Hover scenes: largest |true CM - set point| per axis [m] from trial.hover_settle after the
  // board was acquired, and over how long [s]; hover_ok: within trial.hover_tolerance.
  bool hover_mode = false;
  Vec3 hover_max_abs_error = Vec3::Zero();
  double hover_time = 0.0;
  bool hover_ok = false;
};

// The calibration the flight code is told: the true one with the scene's calibration error, and
// the simulated camera's readout time (camera_sim.readout_time).
CameraModel BelievedCamera(const Scene& scene, const CameraModel& truth);
// The flight configuration of a scene: its estimator, fusion and controller sections, the camera
// mount and gear of its vehicle, its dock as the pad, and its control and IMU rates.
flight::FlightConfig FlightConfigFor(const Scene& scene);

// The closed loop on an already sampled scene. Schedules, one simulated clock, step dt of the
// scene's physics rate: camera capture at the camera rate (render at the true camera pose),
// delivery after the latency, detection + VBPEA + VBHEA, fusion update at capture time;
// IMU samples into the fusion's prediction; controller at trial.control_rate; autopilot and
// Bullet every step. Throws config::ConfigError for assets that fail to load.
TrialRun RunTrial(const SampledScene& scene, std::uint64_t seed, const TrialOptions& options);

}  // namespace quadland::sim
