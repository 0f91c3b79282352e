// The vehicle's shadow: where the rendered image darkens against where the geometry puts the
// silhouette (projected along the sun onto the dock's top and the ground, the dock's own sun
// shadow and the box's outline taken out), rasterised here independently with OpenCV.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "sim/renderer.h"
#include "sim/vehicle.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";
const std::string kVehicle = std::string(QL_SOURCE_DIR) + "/assets/vehicles/ux4001.yaml";

constexpr double kDepth = 0.8;

struct Fixture {
  estimator::Board board = estimator::LoadBoard(kBoard);
  CameraModel cam = LoadCameraModel(kCamera);
  VehicleParams vehicle = LoadVehicle(kVehicle);
  DockParams dock;
  CameraMount mount = vehicle.camera_mount();
};

cv::Point2f Project(const CameraModel& cam, const Pose& T_C_G, const Vec3& p_G) {
  const Vec3 p = T_C_G * p_G;
  return {static_cast<float>(cam.fx * p.x() / p.z() + cam.cx),
          static_cast<float>(cam.fy * p.y() / p.z() + cam.cy)};
}

void Fill(const CameraModel& cam, const Pose& T_C_G, const std::vector<Vec3>& poly_G,
          cv::Mat* mask) {
  std::vector<cv::Point> px;
  for (const Vec3& p : poly_G) {
    const cv::Point2f q = Project(cam, T_C_G, p);
    px.emplace_back(cvRound(q.x * 256.0f), cvRound(q.y * 256.0f));  // 8 fractional bits
  }
  cv::fillConvexPoly(*mask, px, cv::Scalar(255), cv::LINE_8, 8);
}

// Where the geometry puts the shadow in the (undistorted) image.
cv::Mat PredictedShadow(const Fixture& f, const Pose& T_G_B, const Vec3& sun_G) {
  const Vec3 s = sun_G.normalized();
  const Pose T_G_C = f.mount.T_G_C(T_G_B), T_C_G = T_G_C.inverse();
  const cv::Size size(f.cam.width, f.cam.height);
  const double x0 = f.dock.centre_x - 0.5 * f.dock.size_x, x1 = x0 + f.dock.size_x;
  const double y0 = f.dock.centre_y - 0.5 * f.dock.size_y, y1 = y0 + f.dock.size_y;
  const double zg = -f.dock.height;
  auto onto = [&](const Vec3& p, double z0) { return Vec3(p - s * ((p.z() - z0) / s.z())); };
  cv::Mat top(size, CV_8U, cv::Scalar(0)), ground = top.clone(), top_face = top.clone();
  cv::Mat blocked = top.clone(), box = top.clone();
  for (const auto& poly_B : VehicleSilhouette(f.vehicle)) {
    std::vector<Vec3> on_top, on_ground;
    for (const Vec3& p_B : poly_B) {
      on_top.push_back(onto(T_G_B * p_B, 0.0));
      on_ground.push_back(onto(T_G_B * p_B, zg));
    }
    Fill(f.cam, T_C_G, on_top, &top);
    Fill(f.cam, T_C_G, on_ground, &ground);
  }
  Fill(f.cam, T_C_G, {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}}, &top_face);
  // The dock's sun shadow on the ground: its footprint swept along the sun, as a hull.
  std::vector<cv::Point2f> swept, outline;
  for (const double x : {x0, x1}) {
    for (const double y : {y0, y1}) {
      swept.push_back(Project(f.cam, T_C_G, Vec3(x, y, zg)));
      swept.push_back(Project(f.cam, T_C_G, onto(Vec3(x, y, 0.0), zg)));
      outline.push_back(Project(f.cam, T_C_G, Vec3(x, y, zg)));
      outline.push_back(Project(f.cam, T_C_G, Vec3(x, y, 0.0)));
    }
  }
  auto fill_hull = [](const std::vector<cv::Point2f>& pts, cv::Mat* m) {
    std::vector<cv::Point2f> hull;
    cv::convexHull(pts, hull);
    std::vector<cv::Point> px;
    for (const auto& p : hull) px.emplace_back(cvRound(p.x * 256.0f), cvRound(p.y * 256.0f));
    cv::fillConvexPoly(*m, px, cv::Scalar(255), cv::LINE_8, 8);
  };
  fill_hull(swept, &blocked);
  fill_hull(outline, &box);  // the box hides the ground behind it
  cv::Mat predicted = (top & top_face) | (ground & ~blocked & ~box);
  return predicted;
}

struct Check {
  int predicted = 0;   // pixels
  int stray = 0;       // darkened, more than 2 px from the prediction
  int missed = 0;      // predicted (2 px inside), bright enough to show it, not darkened
  double depth = 0.0;  // measured share of the light cut, inside
};

