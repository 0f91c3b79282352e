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

#include "sim/trial_result.h"

namespace quadland::sim {

TrialResult RunLandingTrial(const std::string& scene_path, std::uint64_t seed);

}  // namespace quadland::sim
