// Ground types: each procedural ground has the statistics it is designed with (mean grey,
// contrast, share of fine grain), and an image ground is what the renderer draws.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "sim/board_texture.h"
#include "sim/renderer.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

struct Stats {
  double mean = 0, sd = 0, grain = 0;  // grain: sd left after a 2-texel Gaussian blur, / sd
};

Stats Measure(const cv::Mat& tex) {
  cv::Mat f, padded, blurred;
  tex.convertTo(f, CV_32F);
  // The tile wraps: blur it padded periodically.
  constexpr int kPad = 16;
  cv::copyMakeBorder(f, padded, kPad, kPad, kPad, kPad, cv::BORDER_WRAP);
  cv::GaussianBlur(padded, blurred, cv::Size(0, 0), 2.0, 2.0);
  blurred = blurred(cv::Rect(kPad, kPad, f.cols, f.rows));
  cv::Scalar mean, sd, fine_mean, fine_sd;
  cv::meanStdDev(f, mean, sd);
  cv::meanStdDev(f - blurred, fine_mean, fine_sd);
  return {mean[0], sd[0], fine_sd[0] / sd[0]};
}

TEST(RendererGround, EachTypeHasItsDesignedStatistics) {
  struct Case {
    const char* name;
    GroundType type;
    double mean_lo, mean_hi, sd_lo, sd_hi, grain_lo, grain_hi;
  };
  // sim/board_texture.h: clouds ~110 / ~20 / smooth, grass 90 / 20 / grainy, concrete 150 / 9,
  // asphalt 65 / 13 / the grainiest.
  const Case cases[] = {
      {"clouds", GroundType::kClouds, 100, 120, 15, 25, 0.0, 0.15},
      {"grass", GroundType::kGrass, 87, 93, 18, 22, 0.6, 0.9},
      {"concrete", GroundType::kConcrete, 147, 153, 7.5, 10.5, 0.3, 0.7},
      {"asphalt", GroundType::kAsphalt, 62, 68, 11.5, 14.5, 0.85, 1.0},
  };
  for (const Case& c : cases) {
    const cv::Mat tex = GroundTexture(GroundParams{c.type, ""}, 512);
    ASSERT_EQ(tex.type(), CV_8UC1);
    const Stats s = Measure(tex);
    std::printf("%-9s mean %6.1f  sd %5.1f  grain %.2f\n", c.name, s.mean, s.sd, s.grain);
    EXPECT_GE(s.mean, c.mean_lo) << c.name;
    EXPECT_LE(s.mean, c.mean_hi) << c.name;
    EXPECT_GE(s.sd, c.sd_lo) << c.name;
    EXPECT_LE(s.sd, c.sd_hi) << c.name;
    EXPECT_GE(s.grain, c.grain_lo) << c.name;
    EXPECT_LE(s.grain, c.grain_hi) << c.name;
  }
  // The default is the ground every earlier scene had.
  EXPECT_EQ(cv::norm(GroundTexture(GroundParams{}, 512), GroundTexture(512), cv::NORM_INF), 0.0);
}

// The ground's pixel under a straight-down pinhole camera: the texel the ray meets (tiles of 2 m,
// 512 texels), times the light on an upward face.
TEST(RendererGround, AnImageGroundIsWhatIsDrawn) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "quadland_ground_test.png").string();
  cv::Mat img(512, 512, CV_8UC1);
  for (int r = 0; r < img.rows; ++r) {
    for (int c = 0; c < img.cols; ++c) {
      // Smooth (so that nearest sampling at a texel edge is off by little) yet unique.
      img.at<std::uint8_t>(r, c) = cv::saturate_cast<std::uint8_t>(
          128 + 60 * std::sin(c / 23.0) * std::cos(r / 31.0) + 0.1 * (r - c));
    }
  }
  ASSERT_TRUE(cv::imwrite(path, img));
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  const DockParams dock;
  LightingParams light;
  Renderer r(cam, board, dock, light, SceneAlbedo{}, false);
  r.set_ground(GroundParams{GroundType::kImage, path});
  // 0.8 m above the ground, 1 m off the dock: only ground in view.
  const double zg = -dock.height, h = 0.8;
  const Vec3 p_G_C(1.3, 1.1, zg + h);
  const Pose T_G_C = MakePose(DownwardCameraRotation(), p_G_C);
  const cv::Mat out = r.Render(T_G_C);
  const Vec3 sun = light.sun_direction_G.normalized();
  const double lit = std::min(1.0, light.ambient + light.sun * sun.z());
  int close = 0, total = 0;
  double sum_abs = 0.0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Vec3 ray_G = T_G_C.linear() * Vec3((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const Vec3 q = p_G_C + ray_G * ((zg - p_G_C.z()) / ray_G.z());
      const double s = q.x() / 2.0 - std::floor(q.x() / 2.0),
                   t = q.y() / 2.0 - std::floor(q.y() / 2.0);
      const int col = std::min(511, static_cast<int>(s * 512)),
                row = std::min(511, static_cast<int>(t * 512));
      const double expected = img.at<std::uint8_t>(row, col) * lit;
      const double d = std::abs(out.at<std::uint8_t>(v, u) - expected);
      sum_abs += d;
      close += d <= 2.0;
      ++total;
    }
  }
  std::printf("image ground: mean |rendered - expected| %.2f DN, %.1f %% within 2 DN\n",
              sum_abs / total, 100.0 * close / total);
  EXPECT_LT(sum_abs / total, 1.0);
  EXPECT_GT(static_cast<double>(close) / total, 0.97);
  // And not the default ground.
  Renderer plain(cam, board, dock, light, SceneAlbedo{}, false);
  EXPECT_GT(cv::norm(plain.Render(T_G_C), out, cv::NORM_L1) / total, 10.0);
  // Reset goes back to the default ground.
  r.Reset(cam, board, dock, light, SceneAlbedo{}, false);
  EXPECT_EQ(cv::norm(plain.Render(T_G_C), r.Render(T_G_C), cv::NORM_INF), 0.0);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace quadland::sim
