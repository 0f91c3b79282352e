// Issue 3, motion blur: the image-space blur (blur_mode image, CameraSim one render + board-plane
// flow) against the reference (blur_mode subrender, one true render per exposure sample); the
// same for the rolling shutter.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/core.hpp>
#include <string>

#include "common/config.h"
#include "sim/camera_sim.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

// Camera above the board at height h [m], slightly tilted, yaw [rad].
Pose Above(double h, double yaw = 0.3) {
  return MakePose(RotationFromEuler({0.04, -0.03, yaw}) * DownwardCameraRotation(),
                  Vec3(0.09, 0.05, h));
}

// The pose after the exposure (10 ms) for a velocity v_G [m/s] and a yaw rate [rad/s].
Pose After(const Pose& a, const Vec3& v_G, double yaw_rate, double dt = 0.01) {
  Pose b = a;
  b.linear() = Eigen::AngleAxisd(yaw_rate * dt, Vec3::UnitZ()).toRotationMatrix() * a.linear();
  b.translation() += v_G * dt;
  return b;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_L1) / a.total();
}

CameraSimParams Blur(BlurMode mode) {
  CameraSimParams p = IdealCameraSimParams();
  p.motion_blur = true;
  p.blur_mode = mode;
  return p;
}

struct Motion {
  const char* name;
  double h;         // [m] height
  Vec3 v_G;         // [m/s]
  double yaw_rate;  // [rad/s]
  Vec3 wrong_v_G;   // the same amount of motion along another direction
  double wrong_yaw_rate;
};

TEST(CameraSimBlur, ImageBlurMatchesTheSubrenderReference) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSim image(Blur(BlurMode::kImage), cam, board, DockParams{}, 1);
  CameraSim ref(Blur(BlurMode::kSubrender), cam, board, DockParams{}, 1);
  const Motion motions[] = {
      {"x 150 mm/s at 1 m", 1.0, Vec3(0.15, 0, 0), 0.0, Vec3(0, 0.15, 0), 0.0},
      {"y 300 mm/s at 1 m", 1.0, Vec3(0, 0.3, 0), 0.0, Vec3(0.3, 0, 0), 0.0},
      {"yaw 1 rad/s at 0.6 m", 0.6, Vec3::Zero(), 1.0, Vec3(0, 0, -0.5), 0.0},
      {"descent 0.5 m/s at 0.6 m", 0.6, Vec3(0, 0, -0.5), 0.0, Vec3::Zero(), 1.0},
      {"x 300 mm/s + yaw 0.5 rad/s at 0.4 m", 0.4, Vec3(0.3, 0, 0), 0.5, Vec3(0, 0.3, 0), -0.5},
  };
  for (const Motion& m : motions) {
    const Pose a = Above(m.h);
    const Pose b = After(a, m.v_G, m.yaw_rate);
    const Pose wrong_b = After(a, m.wrong_v_G, m.wrong_yaw_rate);
    cv::Mat fast, reference, unblurred, wrong;
    const int n = image.Expose(0, a, b, &fast);
    EXPECT_EQ(ref.Expose(0, a, b, &reference), n) << m.name;
    EXPECT_GE(n, 2) << m.name;
    image.Expose(0, a, a, &unblurred);
    image.Expose(0, a, wrong_b, &wrong);
    const double err = MeanAbsDiff(fast, reference);
    const double err_unblurred = MeanAbsDiff(unblurred, reference);
    const double err_wrong = MeanAbsDiff(wrong, reference);
    std::printf(
        "%-36s n %d  |image - ref| %.3f DN  |unblurred - ref| %.3f  |wrong axis - ref| %.3f\n",
        m.name, n, err, err_unblurred, err_wrong);
    // The residual (~0.25 DN) is the renderer's own sub-pixel aliasing, which a shifted
    // bilinear read of one render cannot reproduce; no blur, or blur along the wrong axis, is
    // 2x to 20x further from the reference.
    EXPECT_LT(err, 0.35) << m.name;
    EXPECT_LT(err, 0.5 * err_unblurred) << m.name;
    EXPECT_LT(err, 0.3 * err_wrong) << m.name;
  }
}

