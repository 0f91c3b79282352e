// Hover controller (thesis 3.4.2, Eq. 3.6-3.9): position + yaw hold to a trpy command.
//
// Model, per Step (explicit t and dt, no clock):
//  1. Latency compensation (beyond the thesis): the estimate holds at est.t <= t; the velocity
//     is predicted to t with the net acceleration commanded since est.t (command minus trim),
//     v = v_est + dv, and the position extrapolated, p = p_G_B + (v_est + dv/2) lead,
//     lead = min(t - est.t, max_prediction). dv = 0 on each new estimate.
//  2. Eq. 3.6: the position error is expressed in the yaw-aligned frame H (Z_G up, X_H the
//     body's heading projected on the ground plane): e_H = Rz(yaw)^T (p_G_d - p),
//     v_H = Rz(yaw)^T v.
//  3. Eq. 3.7 (derivative on the measurement, see pid.h), signs of SPEC §2, with
//     dv_H = Rz(yaw)^T (v - v_G_d) (v_G_d = 0 reproduces Eq. 3.7 exactly):
//        pitch =  PID_x(e_H.x, dv_H.x)       positive pitch accelerates toward +X_H
//        roll  = -PID_y(e_H.y, dv_H.y)       positive roll accelerates toward -Y_H
//     The x/y integrators (in H) cancel a constant autopilot attitude drift (thesis 5.7).
//  4. Eq. 3.9: a_z = PID_z(e_z, dv_z) [m/s^2];
//        thrust = mass (g + a_z) / (cos(roll) cos(pitch))   (hover thrust m g / (c_roll c_pitch)
//     plus the PID's correction, using the commanded roll and pitch of this step).
//  5. Eq. 3.8: yaw_rate = PID_yaw(wrap(yaw_d - yaw), d yaw/dt).
//  5b. Feed-forward (a moving board): with a_G_d != 0, a_H = Rz(yaw)^T a_G_d adds
//     pitch += a_H.x / g, roll -= a_H.y / g, a_z += a_H.z before the limits.
//  6. Limits: |roll|, |pitch| <= max_tilt; a_z in [-max_descent_accel, max_climb_accel];
//     thrust in [thrust_min, thrust_max]; |yaw_rate| <= max_yaw_rate. The PID output limits are
//     set from these, so anti-windup acts on the physical limits.
// Velocity: the estimate's v_G_B when est.has_velocity, otherwise the finite difference of
// successive estimates (only when est.t advances; Delta t > max_gap resets it), low-pass
// filtered with time constant velocity_tau. The same for the yaw rate.
// Output: always finite and within the limits, whatever the input (non-finite input => the
// previous command is repeated; see Blind() for flying without a usable estimate).
#pragma once

#include <limits>

#include "common/config.h"
#include "controller/pid.h"
#include "controller/types.h"

namespace quadland::controller {

struct HoverParams {
  double mass = 1.0;               // [kg] controller's nominal mass
  double gravity = 9.81;           // [m/s^2]
  double max_tilt = 0.25;          // [rad] limit on |roll| and |pitch| command
  double max_climb_accel = 4.0;    // [m/s^2] upper limit of a_z
  double max_descent_accel = 3.0;  // [m/s^2] |lower limit| of a_z
  double thrust_min = 1.0;         // [N]
  double thrust_max = 20.0;        // [N]
  double max_yaw_rate = 1.0;       // [rad/s]
  double velocity_tau = 0.08;      // [s] low-pass of differentiated estimates
  double max_prediction = 0.25;    // [s] latency compensation cap (0 = off)
  double max_gap = 0.5;            // [s] longer gaps between estimates reset d/dt
  double blind_brake_time = 0.5;   // [s] see Blind()
  double trim_tau = 3.0;           // [s] slow mean of the commands used by Blind()
  double trim_max_speed = 0.2;     // [m/s] trim learnt only below this speed
  // [1/s] vertical-velocity gain of BlindVertical(): a_z = trim + gain (v_z_d - v_z)
  double blind_velocity_gain = 2.0;
  // Position loop: tilt [rad] per metre of error; see hover.cpp for the tuning argument.
  PidGains xy = MakeGains(0.16, 0.07, 0.20, 0.10);
  // Height loop: vertical acceleration [m/s^2] per metre of error.
  PidGains z = MakeGains(2.5, 0.8, 2.4, 2.0);
  // Yaw loop: yaw rate [rad/s] per radian of error.
  PidGains yaw = MakeGains(1.2, 0.05, 0.0, 0.2);
};

// Section `controller.hover`: the keys above and the PID sections `xy`, `z`, `yaw` (hover.cpp).
const config::Schema<HoverParams>& HoverParamsSchema();
// Throws std::invalid_argument when a value is out of its range.
void ValidateHoverParams(const HoverParams& p);
// Absent keys keep the defaults. Calls m.Finish().
HoverParams ParseHoverParams(config::Map& m);

struct HoverTarget {
  Vec3 p_G_d = Vec3::Zero();  // [m] desired CM position in G (X_d of Eq. 3.6)
  double yaw_d = 0.0;         // [rad] desired heading
  // [m/s] velocity feed-forward of a moving set point (a descent ramp), 0 when holding. The
  // D terms act on (v - v_G_d): still no kick on a set-point step (v_G_d is given, never
  // differentiated), and no integrator wind-up fighting a steady descent.
  Vec3 v_G_d = Vec3::Zero();
  // [m/s^2] acceleration feed-forward: what the set point's frame does in the world (a moving
  // board), added to the loops' outputs (tilt a / g in H, a_z), then limited; 0: none.
  Vec3 a_G_d = Vec3::Zero();
};

class HoverController {
 public:
  explicit HoverController(const HoverParams& params = {});

