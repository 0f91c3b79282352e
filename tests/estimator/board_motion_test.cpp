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