TEST(CameraSimBlur, StillCameraGivesTheUnblurredImage) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSimParams off = Blur(BlurMode::kImage);
  off.motion_blur = false;
  CameraSim blur(Blur(BlurMode::kImage), cam, board, DockParams{}, 1);
  CameraSim no_blur(off, cam, board, DockParams{}, 1);
  for (double h : {0.3, 1.0, 2.5}) {
    cv::Mat a, b;
    EXPECT_EQ(blur.Expose(3, Above(h), Above(h), &a), 1);
    no_blur.Expose(3, Above(h), Above(h), &b);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << h;
  }
  // Also with noise (the same seed and frame: the same deviates) and vignetting.
  CameraSimParams noisy = CameraSimParams{};
  noisy.vignetting = 0.4;
  CameraSimParams noisy_off = noisy;
  noisy_off.motion_blur = false;
  CameraSim c(noisy, cam, board, DockParams{}, 9), d(noisy_off, cam, board, DockParams{}, 9);
  cv::Mat a, b;
  c.Expose(5, Above(0.8), Above(0.8), &a);
  d.Expose(5, Above(0.8), Above(0.8), &b);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

// Determinism and reuse with motion: the same frame gives the same bytes, also after Reset.
TEST(CameraSimBlur, MovingFramesAreDeterministicAcrossReset) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSimParams p;  // defaults: image blur, noise
  CameraSim reused(IdealCameraSimParams(), cam, board, DockParams{}, 3);
  cv::Mat a, b;
  reused.Expose(0, Above(0.5), After(Above(0.5), Vec3(0, 0.4, 0), 0.0), &a);
  reused.Reset(p, cam, board, DockParams{}, 42);
  CameraSim fresh(p, cam, board, DockParams{}, 42);
  const Pose s = Above(0.7), e = After(s, Vec3(0.2, -0.1, -0.3), 0.8);
  EXPECT_GE(reused.Expose(4, s, e, &a), 2);
  fresh.Expose(4, s, e, &b);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

// The AVX2 pixel loops (distortion remap, blur, exposure and noise) give the same bytes as the
// SSE2/scalar ones.
TEST(CameraSimBlur, Avx2AndSse2PathsGiveTheSameBytes) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSimParams p;  // defaults: image blur, read + shot noise
  p.vignetting = 0.3;
  p.gain = 1.3;
  CameraSim sim(p, cam, board, DockParams{}, 5);
  const Pose s = Above(0.45), e = After(s, Vec3(0.3, 0.2, -0.4), 1.5);
  cv::Mat fast, plain;
  const bool had_avx2 = SetAvx2Enabled(true);
  sim.Expose(2, s, e, &fast);
  SetAvx2Enabled(false);
  sim.Expose(2, s, e, &plain);
  SetAvx2Enabled(true);
  if (!had_avx2) GTEST_SKIP() << "no AVX2 on this CPU";
  EXPECT_EQ(cv::norm(fast, plain, cv::NORM_INF), 0.0);
}

// Rolling shutter: the image-space path (blur_mode image: one render, per-row board-plane warp)
// against the reference (blur_mode subrender: per image row, true renders at that row's poses).

constexpr double kExposure = 0.01;  // [s]
constexpr double kReadout = 0.03;   // [s]

CameraSimParams Rolling(BlurMode mode, bool blur) {
  CameraSimParams p = IdealCameraSimParams();
  p.exposure = kExposure;
  p.readout_time = kReadout;
  p.motion_blur = blur;
  p.blur_mode = mode;
  return p;
}

struct RollingMotion {
  const char* name;
  double h;         // [m]
  Vec3 v_G;         // [m/s]
  double yaw_rate;  // [rad/s]
  bool blur;        // motion blur on as well
};

