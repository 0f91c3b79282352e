#include "controller/hover.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

// Tuning argument for the defaults (vehicle of SPEC §3.3, autopilot of SPEC §4):
//  - Horizontal: with small angles x'' = g * pitch, and the PID with derivative on the
//    measurement gives the characteristic polynomial s^3 + g kd s^2 + g kp s + g ki. The
//    autopilot's attitude loop (rise ~250 ms, ~20 % overshoot => omega_n ~ 7 rad/s) plus
//    ~100-170 ms of camera latency and frame hold costs ~0.3 rad of phase at 1.2 rad/s, so the
//    outer loop is kept near 1.2 rad/s: kp = 0.16 rad/m (g kp ~ 1.6 s^-2), kd = 0.20 rad s/m
//    (g kd ~ 2 s^-1, damping ~0.8), ki = 0.07 rad/(m s), well inside the Routh bound
//    ki < g kp kd ~ 0.31, enough to cancel a 0.02 rad pitch drift in a few seconds.
//    These defaults must also hold with per-frame vision (latency, no IMU propagation; the
//    onboard program and tests/controller/harness.h fly that way). With the simulator's
//    IMU-propagated fusion (no latency left) a stiffer loop pays: scenes/hover.yaml sets
//    kp 0.32 / ki 0.30 / kd 0.36 (seed 1, 60 s: +-29 mm against +-42 mm with these defaults;
//    0.40 / 0.35 / 0.40 is no better); with 80 ms latency and per-frame fixes (the harness)
//    those gains diverge (0.67 m), so they are not the default.
//  - Vertical: thrust acts within the motor lag (30 ms), so kp = 2.5 s^-2, kd = 2.4 s^-1
//    (omega ~ 1.6 rad/s, damping ~0.76), ki = 0.8 s^-3 to learn the hover thrust error.
//  - Yaw: the autopilot takes a yaw rate, so yaw is a first-order loop; kp = 1.2 s^-1.

namespace quadland::controller {
namespace {

void Require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("hover params: ") + what);
}

// The PID gains with output limits taken from the physical limits.
PidGains WithLimits(PidGains g, double lo, double hi) {
  g.out_min = lo;
  g.out_max = hi;
  return g;
}

bool AllFinite(const PoseEstimate& e) {
  return std::isfinite(e.t) && e.p_G_B.allFinite() && std::isfinite(e.yaw) &&
         (!e.has_velocity || e.v_G_B.allFinite());
}

}  // namespace

void ValidateHoverParams(const HoverParams& p) {
  Require(p.mass > 0 && p.mass <= 100, "mass must be in (0, 100] kg");
  Require(p.gravity > 0 && p.gravity <= 20, "gravity must be in (0, 20] m/s^2");
  Require(p.max_tilt > 0 && p.max_tilt <= 0.7, "max_tilt must be in (0, 0.7] rad");
  Require(p.max_climb_accel > 0 && p.max_climb_accel <= 20, "max_climb_accel in (0, 20]");
  Require(p.max_descent_accel > 0 && p.max_descent_accel < p.gravity,
          "max_descent_accel must be in (0, gravity)");
  Require(p.thrust_max > 0 && p.thrust_max <= 1000, "thrust_max must be in (0, 1000] N");
  Require(p.thrust_min >= 0 && p.thrust_min < p.thrust_max, "thrust_min in [0, thrust_max)");
  Require(p.max_yaw_rate > 0 && p.max_yaw_rate <= 10, "max_yaw_rate in (0, 10] rad/s");
  Require(p.velocity_tau >= 0 && p.velocity_tau <= 2, "velocity_tau in [0, 2] s");
  Require(p.max_prediction >= 0 && p.max_prediction <= 1, "max_prediction in [0, 1] s");
  Require(p.max_gap > 0 && p.max_gap <= 5, "max_gap in (0, 5] s");
  Require(p.blind_brake_time > 0 && p.blind_brake_time <= 5, "blind_brake_time in (0, 5] s");
  Require(p.trim_tau > 0 && p.trim_tau <= 60, "trim_tau in (0, 60] s");
  Require(p.trim_max_speed >= 0 && p.trim_max_speed <= 10, "trim_max_speed in [0, 10] m/s");
  Require(p.blind_velocity_gain > 0 && p.blind_velocity_gain <= 20,
          "blind_velocity_gain in (0, 20] 1/s");
  ValidatePidGains(p.xy);
  ValidatePidGains(p.z);
  ValidatePidGains(p.yaw);
}

