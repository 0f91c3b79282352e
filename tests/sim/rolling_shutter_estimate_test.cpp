// The estimator under a rolling shutter: told the readout time and the camera's motion, it moves
// each corner to the middle row's instant (estimator.h RollingShutterCorrected).
#include <gtest/gtest.h>

#include <cmath>

#include "sim/camera_sim.h"
#include "tests/sim/estimator_study.h"

namespace quadland {
namespace {

using namespace study;

const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

estimator::FrameMotion MotionOf(const Pose& T_G_C, const Vec3& v_G, const Vec3& w_G) {
  const Mat3 R_G_B = T_G_C.linear() * DownwardCameraRotation().transpose();
  return {R_G_B.transpose() * w_G, v_G};
}

// Exact geometry: a board corner seen by the row whose instant puts it on that row, moved, lands
// where the camera at the middle row's instant sees it.
TEST(RollingShutterEstimate, MovedCornersAreTheMiddleRowsView) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  CameraModel cam = LoadCameraModel(kCamera);
  cam.readout_time = 0.03;
  const Pose T_mid = CameraPose(Vec3(0.02, -0.01, 1.0), Mat3::Identity());
  const std::pair<Vec3, Vec3> motions[] = {{Vec3(0.5, 0.0, -0.3), Vec3::Zero()},
                                           {Vec3::Zero(), Vec3(1.0, 0.0, 0.0)},
                                           {Vec3(0.2, -0.3, 0.0), Vec3(0.3, 1.0, 0.5)}};
  for (const auto& [v_G, w_G] : motions) {
    estimator::Detections seen;
    std::vector<Eigen::Vector2d> want;
    for (const auto& marker : board.markers) {
      estimator::MarkerDetection m;
      m.id = marker.id;
      const auto corners_G = marker.CornersG();
      for (int i = 0; i < 4; ++i) {
        double v = 0.5 * (cam.height - 1);
        Eigen::Vector2d px;
        for (int it = 0; it < 30; ++it) {  // the row that sees the corner at its own instant
          const double tau = cam.readout_time * (v / (cam.height - 1) - 0.5);
          px = cam.Project(MovedBy(T_mid, v_G, w_G, tau).inverse() * corners_G[i]);
          v = px.y();
        }
        m.corners[i] = cv::Point2f(static_cast<float>(px.x()), static_cast<float>(px.y()));
        want.push_back(cam.Project(T_mid.inverse() * corners_G[i]));
      }
      seen.markers.push_back(m);
    }
    const estimator::Detections moved = estimator::RollingShutterCorrected(
        seen, cam, estimator::CameraMount{}, T_mid, MotionOf(T_mid, v_G, w_G));
    double worst_seen = 0.0, worst_moved = 0.0;
    for (std::size_t k = 0; k < moved.markers.size(); ++k) {
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector2d& w = want[4 * k + i];
        const cv::Point2f a = seen.markers[k].corners[i], b = moved.markers[k].corners[i];
        worst_seen = std::max(worst_seen, std::hypot(a.x - w.x(), a.y - w.y()));
        worst_moved = std::max(worst_moved, std::hypot(b.x - w.x(), b.y - w.y()));
      }
    }
    EXPECT_GT(worst_seen, 2.0);    // [px] the skew is there
    EXPECT_LT(worst_moved, 0.02);  // [px] and is gone
  }
}

// On frames of the simulated camera's per-row reference (30 ms readout, no noise, no blur):
// the gravity-aided position error as seen and with the corners moved.
TEST(RollingShutterEstimate, CorrectedCornersRemoveMostOfTheSkewErrorOnRenders) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  const CameraModel cam = LoadCameraModel(kCamera);
  sim::CameraSimParams p = sim::IdealCameraSimParams();
  p.readout_time = 0.03;
  p.blur_mode = sim::BlurMode::kSubrender;
  sim::CameraSim camera(p, cam, board, DockFor(board), 1);
  CameraModel told = cam;
  told.readout_time = p.readout_time;
  estimator::EstimatorConfig cfg;
  cfg.track_previous_pose = false;
  struct Case {
    double h;       // [m] camera height
    Vec3 v_G, w_G;  // [m/s], [rad/s]
  } cases[] = {
      {0.4, Vec3(0.0, 0.0, -0.5), Vec3::Zero()},  // descending: the rows see different scales
      {1.0, Vec3::Zero(), Vec3(0.0, 1.0, 0.0)},   // pitching: the rows stretch
      {1.0, Vec3(0.5, 0.0, 0.0), Vec3::Zero()},   // drifting along the rows
      {0.4, Vec3(0.3, 0.0, -0.2), Vec3(0.0, 1.0, 0.0)},
  };
  for (const Case& c : cases) {
    const Pose T = CameraPose(Vec3(0.02, -0.01, c.h), Mat3::Identity());
    const double half = 0.5 * (p.exposure + p.readout_time);
    cv::Mat img;
    camera.Expose(0, MovedBy(T, c.v_G, c.w_G, -half), MovedBy(T, c.v_G, c.w_G, half), &img);
    const Euler prior = EulerFromRotation(T.linear() * DownwardCameraRotation().transpose());
    estimator::FrameEstimator plain(board, cam, estimator::CameraMount{}, cfg);
    estimator::FrameEstimator corrected(board, told, estimator::CameraMount{}, cfg);
    const estimator::FrameEstimate a = plain.Process(img, prior);
    const estimator::FrameEstimate b = corrected.Process(img, prior, MotionOf(T, c.v_G, c.w_G));
    ASSERT_TRUE(a.ok() && b.ok());
    const double e_seen = (a.BestBodyPosition() - T.translation()).norm();
    const double e_moved = (b.BestBodyPosition() - T.translation()).norm();
    std::printf("h %.1f m: position error %.2f mm as seen, %.2f mm corrected\n", c.h, 1000 * e_seen,
                1000 * e_moved);
    EXPECT_GT(e_seen, 0.002);           // [m] well above the still frame's (0.8 mm at 0.4 m,
    EXPECT_LT(e_moved, 0.35 * e_seen);  // 3.3 mm at 1 m)
  }
}

// Without a readout time the motion is not used: the estimate is the global shutter's.
TEST(RollingShutterEstimate, AGlobalShutterIgnoresTheMotion) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  const CameraModel cam = LoadCameraModel(kCamera);
  sim::Renderer r(cam, board, DockFor(board));
  const Pose T = CameraPose(Vec3(0.02, -0.01, 0.6), Mat3::Identity());
  const cv::Mat img = r.Render(T).clone();
  estimator::FrameEstimator a(board, cam, estimator::CameraMount{}, {});
  estimator::FrameEstimator b(board, cam, estimator::CameraMount{}, {});
  const estimator::FrameEstimate ea = a.Process(img, std::nullopt);
  const estimator::FrameEstimate eb =
      b.Process(img, std::nullopt, MotionOf(T, Vec3(0.5, 0.0, 0.0), Vec3(0.0, 1.0, 0.0)));
  ASSERT_TRUE(ea.ok() && eb.ok());
  EXPECT_EQ(ea.vbpea.T_G_C.matrix(), eb.vbpea.T_G_C.matrix());
}

}  // namespace
}  // namespace quadland
