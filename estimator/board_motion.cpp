// The board's motion in the world (see board_motion.h).
#include "estimator/board_motion.h"

#include <algorithm>
#include <cmath>

namespace quadland::estimator {

const config::Schema<BoardMotionConfig>& BoardMotionConfigSchema() {
  using C = BoardMotionConfig;
  static const config::Schema<C> schema = [] {
    config::Schema<C> s("board motion config");
    s.Flag("enabled", &C::enabled,
           "estimate the board's motion from the autopilot's velocity and feed it forward");
    s.Number("velocity_time_constant", &C::velocity_time_constant, "s", "(0, 100]",
             "horizontal velocity low-pass");
    s.Number("heave_bandwidth", &C::heave_bandwidth, "rad/s", "(0, 10]",
             "vertical velocity tracker");
    s.Number("turn_bandwidth", &C::turn_bandwidth, "rad/s", "(0, 10]", "heading tracker");
    s.Number("settle_time", &C::settle_time, "s", "[0, 100]",
             "tracking before the estimate is used");
    s.Number("max_gap", &C::max_gap, "s", "(0, 10]", "longest gap between velocity samples");
    s.Number("max_heading_age", &C::max_heading_age, "s", "(0, 60]",
             "the board's heading extrapolated at its turn rate so long");
    return s;
  }();
  return schema;
}

void BoardMotionEstimator::Tracker::Step(double m, double w, double dt) {
  x += r * dt;
  const double e = m - x;
  x += 2.0 * w * dt * e;
  r += w * w * dt * e;
}

void BoardMotionEstimator::Reset() {
  t_start_.reset();
  t_heading_.reset();
  motion_ = BoardMotion{};
}

void BoardMotionEstimator::UpdateHeading(double t, double psi) {
  if (!std::isfinite(t) || !std::isfinite(psi)) return;
  if (!t_heading_ || !(t > *t_heading_ && t - *t_heading_ <= config_.max_heading_age)) {
    if (t_heading_ && t <= *t_heading_) return;  // out of order: keep the track
    Reset();
    heading_ = Tracker{psi, 0.0};
  } else {
    heading_.Step(heading_.x + WrapAngle(psi - heading_.x), config_.turn_bandwidth,
                  t - *t_heading_);
  }
  t_heading_ = t;
}

void BoardMotionEstimator::UpdateVelocity(double t, const Vec3& v_A_B, const FusionState& fusion) {
  if (!std::isfinite(t) || !v_A_B.allFinite()) return;
  if (!fusion.initialized) {
    Reset();
    return;
  }
  if (!t_heading_ || t - *t_heading_ > config_.max_heading_age) {
    t_start_.reset();
    motion_.valid = false;
    return;
  }
  const double dt = t - motion_.t;
  if (t_start_ && !(dt > 0.0 && dt <= config_.max_gap)) t_start_.reset();
  const double psi = heading_.x + heading_.r * (t - *t_heading_);
  const Mat3 R_D_A = RotationFromEuler({0.0, 0.0, -psi});
  const Vec3 m = R_D_A * v_A_B - fusion.v_G;
  if (!t_start_) {
    t_start_ = t;
    samples_ = 1;
    v_xy_ = m.head<2>();
    v_z_ = Tracker{m.z(), 0.0};
  } else {
    ++samples_;
    const double g = std::max(1.0 - std::exp(-dt / config_.velocity_time_constant),
                              1.0 / static_cast<double>(samples_));
    v_xy_ += g * (m.head<2>() - v_xy_);
    v_z_.Step(m.z(), config_.heave_bandwidth, dt);
  }
  motion_.t = t;
  motion_.v_D = Vec3(v_xy_.x(), v_xy_.y(), v_z_.x);
  motion_.turn_rate = heading_.r;
  motion_.a_D = Vec3::UnitZ().cross(motion_.v_D) * heading_.r;
  motion_.valid = t - *t_start_ >= config_.settle_time;
}

}  // namespace quadland::estimator
