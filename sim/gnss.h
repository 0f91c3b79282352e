// The autopilot's GNSS-aided horizontal estimate as it streams it (LOCAL_POSITION_NED x, y, vx,
// vy): the truth plus NavError's errors. Sample k is taken on the first step with t >= k / rate.
// Draws from Rng(seed, kGnss): a pure function of the call sequence and the seed.
#pragma once

#include <cstdint>
#include <optional>

#include "common/config.h"
#include "common/geometry.h"
#include "common/rng.h"
#include "common/schema.h"

namespace quadland::sim {

struct GnssParams {
  double rate_hz = 10.0;    // [Hz] (0, 1000]
  double vel_sigma = 0.05;  // [m/s] stationary sigma of the horizontal velocity error, [0, 10]
  double vel_tau = 1.0;     // [s] its correlation time, (0, 1e4]
  double pos_tau = 300.0;   // [s] return time of the position error it integrates, (0, 1e5]
};

// The `gnss:` section of a vehicle asset (every key optional, defaults above; `rate` for
// rate_hz).
const config::Schema<GnssParams>& GnssParamsSchema();
GnssParams ParseGnssParams(config::Map& m);

// The horizontal errors of a GNSS-aided EKF (EKF2 on a standard receiver), agreeing with each
// other as an EKF's do: per axis the velocity error e_v is Gauss-Markov, stationary sigma
// vel_sigma over vel_tau, and the position error integrates it, leaking back over pos_tau
// (de_p/dt = e_v - e_p / pos_tau); both start stationary. Draws, in a fixed order: per axis e_p
// then e_v at construction, then per step and axis the e_v step.
class NavError {
 public:
  NavError(const GnssParams& params, Rng* rng);
  void Step(double dt, Rng* rng);                           // dt [s] > 0
  const Eigen::Vector2d& position() const { return pos_; }  // [m] e_p
  const Eigen::Vector2d& velocity() const { return vel_; }  // [m/s] e_v

 private:
  double vel_sigma_, vel_tau_, pos_tau_;
  Eigen::Vector2d pos_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d vel_ = Eigen::Vector2d::Zero();
};

struct GnssSample {
  double t = 0.0;                                     // [s] k / rate
  Eigen::Vector2d p_G = Eigen::Vector2d::Zero();      // [m] horizontal CM position in G
  Eigen::Vector2d v_G = Eigen::Vector2d::Zero();      // [m/s] horizontal CM velocity in G
  Eigen::Vector2d v_error = Eigen::Vector2d::Zero();  // [m/s] e_v (truth, for tests)
};

class Gnss {
 public:
  // Throws std::invalid_argument for a value outside GnssParamsSchema.
  Gnss(const GnssParams& params, std::uint64_t seed);
  // p_G, v_G: the true CM position and velocity in G at t.
  std::optional<GnssSample> Step(double t, const Vec3& p_G, const Vec3& v_G);

 private:
  GnssParams p_;
  Rng rng_;
  double period_;
  std::int64_t samples_ = 0;
  NavError error_;
};

}  // namespace quadland::sim
