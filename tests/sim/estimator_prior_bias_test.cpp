// The attitude prior's bias estimate (estimator.h PriorBiasConfig) on images from the real
// renderer: a hover 1 m above the board with the prior's pitch 30 mrad off (the autopilot's
// drift at its limit, thesis 5.7). The gravity-aided fit weighs the prior against the PnP's own
// tilt, so at 1 m the bias moves the position by ~5 mm rather than h * 30 mrad; the estimate
// must find the bias and take most of that offset away, and must not invent a bias.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/sim/estimator_study.h"

namespace quadland {
namespace {

using namespace study;

struct HoverRun {
  double bias_pitch = 0;  // [rad] the estimator's final prior-bias estimate
  double bias_roll = 0;   // [rad]
  double mean_err_x = 0;  // [m] mean along-pitch body-position error over the last 60 frames
  double mean_err_y = 0;  // [m]
};

// 150 frames of a small random wander (tilt <= 2 deg, +-3 cm) 1 m above the reference point.
HoverRun Hover(bool estimate_bias, double prior_pitch_bias) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  const CameraModel cam =
      LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
  sim::Renderer renderer(cam, board, DockFor(board));
  estimator::EstimatorConfig cfg;
  cfg.prior_bias.enabled = estimate_bias;
  estimator::FrameEstimator est(board, cam, estimator::CameraMount{}, cfg);
  Rng rng(5, Stream::kScene), noise(5, Stream::kCamera);
  HoverRun out;
  int n = 0;
  for (int k = 0; k < 150; ++k) {
    const Euler att{rng.Uniform(-0.035, 0.035), rng.Uniform(-0.035, 0.035), 0.3};
    const Mat3 R_G_B = RotationFromEuler(att);
    const Vec3 p_G_B(rng.Uniform(-0.03, 0.03), rng.Uniform(-0.03, 0.03), 1.0);
    const Pose T_G_C = CameraPose(p_G_B + R_G_B * estimator::CameraMount{}.p_B_C, R_G_B);
    const cv::Mat img = Capture(renderer, T_G_C, 2.0, noise);
    Euler prior = att;
    prior.pitch += prior_pitch_bias + rng.Normal(0.0, 0.005);
    prior.roll += rng.Normal(0.0, 0.005);
    prior.yaw = 0;
    const estimator::FrameEstimate e = est.Process(img, prior);
    if (k >= 90 && e.ok()) {
      const Vec3 err = e.BestBodyPosition() - p_G_B;
      out.mean_err_x += err.x();
      out.mean_err_y += err.y();
      ++n;
    }
  }
  EXPECT_GE(n, 55);
  out.mean_err_x /= std::max(n, 1);
  out.mean_err_y /= std::max(n, 1);
  out.bias_pitch = est.prior_bias_pitch();
  out.bias_roll = est.prior_bias_roll();
  return out;
}

TEST(PriorBias, FoundFromVisionAndRemovedFromThePosition) {
  const HoverRun off = Hover(false, 0.03);
  const HoverRun on = Hover(true, 0.03);
  std::printf("bias off: mean error (%.1f, %.1f) mm; on: (%.1f, %.1f) mm, bias (%.1f, %.1f) mrad\n",
              off.mean_err_x * 1e3, off.mean_err_y * 1e3, on.mean_err_x * 1e3, on.mean_err_y * 1e3,
              on.bias_roll * 1e3, on.bias_pitch * 1e3);
  // The uncorrected prior drags the horizontal estimate by ~h * bias.
  const double err_off = std::hypot(off.mean_err_x, off.mean_err_y);
  const double err_on = std::hypot(on.mean_err_x, on.mean_err_y);
  EXPECT_GT(err_off, 0.004);  // the uncorrected prior drags the horizontal estimate
  EXPECT_NEAR(on.bias_pitch, 0.03, 0.004);
  EXPECT_NEAR(on.bias_roll, 0.0, 0.004);
  EXPECT_LT(err_on, 0.5 * err_off);
  EXPECT_LT(err_on, 0.0025);
}

TEST(PriorBias, UnbiasedPriorStaysUnbiased) {
  const HoverRun on = Hover(true, 0.0);
  EXPECT_NEAR(on.bias_pitch, 0.0, 0.004);
  EXPECT_NEAR(on.bias_roll, 0.0, 0.004);
  EXPECT_LT(std::hypot(on.mean_err_x, on.mean_err_y), 0.0025);
}

// A ship's deck: the board rolls by 0.07 sin(2 pi t / 6 s) and pitches by 0.05 sin(2 pi t / 8 s
// + 1) under a vehicle hovering level in the world 0.5 m above it, the prior its attitude in the
// world (plus 3 mrad noise), 30 frames/s for 8 s. The prior's difference from the vision tilt is
// the deck's tilt; returns the RMS of the bias estimate less it over the last 4 s [rad].
double TrackRollingDeck(const estimator::PriorBiasConfig& pb) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  const CameraModel cam =
      LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
  sim::Renderer renderer(cam, board, DockFor(board));
  estimator::EstimatorConfig cfg;
  cfg.prior_bias = pb;
  estimator::FrameEstimator est(board, cam, estimator::CameraMount{}, cfg);
  Rng rng(7, Stream::kScene), noise(7, Stream::kCamera);
  double sum2 = 0.0;
  int n = 0;
  for (int k = 0; k < 240; ++k) {
    const double t = k / 30.0;
    const Mat3 R_G_D = RotationFromEuler(
        {0.07 * std::sin(2.0 * M_PI * t / 6.0), 0.05 * std::sin(2.0 * M_PI * t / 8.0 + 1.0), 0.0});
    const Mat3 R_G_B = RotationFromEuler({0.0, 0.0, 0.3});
    const Vec3 p_G_B(rng.Uniform(-0.01, 0.01), rng.Uniform(-0.01, 0.01), 0.5);
    const Pose T_G_C = CameraPose(p_G_B + R_G_B * estimator::CameraMount{}.p_B_C, R_G_B);
    const Pose T_D_C = Pose(R_G_D.transpose()) * T_G_C;
    const Euler world = EulerFromRotation(R_G_B);
    Euler prior{world.roll + rng.Normal(0.0, 0.003), world.pitch + rng.Normal(0.0, 0.003), 0.0};
    est.Process(Capture(renderer, T_D_C, 2.0, noise), prior);
    if (t >= 4.0) {
      const Euler deck = EulerFromRotation(R_G_D.transpose() * R_G_B);
      const double e_roll = est.prior_bias_roll() - (world.roll - deck.roll);
      const double e_pitch = est.prior_bias_pitch() - (world.pitch - deck.pitch);
      sum2 += e_roll * e_roll + e_pitch * e_pitch;
      ++n;
    }
  }
  return std::sqrt(sum2 / n);
}

TEST(PriorBias, TracksARollingDeckWithItsRate) {
  estimator::PriorBiasConfig mean;
  mean.frames = 15;
  mean.gate = 0.15;
  estimator::PriorBiasConfig tracker = mean;
  tracker.tilting_board = true;
  const double e_mean = TrackRollingDeck(mean), e_tracker = TrackRollingDeck(tracker);
  std::printf("deck tilt RMS error: mean over 15 frames %.1f mrad, tracker %.1f mrad\n",
              e_mean * 1e3, e_tracker * 1e3);
  EXPECT_LT(e_tracker, 0.5 * e_mean);
  EXPECT_LT(e_tracker, 0.015);  // 7.5 mm of position at 0.5 m
}

}  // namespace
}  // namespace quadland
