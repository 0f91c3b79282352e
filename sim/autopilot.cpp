#include "sim/autopilot.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace quadland::sim {

AutopilotParams AutopilotParams::WithoutNoise() const {
  AutopilotParams p = *this;
  p.noise.attitude_sigma = 0.0;
  p.noise.rate_sigma = 0.0;
  p.noise.rotor_speed_sigma = 0.0;
  p.noise.drift_initial_sigma = 0.0;
  p.noise.drift_rate = 0.0;
  p.noise.drift_limit = 0.0;
  return p;
}

const config::Schema<AutopilotNoiseParams>& AutopilotNoiseParamsSchema() {
  using N = AutopilotNoiseParams;
  static const config::Schema<N> schema = [] {
    config::Schema<N> s("autopilot noise");
    s.Number("attitude_sigma", &N::attitude_sigma, "rad", "[0, 0.2]",
             "stationary sigma of the roll/pitch estimate error");
    s.Number("attitude_tau", &N::attitude_tau, "s", "(0, 100]", "its correlation time");
    s.Number("rate_sigma", &N::rate_sigma, "rad/s", "[0, 1]",
             "white body-rate noise per loop sample");
    s.Number("rotor_speed_sigma", &N::rotor_speed_sigma, "", "[0, 0.1]",
             "relative white rotor-speed jitter per sample");
    s.Number("drift_initial_sigma", &N::drift_initial_sigma, "rad", "[0, 0.2]",
             "sigma of the initial pitch bias");
    s.Number("drift_rate", &N::drift_rate, "rad/s", "[-0.1, 0.1]",
             "growth rate of the pitch bias (signed)");
    s.Number("drift_limit", &N::drift_limit, "rad", "[0, 0.5]", "bound on |pitch bias|");
    return s;
  }();
  return schema;
}

const config::Schema<AutopilotParams>& AutopilotParamsSchema() {
  using P = AutopilotParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("autopilot params");
    s.Number("rate", &P::rate_hz, "Hz", "(0, 1e4]", "inner loop rate");
    s.Number("attitude_kp", &P::attitude_kp, "1/s^2", "(0, 1e4]",
             "angle error -> angular acceleration");
    s.Number("attitude_ki", &P::attitude_ki, "1/s^3", "[0, 1e5]", "integral of the angle error");
    s.Number("attitude_kd", &P::attitude_kd, "1/s", "[0, 1e3]",
             "body rate -> angular acceleration (damping)");
    s.Number("attitude_i_limit", &P::attitude_i_limit, "rad s", "(0, 100]",
             "anti-windup bound on each angle integral");
    s.Number("yaw_rate_kp", &P::yaw_rate_kp, "1/s", "(0, 1e3]",
             "yaw rate error -> yaw acceleration");
    s.Number("yaw_rate_ki", &P::yaw_rate_ki, "1/s^2", "[0, 1e4]", "integral of the yaw rate error");
    s.Number("yaw_rate_i_limit", &P::yaw_rate_i_limit, "rad", "(0, 100]",
             "anti-windup bound on the yaw rate integral");
    s.Section("noise", &P::noise, AutopilotNoiseParamsSchema());
    return s;
  }();
  return schema;
}

AutopilotParams ParseAutopilotParams(config::Map& m) { return AutopilotParamsSchema().Parse(m); }

Autopilot::Autopilot(const AutopilotParams& params, const RotorParams& rotor, const Vec3& inertia_B,
                     std::uint64_t seed)
    : p_(params), rotor_(rotor), inertia_B_(inertia_B), rng_(seed, Stream::kAutopilot) {
  if (!(inertia_B.minCoeff() > 0.0) || !inertia_B.allFinite()) {
    throw std::invalid_argument("Autopilot: inertia must be positive and finite");
  }
  if (!(p_.rate_hz > 0.0) || !std::isfinite(p_.rate_hz)) {
    throw std::invalid_argument("Autopilot: rate must be positive and finite");
  }
  period_ = 1.0 / p_.rate_hz;
  // Start the estimate errors in their stationary distribution, so a trial has no transient
  // that depends on when the noise was switched on. Draw order is fixed (see header).
  const AutopilotNoiseParams& n = p_.noise;
  att_err_roll_ = n.attitude_sigma * rng_.Normal();
  att_err_pitch_ = n.attitude_sigma * rng_.Normal();
  pitch_bias0_ = n.drift_initial_sigma * rng_.Normal();
}

