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

Gnss::Gnss(const GnssParams& params, std::uint64_t seed) : p_(params), rng_(seed, Stream::kGnss) {
  GnssParamsSchema().Validate(p_);
  period_ = 1.0 / p_.rate_hz;
  // Stationary draws: sigma_p^2 = sigma_v^2 tau_v tau_p / (1 + tau_v / tau_p).
  const double tv = p_.vel_tau, tp = p_.pos_tau;
  const double pos_sigma = p_.vel_sigma * std::sqrt(tv * tp / (1.0 + tv / tp));
  for (int i = 0; i < 2; ++i) {
    pos_error_[i] = pos_sigma * rng_.Normal();
    vel_error_[i] = p_.vel_sigma * rng_.Normal();
  }
}

std::optional<GnssSample> Gnss::Step(double t, const Vec3& p_G, const Vec3& v_G) {
  const double tol = 1e-9 * period_;
  if (t + tol < static_cast<double>(samples_) * period_) return std::nullopt;
  GnssSample s;
  while (t + tol >= static_cast<double>(samples_) * period_) {
    if (samples_ > 0) {
      const double a = std::exp(-period_ / p_.vel_tau);
      for (int i = 0; i < 2; ++i) {
        pos_error_[i] += (vel_error_[i] - pos_error_[i] / p_.pos_tau) * period_;
        vel_error_[i] = a * vel_error_[i] + p_.vel_sigma * std::sqrt(1.0 - a * a) * rng_.Normal();
      }
    }
    s.t = static_cast<double>(samples_) * period_;
    ++samples_;
  }
  s.p_G = p_G.head<2>() + pos_error_;
  s.v_G = v_G.head<2>() + vel_error_;
  s.v_error = vel_error_;
  return s;
}

}  // namespace quadland::sim
