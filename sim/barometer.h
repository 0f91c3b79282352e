// The autopilot's vertical estimate as it reports it to the flight computer (VFR_HUD alt and
// climb): a barometer aided by the accelerometer, as PX4's EKF2 and ArduPilot's EKF3 give it.
//   alt_k   = z_k + d + b_k + n_k,   n_k ~ N(0, alt_noise^2) white,
//   b_k     = b_{k-1} + alt_bias_random_walk sqrt(dt) N(0, 1),  b_0 ~ N(0, alt_bias_sigma^2),
//   climb_k = vz_k + c_k,  c_k Gauss-Markov: sigma climb_noise, correlation climb_correlation_time,
// with z, vz the true CM height and vertical speed in G and d = `datum` the altitude of G's
// origin (the flight code sees only differences: the datum and the bias are unknown to it).
// Sample k is taken on the first step with t >= k / rate. Draws from Rng(seed, kBarometer) in a
// fixed order (b_0, then per sample: n, the bias step, the climb step): a pure function of the
// call sequence and the seed.
#pragma once

#include <cstdint>
#include <optional>

#include "common/config.h"
#include "common/rng.h"
#include "common/schema.h"

namespace quadland::sim {

struct BarometerParams {
  double rate_hz = 50.0;                // [Hz] (0, 1000]
  double datum = 100.0;                 // [m] altitude of G's origin, [-1000, 10000]
  double alt_noise = 0.05;              // [m] white noise per sample, [0, 10]
  double alt_bias_sigma = 0.5;          // [m] turn-on bias, [0, 100]
  double alt_bias_random_walk = 0.01;   // [m/sqrt(s)] bias drift, [0, 10]
  double climb_noise = 0.05;            // [m/s] [0, 10]
  double climb_correlation_time = 0.5;  // [s] (0, 100]
};

// The `barometer:` section of a vehicle asset (every key optional, defaults above; `rate` for
// rate_hz).
const config::Schema<BarometerParams>& BarometerParamsSchema();
BarometerParams ParseBarometerParams(config::Map& m);

struct BarometerSample {
  double t = 0.0;      // [s] k / rate
  double alt = 0.0;    // [m]
  double climb = 0.0;  // [m/s]
  double bias = 0.0;   // [m] b_k (truth, for tests and traces)
};

class Barometer {
 public:
  // Throws std::invalid_argument for a value outside BarometerParamsSchema.
  Barometer(const BarometerParams& params, std::uint64_t seed);
  std::optional<BarometerSample> Step(double t, double z, double vz);

 private:
  BarometerParams p_;
  Rng rng_;
  double period_;
  std::int64_t samples_ = 0;
  double bias_ = 0.0;
  double climb_error_ = 0.0;
};

}  // namespace quadland::sim