HoverParams ParseHoverParams(config::Map& m) {
  using config::Range;
  HoverParams p;
  p.mass = m.Number("mass", p.mass, Range{0.0, 100.0, true, false});
  p.gravity = m.Number("gravity", p.gravity, Range{0.0, 20.0, true, false});
  p.max_tilt = m.Number("max_tilt", p.max_tilt, Range{0.0, 0.7, true, false});
  p.max_climb_accel = m.Number("max_climb_accel", p.max_climb_accel, Range{0.0, 20.0, true, false});
  p.max_descent_accel =
      m.Number("max_descent_accel", p.max_descent_accel, Range{0.0, p.gravity, true, true});
  p.thrust_max = m.Number("thrust_max", p.thrust_max, Range{0.0, 1000.0, true, false});
  p.thrust_min = m.Number("thrust_min", p.thrust_min, Range{0.0, p.thrust_max, false, true});
  p.max_yaw_rate = m.Number("max_yaw_rate", p.max_yaw_rate, Range{0.0, 10.0, true, false});
  p.velocity_tau = m.Number("velocity_tau", p.velocity_tau, Range::Closed(0.0, 2.0));
  p.max_prediction = m.Number("max_prediction", p.max_prediction, Range::Closed(0.0, 1.0));
  p.max_gap = m.Number("max_gap", p.max_gap, Range{0.0, 5.0, true, false});
  p.blind_brake_time =
      m.Number("blind_brake_time", p.blind_brake_time, Range{0.0, 5.0, true, false});
  p.trim_tau = m.Number("trim_tau", p.trim_tau, Range{0.0, 60.0, true, false});
  p.trim_max_speed = m.Number("trim_max_speed", p.trim_max_speed, Range::Closed(0.0, 10.0));
  p.blind_velocity_gain =
      m.Number("blind_velocity_gain", p.blind_velocity_gain, Range{0.0, 20.0, true, false});
  if (auto sub = m.OptionalSubMap("xy")) p.xy = ParsePidGains(*sub, p.xy);
  if (auto sub = m.OptionalSubMap("z")) p.z = ParsePidGains(*sub, p.z);
  if (auto sub = m.OptionalSubMap("yaw")) p.yaw = ParsePidGains(*sub, p.yaw);
  m.Finish();
  ValidateHoverParams(p);
  return p;
}

HoverController::HoverController(const HoverParams& params)
    : params_((ValidateHoverParams(params), params)),
      pid_x_(WithLimits(params.xy, -params.max_tilt, params.max_tilt)),
      pid_y_(WithLimits(params.xy, -params.max_tilt, params.max_tilt)),
      pid_z_(WithLimits(params.z, -params.max_descent_accel, params.max_climb_accel)),
      pid_yaw_(WithLimits(params.yaw, -params.max_yaw_rate, params.max_yaw_rate)) {
  Reset();
}

void HoverController::Reset() {
  pid_x_.Reset();
  pid_y_.Reset();
  pid_z_.Reset();
  pid_yaw_.Reset();
  have_prev_est_ = false;
  v_fd_.setZero();
  yaw_rate_fd_ = 0.0;
  e_H_.setZero();
  v_G_.setZero();
  a_z_ = 0.0;
  last_yaw_ = 0.0;
  blind_ = false;
  trim_roll_ = trim_pitch_ = trim_a_z_ = 0.0;
  dv_since_est_.setZero();
  dv_est_t_ = std::numeric_limits<double>::quiet_NaN();
  last_ = Trpy{};
  last_.thrust = ThrustFor(0.0, 0.0, 0.0);
}

