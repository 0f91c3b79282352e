// The autopilot's own precision landing (trial.landing_control: autopilot_precland): a PX4-like
// model of the simulated autopilot flying to the target that the flight computer reports in
// MAVLink LANDING_TARGET (onboard/mavlink_bridge.h, output landing-target, frame local NED).
//
// What the simulated autopilot knows, and from where:
//   attitude    its own noisy estimate (sim/autopilot.h: AutopilotOutput::estimate), the one
//               it streams as ATTITUDE;
//   vertical    its baro-aided altitude and climb rate (sim/barometer.h, what it streams as
//               VFR_HUD); z_NED = -(alt - datum): the local origin is at the dock's top (home);
//   horizontal  a GNSS-aided EKF's position and velocity: truth plus the vehicle's `gnss:` errors
//               (sim/gnss.h NavError), drawn from Rng(seed, kNavigation);
//   target      the last LANDING_TARGET: x, y, z in its local NED frame, stamped with time_usec.
// It streams that local position as LOCAL_POSITION_NED, which the flight computer needs to
// place the target in local NED. Local NED here is G turned by F = diag(1, -1, -1) (north = +X_G:
// the autopilot's heading is the board's, as in the ATTITUDE stream).
//
// Navigator (PX4 src/modules/navigator/precland.cpp, parameters and defaults from its
// precland_params.c), run at 20 Hz like PX4's navigator loop:
//   start                target seen (a new message) -> horizontal approach; else hold the
//                        current position and after 2 s -> search (PLD_SRCH_TOUT > 0) or fallback.
//   horizontal approach  fly at the altitude of entry to the target's x, y through PX4's
//                        setpoint slew limiter (MPC_XY_CRUISE, MPC_ACC_HOR); within PLD_HACC_RAD
//                        (each axis) for 2 s -> descend above target; target lost after reaching
//                        it -> start (one of PLD_MAX_SRCH searches); over 10 s -> fallback.
//   descend above target land (MPC_LAND_SPEED down) at the target's x, y, following each new
//                        message; target invalid (older than PLD_BTOUT; near the ground, within
//                        PLD_FAPPR_ALT, older than 0.5 s) -> final approach if below
//                        PLD_FAPPR_ALT above the target, else start.
//   final approach       land at the last setpoint.
//   search               climb to PLD_SRCH_ALT above home; target seen -> stop 1 m above the
//                        current altitude, after 1 s -> horizontal approach; PLD_SRCH_TOUT ->
//                        fallback.
//   fallback             land where it is.
//   done                 landed (the land detector: the gear's contact switch), rotors off.
// Position control (PX4 src/modules/mc_pos_control, PositionControl, with the defaults of its
// parameters): P on position -> velocity setpoint (MPC_XY_P 0.95, MPC_Z_P 1.0, limits
// MPC_XY_VEL_MAX 12, MPC_Z_VEL_MAX_UP 3, MPC_Z_VEL_MAX_DN 1.5 m/s), PI on velocity -> acceleration
// (MPC_XY_VEL_P_ACC 1.8, MPC_XY_VEL_I_ACC 0.4, MPC_Z_VEL_P_ACC 4, MPC_Z_VEL_I_ACC 2), the thrust
// vector m (a + g) tilted at most MPC_TILTMAX_AIR (45 deg), as roll and pitch at the estimated
// heading and thrust [N] for the attitude loop (sim/autopilot.h); a heading is held (yaw rate
// MC_YAW_P 2.8 times its error, at most 45 deg/s): the start's, or the dock's when the land
// command gives it (land_heading: dock). Left out: the derivative terms, the land speed's altitude
// bands (MPC_LAND_ALT1/2) and the land detector's delays (the rotors stop at contact).
// Pure: a function of the call sequence and the seed.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "common/config.h"
#include "common/geometry.h"
#include "common/rng.h"
#include "common/schema.h"
#include "controller/types.h"
#include "onboard/mavlink.h"
#include "sim/barometer.h"
#include "sim/gnss.h"

