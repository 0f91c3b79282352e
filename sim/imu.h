// IMU model (SPEC §4, issue 2): a 3-axis gyroscope and a 3-axis accelerometer at the CM, aligned
// with B, sampled at `rate_hz`. The standard continuous-time model (Kalibr's "IMU noise model";
// the same as RotorS' gazebo_imu_plugin, whose ADIS16448 figures are the defaults here):
//   gyro_B  = w_B + b_g + b_g0 + n_g,      accel_B = f_B + b_a + b_a0 + n_a
// with w_B [rad/s] the true body rate, f_B [m/s^2] the true specific force in B (R_B_G (a_G - g_G);
// (0, 0, +g) at rest), n white with density sigma (discretised as sigma / sqrt(dt_s), dt_s the
// sample interval), b a first-order Gauss-Markov bias driven by white noise of density
// sigma_b (random walk) with correlation time tau, discretised exactly:
//   b_{k+1} = e^{-dt_s/tau} b_k + sigma_b sqrt(tau/2 (1 - e^{-2 dt_s/tau})) N(0, 1)
// (-> sigma_b sqrt(dt_s) N(0,1), a pure random walk, as tau -> inf), and b0 a turn-on bias drawn
// once per trial, N(0, sigma_0) per axis. All draws come from Rng(seed, Stream::kImu) in a fixed
// order: turn-on biases (gyro xyz, accel xyz) at construction; per sample gyro white xyz,
// accel white xyz, gyro bias xyz, accel bias xyz.
//
// Timing: Step(t, dt, ...) is called at the vehicle's step. Sample k is taken on the first call
// with t >= k / rate_hz (k = 0, 1, ...), from the truth passed in that call (point sampling,
// no averaging); other calls return nothing. No clock or file access: a pure function of the
// call sequence and the seed.
#pragma once

#include <cstdint>
#include <optional>

#include "common/config.h"
#include "common/geometry.h"
#include "common/rng.h"
#include "common/schema.h"

namespace quadland::sim {

struct ImuParams {
  double rate_hz = 200.0;                      // [Hz] sample rate, (0, 10000]
  double gyro_noise_density = 3.39e-4;         // [rad/s/sqrt(Hz)] white noise, [0, 1]
  double gyro_bias_random_walk = 3.88e-5;      // [rad/s^2/sqrt(Hz)] bias diffusion, [0, 1]
  double gyro_bias_correlation_time = 1000.0;  // [s] bias Gauss-Markov time, (0, 1e9]
  double gyro_turn_on_bias_sigma = 8.7e-3;     // [rad/s] per-trial constant bias sigma, [0, 1]
  double accel_noise_density = 4.0e-3;         // [m/s^2/sqrt(Hz)] white noise, [0, 10]
  double accel_bias_random_walk = 6.0e-3;      // [m/s^3/sqrt(Hz)] bias diffusion, [0, 10]
  double accel_bias_correlation_time = 300.0;  // [s] bias Gauss-Markov time, (0, 1e9]
  double accel_turn_on_bias_sigma = 0.196;     // [m/s^2] per-trial constant bias sigma, [0, 10]

  // The same rate with every noise, bias and turn-on term zero (a perfect IMU).
  ImuParams WithoutNoise() const;
};

// The `imu:` section of a vehicle asset: every key optional (defaults above), the field names
// with `rate` for rate_hz (imu.cpp). Parse throws ConfigErrors.
const config::Schema<ImuParams>& ImuParamsSchema();
ImuParams ParseImuParams(config::Map& m);

struct ImuSample {
  double t = 0.0;         // [s] sample time k / rate_hz
  Vec3 gyro_B{0, 0, 0};   // [rad/s] measured angular rate of B, in B
  Vec3 accel_B{0, 0, 0};  // [m/s^2] measured specific force, in B
};

class Imu {
 public:
  // Throws std::invalid_argument for a value outside ImuParamsSchema. seed: the trial seed.
  Imu(const ImuParams& params, std::uint64_t seed);

  // t [s]: time of the truth passed (non-decreasing across calls); dt [s] > 0: the caller's step
  // (checked, not used by the model). w_B [rad/s], f_B [m/s^2]: truth (sim::VehicleState w_B,
  // f_B). Returns the sample when one is due at this call. If the caller's step is longer than
  // the sample interval, only the latest due sample is returned (the skipped ones still advance
  // the biases, so statistics do not depend on the caller's step).
  std::optional<ImuSample> Step(double t, double dt, const Vec3& w_B, const Vec3& f_B);

  // Current total biases (drifting + turn-on), for tests and logs.
  Vec3 gyro_bias() const { return gyro_bias_ + gyro_bias0_; }     // [rad/s]
  Vec3 accel_bias() const { return accel_bias_ + accel_bias0_; }  // [m/s^2]
  const ImuParams& params() const { return p_; }
  std::int64_t samples() const { return samples_; }

 private:
  ImuParams p_;
  Rng rng_;
  double period_;             // [s]
  std::int64_t samples_ = 0;  // samples taken; the next is due at samples_ * period_
  Vec3 gyro_bias0_, accel_bias0_;
  Vec3 gyro_bias_{0, 0, 0}, accel_bias_{0, 0, 0};
};

}  // namespace quadland::sim
