// Parameters of a closed-loop trial: scheduling, outcome limits and injected faults.
// Scene sections `trial:` and `faults:` (both optional, every key optional).
#pragma once

#include <limits>
#include <optional>
#include <utility>
#include <vector>

#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"

namespace quadland::sim {

// How the simulated autopilot and the flight computer talk: kDirect hands the MAVLink messages'
// contents to the bridge (onboard/mavlink_bridge.h) in memory, kMavlink encodes every message as
// MAVLink 2 bytes and parses them on the other side.
enum class FlightLink { kDirect, kMavlink };

// Who flies the landing: the thesis' controller in the flight stack (SET_ATTITUDE_TARGET), or the
// autopilot's own precision landing fed with LANDING_TARGET (sim/precland.h).
enum class LandingControl { kThesis, kAutopilotPrecland };

struct TrialParams {
  double control_rate = 50.0;      // [Hz] controller and fusion output rate
  double target_tolerance = 0.05;  // [m] touchdown error counted as on target
  // [m/s] vertical speed at first contact; above: crash. The rotors are cut 5 cm
  // above the surface (thesis 3.4.3), so a nominal touchdown is a ~1 m/s drop: sqrt(2 g 0.05).
  double max_contact_speed = 1.5;
  double max_rest_tilt = 0.35;   // [rad] tilt at rest above which: crash (tipped over)
  double max_flight_tilt = 1.2;  // [rad] tilt in flight above which: crash (lost control)
  double rest_speed = 0.02;      // [m/s] CM speed counted as at rest
  double rest_time = 0.5;        // [s] at rest that long after the cut: trial over
  double settle_timeout = 5.0;   // [s] after the cut, end the trial anyway
  // Hover scenes (controller.landing.mode: hover): the run succeeds when the true CM stays within
  // hover_tolerance of the set point (each axis) from hover_settle after acquisition on.
  double hover_tolerance = 0.03;                 // [m]
  double hover_settle = 5.0;                     // [s]
  double estimator_delay = 0.0;                  // [s] processing time added to a frame's delivery
  FlightLink flight_link = FlightLink::kDirect;  // flight_link: direct | mavlink
  // landing_control: thesis | autopilot_precland
  LandingControl landing_control = LandingControl::kThesis;
  // [-] the autopilot's normalised throttle that gives the controller's m g (the bridge's
  // hover_thrust: SET_ATTITUDE_TARGET.thrust = hover_throttle * thrust / (m g)).
  double hover_throttle = 0.5;
  // Calibration error: the estimator and controller use the scene's calibration perturbed by
  // these, while the renderer uses it exactly (a miscalibrated camera).
  double calib_focal_error = 0.0;  // [-] relative error of fx and fy
  double calib_cx_error = 0.0;     // [px] error of cx
  double calib_cy_error = 0.0;     // [px] error of cy
  double calib_k1_error = 0.0;     // [-] error of k1
  // The simulated autopilot's offboard-loss failsafe, after ArduPilot's GUIDED_NOGPS (which
  // takes SET_ATTITUDE_TARGET; GUID_TIMEOUT) and PX4's COM_OF_LOSS_T: with no setpoint for
  // offboard_timeout it holds level at the altitude it had (its baro-aided estimate) and takes
  // the next setpoint that comes; with none for failsafe_land_after it descends level at
  // failsafe_descent_speed and disarms on touchdown, and no longer takes setpoints.
  double offboard_timeout = 1.0;        // [s]
  double failsafe_land_after = 5.0;     // [s] counted from the last setpoint
  double failsafe_descent_speed = 0.7;  // [m/s] (PX4 MPC_LAND_SPEED default)
};

constexpr double kNever = std::numeric_limits<double>::infinity();

// A fault active over [at, at + duration) [s].
struct FaultWindow {
  double at = 0.0;
  double duration = 0.0;
  bool Active(double t) const { return t >= at && t < at + duration; }
};

// The IMU the flight computer reads (HIGHRES_IMU): a gyro bias step from `at` on [rad/s, B].
struct GyroBiasStep {
  double at = 0.0;  // [s]
  Vec3 rate_B = Vec3::Zero();
};
// A specific-force spike over a window [m/s^2, B].
struct AccelSpike : FaultWindow {
  Vec3 accel_B = Vec3::Zero();
};
// The autopilot's attitude estimate jumps by (roll, pitch, yaw) at `at` and stays off (a bad
// estimator reset): it flies and reports the wrong attitude.
struct AttitudeJump {
  double at = 0.0;                            // [s]
  double roll = 0.0, pitch = 0.0, yaw = 0.0;  // [rad]
  Euler Offset() const { return {roll, pitch, yaw}; }
};
// From `at` on, rotor `rotor` (0..3) gives (1 - fraction) of its thrust.
struct RotorLoss {
  double at = 0.0;  // [s]
  int rotor = 0;
  double fraction = 0.0;  // [-]
};
// From `at` on, frame timestamps are `offset` [s] off the flight computer's clock.
struct FrameTimeJump {
  double at = 0.0;      // [s]
  double offset = 0.0;  // [s]
};

// The faults of a section by number, as `faults.select` keeps one of them (kAll: every one).
enum class Fault {
  kAll = 0,
  kGyroBiasStep,
  kAccelSpike,
  kImuStop,
  kAttitudeJump,
  kRotorLoss,
  kCameraFrozen,
  kFrameTimeJump,
  kLinkLoss,
};
inline constexpr int kFaultCount = 9;  // kAll and the eight faults

// Faults injected into the world, the autopilot and the link (failsafe tests and robustness
// sweeps). Every time and magnitude is randomisable (sim/randomize.h). The flight stack must
// meet each with its safe outcome (README, "Faults"). An absent fault (nullopt) never happens.
struct FaultParams {
  // [s] intervals [t0, t1) in which frames arrive but show no board (occluded view).
  std::vector<std::pair<double, double>> board_hidden;
  // [s] from this time on the camera delivers no frame at all (dead camera).
  std::optional<double> camera_dead_after;
  // The board is not on the dock at all (never seen).
  bool board_absent = false;

