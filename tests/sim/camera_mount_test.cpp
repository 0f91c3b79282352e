// One camera mount T_B_C (common/geometry.h): at random body poses and mounts, the renderer's
// camera pose (sim::CameraPoseInG), the estimator's inverse model (VBHEA, IMU-aided: from the
// reference pixel back to the body) and the controller's condition-(b) projection
// (controller::ProjectReferencePoint) put the reference point on the same pixel, to 1e-9 px.
#include <gtest/gtest.h>

#include <random>

#include "controller/landing.h"
#include "estimator/vbhea.h"
#include "sim/renderer.h"

namespace quadland::sim {
namespace {

// The pixel of G's origin seen from the body pose T_G_B through the renderer's camera pose.
Eigen::Vector2d RendererPixel(const CameraModel& cam, const CameraMount& mount, const Pose& T_G_B,
                              Vec3* p_C) {
  *p_C = CameraPoseInG(T_G_B, mount).inverse() * Vec3::Zero();
  return cam.Project(*p_C);
}

TEST(CameraMount, RendererEstimatorAndControllerProjectTheReferencePointAlike) {
  std::mt19937_64 engine(12);
  const auto u = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(engine);
  };
  CameraModel cam;  // pinhole: condition (b) ignores the lens distortion
  cam.fx = 700.0;
  cam.fy = 705.0;
  cam.cx = 321.3;
  cam.cy = 238.1;
  int checked = 0;
  for (int i = 0; i < 5000 && checked < 1000; ++i) {
    CameraMount mount;
    mount.R_B_C =
        DownwardCameraRotation() * RotationFromEuler({u(-0.1, 0.1), u(-0.1, 0.1), u(-0.1, 0.1)});
    mount.p_B_C = Vec3(u(-0.1, 0.1), u(-0.1, 0.1), u(-0.1, -0.01));
    const Euler e{u(-0.4, 0.4), u(-0.4, 0.4), u(-M_PI, M_PI)};
    const Vec3 p_G_B(u(-1, 1), u(-1, 1), u(0.3, 3.0));
    const Pose T_G_B = MakePose(RotationFromEuler(e), p_G_B);
    Vec3 p_C;
    const Eigen::Vector2d px_renderer = RendererPixel(cam, mount, T_G_B, &p_C);
    if (!(p_C.z() > 0.1)) continue;  // the reference point behind the camera

    controller::PoseEstimate pose;
    pose.valid = true;
    pose.p_G_B = p_G_B;
    pose.roll = e.roll;
    pose.pitch = e.pitch;
    pose.yaw = e.yaw;
    Eigen::Vector2d px_controller;
    ASSERT_TRUE(controller::ProjectReferencePoint(pose, mount, cam, &px_controller));

    const estimator::ReferencePixel ref{px_renderer,
                                        Eigen::Vector2d(p_C.x() / p_C.z(), p_C.y() / p_C.z())};
    estimator::VbheaInput in;
    in.z_camera = CameraPoseInG(T_G_B, mount).translation().z();
    in.yaw = e.yaw;
    in.attitude = {e.roll, e.pitch, 0.0};
    const estimator::VbheaResult r =
        estimator::EstimateHorizontal(ref, in, cam, mount, estimator::VbheaMode::kImuAided);
    ASSERT_TRUE(r.ok) << r.reason;
    Vec3 p_C_estimated;
    const Eigen::Vector2d px_estimator =
        RendererPixel(cam, mount, MakePose(r.R_G_B, r.p_G_B), &p_C_estimated);

    EXPECT_LT((px_controller - px_renderer).norm(), 1e-9) << i;
    EXPECT_LT((px_estimator - px_renderer).norm(), 1e-9) << i;
    ++checked;
  }
  EXPECT_GE(checked, 1000);
}

}  // namespace
}  // namespace quadland::sim