double HoverController::ThrustFor(double a_z, double roll, double pitch) const {
  // Tilt compensation of Eq. 3.9's feed-forward: the vertical component of the thrust must
  // carry m (g + a_z). Roll/pitch are already within max_tilt <= 0.7 rad, so c >= 0.58.
  const double c = std::cos(roll) * std::cos(pitch);
  const double thrust = params_.mass * (params_.gravity + a_z) / c;
  return std::clamp(thrust, params_.thrust_min, params_.thrust_max);
}

void HoverController::UpdateRates(const PoseEstimate& est) {
  // Differentiate only when a new estimate arrives: a controller running faster than the
  // camera would otherwise see zero velocity between frames and a spike at each frame.
  if (!have_prev_est_) {
    have_prev_est_ = true;
    v_fd_.setZero();
    yaw_rate_fd_ = 0.0;
  } else if (est.t > prev_est_t_) {
    const double gap = est.t - prev_est_t_;
    if (gap > params_.max_gap) {
      v_fd_.setZero();
      yaw_rate_fd_ = 0.0;
    } else {
      const Vec3 v_raw = (est.p_G_B - prev_p_) / gap;
      const double r_raw = WrapAngle(est.yaw - prev_yaw_) / gap;
      const double a =
          params_.velocity_tau > 0.0 ? 1.0 - std::exp(-gap / params_.velocity_tau) : 1.0;
      v_fd_ += a * (v_raw - v_fd_);
      yaw_rate_fd_ += a * (r_raw - yaw_rate_fd_);
    }
  } else if (est.t == prev_est_t_) {
    return;  // same estimate again: keep the rates
  }
  // (An estimate older than the previous one restarts the history below.)
  prev_est_t_ = est.t;
  prev_p_ = est.p_G_B;
  prev_yaw_ = est.yaw;
}

Trpy HoverController::Step(double t, double dt, const HoverTarget& target,
                           const PoseEstimate& est) {
  if (!est.valid) return Blind(t, 0.0);
  if (!(dt > 0.0) || !std::isfinite(dt) || !std::isfinite(t) || !AllFinite(est) ||
      !target.p_G_d.allFinite() || !std::isfinite(target.yaw_d) || !target.v_G_d.allFinite()) {
    return last_;
  }
  UpdateRates(est);
  if (est.t != dv_est_t_) {
    dv_est_t_ = est.t;
    dv_since_est_.setZero();
  }
  const Vec3 v_est = est.has_velocity ? est.v_G_B : v_fd_;
  // Between estimates, the velocity is predicted with the net acceleration commanded since the
  // last one (dead reckoning on our own commands; zero right after each new estimate).
  const Vec3 v = v_est + dv_since_est_;
  // Latency compensation: bring the estimate forward to now (never backward).
  const double lead = std::clamp(t - est.t, 0.0, params_.max_prediction);
  const Vec3 p = est.p_G_B + (v_est + 0.5 * dv_since_est_) * lead;

  // Eq. 3.6: errors in the yaw-aligned frame H.
  const Mat3 R_G_H = Eigen::AngleAxisd(est.yaw, Vec3::UnitZ()).toRotationMatrix();
  const Vec3 e_H = R_G_H.transpose() * (target.p_G_d - p);
  const Vec3 v_H = R_G_H.transpose() * (v - target.v_G_d);

  Trpy cmd;
  // Eq. 3.7a/b with the SPEC §2 signs.
  cmd.pitch = pid_x_.Update(e_H.x(), v_H.x(), dt);
  cmd.roll = -pid_y_.Update(e_H.y(), v_H.y(), dt);
  // Eq. 3.9.
  a_z_ = pid_z_.Update(e_H.z(), v_H.z(), dt);
  cmd.thrust = ThrustFor(a_z_, cmd.roll, cmd.pitch);
  // Eq. 3.8 (error wrapped so the vehicle turns the short way round).
  cmd.yaw_rate = pid_yaw_.Update(WrapAngle(target.yaw_d - est.yaw), yaw_rate_fd_, dt);

  // Open-loop velocity change since this estimate: the net acceleration commanded (command
  // minus trim), for braking correctly if the estimate is lost now.
  const Vec3 a_net_H(params_.gravity * (cmd.pitch - trim_pitch_),
                     -params_.gravity * (cmd.roll - trim_roll_), a_z_ - trim_a_z_);
  dv_since_est_ += R_G_H * a_net_H * dt;

  // The trim is what it takes to hold still: learnt only while the set point is fixed and the
  // vehicle slow (a descent's decelerations would bias it).
  if (target.v_G_d.squaredNorm() == 0.0 && v.norm() <= params_.trim_max_speed) {
    const double a_trim = 1.0 - std::exp(-dt / params_.trim_tau);
    trim_roll_ += a_trim * (cmd.roll - trim_roll_);
    trim_pitch_ += a_trim * (cmd.pitch - trim_pitch_);
    trim_a_z_ += a_trim * (a_z_ - trim_a_z_);
  }

  e_H_ = e_H;
  v_G_ = v_est;
  last_yaw_ = est.yaw;
  blind_ = false;
  last_ = cmd;
  return cmd;
}

