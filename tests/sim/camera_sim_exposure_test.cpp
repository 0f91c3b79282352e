// Auto-exposure: the image's mean brightness follows the target with the configured time
// constant, also across a step in the scene's light and with frames skipped (dropped).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "sim/camera_sim.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

constexpr double kTau = 0.9;      // [s] off the frame grid (1 / 15 s), so no frame sits on it
constexpr double kTarget = 60.0;  // [DN] below the scene's own mean: no pixel saturates

Pose Above(double h) {
  return MakePose(RotationFromEuler({0.02, -0.03, 0.3}) * DownwardCameraRotation(),
                  Vec3(0.09, 0.05, h));
}

CameraSimParams AutoExposure() {
  CameraSimParams p = IdealCameraSimParams();
  p.auto_exposure_tau = kTau;
  p.auto_exposure_target = kTarget;
  return p;
}

// Exposes frames first, first + step, ... up to time `until` [s]; returns (time, mean) pairs.
std::vector<std::pair<double, double>> ExposeRun(CameraSim* sim, std::int64_t first, int step,
                                                 double until) {
  std::vector<std::pair<double, double>> out;
  cv::Mat img;
  for (std::int64_t k = first; sim->ExposureStart(k) <= until; k += step) {
    sim->Expose(k, Above(1.0), Above(1.0), &img);
    out.emplace_back(sim->ExposureStart(k), cv::mean(img)[0]);
  }
  return out;
}

// The time after the first frame at which log(mean) has gone 1 - 1/e of the way from the first
// frame's value to log(target).
double TimeConstant(const std::vector<std::pair<double, double>>& run) {
  const double l0 = std::log(run.front().second), goal = std::log(kTarget);
  for (const auto& [t, mean] : run) {
    if ((std::log(mean) - l0) / (goal - l0) >= 1.0 - std::exp(-1.0)) return t - run.front().first;
  }
  return -1.0;
}

TEST(CameraSimAutoExposure, ConvergesWithinItsTimeConstant) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSim sim(AutoExposure(), cam, board, DockParams{}, 1);
  const auto first = ExposeRun(&sim, 0, 1, 5.0 * kTau);
  const double tau_first = TimeConstant(first);
  std::printf("start: mean %.1f DN -> %.1f DN, 63 %% after %.3f s (tau %.3f s)\n",
              first.front().second, first.back().second, tau_first, kTau);
  EXPECT_GT(first.front().second, 1.5 * kTarget);  // a real step to follow
  EXPECT_NEAR(tau_first, kTau, 0.2 * kTau);
  EXPECT_NEAR(first.back().second, kTarget, 1.5);
  const double factor_before = sim.auto_exposure_factor();
  EXPECT_LT(factor_before, 0.7);

  // The light halves: the image darkens, then the gain brings it back.
  LightingParams dim = sim.params().lighting;
  dim.ambient *= 0.5;
  dim.sun *= 0.5;
  sim.renderer().set_lighting(dim);
  const std::int64_t k_step = static_cast<std::int64_t>(first.size());
  const auto second = ExposeRun(&sim, k_step, 1, sim.ExposureStart(k_step) + 5.0 * kTau);
  const double tau_second = TimeConstant(second);
  std::printf("light halved: mean %.1f DN -> %.1f DN, 63 %% after %.3f s\n", second.front().second,
              second.back().second, tau_second);
  EXPECT_LT(second.front().second, 0.6 * kTarget);
  EXPECT_NEAR(tau_second, kTau, 0.2 * kTau);
  EXPECT_NEAR(second.back().second, kTarget, 1.5);
  EXPECT_NEAR(sim.auto_exposure_factor() / factor_before, 2.0, 0.1);
}

// Frames that are never exposed (dropped) do not slow it: the update uses the time elapsed.
TEST(CameraSimAutoExposure, SkippedFramesKeepTheTimeConstant) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSim sim(AutoExposure(), cam, board, DockParams{}, 1);
  const double tau = TimeConstant(ExposeRun(&sim, 0, 3, 5.0 * kTau));
  std::printf("every third frame: 63 %% after %.3f s\n", tau);
  EXPECT_NEAR(tau, kTau, 0.2 * kTau);
}

TEST(CameraSimAutoExposure, OffKeepsTheGainFixed) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSim sim(IdealCameraSimParams(), cam, board, DockParams{}, 1);
  const auto run = ExposeRun(&sim, 0, 1, 1.0);
  EXPECT_EQ(sim.auto_exposure_factor(), 1.0);
  EXPECT_EQ(run.front().second, run.back().second);
}

}  // namespace
}  // namespace quadland::sim
