// The autopilot's vertical estimate (see barometer.h).
#include "sim/barometer.h"

#include <cmath>
#include <stdexcept>

namespace quadland::sim {

BarometerParams ParseBarometerParams(config::Map& m) {
  using config::Range;
  BarometerParams p;
  p.rate_hz = m.Number("rate", p.rate_hz, Range::Positive(1000));
  p.datum = m.Number("datum", p.datum, Range::Closed(-1000, 10000));
  p.alt_noise = m.Number("alt_noise", p.alt_noise, Range::Closed(0, 10));
  p.alt_bias_sigma = m.Number("alt_bias_sigma", p.alt_bias_sigma, Range::Closed(0, 100));
  p.alt_bias_random_walk =
      m.Number("alt_bias_random_walk", p.alt_bias_random_walk, Range::Closed(0, 10));
  p.climb_noise = m.Number("climb_noise", p.climb_noise, Range::Closed(0, 10));
  p.climb_correlation_time =
      m.Number("climb_correlation_time", p.climb_correlation_time, Range::Positive(100));
  m.Finish();
  return p;
}

Barometer::Barometer(const BarometerParams& params, std::uint64_t seed)
    : p_(params), rng_(seed, Stream::kBarometer) {
  if (!(p_.rate_hz > 0.0) || !std::isfinite(p_.rate_hz)) {
    throw std::invalid_argument("Barometer: rate must be > 0");
  }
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