Trpy HoverController::Blind(double t, double vertical_accel) {
  return BlindCommand(t, vertical_accel, /*brake_z=*/true, params_.max_climb_accel);
}

Trpy HoverController::BlindVertical(double t, double v_z_G, double v_z_d, double a_z_ff,
                                    double a_z_max) {
  if (!std::isfinite(v_z_G) || !std::isfinite(v_z_d)) return Blind(t, a_z_ff);
  if (!std::isfinite(a_z_ff)) a_z_ff = 0.0;
  if (std::isnan(a_z_max)) a_z_max = std::numeric_limits<double>::infinity();
  // Proportional only: the trim already carries the weight; an integrator would wind up on
  // the velocity estimate's own drift.
  const double a = a_z_ff + params_.blind_velocity_gain * (v_z_d - v_z_G);
  return BlindCommand(t, a, /*brake_z=*/false, std::min(params_.max_climb_accel, a_z_max));
}

Trpy HoverController::BlindCommand(double t, double vertical_accel, bool brake_z, double a_z_max) {
  if (!std::isfinite(vertical_accel)) vertical_accel = 0.0;
  if (!std::isfinite(t)) return last_;
  if (!blind_) {
    // Start of a blind period: remember the velocity to brake, in H of the last heading (the
    // heading is held: yaw_rate 0).
    blind_ = true;
    blind_t0_ = t;
    const Mat3 R_G_H = Eigen::AngleAxisd(last_yaw_, Vec3::UnitZ()).toRotationMatrix();
    blind_v0_H_ = R_G_H.transpose() * (v_G_ + dv_since_est_);
  }
  Vec3 a_brake_H = Vec3::Zero();
  if (t - blind_t0_ < params_.blind_brake_time) a_brake_H = -blind_v0_H_ / params_.blind_brake_time;
  const double g = params_.gravity;
  // The trim learnt while the estimate was good, plus the braking manoeuvre.
  const double a_z_hi = std::max(-params_.max_descent_accel, a_z_max);
  const double a_z = std::clamp(trim_a_z_ + (brake_z ? a_brake_H.z() : 0.0) + vertical_accel,
                                -params_.max_descent_accel, a_z_hi);
  Trpy cmd;
  cmd.pitch = std::clamp(trim_pitch_ + a_brake_H.x() / g, -params_.max_tilt, params_.max_tilt);
  cmd.roll = std::clamp(trim_roll_ - a_brake_H.y() / g, -params_.max_tilt, params_.max_tilt);
  cmd.thrust = ThrustFor(a_z, cmd.roll, cmd.pitch);
  cmd.yaw_rate = 0.0;
  // Do not differentiate across the blind gap when the estimate returns.
  have_prev_est_ = false;
  pid_x_.ResetDerivative();
  pid_y_.ResetDerivative();
  pid_z_.ResetDerivative();
  pid_yaw_.ResetDerivative();
  a_z_ = a_z;
  last_ = cmd;
  return cmd;
}

}  // namespace quadland::controller