TEST(CameraSimRolling, ImagePathMatchesThePerRowReference) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  const RollingMotion motions[] = {
      {"x 300 mm/s at 1 m", 1.0, Vec3(0.3, 0, 0), 0.0, false},
      {"y 300 mm/s at 1 m", 1.0, Vec3(0, 0.3, 0), 0.0, false},
      {"yaw 1 rad/s at 0.6 m", 0.6, Vec3::Zero(), 1.0, false},
      {"descent 0.5 m/s at 0.6 m", 0.6, Vec3(0, 0, -0.5), 0.0, false},
      {"x 300 mm/s at 1 m, blurred", 1.0, Vec3(0.3, 0, 0), 0.0, true},
  };
  const double window = kExposure + kReadout;
  for (const RollingMotion& m : motions) {
    CameraSim fast_sim(Rolling(BlurMode::kImage, m.blur), cam, board, DockParams{}, 1);
    CameraSim ref_sim(Rolling(BlurMode::kSubrender, m.blur), cam, board, DockParams{}, 1);
    CameraSimParams global = Rolling(BlurMode::kImage, m.blur);
    global.readout_time = 0.0;
    CameraSim global_sim(global, cam, board, DockParams{}, 1);
    const Pose a = Above(m.h);
    const Pose b = After(a, m.v_G, m.yaw_rate, window);
    cv::Mat fast, reference, global_img;
    const int n = fast_sim.Expose(0, a, b, &fast);
    EXPECT_EQ(ref_sim.Expose(0, a, b, &reference), n) << m.name;
    EXPECT_EQ(n >= 2, m.blur) << m.name;
    // A global shutter exposed at the window's middle: what the rolling shutter changes.
    const Pose mid_a = After(a, m.v_G, m.yaw_rate, 0.5 * (window - kExposure));
    global_sim.Expose(0, mid_a, After(mid_a, m.v_G, m.yaw_rate, kExposure), &global_img);
    const double err = MeanAbsDiff(fast, reference);
    const double err_global = MeanAbsDiff(global_img, reference);
    std::printf("%-30s n %d  |image - ref| %.3f DN  |global shutter - ref| %.3f DN\n", m.name, n,
                err, err_global);
    EXPECT_LE(err, 0.5) << m.name;
    EXPECT_LT(err, 0.5 * err_global) << m.name;
  }
}

TEST(CameraSimRolling, WindowAndRowTiming) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSim sim(Rolling(BlurMode::kImage, false), cam, board, DockParams{}, 1);
  EXPECT_NEAR(sim.ExposureEnd(3) - sim.ExposureStart(3), kExposure + kReadout, 1e-12);
  CameraSimParams p = IdealCameraSimParams();
  CameraSim global(p, cam, board, DockParams{}, 1);
  EXPECT_NEAR(global.ExposureEnd(3) - global.ExposureStart(3), p.exposure, 1e-12);
}

// A still camera: the rolling shutter changes nothing but the warp's rounding.
TEST(CameraSimRolling, StillCameraIsTheGlobalShutterImage) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSim rolling(Rolling(BlurMode::kImage, true), cam, board, DockParams{}, 1);
  CameraSim global(IdealCameraSimParams(), cam, board, DockParams{}, 1);
  cv::Mat a, b;
  rolling.Expose(0, Above(0.8), Above(0.8), &a);
  global.Expose(0, Above(0.8), Above(0.8), &b);
  EXPECT_LE(cv::norm(a, b, cv::NORM_INF), 1.0);
}

TEST(CameraSimRolling, ReadoutMustFitTheFramePeriod) {
  config::Map ok(YAML::Load("rate: 15\nexposure: 0.01\nreadout_time: 0.05\n"), "scene.yaml",
                 "camera_sim");
  EXPECT_NO_THROW(ParseCameraSimParams(ok));
  config::Map bad(YAML::Load("rate: 15\nexposure: 0.01\nreadout_time: 0.06\n"), "scene.yaml",
                  "camera_sim");
  try {
    ParseCameraSimParams(bad);
    FAIL() << "readout_time beyond the frame period accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("readout_time"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace quadland::sim
