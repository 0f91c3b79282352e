#include "controller/pid.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "common/geometry.h"

namespace quadland::controller {

void ValidatePidGains(const PidGains& g) {
  auto finite_nonneg = [](double v, const char* name) {
    if (!std::isfinite(v) || v < 0.0) {
      throw std::invalid_argument(std::string("PID ") + name + " must be finite and >= 0");
    }
  };
  finite_nonneg(g.kp, "kp");
  finite_nonneg(g.ki, "ki");
  finite_nonneg(g.kd, "kd");
  finite_nonneg(g.back_calc_gain, "back_calc_gain");
  finite_nonneg(g.derivative_tau, "derivative_tau");
  // Limits may be infinite (unbounded) but not NaN.
  if (std::isnan(g.out_min) || std::isnan(g.out_max) || g.out_min > g.out_max) {
    throw std::invalid_argument("PID out_min must be <= out_max");
  }
  if (std::isnan(g.integral_limit) || g.integral_limit < 0.0) {
    throw std::invalid_argument("PID integral_limit must be >= 0");
  }
}

PidGains ParsePidGains(config::Map& m, const PidGains& defaults) {
  PidGains g = defaults;
  const config::Range gain = config::Range::NonNegative(1e4);
  g.kp = m.Number("kp", defaults.kp, gain);
  g.ki = m.Number("ki", defaults.ki, gain);
  g.kd = m.Number("kd", defaults.kd, gain);
  g.integral_limit =
      m.Number("integral_limit", defaults.integral_limit, config::Range::NonNegative(1e6));
  g.derivative_tau =
      m.Number("derivative_tau", defaults.derivative_tau, config::Range::NonNegative(10.0));
  const std::string aw =
      m.Choice("anti_windup", {"clamp", "back_calculation"},
               defaults.anti_windup == AntiWindup::kClamp ? "clamp" : "back_calculation");
  g.anti_windup = aw == "clamp" ? AntiWindup::kClamp : AntiWindup::kBackCalculation;
  g.back_calc_gain =
      m.Number("back_calc_gain", defaults.back_calc_gain, config::Range::NonNegative(1e3));
  m.Finish();
  return g;
}

Pid::Pid(const PidGains& gains) : gains_(gains) {
  ValidatePidGains(gains_);
  Reset();
}

void Pid::Reset() {
  integral_ = 0.0;
  ResetDerivative();
  // The "previous output" must itself respect the limits (they need not contain 0).
  output_ = std::clamp(0.0, gains_.out_min, gains_.out_max);
  p_ = d_ = 0.0;
  saturated_ = false;
}

void Pid::ResetDerivative() {
  rate_f_ = 0.0;
  have_rate_ = false;
  prev_meas_ = 0.0;
  have_prev_ = false;
}

double Pid::ClampIntegral(double i) const {
  return std::clamp(i, -gains_.integral_limit, gains_.integral_limit);
}

void Pid::set_integral(double i) {
  if (std::isfinite(i)) integral_ = ClampIntegral(i);
}

double Pid::Update(double error, double measurement_rate, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt) || !std::isfinite(error) ||
      !std::isfinite(measurement_rate)) {
    return output_;
  }
  // Derivative filter: exact discretisation of a first-order lag, stable for any dt.
  if (!have_rate_ || gains_.derivative_tau <= 0.0) {
    rate_f_ = measurement_rate;
    have_rate_ = true;
  } else {
    const double a = 1.0 - std::exp(-dt / gains_.derivative_tau);
    rate_f_ += a * (measurement_rate - rate_f_);
  }
  p_ = gains_.kp * error;
  d_ = -gains_.kd * rate_f_;

  const double lo = gains_.out_min;
  const double hi = gains_.out_max;
  const double step_i = gains_.ki * error * dt;
  if (gains_.anti_windup == AntiWindup::kClamp) {
    // Conditional integration: integrate only if that does not push a saturated output
    // further out. Judged on the output the candidate integrator would give.
    const double candidate = ClampIntegral(integral_ + step_i);
    const double u_candidate = p_ + candidate + d_;
    const bool pushes_high = u_candidate > hi && step_i > 0.0;
    const bool pushes_low = u_candidate < lo && step_i < 0.0;
    if (!pushes_high && !pushes_low) integral_ = candidate;
  } else {
    // Back-calculation: the saturation excess of the previous-integrator output drains I.
    const double u_unsat = p_ + integral_ + d_;
    const double u_sat = std::clamp(u_unsat, lo, hi);
    integral_ = ClampIntegral(integral_ + step_i + gains_.back_calc_gain * (u_sat - u_unsat) * dt);
  }
  const double u_unsat = p_ + integral_ + d_;
  output_ = std::clamp(u_unsat, lo, hi);
  saturated_ = u_unsat > hi || u_unsat < lo;
  return output_;
}

double Pid::Step(double setpoint, double measurement, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt) || !std::isfinite(setpoint) ||
      !std::isfinite(measurement)) {
    return output_;
  }
  const double rate = have_prev_ ? (measurement - prev_meas_) / dt : 0.0;
  prev_meas_ = measurement;
  have_prev_ = true;
  return Update(setpoint - measurement, rate, dt);
}

double Pid::StepAngle(double setpoint, double measurement, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt) || !std::isfinite(setpoint) ||
      !std::isfinite(measurement)) {
    return output_;
  }
  const double rate = have_prev_ ? WrapAngle(measurement - prev_meas_) / dt : 0.0;
  prev_meas_ = measurement;
  have_prev_ = true;
  return Update(WrapAngle(setpoint - measurement), rate, dt);
}

}  // namespace quadland::controller
