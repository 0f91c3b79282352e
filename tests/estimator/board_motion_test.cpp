// The board-motion estimate (estimator/board_motion.h) on exact inputs: a rover turning on a
// circle, seen from a vehicle holding still relative to it.
#include "estimator/board_motion.h"

#include <gtest/gtest.h>

#include <cmath>

namespace quadland::estimator {
namespace {

FusionState Tracking(double yaw_D, const Vec3& v_D_B) {
  FusionState fs;
  fs.initialized = true;
  fs.yaw = yaw_D;
  fs.v_G = v_D_B;
  return fs;
}

TEST(BoardMotion, ATurningRoversVelocityAndCentripetalAcceleration) {
  BoardMotionConfig c;
  c.enabled = true;
  BoardMotionEstimator est(c);
  const double speed = 1.5, w = 0.2, yaw_D = 0.7, heading0 = -1.0;
  const Vec3 v_rel_D(0.05, -0.02, 0.0);  // the vehicle creeping relative to the deck
  for (int k = 0; k <= 400; ++k) {       // 40 s at 10 Hz
    const double t = 0.1 * k;
    const double board_heading = heading0 + w * t;
    const Mat3 R_A_D = RotationFromEuler({0.0, 0.0, board_heading});
    const Vec3 v_A_B = R_A_D * (Vec3(speed, 0.0, 0.0) + v_rel_D);
    est.UpdateHeading(t - 0.05, board_heading - 0.05 * w);  // a frame captured before
    est.UpdateVelocity(t, v_A_B, Tracking(yaw_D, v_rel_D));
    if (t < c.settle_time - 1e-9) {
      EXPECT_FALSE(est.motion().valid) << t;
    }
  }
  const BoardMotion& m = est.motion();
  ASSERT_TRUE(m.valid);
  EXPECT_LT((m.v_D - Vec3(speed, 0.0, 0.0)).norm(), 1e-4);
  EXPECT_NEAR(m.turn_rate, w, 1e-4);
  // Centripetal, toward the circle's centre (+Y_D for a left turn): w x v.
  EXPECT_LT((m.a_D - Vec3(0.0, w * speed, 0.0)).norm(), 1e-4);
}

TEST(BoardMotion, AHeavingDecksAccelerationIsTheVerticalTrackersRate) {
  BoardMotionConfig c;
  c.enabled = true;
  BoardMotionEstimator est(c);
  const double amplitude = 0.3, w = 2.0 * M_PI / 8.0;  // heave 0.3 m over 8 s
  // The tracker's rate is the derivative through bw^2 / (s + bw)^2: at 1.5 rad/s, 0.79 of the
  // heave's acceleration, 55 deg late.
  const double bw = c.heave_bandwidth;
  const double gain = bw * bw / (bw * bw + w * w), lag = 2.0 * std::atan(w / bw);
  double sum_e2 = 0.0, sum_a2 = 0.0;
  for (int k = 0; k <= 600; ++k) {  // 60 s at 10 Hz, the vehicle riding the heave
    const double t = 0.1 * k;
    est.UpdateHeading(t - 0.05, 0.0);
    est.UpdateVelocity(t, Vec3(0.0, 0.0, amplitude * w * std::cos(w * t)),
                       Tracking(0.0, Vec3::Zero()));
    if (t < 20.0) continue;
    const double a_expected = -gain * amplitude * w * w * std::sin(w * t - lag);
    sum_e2 += std::pow(est.motion().heave_accel - a_expected, 2);
    sum_a2 += a_expected * a_expected;
    EXPECT_EQ(est.motion().a_D.z(), 0.0) << "the fusion's frame acceleration stays horizontal";
  }
  EXPECT_LT(std::sqrt(sum_e2 / sum_a2), 0.1);
}

TEST(BoardMotion, RestartsWithoutAFusionOrAfterAGap) {
  BoardMotionConfig c;
  c.enabled = true;
  c.settle_time = 1.0;
  BoardMotionEstimator est(c);
  for (int k = 0; k <= 20; ++k) {
    est.UpdateHeading(0.1 * k, 0.0);
    est.UpdateVelocity(0.1 * k, Vec3(1, 0, 0), Tracking(0.0, Vec3::Zero()));
  }
  EXPECT_TRUE(est.motion().valid);
  est.UpdateVelocity(2.0 + c.max_gap + 0.1, Vec3(1, 0, 0), Tracking(0.0, Vec3::Zero()));
  EXPECT_FALSE(est.motion().valid) << "a gap restarts the settling";
  est.UpdateVelocity(2.0 + c.max_heading_age + 0.2, Vec3(1, 0, 0), Tracking(0.0, Vec3::Zero()));
  EXPECT_FALSE(est.motion().valid) << "no heading for max_heading_age";
  est.UpdateHeading(6.0, 0.0);
  est.UpdateVelocity(6.0, Vec3(1, 0, 0), FusionState{});
  EXPECT_FALSE(est.motion().valid);
  EXPECT_EQ(est.motion().v_D, Vec3::Zero()) << "no fusion: nothing to subtract from";
}

}  // namespace
}  // namespace quadland::estimator