namespace quadland::sim {

// Scene section `precland:` (every key optional; PX4's parameter names, lower case).
struct PrecLandParams {
  double pld_btout = 5.0;       // [s] target lost after this long without a message
  double pld_hacc_rad = 0.2;    // [m] horizontal acceptance radius to descend
  double pld_fappr_alt = 0.1;   // [m] final approach below this height above the target
  double pld_srch_alt = 10.0;   // [m] search altitude above home
  double pld_srch_tout = 10.0;  // [s] search time before falling back to a plain land
  int pld_max_srch = 3;         // [-] searches allowed after losing the target
  double mpc_land_speed = 0.7;  // [m/s] descent speed while landing
  double mpc_xy_cruise = 5.0;   // [m/s] setpoint slew speed limit
  double mpc_acc_hor = 3.0;     // [m/s^2] setpoint slew acceleration limit
  // Heading held while landing: the one at the start (PX4's default, a land command with yaw NaN)
  // or the dock's (MAV_CMD_NAV_LAND param 4 set to it): land_heading: current | dock.
  bool land_heading_dock = false;
};

const config::Schema<PrecLandParams>& PrecLandParamsSchema();
PrecLandParams ParsePrecLandParams(config::Map& m);

enum class PrecLandState {
  kStart,
  kHorizontalApproach,
  kDescendAboveTarget,
  kFinalApproach,
  kSearch,
  kFallback,
  kDone
};
std::string ToString(PrecLandState s);

// The autopilot's navigation estimate in its local NED frame.
struct NavState {
  double t = 0.0;
  Vec3 p_ned = Vec3::Zero();  // [m]
  Vec3 v_ned = Vec3::Zero();  // [m/s]
  Euler attitude_G;           // [rad] its attitude estimate (B in G)
};

// The truth the navigation error model perturbs (G frame).
struct NavTruth {
  Vec3 p_G_B = Vec3::Zero();
  Vec3 v_G = Vec3::Zero();
};

class PrecLandAutopilot {
 public:
  // mass [kg], gravity [m/s^2]: what the autopilot believes of the vehicle (the controller's
  // hover mass); datum [m]: its home altitude (the barometer's datum); dock_yaw [rad]: the dock's
  // heading in G (land_heading: dock); nav: its horizontal errors (the vehicle's `gnss:`).
  // seed: the trial's.
  PrecLandAutopilot(const PrecLandParams& params, double mass, double gravity, double datum,
                    double dock_yaw, const GnssParams& nav, std::uint64_t seed);

  // A LANDING_TARGET as the autopilot receives it (PX4 keeps only position_valid frames in
  // MAV_FRAME_LOCAL_NED, mavlink_receiver.cpp handle_message_landing_target).
  void OnLandingTarget(const onboard::mavlink::LandingTarget& m);
  void OnAltitude(const BarometerSample& s) { baro_ = s; }
  void OnLanded(bool landed) { landed_ = landed; }

  // One control step at t: updates the estimate, the navigator when due, and the command.
  void Step(double t, const NavTruth& truth, const Euler& attitude_estimate_G);

  const controller::Trpy& command() const { return command_; }
  bool armed() const { return armed_; }
  PrecLandState state() const { return state_; }
  const NavState& nav() const { return nav_; }
  // The estimate as the autopilot streams it.
  onboard::mavlink::LocalPositionNed LocalPosition() const;

 private:
  struct Setpoint {
    Vec3 p_ned = Vec3::Zero();  // x, y always; z when !land
    bool land = false;          // descend at mpc_land_speed
  };
  struct Target {
    double t = -1.0;  // [s] time_usec of the last message; < 0: none yet
    Vec3 p_ned = Vec3::Zero();
  };

  void UpdateNav(double t, const NavTruth& truth, const Euler& attitude_G);
  void Navigate(double t);
  void RunStart(double t);
  void RunHorizontalApproach(double t);
  void RunDescend(double t);
  void RunSearch(double t);
  bool TargetValid() const { return target_valid_; }
  bool WithinHaccRad() const;
  bool BelowFinalApproachAlt() const;
  bool CanEnterHorizontalApproach() const;
  bool DescendConditionHolds(double t) const;
  void Enter(PrecLandState s, double t);
  bool SwitchToStart(double t);
  void SwitchToHorizontalApproach(double t);
  void SwitchToSearch(double t);
  void SwitchToFallback(double t);
  void HoldHere();
  Vec3 SlewRate(double t, const Vec3& target);
  void Control(double dt);

  PrecLandParams p_;
  double mass_, gravity_, datum_, dock_yaw_;
  Rng rng_;
  NavState nav_;
  NavError nav_error_;  // in local NED's x, y
  std::optional<BarometerSample> baro_;
  bool landed_ = false;
  std::optional<double> last_t_;

  PrecLandState state_ = PrecLandState::kStart;
  bool activated_ = false;
  double next_nav_t_ = 0.0;
  double state_start_t_ = 0.0;
  std::optional<double> point_reached_t_;
  std::optional<double> target_acquired_t_;
  int search_count_ = 0;
  double approach_alt_ned_ = 0.0;  // [m] z held during the horizontal approach
  Target target_;
  bool target_updated_ = false;  // a message since the navigator's last run
  bool target_valid_ = false;
  Setpoint sp_;
  std::optional<double> last_slew_t_;
  Eigen::Vector2d slew_prev_ = Eigen::Vector2d::Zero(), slew_prev2_ = Eigen::Vector2d::Zero();

  Vec3 vel_integral_ = Vec3::Zero();  // [m/s * s] velocity error integral, NED
  double yaw_hold_ = 0.0;             // [rad] heading held (G)
  controller::Trpy command_;
  bool armed_ = true;
};

}  // namespace quadland::sim
