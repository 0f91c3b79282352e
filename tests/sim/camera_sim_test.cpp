#include "sim/camera_sim.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/config.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

config::Map FromText(const std::string& text) {
  return config::Map(YAML::Load(text), "scene.yaml", "camera_sim");
}

Pose Above(double h, double yaw = 0.3) {
  return MakePose(RotationFromEuler({0.02, -0.03, yaw}) * DownwardCameraRotation(),
                  Vec3(0.09, 0.05, h));
}

TEST(CameraSimParams, ParsesAndRejects) {
  config::Map m = FromText(
      "rate: 30\nexposure: 0.02\nlatency: 0.05\ndrop_probability: 0.1\ngain: 1.2\n"
      "read_noise: 2\nshot_noise: 0.1\nmotion_blur: false\nvignetting: 0.3\n"
      "lighting: {ambient: 0.3, sun: 0.7, sun_direction: [0, 0, 2]}\n");
  const CameraSimParams p = ParseCameraSimParams(m);
  EXPECT_DOUBLE_EQ(p.rate, 30.0);
  EXPECT_DOUBLE_EQ(p.exposure, 0.02);
  EXPECT_FALSE(p.motion_blur);
  EXPECT_DOUBLE_EQ(p.lighting.sun_direction_G.z(), 1.0);
  EXPECT_EQ(p.blur_mode, BlurMode::kImage);  // the default
  config::Map sub = FromText("blur_mode: subrender\n");
  EXPECT_EQ(ParseCameraSimParams(sub).blur_mode, BlurMode::kSubrender);
  for (const char* bad : {"rate: 0", "exposure: 0.5", "drop_probability: 1", "gain: -1", "typo: 1",
                          "lighting: {sun_direction: [0, 0, -1]}", "blur_max_subframes: 0",
                          "read_noise: .nan", "blur_mode: fast"}) {
    config::Map b = FromText(bad);
    EXPECT_THROW(ParseCameraSimParams(b), config::ConfigError) << bad;
  }
  const CameraSimParams d;
  EXPECT_DOUBLE_EQ(d.rate, 15.0);  // the thesis' webcam
}

TEST(CameraSim, TimingDropsAndDeterminism) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSimParams p;
  p.drop_probability = 0.25;
  CameraSim a(p, cam, board, DockParams{}, 42), b(p, cam, board, DockParams{}, 42),
      c(p, cam, board, DockParams{}, 43);
  EXPECT_DOUBLE_EQ(a.ExposureStart(15), 1.0);
  EXPECT_DOUBLE_EQ(a.DeliveryTime(15), 1.0 + p.exposure + p.latency);
  EXPECT_EQ(a.FirstFrameAtOrAfter(1.0), 15);
  EXPECT_EQ(a.FirstFrameAtOrAfter(1.01), 16);
  int drops = 0, differ = 0;
  for (int k = 0; k < 2000; ++k) {
    drops += a.Dropped(k);
    EXPECT_EQ(a.Dropped(k), b.Dropped(k));
    differ += a.Dropped(k) != c.Dropped(k);
  }
  EXPECT_NEAR(drops / 2000.0, 0.25, 0.03);
  EXPECT_GT(differ, 100);
  // Same seed, same frame -> identical image, whatever was rendered before; other frame or
  // seed -> different noise.
  cv::Mat i1, i2, i3, i4;
  a.Expose(7, Above(1.0), Above(1.0), &i1);
  b.Expose(3, Above(0.5), Above(0.5), &i2);
  b.Expose(7, Above(1.0), Above(1.0), &i2);
  a.Expose(8, Above(1.0), Above(1.0), &i3);
  c.Expose(7, Above(1.0), Above(1.0), &i4);
  EXPECT_EQ(cv::norm(i1, i2, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(i1, i3, cv::NORM_L1), 0.0);
  EXPECT_GT(cv::norm(i1, i4, cv::NORM_L1), 0.0);
}

// Issue 3, reuse: CameraSim::Reset gives the images of a new CameraSim for that trial.
TEST(CameraSim, ResetBehavesLikeANewCameraSim) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSimParams first = IdealCameraSimParams(), second;
  second.vignetting = 0.5;
  second.gain = 1.2;
  CameraSim reused(first, cam, board, DockParams{}, 1);
  cv::Mat a, b;
  reused.Expose(0, Above(0.7), Above(0.7), &a);
  reused.Reset(second, cam, board, DockParams{}, 42);
  CameraSim fresh(second, cam, board, DockParams{}, 42);
  for (int k : {0, 5}) {
    reused.Expose(k, Above(0.4 + 0.3 * k), Above(0.4 + 0.3 * k), &a);
    fresh.Expose(k, Above(0.4 + 0.3 * k), Above(0.4 + 0.3 * k), &b);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "frame " << k;
  }
}

TEST(CameraSim, NoiseHasTheConfiguredSigma) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSimParams ideal = IdealCameraSimParams(), noisy = IdealCameraSimParams();
  noisy.read_noise = 3.0;
  noisy.shot_noise = 0.0;
  CameraSim a(ideal, cam, board, DockParams{}, 1), b(noisy, cam, board, DockParams{}, 1);
  cv::Mat clean, n;
  a.Expose(0, Above(1.0), Above(1.0), &clean);
  b.Expose(0, Above(1.0), Above(1.0), &n);
  cv::Mat diff;
  cv::subtract(n, clean, diff, cv::noArray(), CV_32F);
  cv::Scalar mean, sd;
  cv::meanStdDev(diff, mean, sd);
  EXPECT_NEAR(mean[0], 0.0, 0.05);
  EXPECT_NEAR(sd[0], 3.0, 0.15);
}

TEST(CameraSim, MotionBlurFollowsTheMotion) {
  const auto board = estimator::LoadBoard(kBoard);
  const auto cam = LoadCameraModel(kCamera);
  CameraSimParams p = IdealCameraSimParams();
  p.motion_blur = true;
  CameraSim sim(p, cam, board, DockParams{}, 1);
  const Pose a = Above(0.6, 0.0);
  Pose b = a;
  b.translation().x() += 0.004;  // 4 mm in 10 ms at 0.6 m: ~5 px of image motion
  EXPECT_NEAR(sim.ImageMotion(a, b), 0.004 * cam.fx / 0.6, 0.5);
  cv::Mat still, moving;
  EXPECT_EQ(sim.Expose(0, a, a, &still), 1);
  const int n = sim.Expose(0, a, b, &moving);
  EXPECT_GE(n, 5);
  // Blur along the motion (image y, since +X_G is image up): vertical gradients drop, the
  // horizontal ones much less.
  cv::Mat gx0, gy0, gx1, gy1;
  cv::Sobel(still, gx0, CV_32F, 1, 0);
  cv::Sobel(still, gy0, CV_32F, 0, 1);
  cv::Sobel(moving, gx1, CV_32F, 1, 0);
  cv::Sobel(moving, gy1, CV_32F, 0, 1);
  const double ry = cv::norm(gy1, cv::NORM_L2) / cv::norm(gy0, cv::NORM_L2);
  const double rx = cv::norm(gx1, cv::NORM_L2) / cv::norm(gx0, cv::NORM_L2);
  EXPECT_LT(ry, 0.7);
  EXPECT_GT(rx, 0.85);
  if (const char* dir = std::getenv("QL_DUMP_DIR")) {
    cv::imwrite(std::string(dir) + "/blur_still.png", still);
    cv::imwrite(std::string(dir) + "/blur_moving.png", moving);
  }
}

}  // namespace
}  // namespace quadland::sim