Check Compare(const cv::Mat& off, const cv::Mat& on, const cv::Mat& predicted, double cut) {
  Check c;
  c.predicted = cv::countNonZero(predicted);
  cv::Mat outside_dist, inside_dist;
  cv::distanceTransform(~predicted, outside_dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::distanceTransform(predicted, inside_dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  double sum_off = 0.0, sum_on = 0.0;
  for (int v = 0; v < off.rows; ++v) {
    for (int u = 0; u < off.cols; ++u) {
      const int a = off.at<std::uint8_t>(v, u), b = on.at<std::uint8_t>(v, u);
      const bool dark = a - b >= std::max(2.0, 0.25 * cut * a);
      if (dark && outside_dist.at<float>(v, u) > 2.0f) ++c.stray;
      if (inside_dist.at<float>(v, u) > 2.0f && a >= 30) {
        if (!dark) ++c.missed;
        sum_off += a;
        sum_on += b;
      }
    }
  }
  c.depth = sum_off > 0.0 ? 1.0 - sum_on / sum_off : 0.0;
  return c;
}

TEST(RendererShadow, FallsWhereTheGeometryPutsIt) {
  Fixture f;
  LightingParams light;
  light.shadow_depth = kDepth;
  const Vec3 s = light.sun_direction_G.normalized();
  const double direct = light.sun * s.z(), cut = kDepth * direct / (light.ambient + direct);
  Renderer shadowed(f.cam, f.board, f.dock, light, SceneAlbedo{}, false);
  shadowed.set_shadow_caster({VehicleSilhouette(f.vehicle), f.mount.T_B_C().inverse()});
  Renderer plain(f.cam, f.board, f.dock, LightingParams{}, SceneAlbedo{}, false);
  struct Case {
    const char* name;
    Vec3 p_G_B;
    Euler attitude;  // the 3 m view tilts towards the shadow, 1 m off beneath the sun's path
  };
  const Case cases[] = {
      {"0.5 m over the board (dock and ground)", Vec3(0.09, 0.05, 0.5), {0.03, -0.02, 0.3}},
      {"1.5 m, beside the dock", Vec3(0.3, 0.3, 1.5), {0.03, -0.02, -0.6}},
      {"3 m, tilted towards the shadow", Vec3(0.4, 0.2, 3.0), {-0.2, 0.3, 0.0}}};
  for (const Case& c : cases) {
    const Pose T_G_B = MakePose(RotationFromEuler(c.attitude), c.p_G_B);
    const Pose T_G_C = f.mount.T_G_C(T_G_B);
    const cv::Mat on = shadowed.Render(T_G_C), off = plain.Render(T_G_C);
    const cv::Mat predicted = PredictedShadow(f, T_G_B, light.sun_direction_G);
    const Check k = Compare(off, on, predicted, cut);
    std::printf("%-40s predicted %6d px  stray %d  missed %d  depth %.3f (expected %.3f)\n", c.name,
                k.predicted, k.stray, k.missed, k.depth, cut);
    EXPECT_GT(k.predicted, 2000) << c.name;  // the shadow is in view
    EXPECT_EQ(k.stray, 0) << c.name;
    EXPECT_EQ(k.missed, 0) << c.name;
    EXPECT_NEAR(k.depth, cut, 0.02) << c.name;
  }
}

TEST(RendererShadow, DepthZeroDrawsNothing) {
  Fixture f;
  Renderer with(f.cam, f.board, f.dock), without(f.cam, f.board, f.dock);
  with.set_shadow_caster({VehicleSilhouette(f.vehicle), f.mount.T_B_C().inverse()});
  const Pose T_G_C = f.mount.T_G_C(MakePose(Mat3::Identity(), Vec3(0.09, 0.05, 0.5)));
  EXPECT_EQ(cv::norm(with.Render(T_G_C), without.Render(T_G_C), cv::NORM_INF), 0.0);
}

TEST(RendererShadow, SilhouetteFromTheVehicleFile) {
  Fixture f;
  const auto polys = VehicleSilhouette(f.vehicle);
  ASSERT_EQ(polys.size(), 6u + 4u * 2u);  // box faces, then an arm and a disk per rotor
  double reach = 0.0;
  for (const auto& p : polys) {
    for (const Vec3& v : p) reach = std::max(reach, v.head<2>().norm());
  }
  EXPECT_NEAR(reach, f.vehicle.rotors.l + f.vehicle.shape.rotor_radius, 1e-9);
}

}  // namespace
}  // namespace quadland::sim
