// estimator/attitude_filter.h: the gyro carries the motion, the reference the level.
#include "estimator/attitude_filter.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/rng.h"

namespace quadland::estimator {
namespace {

// A vehicle rocking in roll and pitch (true rates fed to the gyro with a constant bias), and a
// reference = truth + fast Gauss-Markov noise (the autopilot's estimate error, 5 mrad, 50 ms).
struct RockRun {
  double rms_filter = 0, rms_reference = 0, rms_offset_error = 0;
  Vec3 bias_estimate = Vec3::Zero();
};

RockRun Rock(const AttitudeFilterConfig& cfg, const Vec3& gyro_bias) {
  AttitudeFilter f(cfg);
  Rng rng(7, Stream::kImu);
  const double dt = 0.005, sigma = 0.005, tau = 0.05;
  const double a = std::exp(-dt / tau), w = sigma * std::sqrt(1 - a * a);
  double n_roll = 0, n_pitch = 0;
  RockRun r;
  int n = 0;
  for (int k = 0; k <= 12000; ++k) {
    const double t = k * dt;
    const double roll = 0.05 * std::sin(1.3 * t), pitch = 0.04 * std::sin(0.7 * t + 1.0);
    const double roll_dot = 0.05 * 1.3 * std::cos(1.3 * t);
    const double pitch_dot = 0.04 * 0.7 * std::cos(0.7 * t + 1.0);
    // Body rates of a ZYX attitude with zero yaw rate: p = roll_dot, q = cos(roll) pitch_dot,
    // r = -sin(roll) pitch_dot.
    const Vec3 w_B(roll_dot, std::cos(roll) * pitch_dot, -std::sin(roll) * pitch_dot);
    n_roll = a * n_roll + rng.Normal(0, w);
    n_pitch = a * n_pitch + rng.Normal(0, w);
    f.Step(k == 0 ? 0.0 : dt, w_B + gyro_bias, Euler{roll + n_roll, pitch + n_pitch, 0.0});
    if (t < 20.0) continue;  // converged
    const Euler e = f.attitude();
    r.rms_filter += std::pow(e.roll - roll, 2) + std::pow(e.pitch - pitch, 2);
    r.rms_reference += n_roll * n_roll + n_pitch * n_pitch;
    const Euler off = f.AutopilotCommandOffset();
    r.rms_offset_error += std::pow(off.roll - n_roll, 2) + std::pow(off.pitch - n_pitch, 2);
    ++n;
  }
  r.rms_filter = std::sqrt(r.rms_filter / (2 * n));
  r.rms_reference = std::sqrt(r.rms_reference / (2 * n));
  r.rms_offset_error = std::sqrt(r.rms_offset_error / (2 * n));
  r.bias_estimate = f.gyro_bias();
  return r;
}

TEST(AttitudeFilter, RemovesMostOfTheReferenceNoiseAndLearnsTheGyroBias) {
  const Vec3 bias(0.009, -0.006, 0.0);  // [rad/s] ~ the IMU's turn-on bias sigma
  const RockRun r = Rock(AttitudeFilterConfig{}, bias);
  std::printf("reference %.2f mrad, filter %.2f mrad, offset error %.2f mrad, bias (%.4f, %.4f)\n",
              r.rms_reference * 1e3, r.rms_filter * 1e3, r.rms_offset_error * 1e3,
              r.bias_estimate.x(), r.bias_estimate.y());
  EXPECT_NEAR(r.rms_reference, 0.005, 0.001);
  EXPECT_LT(r.rms_filter, 0.4 * r.rms_reference);
  EXPECT_LT(r.rms_offset_error, 0.4 * r.rms_reference);  // the offset is the reference's error
  EXPECT_NEAR(r.bias_estimate.x(), bias.x(), 0.001);
  EXPECT_NEAR(r.bias_estimate.y(), bias.y(), 0.001);
}

TEST(AttitudeFilter, DisabledPassesTheReferenceThrough) {
  AttitudeFilterConfig cfg;
  cfg.enabled = false;
  AttitudeFilter f(cfg);
  f.Step(0.0, Vec3::Zero(), Euler{0.1, -0.2, 0.0});
  f.Step(0.005, Vec3(1, 1, 1), Euler{0.12, -0.21, 0.0});
  EXPECT_DOUBLE_EQ(f.attitude().roll, 0.12);
  EXPECT_DOUBLE_EQ(f.attitude().pitch, -0.21);
  EXPECT_DOUBLE_EQ(f.AutopilotCommandOffset().roll, 0.0);
}

TEST(AttitudeFilter, FirstStepStartsAtTheReference) {
  AttitudeFilter f;
  EXPECT_FALSE(f.initialized());
  f.Step(0.005, Vec3(0.3, 0.3, 0.3), Euler{0.05, 0.02, 0.0});
  EXPECT_TRUE(f.initialized());
  EXPECT_DOUBLE_EQ(f.attitude().roll, 0.05);
  EXPECT_DOUBLE_EQ(f.attitude().pitch, 0.02);
}

}  // namespace
}  // namespace quadland::estimator
