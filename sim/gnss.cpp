// The autopilot's GNSS-aided horizontal estimate (see gnss.h).
#include "sim/gnss.h"

#include <cmath>

namespace quadland::sim {

const config::Schema<GnssParams>& GnssParamsSchema() {
  using P = GnssParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("gnss params");
    s.Number("rate", &P::rate_hz, "Hz", "(0, 1000]", "sample rate (LOCAL_POSITION_NED)");
    s.Number("vel_sigma", &P::vel_sigma, "m/s", "[0, 10]",
             "stationary sigma of the horizontal velocity error");
    s.Number("vel_tau", &P::vel_tau, "s", "(0, 1e4]", "its correlation time");
    s.Number("pos_tau", &P::pos_tau, "s", "(0, 1e5]",
             "return time of the position error it integrates");
    return s;
  }();
  return schema;
}

GnssParams ParseGnssParams(config::Map& m) { return GnssParamsSchema().Parse(m); }

NavError::NavError(const GnssParams& params, Rng* rng)
    : vel_sigma_(params.vel_sigma), vel_tau_(params.vel_tau), pos_tau_(params.pos_tau) {
  // Stationary draws: sigma_p^2 = sigma_v^2 tau_v tau_p / (1 + tau_v / tau_p).
  const double tv = vel_tau_, tp = pos_tau_;
  const double pos_sigma = vel_sigma_ * std::sqrt(tv * tp / (1.0 + tv / tp));
  for (int i = 0; i < 2; ++i) {
    pos_[i] = pos_sigma * rng->Normal();
    vel_[i] = vel_sigma_ * rng->Normal();
  }
}

void NavError::Step(double dt, Rng* rng) {
  const double a = std::exp(-dt / vel_tau_);
  for (int i = 0; i < 2; ++i) {
    pos_[i] += (vel_[i] - pos_[i] / pos_tau_) * dt;
    vel_[i] = a * vel_[i] + vel_sigma_ * std::sqrt(1.0 - a * a) * rng->Normal();
  }
}

namespace {

const GnssParams& Validated(const GnssParams& p) {
  GnssParamsSchema().Validate(p);
  return p;
}

}  // namespace

Gnss::Gnss(const GnssParams& params, std::uint64_t seed)
    : p_(Validated(params)),
      rng_(seed, Stream::kGnss),
      period_(1.0 / p_.rate_hz),
      error_(p_, &rng_) {}

std::optional<GnssSample> Gnss::Step(double t, const Vec3& p_G, const Vec3& v_G) {
  const double tol = 1e-9 * period_;
  if (t + tol < static_cast<double>(samples_) * period_) return std::nullopt;
  GnssSample s;
  while (t + tol >= static_cast<double>(samples_) * period_) {
    if (samples_ > 0) error_.Step(period_, &rng_);
    s.t = static_cast<double>(samples_) * period_;
    ++samples_;
  }
  s.p_G = p_G.head<2>() + error_.position();
  s.v_G = v_G.head<2>() + error_.velocity();
  s.v_error = error_.velocity();
  return s;
}

}  // namespace quadland::sim
