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

const config::Schema<HoverParams>& HoverParamsSchema() {
  using P = HoverParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("hover params");
    s.Number("mass", &P::mass, "kg", "(0, 100]", "the controller's nominal mass");
    s.Number("gravity", &P::gravity, "m/s^2", "(0, 20]", "gravity of Eq. 3.9");
    s.Number("max_tilt", &P::max_tilt, "rad", "(0, 0.7]", "limit of |roll| and |pitch| commands");
    s.Number("max_climb_accel", &P::max_climb_accel, "m/s^2", "(0, 20]", "upper limit of a_z");
    s.Number("max_descent_accel", &P::max_descent_accel, "m/s^2", "(0, gravity)",
             "|lower limit| of a_z");
    s.Number("thrust_max", &P::thrust_max, "N", "(0, 1000]", "largest thrust command");
    s.Number("thrust_min", &P::thrust_min, "N", "[0, thrust_max)", "smallest thrust command");
    s.Number("max_yaw_rate", &P::max_yaw_rate, "rad/s", "(0, 10]", "limit of the yaw rate command");
    s.Number("velocity_tau", &P::velocity_tau, "s", "[0, 2]",
             "low-pass of differentiated estimates");
    s.Number("max_prediction", &P::max_prediction, "s", "[0, 1]",
             "latency compensation cap (0 = off)");
    s.Number("max_gap", &P::max_gap, "s", "(0, 5]", "longer gaps between estimates reset d/dt");
    s.Number("blind_brake_time", &P::blind_brake_time, "s", "(0, 5]",
             "blind flight brakes the last velocity over this time");
    s.Number("trim_tau", &P::trim_tau, "s", "(0, 60]",
             "slow mean of the commands used by blind flight");
    s.Number("trim_max_speed", &P::trim_max_speed, "m/s", "[0, 10]",
             "trim learnt only below this speed");
    s.Number("blind_velocity_gain", &P::blind_velocity_gain, "1/s", "(0, 20]",
             "BlindVertical: a_z = trim + gain (v_z_d - v_z)");
    s.Section("xy", &P::xy, PidGainsSchema());
    s.Section("z", &P::z, PidGainsSchema());
    s.Section("yaw", &P::yaw, PidGainsSchema());
    return s;
  }();
  return schema;
}

void ValidateHoverParams(const HoverParams& p) { HoverParamsSchema().Validate(p); }

HoverParams ParseHoverParams(config::Map& m) { return HoverParamsSchema().Parse(m); }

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
      !target.p_G_d.allFinite() || !std::isfinite(target.yaw_d) || !target.v_G_d.allFinite() ||
      !target.a_G_d.allFinite()) {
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
  const Vec3 a_H = R_G_H.transpose() * target.a_G_d;
  if (!target.a_G_d.isZero(0.0)) {
    const double tilt = params_.max_tilt;
    cmd.pitch = std::clamp(cmd.pitch + a_H.x() / params_.gravity, -tilt, tilt);
    cmd.roll = std::clamp(cmd.roll - a_H.y() / params_.gravity, -tilt, tilt);
    a_z_ = std::clamp(a_z_ + a_H.z(), -params_.max_descent_accel, params_.max_climb_accel);
  }
  cmd.thrust = ThrustFor(a_z_, cmd.roll, cmd.pitch);
  // Eq. 3.8 (error wrapped so the vehicle turns the short way round).
  cmd.yaw_rate = pid_yaw_.Update(WrapAngle(target.yaw_d - est.yaw), yaw_rate_fd_, dt);

  // Open-loop velocity change since this estimate: the net acceleration commanded (command
  // minus trim), for braking correctly if the estimate is lost now.
  const Vec3 a_net_H(params_.gravity * (cmd.pitch - trim_pitch_),
                     -params_.gravity * (cmd.roll - trim_roll_), a_z_ - trim_a_z_);
  // (The feed-forward moves the vehicle with the board: no velocity relative to it.)
  if (!target.a_G_d.isZero(0.0)) {
    dv_since_est_ += R_G_H * (a_net_H - a_H) * dt;
  } else {
    dv_since_est_ += R_G_H * a_net_H * dt;
  }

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