  std::optional<GyroBiasStep> gyro_bias_step;
  std::optional<AccelSpike> accel_spike;
  std::optional<FaultWindow> imu_stop;  // IMU samples stop over the window
  std::optional<AttitudeJump> attitude_jump;
  std::optional<RotorLoss> rotor_loss;
  // Frames exposed in the window repeat the last image before it (a frozen camera driver).
  std::optional<FaultWindow> camera_frozen;
  std::optional<FrameTimeJump> frame_time_jump;
  // No MAVLink either way between the autopilot and the flight computer over the window.
  std::optional<FaultWindow> link_loss;
  // The one of the eight faults above kept (a sweep draws it per trial); kAll: all of them.
  Fault select = Fault::kAll;

  // The faults that happen: these with the ones `select` leaves out removed.
  FaultParams InEffect() const;
};

// A fault time that is given and has come by t.
inline bool Started(const std::optional<double>& at, double t) { return at && t >= *at; }
// A fault that is given and has started by t.
template <class F>
bool Started(const std::optional<F>& fault, double t) {
  return fault && t >= fault->at;
}
// A windowed fault that is given and active at t.
template <class F>
bool ActiveAt(const std::optional<F>& fault, double t) {
  return fault && fault->Active(t);
}

// Section `trial:` (trial_params.cpp).
const config::Schema<TrialParams>& TrialParamsSchema();
TrialParams ParseTrialParams(config::Map& m);
// Section `faults:` (docs/config-keys.md): each fault a mapping with the member names as keys.
const config::Schema<FaultParams>& FaultParamsSchema();
FaultParams ParseFaultParams(config::Map& m);

}  // namespace quadland::sim