const AutopilotOutput& Autopilot::Step(double t, double dt, const TrpyCommand& cmd,
                                       const Mat3& R_G_B, const Vec3& omega_B) {
  if (!(dt > 0.0) || !std::isfinite(t)) {
    throw std::invalid_argument("Autopilot::Step: t must be finite and dt > 0");
  }
  if (!std::isfinite(cmd.thrust) || !std::isfinite(cmd.roll) || !std::isfinite(cmd.pitch) ||
      !std::isfinite(cmd.yaw_rate)) {
    throw std::invalid_argument("Autopilot::Step: non-finite trpy command");
  }
  // Tick k is due at k * period; the small tolerance keeps a 1 kHz caller whose t is an
  // accumulated sum from missing a 500 Hz tick by one ulp. Several ticks run when the caller's
  // step is longer than the loop period.
  const double tol = 1e-9 * period_;
  while (t + tol >= static_cast<double>(ticks_) * period_) {
    Tick(static_cast<double>(ticks_) * period_, cmd, R_G_B, omega_B);
    ++ticks_;
  }
  return out_;
}

void Autopilot::Tick(double t, const TrpyCommand& cmd, const Mat3& R_G_B, const Vec3& omega_B) {
  const AutopilotNoiseParams& n = p_.noise;
  const double Ts = period_;

  // Estimate errors: exact discretisation of a first-order Gauss-Markov process.
  const double a = std::exp(-Ts / n.attitude_tau);
  const double s = n.attitude_sigma * std::sqrt(1.0 - a * a);
  att_err_roll_ = a * att_err_roll_ + s * rng_.Normal();
  att_err_pitch_ = a * att_err_pitch_ + s * rng_.Normal();
  const Vec3 rate_noise(rng_.Normal(), rng_.Normal(), rng_.Normal());
  double jitter[4];
  for (double& j : jitter) j = rng_.Normal();

  double bias = pitch_bias0_ + n.drift_rate * t;
  bias = std::clamp(bias, -n.drift_limit, n.drift_limit);

  const Euler truth = EulerFromRotation(R_G_B);
  Euler est;
  est.roll = truth.roll + att_err_roll_ + estimate_offset_.roll;
  est.pitch = truth.pitch + att_err_pitch_ + bias + estimate_offset_.pitch;
  est.yaw = estimate_offset_.yaw == 0.0 ? truth.yaw : WrapAngle(truth.yaw + estimate_offset_.yaw);
  const Vec3 omega_hat = omega_B + n.rate_sigma * rate_noise;

  // Roll and pitch: PID, derivative on the measured body rate (no derivative kick on a step).
  const double e_roll = WrapAngle(cmd.roll - est.roll);
  const double e_pitch = WrapAngle(cmd.pitch - est.pitch);
  i_roll_ = std::clamp(i_roll_ + e_roll * Ts, -p_.attitude_i_limit, p_.attitude_i_limit);
  i_pitch_ = std::clamp(i_pitch_ + e_pitch * Ts, -p_.attitude_i_limit, p_.attitude_i_limit);
  const double alpha_x = p_.attitude_kp * e_roll + p_.attitude_ki * i_roll_ -
                         p_.attitude_kd * omega_hat.x();  // [rad/s^2]
  const double alpha_y = p_.attitude_kp * e_pitch + p_.attitude_ki * i_pitch_ -
                         p_.attitude_kd * omega_hat.y();  // [rad/s^2]
  // Yaw: PI on the rate.
  const double e_r = cmd.yaw_rate - omega_hat.z();
  i_yaw_rate_ = std::clamp(i_yaw_rate_ + e_r * Ts, -p_.yaw_rate_i_limit, p_.yaw_rate_i_limit);
  const double alpha_z = p_.yaw_rate_kp * e_r + p_.yaw_rate_ki * i_yaw_rate_;

  const double thrust_max = 4.0 * rotor_.b * rotor_.omega_max * rotor_.omega_max;
  out_.U = {std::clamp(cmd.thrust, 0.0, thrust_max), inertia_B_.x() * alpha_x,
            inertia_B_.y() * alpha_y, inertia_B_.z() * alpha_z};
  const MixResult mix = Mix(rotor_, out_.U);
  out_.saturated = mix.saturated;
  for (int i = 0; i < 4; ++i) {
    // Jitter is applied after the mixer (it is the ESC/motor's, not the controller's) and kept
    // within the speed limits.
    out_.omega[i] = std::clamp(mix.omega[i] * (1.0 + n.rotor_speed_sigma * jitter[i]),
                               rotor_.omega_min, rotor_.omega_max);
  }
  out_.estimate = est;
  out_.pitch_bias = bias;
}

void Autopilot::PrimeEstimate(const Mat3& R_G_B) {
  const AutopilotNoiseParams& n = p_.noise;
  const Euler truth = EulerFromRotation(R_G_B);
  out_.estimate.roll = truth.roll + att_err_roll_;
  out_.estimate.pitch =
      truth.pitch + att_err_pitch_ + std::clamp(pitch_bias0_, -n.drift_limit, n.drift_limit);
  out_.estimate.yaw = truth.yaw;
  out_.pitch_bias = std::clamp(pitch_bias0_, -n.drift_limit, n.drift_limit);
}

}  // namespace quadland::sim
