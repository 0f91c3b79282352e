// Detector, VBPEA, VBHEA and the facade on exact synthetic views (tests/estimator/
// synthetic_view.h: the dictionary's markers cut by the camera rays; no simulator).
#include <gtest/gtest.h>

#include <cmath>

#include "common/rng.h"
#include "estimator/detector.h"
#include "estimator/estimator.h"
#include "estimator/vbhea.h"
#include "estimator/vbpea.h"
#include "tests/estimator/synthetic_view.h"

namespace quadland::estimator {
namespace {

using testing::CameraPoseFromEuler;
using testing::RenderSyntheticView;
using testing::SyntheticViewOptions;

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

class Vision : public ::testing::Test {
 protected:
  void SetUp() override {
    board_ = LoadBoard(kBoard);
    camera_ = LoadCameraModel(kCamera);
    opt_.noise_sigma = 2.0;
    opt_.distort = true;
  }
  double MaxCornerError(const Detections& d, const Pose& T_G_C) const {
    double worst = 0.0;
    for (const MarkerDetection& m : d.markers) {
      const auto c = board_.Find(m.id)->CornersG();
      for (int k = 0; k < 4; ++k) {
        const Eigen::Vector2d uv = camera_.Project(T_G_C.inverse() * c[k]);
        worst = std::max(worst, std::hypot(m.corners[k].x - uv.x(), m.corners[k].y - uv.y()));
      }
    }
    return worst;
  }
  Board board_;
  CameraModel camera_;
  SyntheticViewOptions opt_;
};

TEST_F(Vision, DetectsAllVisibleMarkersWithSubpixelCorners) {
  struct Case {
    double h;
    std::vector<int> ids;
  };
  for (const Case& c : {Case{0.3, {3, 6}}, Case{1.0, {3, 6, 100, 201}}, Case{2.0, {100, 201}}}) {
    const Pose T = CameraPoseFromEuler(Vec3(0.01, 0.02, c.h), {0.03, -0.02, 0.4});
    const cv::Mat img = RenderSyntheticView(board_, camera_, T, opt_);
    MarkerDetector det(board_, DetectorConfig{});
    const Detections d = det.Detect(img);
    std::vector<int> ids;
    for (const auto& m : d.markers) ids.push_back(m.id);
    for (int id : c.ids) {
      EXPECT_NE(std::find(ids.begin(), ids.end(), id), ids.end()) << "h " << c.h << " id " << id;
    }
    EXPECT_LT(MaxCornerError(d, T), c.h < 1.5 ? 0.6 : 1.0) << "h " << c.h;
  }
}

TEST_F(Vision, RegionOfInterestFindsTheSameMarkers) {
  const Pose T = CameraPoseFromEuler(Vec3(-0.05, 0.03, 1.2), {-0.05, 0.04, 2.0});
  const cv::Mat img = RenderSyntheticView(board_, camera_, T, opt_);
  MarkerDetector det(board_, DetectorConfig{});
  const Detections full = det.Detect(img);
  const auto roi = PredictBoardRoi(board_, camera_, T, DetectorConfig{});
  ASSERT_TRUE(roi.has_value());
  EXPECT_LT(roi->area(), 640 * 480 / 2);
  const Detections tracked = det.Detect(img, roi);
  EXPECT_TRUE(tracked.used_roi);
  ASSERT_EQ(full.markers.size(), tracked.markers.size());
  for (std::size_t i = 0; i < full.markers.size(); ++i) {
    EXPECT_EQ(full.markers[i].id, tracked.markers[i].id);
    for (int k = 0; k < 4; ++k) {
      EXPECT_NEAR(full.markers[i].corners[k].x, tracked.markers[i].corners[k].x, 0.05);
      EXPECT_NEAR(full.markers[i].corners[k].y, tracked.markers[i].corners[k].y, 0.05);
    }
  }
  // A wrong hint (board elsewhere) falls back to the full frame.
  const Detections fallback = det.Detect(img, cv::Rect(0, 0, 40, 40));
  EXPECT_FALSE(fallback.used_roi);
  EXPECT_EQ(fallback.markers.size(), full.markers.size());
}

// Issue 4 bug: with region-of-interest tracking the pyramid's detections came back in
// downscaled pixel coordinates, so on a steady view the reference pixel (and the pose) jumped by
// ~100 px every other frame. A steady view processed frame after frame must give the projected
// truth every time, through the pyramid path (the small markers are 67-100 px at these heights).
TEST_F(Vision, TrackingGivesTheSameReferencePixelEveryFrame) {
  for (double h : {0.3, 0.45}) {  // pyramid factors 3 and 2
    const Pose T = CameraPoseFromEuler(Vec3(0.01, -0.015, h), {0.02, -0.01, 0.3});
    const Eigen::Vector2d truth = camera_.Project(T.inverse() * Vec3::Zero());
    FrameEstimator est(board_, camera_, CameraMount{}, EstimatorConfig{});
    int pyramid_frames = 0;
    std::optional<Eigen::Vector2d> previous;
    for (int f = 0; f < 5; ++f) {
      SyntheticViewOptions o = opt_;
      o.seed = 40 + f;
      const cv::Mat img = RenderSyntheticView(board_, camera_, T, o);
      const FrameEstimate e = est.Process(img, Euler{0.02, -0.01, 0.0});
      ASSERT_TRUE(e.ok()) << "h " << h << " frame " << f << ": " << e.vbpea.reason;
      ASSERT_TRUE(e.reference.has_value()) << "h " << h << " frame " << f;
      EXPECT_LT((e.reference->pixel - truth).norm(), 1.0) << "h " << h << " frame " << f;
      if (previous) {
        EXPECT_LT((e.reference->pixel - *previous).norm(), 1.0) << "frame " << f;
      }
      previous = e.reference->pixel;
      EXPECT_LT(std::abs(e.vbpea.T_G_C.translation().z() - h), 0.01 * h) << "frame " << f;
      EXPECT_LT(MaxCornerError(e.detections, T), 0.6) << "h " << h << " frame " << f;
      pyramid_frames += e.detections.used_roi && e.detections.pyramid_scale < 1.0;
    }
    EXPECT_GE(pyramid_frames, 4) << "h " << h << ": the tracked frames should use the pyramid";
  }
}

TEST_F(Vision, IdsNotOnTheBoardAreIgnored) {
  const Pose T = CameraPoseFromEuler(Vec3(0.0, 0.0, 0.9), {0.0, 0.0, 0.2});
  const cv::Mat img = RenderSyntheticView(board_, camera_, T, opt_);
  Board partial = board_;
  partial.markers.erase(std::remove_if(partial.markers.begin(), partial.markers.end(),
                                       [](const BoardMarker& m) { return m.id == 100; }),
                        partial.markers.end());
  MarkerDetector det(partial, DetectorConfig{});
  const Detections d = det.Detect(img);
  for (const auto& m : d.markers) EXPECT_NE(m.id, 100);
  EXPECT_NE(std::find(d.unknown_ids.begin(), d.unknown_ids.end(), 100), d.unknown_ids.end());
}

TEST_F(Vision, VbpeaAccurateAndAmbiguityResolvedByGravity) {
  Rng rng(3, Stream::kEstimator);
  int flips_reproj = 0;
  for (int i = 0; i < 12; ++i) {
    const double h = rng.Uniform(0.5, 2.5);
    const Euler e{rng.Uniform(-0.05, 0.05), rng.Uniform(-0.05, 0.05), rng.Uniform(-M_PI, M_PI)};
    const Vec3 p(rng.Uniform(-0.02, 0.02), rng.Uniform(-0.02, 0.02), h);
    const Pose T = CameraPoseFromEuler(p, e);
    SyntheticViewOptions o = opt_;
    o.seed = 100 + i;
    const cv::Mat img = RenderSyntheticView(board_, camera_, T, o);
    MarkerDetector det(board_, DetectorConfig{});
    const Detections d = det.Detect(img);
    VbpeaPrior prior;
    prior.attitude = Euler{e.roll + 0.005, e.pitch - 0.005, 0.0};
    const VbpeaResult r = EstimatePose(d, board_, camera_, CameraMount{}, VbpeaConfig{}, prior);
    ASSERT_TRUE(r.ok) << r.reason;
    EXPECT_LT(std::abs(r.T_G_C.translation().z() - h), 0.01 * h) << "h " << h;
    const Mat3 R_G_B = r.T_G_B.linear();
    EXPECT_LT(std::abs(TiltAngle(R_G_B) - TiltAngle(RotationFromEuler(e))), 0.035) << "h " << h;
    EXPECT_LT(std::abs(WrapAngle(EulerFromRotation(R_G_B).yaw - e.yaw)), 0.035);
    const VbpeaResult plain = EstimatePose(d, board_, camera_, CameraMount{}, VbpeaConfig{});
    if (RotationDistance(plain.T_G_C.linear(), T.linear()) > 0.035) ++flips_reproj;
  }
  std::printf("reprojection-only choice flipped in %d of 12 overhead views\n", flips_reproj);
}

TEST_F(Vision, VbpeaRejectsBadCorrespondences) {
  const Pose T = CameraPoseFromEuler(Vec3(0.0, 0.0, 1.0), {0.0, 0.0, 0.3});
  const cv::Mat img = RenderSyntheticView(board_, camera_, T, opt_);
  MarkerDetector det(board_, DetectorConfig{});
  Detections d = det.Detect(img);
  ASSERT_GE(d.markers.size(), 3u);
  // Swap two markers' ids: a wrong correspondence -> large reprojection error -> rejected.
  std::swap(d.markers[0].id, d.markers[2].id);
  const VbpeaResult r = EstimatePose(d, board_, camera_, CameraMount{}, VbpeaConfig{});
  EXPECT_FALSE(r.ok);
  Detections none;
  EXPECT_FALSE(EstimatePose(none, board_, camera_, CameraMount{}, VbpeaConfig{}).ok);
}

// One marker with a corner 7 px off (as a marker cut by the image border gives): the frame is
// kept by leaving that marker out, and the reference pixel does not use it either.
TEST_F(Vision, VbpeaDropsOneOutlierMarker) {
  const Pose T = CameraPoseFromEuler(Vec3(0.02, 0.03, 1.0), {0.03, 0.0, 0.3});
  const cv::Mat img = RenderSyntheticView(board_, camera_, T, opt_);
  MarkerDetector det(board_, DetectorConfig{});
  Detections d = det.Detect(img);
  ASSERT_EQ(d.markers.size(), 4u);
  d.markers[3].corners[1] += cv::Point2f(5.0f, -5.0f);
  const int bad_id = d.markers[3].id;
  VbpeaConfig strict;
  strict.drop_outlier_marker = false;
  EXPECT_FALSE(EstimatePose(d, board_, camera_, CameraMount{}, strict).ok);
  const VbpeaResult r = EstimatePose(d, board_, camera_, CameraMount{}, VbpeaConfig{});
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.dropped_ids, std::vector<int>{bad_id});
  EXPECT_EQ(r.markers_used, 3);
  // Z to 1 %; XY of vision-only VBPEA straight above the board carries the planar ambiguity's
  // noise (thesis 3.3.2), so only a loose bound.
  EXPECT_LT(std::abs(r.T_G_C.translation().z() - T.translation().z()), 0.01);
  EXPECT_LT((r.T_G_C.translation() - T.translation()).head<2>().norm(), 0.03);
}

TEST_F(Vision, VbheaThesisExactWhenLevelImuAidedExactWhenTilted) {
  CameraModel pinhole = camera_;
  pinhole.dist = {0, 0, 0, 0, 0};
  SyntheticViewOptions o = opt_;
  o.distort = false;
  const CameraMount mount;
  for (double tilt : {0.0, 0.1}) {
    const Euler e{tilt, -0.5 * tilt, 0.7};
    const Vec3 p(0.05, -0.04, 1.0);
    const Pose T = CameraPoseFromEuler(p, e);
    const cv::Mat img = RenderSyntheticView(board_, pinhole, T, o);
    MarkerDetector det(board_, DetectorConfig{});
    const Detections d = det.Detect(img);
    const auto ref = FindReferencePixel(d, board_, pinhole);
    ASSERT_TRUE(ref.has_value());
    const Eigen::Vector2d truth = pinhole.Project(T.inverse() * Vec3::Zero());
    EXPECT_LT((ref->pixel - truth).norm(), 0.3);
    VbheaInput in;
    in.z_camera = p.z();
    in.yaw = e.yaw;
    in.attitude = e;
    const VbheaResult th = EstimateHorizontal(*ref, in, pinhole, mount, VbheaMode::kThesis);
    const VbheaResult im = EstimateHorizontal(*ref, in, pinhole, mount, VbheaMode::kImuAided);
    ASSERT_TRUE(th.ok && im.ok);
    EXPECT_LT((im.p_G_C - p).head<2>().norm(), 0.003) << "tilt " << tilt;
    if (tilt == 0.0) {
      EXPECT_LT((th.p_G_C - p).head<2>().norm(), 0.003);
    } else {
      // roll = pitch = 0 misplaces the camera by about Z * tilt (the thesis' Fig. 5.13 peaks).
      EXPECT_GT((th.p_G_C - p).head<2>().norm(), 0.05);
    }
  }
}

TEST_F(Vision, FacadeAndLensModel) {
  // With distortion the IMU-aided mode (undistorted ray) beats the thesis mode off-centre.
  const Pose T = CameraPoseFromEuler(Vec3(0.25, 0.18, 1.0), {0.0, 0.0, 0.0});
  const cv::Mat img = RenderSyntheticView(board_, camera_, T, opt_);
  FrameEstimator est(board_, camera_, CameraMount{}, EstimatorConfig{});
  const FrameEstimate e = est.Process(img, Euler{0.0, 0.0, 0.0});
  ASSERT_TRUE(e.ok()) << e.vbpea.reason;
  ASSERT_TRUE(e.vbhea_imu.ok && e.vbhea_thesis.ok);
  const double err_imu = (e.vbhea_imu.p_G_C - T.translation()).head<2>().norm();
  const double err_th = (e.vbhea_thesis.p_G_C - T.translation()).head<2>().norm();
  EXPECT_LT(err_imu, 0.005);
  EXPECT_LT(err_imu, err_th);
  EXPECT_THROW(est.Process(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), std::nullopt),
               std::invalid_argument);
  const FrameEstimate blank =
      est.Process(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)), std::nullopt);
  EXPECT_FALSE(blank.ok());
}

TEST(DetectorConfigParse, RejectsBadValues) {
  {
    YAML::Node n = YAML::Load("threshold_window_min: 8\n");
    config::Map m(n, "d.yaml", "detector");
    EXPECT_THROW(ParseDetectorConfig(m), config::ConfigError);
  }
  {
    YAML::Node n = YAML::Load("threshold_window_min: 9\nthreshold_window_max: 7\n");
    config::Map m(n, "d.yaml", "detector");
    EXPECT_THROW(ParseDetectorConfig(m), config::ConfigError);
  }
  {
    YAML::Node n = YAML::Load("subpixle: true\n");
    config::Map m(n, "d.yaml", "detector");
    EXPECT_THROW(ParseDetectorConfig(m), config::ConfigError);
  }
  {
    YAML::Node n =
        YAML::Load("threshold_window_min: 7\nthreshold_window_max: 17\npyramid: false\n");
    config::Map m(n, "d.yaml", "detector");
    const DetectorConfig c = ParseDetectorConfig(m);
    EXPECT_EQ(c.threshold_window_max, 17);
    EXPECT_FALSE(c.pyramid);
  }
}

}  // namespace
}  // namespace quadland::estimator
