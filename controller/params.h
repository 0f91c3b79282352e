// Controller configuration: the scene's `controller:` section.
//
//   controller:
//     hover:   {mass: 1.0, max_tilt: 0.25, ..., xy: {kp: .., ki: .., kd: ..}, z: {...}, yaw: {...}}
//     landing: {mode: land, z_step: 0.05, z_thresh: 0.12, ..., last_resort: land}
// Both sub-sections are optional; every key has a documented default, unit and range (see
// HoverParams in hover.h and LandingTuning in landing.h). Unknown keys are errors.
#pragma once

#include "common/config.h"
#include "common/schema.h"
#include "controller/hover.h"
#include "controller/landing.h"

namespace quadland::controller {

struct ControllerParams {
  HoverParams hover;
  LandingTuning landing;
};

const config::Schema<ControllerParams>& ControllerParamsSchema();
// Reads the `controller` mapping m (the scene loader passes m = root.SubMap("controller")) and
// calls m.Finish(). Throws config::ConfigError naming file, line, key and rule.
ControllerParams ParseControllerParams(config::Map& m);

}  // namespace quadland::controller
