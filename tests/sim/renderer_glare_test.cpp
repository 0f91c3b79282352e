// Glare: the sheet's specular highlight peaks where the sun's ray, mirrored in the sheet, meets
// the camera, and a strong one saturates the marker under it.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <string>

#include "sim/renderer.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

// A camera at height h above the sheet whose mirror point is q_G (z = 0), its optical axis on
// q_G + aim_G, turned by `roll` about that axis.
Pose CameraMirroring(const Vec3& q_G, const Vec3& sun_G, double h, const Vec3& aim_G, double roll) {
  const Vec3 s = sun_G.normalized();
  const Vec3 p_G_C(q_G.x() - s.x() * h / s.z(), q_G.y() - s.y() * h / s.z(), h);
  const Vec3 z = (q_G + aim_G - p_G_C).normalized();
  const Vec3 x0 = Vec3::UnitX().cross(z).normalized(), y0 = z.cross(x0);
  const Vec3 x = std::cos(roll) * x0 + std::sin(roll) * y0, y = z.cross(x);
  Mat3 R_G_C;
  R_G_C << x, y, z;
  return MakePose(R_G_C, p_G_C);
}

cv::Point2d Project(const CameraModel& cam, const Pose& T_G_C, const Vec3& p_G) {
  const Vec3 p = T_G_C.inverse() * p_G;
  return {cam.fx * p.x() / p.z() + cam.cx, cam.fy * p.y() / p.z() + cam.cy};
}

// The centroid of the added light where it is within 30 % of its peak.
cv::Point2d HighlightCentre(const cv::Mat& on, const cv::Mat& off, double* peak) {
  cv::Mat diff;
  cv::subtract(on, off, diff, cv::noArray(), CV_32F);
  double lo = 0.0;
  cv::minMaxLoc(diff, &lo, peak);
  double sw = 0.0, su = 0.0, sv = 0.0;
  for (int v = 0; v < diff.rows; ++v) {
    for (int u = 0; u < diff.cols; ++u) {
      const double d = diff.at<float>(v, u);
      if (d < 0.7 * *peak) continue;
      sw += d, su += d * u, sv += d * v;
    }
  }
  return {su / sw, sv / sw};
}

TEST(RendererGlare, PeaksAtTheMirrorPointAndSaturates) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  const DockParams dock;
  LightingParams light;
  light.sun_direction_G = Vec3(0.25, -0.15, 1.0);
  light.gloss_width = 0.02;  // a highlight well inside the sheet at 3 m
  Renderer plain(cam, board, dock, light, SceneAlbedo{}, false);
  LightingParams faint = light, strong = light;
  faint.gloss = 0.15;  // ~20 DN at the peak: no clipping on white paper
  strong.gloss = 5.0;
  Renderer faint_r(cam, board, dock, faint, SceneAlbedo{}, false);
  Renderer strong_r(cam, board, dock, strong, SceneAlbedo{}, false);
  const Vec3 q_G(0.1525, 0.0545, 0.0);  // the big marker's centre
  struct Case {
    double h;
    Vec3 aim_G;
    double roll;
  };
  for (const Case& c :
       {Case{0.5, Vec3(0.05, -0.03, 0.0), 0.0}, Case{1.5, Vec3(-0.2, 0.1, 0.0), 0.7},
        Case{3.0, Vec3(0.3, 0.4, 0.0), -1.2}}) {
    const Pose T_G_C = CameraMirroring(q_G, light.sun_direction_G, c.h, c.aim_G, c.roll);
    const cv::Point2d expected = Project(cam, T_G_C, q_G);
    ASSERT_TRUE(expected.inside(cv::Rect2d(20, 20, cam.width - 40, cam.height - 40))) << c.h;
    const cv::Mat off = plain.Render(T_G_C);
    double peak = 0.0;
    const cv::Point2d found = HighlightCentre(faint_r.Render(T_G_C), off, &peak);
    std::printf("h %.1f m: mirror point (%.1f, %.1f) px, highlight (%.1f, %.1f) px, peak %.0f DN\n",
                c.h, expected.x, expected.y, found.x, found.y, peak);
    EXPECT_GT(peak, 15.0) << c.h;
    EXPECT_LT(cv::norm(found - expected), 2.0) << c.h;
    // Strong: everything within 4 px of the mirror point reads full scale, and so does the
    // marker's ink (dark without glare) in the 15 px square around it.
    const cv::Mat on = strong_r.Render(T_G_C);
    const cv::Point c0(cvRound(expected.x), cvRound(expected.y));
    double lo = 0.0;
    cv::minMaxLoc(on(cv::Rect(c0.x - 4, c0.y - 4, 9, 9)), &lo);
    EXPECT_EQ(lo, 255.0) << c.h;
    const cv::Rect square(c0.x - 7, c0.y - 7, 15, 15);
    const cv::Mat ink = off(square) < 100;
    const cv::Mat ink_saturated = ink & (on(square) == 255);
    EXPECT_GT(cv::countNonZero(ink), 20) << c.h;
    EXPECT_EQ(cv::countNonZero(ink_saturated), cv::countNonZero(ink)) << c.h;
  }
}

TEST(RendererGlare, ZeroGlossDrawsNothing) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  LightingParams light;
  light.gloss_width = 0.3;  // without gloss the width changes nothing
  Renderer a(cam, board, DockParams{}), b(cam, board, DockParams{}, light);
  const Pose T_G_C = MakePose(DownwardCameraRotation(), Vec3(0.0, 0.0, 1.0));
  EXPECT_EQ(cv::norm(a.Render(T_G_C), b.Render(T_G_C), cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace quadland::sim
