// The autopilot's vertical estimate (see barometer.h).
#include "sim/barometer.h"

#include <cmath>

namespace quadland::sim {

const config::Schema<BarometerParams>& BarometerParamsSchema() {
  using P = BarometerParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("barometer params");
    s.Number("rate", &P::rate_hz, "Hz", "(0, 1000]", "sample rate (VFR_HUD)");
    s.Number("datum", &P::datum, "m", "[-1000, 10000]", "altitude of the board's top face");
    s.Number("alt_noise", &P::alt_noise, "m", "[0, 10]", "white noise of the altitude");
    s.Number("alt_bias_sigma", &P::alt_bias_sigma, "m", "[0, 100]", "turn-on offset");
    s.Number("alt_bias_random_walk", &P::alt_bias_random_walk, "m/sqrt(s)", "[0, 10]",
             "slow drift of the offset");
    s.Number("climb_noise", &P::climb_noise, "m/s", "[0, 10]", "error of the climb rate");
    s.Number("climb_correlation_time", &P::climb_correlation_time, "s", "(0, 100]",
             "its correlation time");
    return s;
  }();
  return schema;
}

BarometerParams ParseBarometerParams(config::Map& m) { return BarometerParamsSchema().Parse(m); }

Barometer::Barometer(const BarometerParams& params, std::uint64_t seed)
    : p_(params), rng_(seed, Stream::kBarometer) {
  BarometerParamsSchema().Validate(p_);
  period_ = 1.0 / p_.rate_hz;
  bias_ = p_.alt_bias_sigma * rng_.Normal();
  climb_error_ = p_.climb_noise * rng_.Normal();
}

std::optional<BarometerSample> Barometer::Step(double t, double z, double vz) {
  const double tol = 1e-9 * period_;
  if (t + tol < static_cast<double>(samples_) * period_) return std::nullopt;
  BarometerSample s;
  while (t + tol >= static_cast<double>(samples_) * period_) {
    s.t = static_cast<double>(samples_) * period_;
    s.bias = bias_;
    s.alt = z + p_.datum + bias_ + p_.alt_noise * rng_.Normal();
    s.climb = vz + climb_error_;
    bias_ += p_.alt_bias_random_walk * std::sqrt(period_) * rng_.Normal();
    const double a = std::exp(-period_ / p_.climb_correlation_time);
    climb_error_ = a * climb_error_ + p_.climb_noise * std::sqrt(1.0 - a * a) * rng_.Normal();
    ++samples_;
  }
  return s;
}

}  // namespace quadland::sim
