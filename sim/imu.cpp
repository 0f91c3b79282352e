#include "sim/imu.h"

#include <cmath>
#include <stdexcept>

namespace quadland::sim {
namespace {

Vec3 Normal3(Rng& rng) {
  // Evaluation order fixed explicitly (function arguments have none).
  const double x = rng.Normal();
  const double y = rng.Normal();
  const double z = rng.Normal();
  return {x, y, z};
}

// Per-step decay and driving-noise sigma of a Gauss-Markov bias with random-walk density
// sigma_b and correlation time tau over dt (exact discretisation; expm1 keeps it accurate for
// tau >> dt, where it tends to the random walk sigma_b sqrt(dt)).
struct GaussMarkovStep {
  double a;
  double s;
};
GaussMarkovStep Discretise(double sigma_b, double tau, double dt) {
  const double a = std::exp(-dt / tau);
  const double s = sigma_b * std::sqrt(-0.5 * tau * std::expm1(-2.0 * dt / tau));
  return {a, s};
}

}  // namespace

ImuParams ImuParams::WithoutNoise() const {
  ImuParams p = *this;
  p.gyro_noise_density = 0.0;
  p.gyro_bias_random_walk = 0.0;
  p.gyro_turn_on_bias_sigma = 0.0;
  p.accel_noise_density = 0.0;
  p.accel_bias_random_walk = 0.0;
  p.accel_turn_on_bias_sigma = 0.0;
  return p;
}

const config::Schema<ImuParams>& ImuParamsSchema() {
  using P = ImuParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("imu params");
    s.Number("rate", &P::rate_hz, "Hz", "(0, 1e4]", "sample rate");
    s.Number("gyro_noise_density", &P::gyro_noise_density, "rad/s/sqrt(Hz)", "[0, 1]",
             "gyro white noise");
    s.Number("gyro_bias_random_walk", &P::gyro_bias_random_walk, "rad/s^2/sqrt(Hz)", "[0, 1]",
             "gyro bias diffusion");
    s.Number("gyro_bias_correlation_time", &P::gyro_bias_correlation_time, "s", "(0, 1e9]",
             "gyro bias Gauss-Markov time");
    s.Number("gyro_turn_on_bias_sigma", &P::gyro_turn_on_bias_sigma, "rad/s", "[0, 1]",
             "per-trial constant gyro bias sigma");
    s.Number("accel_noise_density", &P::accel_noise_density, "m/s^2/sqrt(Hz)", "[0, 10]",
             "accelerometer white noise");
    s.Number("accel_bias_random_walk", &P::accel_bias_random_walk, "m/s^3/sqrt(Hz)", "[0, 10]",
             "accelerometer bias diffusion");
    s.Number("accel_bias_correlation_time", &P::accel_bias_correlation_time, "s", "(0, 1e9]",
             "accelerometer bias Gauss-Markov time");
    s.Number("accel_turn_on_bias_sigma", &P::accel_turn_on_bias_sigma, "m/s^2", "[0, 10]",
             "per-trial constant accelerometer bias sigma");
    return s;
  }();
  return schema;
}

ImuParams ParseImuParams(config::Map& m) { return ImuParamsSchema().Parse(m); }

Imu::Imu(const ImuParams& params, std::uint64_t seed) : p_(params), rng_(seed, Stream::kImu) {
  ImuParamsSchema().Validate(p_);
  period_ = 1.0 / p_.rate_hz;
  gyro_bias0_ = p_.gyro_turn_on_bias_sigma * Normal3(rng_);
  accel_bias0_ = p_.accel_turn_on_bias_sigma * Normal3(rng_);
}

std::optional<ImuSample> Imu::Step(double t, double dt, const Vec3& w_B, const Vec3& f_B) {
  if (!(dt > 0.0) || !std::isfinite(t)) {
    throw std::invalid_argument("Imu::Step: t must be finite and dt > 0");
  }
  const double tol = 1e-9 * period_;
  if (t + tol < static_cast<double>(samples_) * period_) return std::nullopt;

  const double sg = p_.gyro_noise_density / std::sqrt(period_);
  const double sa = p_.accel_noise_density / std::sqrt(period_);
  const GaussMarkovStep bg =
      Discretise(p_.gyro_bias_random_walk, p_.gyro_bias_correlation_time, period_);
  const GaussMarkovStep ba =
      Discretise(p_.accel_bias_random_walk, p_.accel_bias_correlation_time, period_);

  ImuSample s;
  while (t + tol >= static_cast<double>(samples_) * period_) {
    // The sample uses the bias as it stands, then the bias moves on to the next sample.
    const Vec3 ng = sg * Normal3(rng_);
    const Vec3 na = sa * Normal3(rng_);
    s.t = static_cast<double>(samples_) * period_;
    s.gyro_B = w_B + gyro_bias_ + gyro_bias0_ + ng;
    s.accel_B = f_B + accel_bias_ + accel_bias0_ + na;
    gyro_bias_ = bg.a * gyro_bias_ + bg.s * Normal3(rng_);
    accel_bias_ = ba.a * accel_bias_ + ba.s * Normal3(rng_);
    ++samples_;
  }
  return s;
}

}  // namespace quadland::sim
