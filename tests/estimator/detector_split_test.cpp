// The detector's tracked-search speed measures (issue 4 e): the split pyramid, the perimeter
// floor from the prediction and the board-only dictionary must find exactly the markers of a
// full-resolution full-frame search, with the same corners (tests/estimator/synthetic_view.h).
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "estimator/detector.h"
#include "tests/estimator/synthetic_view.h"

namespace quadland::estimator {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

TEST(DetectorSplit, SplitPyramidFindsTheFullFrameMarkersAtOneMetre) {
  const Board board = LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  testing::SyntheticViewOptions opt;
  opt.noise_sigma = 2.0;
  opt.distort = true;
  const DetectorConfig cfg;
  MarkerDetector det(board, cfg, cam);
  int split_frames = 0;
  for (int f = 0; f < 6; ++f) {
    const double h = 0.8 + 0.1 * f;  // small markers 24-37 px: below the pyramid threshold
    const Pose T = testing::CameraPoseFromEuler(Vec3(0.01 * f, -0.01, h), {0.03, -0.02, 0.5 * f});
    opt.seed = 70 + f;
    const cv::Mat img = testing::RenderSyntheticView(board, cam, T, opt);
    const Detections full = det.Detect(img);
    double side = 0.0;
    const auto roi = PredictBoardRoi(board, cam, T, cfg, &side);
    ASSERT_TRUE(roi.has_value());
    const Detections tracked = det.Detect(img, roi, side);
    EXPECT_TRUE(tracked.used_roi) << "h " << h;
    split_frames += tracked.pyramid_scale == 0.5;
    ASSERT_EQ(full.markers.size(), 4u) << "h " << h;
    ASSERT_EQ(tracked.markers.size(), full.markers.size()) << "h " << h;
    // Same ids; corners as close to the truth as the full-resolution search's (refined from
    // other initial corners, the edge samples differ by ~0.1 px).
    const auto worst = [&](const Detections& d) {
      double w = 0.0;
      for (const MarkerDetection& m : d.markers) {
        const auto c = board.Find(m.id)->CornersG();
        for (int k = 0; k < 4; ++k) {
          const Eigen::Vector2d uv = cam.Project(T.inverse() * c[k]);
          w = std::max(w, std::hypot(m.corners[k].x - uv.x(), m.corners[k].y - uv.y()));
        }
      }
      return w;
    };
    for (std::size_t i = 0; i < full.markers.size(); ++i) {
      EXPECT_EQ(tracked.markers[i].id, full.markers[i].id);
    }
    EXPECT_LT(worst(tracked), std::max(0.6, worst(full) + 0.1)) << "h " << h;
    EXPECT_LT(worst(tracked), worst(full) + 0.15) << "h " << h;
  }
  EXPECT_GE(split_frames, 5) << "the split pyramid should serve these heights";
}

TEST(DetectorSplit, NewKeysParsedStrictly) {
  {
    YAML::Node n = YAML::Load("roi_min_perimeter_fraction: 1.5\n");
    config::Map m(n, "d.yaml", "detector");
    EXPECT_THROW(ParseDetectorConfig(m), config::ConfigError);
  }
  {
    YAML::Node n = YAML::Load("pyramid_split: 3\n");
    config::Map m(n, "d.yaml", "detector");
    EXPECT_THROW(ParseDetectorConfig(m), config::ConfigError);
  }
  {
    YAML::Node n = YAML::Load("pyramid_split: false\nroi_min_perimeter_fraction: 0.25\n");
    config::Map m(n, "d.yaml", "detector");
    const DetectorConfig c = ParseDetectorConfig(m);
    EXPECT_FALSE(c.pyramid_split);
    EXPECT_DOUBLE_EQ(c.roi_min_perimeter_fraction, 0.25);
  }
}

}  // namespace
}  // namespace quadland::estimator

namespace quadland::estimator {
namespace {

// The half-resolution search image is exactly what cv::resize INTER_AREA by 2 made of it, on
// noise and on a rendered view, for widths with and without a whole 16-pixel block at the end.
TEST(DetectorSplit, HalveImageIsTheInterAreaResize) {
  cv::RNG rng(3);
  for (const cv::Size size : {cv::Size(640, 480), cv::Size(212, 342), cv::Size(38, 6)}) {
    cv::Mat src(size, CV_8UC1);
    rng.fill(src, cv::RNG::UNIFORM, 0, 256);
    cv::Mat ours, theirs;
    HalveImage(src, &ours);
    cv::resize(src, theirs, cv::Size(size.width / 2, size.height / 2), 0, 0, cv::INTER_AREA);
    EXPECT_EQ(cv::norm(ours, theirs, cv::NORM_INF), 0.0) << size;
    // A region of a larger image (rows not contiguous).
    const cv::Mat view = src(cv::Rect(2, 2, size.width - 4, size.height - 4));
    HalveImage(view, &ours);
    cv::resize(view, theirs, cv::Size(view.cols / 2, view.rows / 2), 0, 0, cv::INTER_AREA);
    EXPECT_EQ(cv::norm(ours, theirs, cv::NORM_INF), 0.0) << size << " region";
  }
  const Board board = LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  testing::SyntheticViewOptions opt;
  opt.noise_sigma = 2.0;
  const cv::Mat img = testing::RenderSyntheticView(
      board, cam, testing::CameraPoseFromEuler(Vec3(0.0, 0.0, 1.0), {0.02, 0.01, 0.3}), opt);
  cv::Mat ours, theirs;
  HalveImage(img, &ours);
  cv::resize(img, theirs, cv::Size(img.cols / 2, img.rows / 2), 0, 0, cv::INTER_AREA);
  EXPECT_EQ(cv::norm(ours, theirs, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace quadland::estimator
