// The board's own motion in the world (a moving dock): its velocity and acceleration, which the
// camera and the IMU cannot observe (a board at constant velocity looks the same at any speed),
// from the autopilot's GNSS-aided velocity of the vehicle (LOCAL_POSITION_NED; vertical: its
// baro-aided climb rate) less the fusion's velocity relative to the board.
//
// Frames: A is the autopilot's local frame turned to quadland's axes (X north, Z up; its heading
// the autopilot's yaw); D is the board's frame, the fusion's G. The board's heading in A,
//   psi = heading_A(t_capture) - yaw_D        (per vision yaw the fusion accepted)
// is tracked (its rate is the board's turn rate; between frames it is extrapolated with it) and
// gives R_D_A = Rz(-psi). Per velocity sample:
//   m_D = R_D_A v_A_B - v_D_B                 (the board's velocity, D axes)
// The horizontal velocity is that low-passed (time constant velocity_time_constant, growing
// memory at the start: gain max(1 - exp(-dt / T), 1 / k) at the k-th sample): the GNSS error
// (Gauss-Markov over ~1 s) averages out only over several seconds, and in D axes the velocity of
// a rover, also on a circle, is constant. The heading and the vertical velocity (the heave) run
// critically damped second-order trackers (bandwidth w [rad/s]: turn_bandwidth,
// heave_bandwidth),
//   x += r dt; e = m - x; x += 2 w dt e; r += w^2 dt e,
// the heading's rate being the turn rate. The board's acceleration in the world, in D axes, is
// the turn's centripetal
//   a_D = w_turn z x v_D
// (the heave's acceleration is left out: from the barometer's climb rate it is ~0.1-0.3 m/s^2 of
// noise, which fed forward lost the board at close range in trials on a flat rover)
// which is the controller's feed-forward. Valid once the velocity has been tracked for
// settle_time with velocity samples at most max_gap apart and a heading at most max_heading_age
// old (extrapolated at its turn rate: the board may be out of view); a fusion that is not
// initialised, or a gap, restarts it.
// Pure: no clock, no files.
#pragma once

#include <cstdint>
#include <optional>

#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"
#include "estimator/fusion.h"

namespace quadland::estimator {

struct BoardMotionConfig {
  bool enabled = false;                 // estimate and use the board's motion
  double velocity_time_constant = 4.0;  // [s] horizontal velocity low-pass
  double heave_bandwidth = 1.5;         // [rad/s] vertical velocity tracker
  double turn_bandwidth = 2.0;          // [rad/s] heading tracker
  double settle_time = 3.0;             // [s] tracking before the estimate is used
  double max_gap = 0.5;                 // [s] between velocity samples
  double max_heading_age = 3.0;         // [s] the heading extrapolated at its turn rate so long
};

const config::Schema<BoardMotionConfig>& BoardMotionConfigSchema();

struct BoardMotion {
  bool valid = false;
  double t = 0.0;           // [s] of the last sample
  Vec3 v_D = Vec3::Zero();  // [m/s] the board's velocity in the world, D axes
  Vec3 a_D = Vec3::Zero();  // [m/s^2] its acceleration in the world, D axes
  double turn_rate = 0.0;   // [rad/s] the board's yaw rate
};

class BoardMotionEstimator {
 public:
  explicit BoardMotionEstimator(const BoardMotionConfig& config = {}) : config_(config) {}

  // The board's heading psi [rad] in A from a frame captured at t.
  void UpdateHeading(double t, double psi);
  // A velocity sample at t: v_A_B [m/s] the vehicle's velocity in A, fusion the fusion's state
  // at t.
  void UpdateVelocity(double t, const Vec3& v_A_B, const FusionState& fusion);
  void Reset();
  const BoardMotion& motion() const { return motion_; }

 private:
  struct Tracker {
    double x = 0.0, r = 0.0;
    void Step(double m, double w, double dt);
  };

  BoardMotionConfig config_;
  std::optional<double> t_start_;    // [s] of the velocity tracking
  std::optional<double> t_heading_;  // [s] of the last heading
  std::int64_t samples_ = 0;         // velocity samples since t_start_
  Eigen::Vector2d v_xy_ = Eigen::Vector2d::Zero();
  Tracker v_z_;
  Tracker heading_;
  BoardMotion motion_;
};

}  // namespace quadland::estimator
