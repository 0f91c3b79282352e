// Parameters of a closed-loop trial (issue 5): scheduling, outcome limits and injected faults.
// Scene sections `trial:` and `faults:` (both optional, every key optional).
#pragma once

#include <limits>
#include <utility>
#include <vector>

#include "common/config.h"

namespace quadland::sim {

// How the simulated autopilot and the flight computer talk: kDirect hands the MAVLink messages'
// contents to the bridge (onboard/mavlink_bridge.h) in memory, kMavlink encodes every message as
// MAVLink 2 bytes and parses them on the other side.
enum class FlightLink { kDirect, kMavlink };

// Who flies the landing: the thesis' controller in the flight stack (SET_ATTITUDE_TARGET), or the
// autopilot's own precision landing fed with LANDING_TARGET (sim/precland.h).
enum class LandingControl { kThesis, kAutopilotPrecland };

struct TrialParams {
  double control_rate = 50.0;      // [Hz] controller and fusion output rate, (0, 1000]
  double target_tolerance = 0.05;  // [m] touchdown error counted as on target, (0, 10]
  // [m/s] vertical speed at first contact; above: crash, (0, 100]. The rotors are cut 5 cm
  // above the surface (thesis 3.4.3), so a nominal touchdown is a ~1 m/s drop: sqrt(2 g 0.05).
  double max_contact_speed = 1.5;
  double max_rest_tilt = 0.35;   // [rad] tilt at rest above which: crash (tipped over), (0, pi]
  double max_flight_tilt = 1.2;  // [rad] tilt in flight above which: crash (lost control), (0, pi]
  double rest_speed = 0.02;      // [m/s] CM speed counted as at rest, (0, 1]
  double rest_time = 0.5;        // [s] at rest that long after the cut: trial over, (0, 10]
  double settle_timeout = 5.0;   // [s] after the cut, end the trial anyway, (0, 60]
  // Hover scenes (controller.landing.mode: hover): the run succeeds when the true CM stays within
  // hover_tolerance of the set point (each axis) from hover_settle after acquisition on.
  double hover_tolerance = 0.03;  // [m] (0, 10]
  double hover_settle = 5.0;      // [s] [0, 600]
  double estimator_delay = 0.0;   // [s] processing time added to a frame's delivery, [0, 1]
  FlightLink flight_link = FlightLink::kDirect;  // flight_link: direct | mavlink
  // landing_control: thesis | autopilot_precland
  LandingControl landing_control = LandingControl::kThesis;
  // [-] the autopilot's normalised throttle that gives the controller's m g, (0, 1) (the bridge's
  // hover_thrust: SET_ATTITUDE_TARGET.thrust = hover_throttle * thrust / (m g)).
  double hover_throttle = 0.5;
  // Calibration error: the estimator and controller use the scene's calibration perturbed by
  // these, while the renderer uses it exactly (a miscalibrated camera).
  double calib_focal_error = 0.0;  // [-] relative error of fx and fy, [-0.5, 0.5]
  double calib_cx_error = 0.0;     // [px] error of cx, [-100, 100]
  double calib_cy_error = 0.0;     // [px] error of cy, [-100, 100]
  double calib_k1_error = 0.0;     // [-] error of k1, [-1, 1]
};

// Faults injected into the camera path (failsafe tests and robustness sweeps).
struct FaultParams {
  // [s] intervals [t0, t1) in which frames arrive but show no board (occluded view).
  std::vector<std::pair<double, double>> board_hidden;
  // [s] from this time on the camera delivers no frame at all (dead camera); inf: never.
  double camera_dead_after = std::numeric_limits<double>::infinity();
  // The board is not on the dock at all (never seen).
  bool board_absent = false;
};

TrialParams ParseTrialParams(config::Map& m);
// board_hidden: [[t0, t1], ...] with 0 <= t0 < t1; camera_dead_after >= 0.
FaultParams ParseFaultParams(config::Map& m);

}  // namespace quadland::sim