  // Position/yaw hold on a valid estimate. With !est.valid this is Blind(t, 0).
  Trpy Step(double t, double dt, const HoverTarget& target, const PoseEstimate& est);

  // Flying without a usable estimate, from time t [s]: roll/pitch = the learnt trim (the slow
  // mean, time constant trim_tau, of the commanded roll and pitch while holding still -- fixed
  // set point, speed <= trim_max_speed: what cancelled the autopilot's attitude drift and the
  // wind) plus, during the first
  // blind_brake_time of a blind period, the tilt that decelerates the last known velocity
  // (the last estimate's velocity plus the net acceleration commanded since it) to
  // zero at a constant rate (a = -v_last / blind_brake_time, mapped through pitch = a_x / g,
  // roll = -a_y / g in H); thrust = mass (g + I_z + a_brake_z + vertical_accel) /
  // (c_roll c_pitch); yaw_rate 0. The vertical trim is likewise the slow mean of the commanded
  // a_z, not the z integrator: during a descent the integrator also holds the ramp-following
  // error, while the mean command is what kept the vehicle from accelerating.
  // Integrators are frozen; derivative history is cleared so the
  // next Step does not differentiate across the gap. The total a_z is clamped to its limits.
  Trpy Blind(double t, double vertical_accel);
  // Blind flight with vertical-velocity feedback (beyond the thesis): as Blind() for roll, pitch
  // and yaw rate, but the vertical acceleration is
  //     a_z = clamp(trim_a_z + a_z_ff + blind_velocity_gain (v_z_d - v_z_G),
  //                 -max_descent_accel, min(max_climb_accel, a_z_max))
  // on a measured vertical velocity v_z_G [m/s] (an IMU-propagated fusion keeps one without
  // vision), with no open-loop vertical brake (the loop brakes). A biased trim then costs a
  // steady speed error of bias / gain instead of a growing climb or sink. Why vertical only:
  // the propagated horizontal velocity drifts with the attitude error (g * tilt error, ~0.05
  // m/s^2 for 5 mrad), the vertical one only with the residual accelerometer bias. Non-finite
  // v_z_G or v_z_d => Blind(t, a_z_ff). a_z_max [m/s^2] is an extra upper bound (+inf: none).
  Trpy BlindVertical(double t, double v_z_G, double v_z_d, double a_z_ff = 0.0,
                     double a_z_max = std::numeric_limits<double>::infinity());
  // roll [rad], pitch [rad], a_z [m/s^2] trims used by Blind().
  Eigen::Vector3d trim() const { return Eigen::Vector3d(trim_roll_, trim_pitch_, trim_a_z_); }
  // Sets the roll/pitch trim [rad] (the attitude that holds the vehicle still, before any was
  // learnt).
  void SeedTrim(double roll, double pitch) {
    trim_roll_ = roll;
    trim_pitch_ = pitch;
  }

  // Clears integrators, velocity estimates and history.
  void Reset();

  const HoverParams& params() const { return params_; }
  // Diagnostics of the last Step.
  const Vec3& last_error_H() const { return e_H_; }     // [m]
  const Vec3& last_velocity_G() const { return v_G_; }  // [m/s] of the estimate (no dead reckoning)
  double last_accel_z() const { return a_z_; }          // [m/s^2]
  const Pid& pid_x() const { return pid_x_; }
  const Pid& pid_y() const { return pid_y_; }
  const Pid& pid_z() const { return pid_z_; }
  const Pid& pid_yaw() const { return pid_yaw_; }
  const Trpy& last_command() const { return last_; }

 private:
  double ThrustFor(double a_z, double roll, double pitch) const;
  // Blind() / BlindVertical(): a_z = clamp(trim + (brake_z ? vertical brake : 0) + accel).
  Trpy BlindCommand(double t, double vertical_accel, bool brake_z, double a_z_max);
  void UpdateRates(const PoseEstimate& est);

  HoverParams params_;
  Pid pid_x_, pid_y_, pid_z_, pid_yaw_;
  // Finite-difference velocity/yaw-rate estimator state.
  bool have_prev_est_ = false;
  double prev_est_t_ = 0.0;
  Vec3 prev_p_ = Vec3::Zero();
  double prev_yaw_ = 0.0;
  double last_yaw_ = 0.0;     // [rad] yaw of the last Step (H of a blind period)
  Vec3 v_fd_ = Vec3::Zero();  // [m/s]
  double yaw_rate_fd_ = 0.0;  // [rad/s]
  // Trim (slow mean of the commands) and blind period state.
  double trim_roll_ = 0.0, trim_pitch_ = 0.0, trim_a_z_ = 0.0;
  bool blind_ = false;
  double blind_t0_ = 0.0;
  Vec3 blind_v0_H_ = Vec3::Zero();    // [m/s] last known velocity in H at the start
  Vec3 dv_since_est_ = Vec3::Zero();  // [m/s] commanded net velocity change since dv_est_t_
  double dv_est_t_ = std::numeric_limits<double>::quiet_NaN();
  // Diagnostics.
  Vec3 e_H_ = Vec3::Zero();
  Vec3 v_G_ = Vec3::Zero();
  double a_z_ = 0.0;
  Trpy last_;
};

}  // namespace quadland::controller
