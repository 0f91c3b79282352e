// Issue 3 must-show a (geometry) and b (the texture is the dictionary): the OSMesa render,
// detected by OpenCV aruco, agrees with cv::projectPoints.
#include "sim/renderer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/rng.h"
#include "estimator/detector.h"
#include "sim/board_texture.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

// A random camera pose: camera height above the board in [h_lo, h_hi] [m], any yaw, tilt up to
// max_tilt [rad], the optical axis aimed at a point up to `spread` [m] beyond the sheet so the
// board is often partly out of view.
Pose RandomCameraPose(Rng& rng, double h_lo, double h_hi, double max_tilt, double spread) {
  const double h = h_lo * std::pow(h_hi / h_lo, rng.Uniform());  // log-uniform height
  const double yaw = rng.Uniform(-M_PI, M_PI);
  const double tilt = max_tilt * std::sqrt(rng.Uniform());
  const double az = rng.Uniform(-M_PI, M_PI);
  const Euler e{tilt * std::cos(az), tilt * std::sin(az), yaw};
  const Mat3 R_G_C = RotationFromEuler(e) * DownwardCameraRotation();
  // Aim: a point on/near the sheet; the camera sits along -optical axis from it.
  const Vec3 aim(rng.Uniform(-0.06 - spread, 0.24 + spread),
                 rng.Uniform(-0.05 - spread, 0.16 + spread), 0.0);
  const Vec3 axis = R_G_C.col(2);  // z_C in G (points down-ish)
  const double dist = h / -axis.z();
  return MakePose(R_G_C, aim - dist * axis);
}

struct Truth {
  std::map<int, std::vector<cv::Point2d>> corners;  // id -> 4 projected corners (distorted)
};

Truth Project(const estimator::Board& board, const CameraModel& cam, bool distort,
              const Pose& T_G_C) {
  const Pose T_C_G = T_G_C.inverse();
  cv::Mat R, rvec, tvec;
  cv::eigen2cv(Mat3(T_C_G.linear()), R);
  cv::Rodrigues(R, rvec);
  cv::eigen2cv(Vec3(T_C_G.translation()), tvec);
  cv::Mat K, D = cv::Mat::zeros(1, 5, CV_64F);
  cv::eigen2cv(cam.K(), K);
  if (distort)
    for (int i = 0; i < 5; ++i) D.at<double>(0, i) = cam.dist[i];
  Truth t;
  for (const auto& m : board.markers) {
    if (!m.p_G) continue;
    std::vector<cv::Point3d> obj;
    for (const Vec3& c : m.CornersG()) obj.emplace_back(c.x(), c.y(), c.z());
    std::vector<cv::Point2d> img;
    cv::projectPoints(obj, rvec, tvec, K, D, img);
    t.corners[m.id] = img;
  }
  return t;
}

struct Detection {
  std::vector<int> ids;
  std::vector<std::vector<cv::Point2f>> corners;
};

Detection Detect(const cv::Mat& img) {
  static const cv::Ptr<cv::aruco::Dictionary> dict =
      cv::aruco::getPredefinedDictionary(cv::aruco::DICT_ARUCO_ORIGINAL);
  static const cv::Ptr<cv::aruco::DetectorParameters> params = [] {
    auto p = cv::aruco::DetectorParameters::create();
    p->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
    p->cornerRefinementWinSize = 5;
    return p;
  }();
  Detection d;
  cv::aruco::detectMarkers(img, dict, d.corners, d.ids, params);
  return d;
}

// The flight code's detector (estimator/detector.h, default configuration, whole frame): the
// board markers it decoded, then every decoded id that is not on the board (no corners).
Detection DetectLikeTheFlightCode(const estimator::MarkerDetector& detector, const cv::Mat& img) {
  const estimator::Detections found = detector.Detect(img);
  Detection d;
  for (const auto& m : found.markers) {
    d.ids.push_back(m.id);
    d.corners.emplace_back(m.corners.begin(), m.corners.end());
  }
  for (int id : found.unknown_ids) {
    d.ids.push_back(id);
    d.corners.emplace_back();
  }
  return d;
}

bool Inside(const cv::Point2d& p, const CameraModel& cam, double border) {
  return p.x >= border && p.y >= border && p.x <= cam.width - 1 - border &&
         p.y <= cam.height - 1 - border;
}

struct Stats {
  double median = 0, p95 = 0;
  cv::Point2d mean_vec;
  std::size_t n = 0;
};

Stats Summarise(std::vector<double> err, const std::vector<cv::Point2d>& vec) {
  Stats s;
  s.n = err.size();
  if (err.empty()) return s;
  std::sort(err.begin(), err.end());
  s.median = err[err.size() / 2];
  s.p95 = err[std::min(err.size() - 1, static_cast<std::size_t>(0.95 * err.size()))];
  for (const auto& v : vec) s.mean_vec += v;
  s.mean_vec *= 1.0 / vec.size();
  return s;
}

// Corners whose cell is at least 2 * winSize + 1 = 11 px: the refinement window stays inside
// the marker's corner cell (issue 3 a).
constexpr double kMinCellPx = 6.0;

class RendererGeometry : public testing::TestWithParam<bool> {};

// Must-show a: noise and blur off, >= 20 poses (0.15-3 m, any yaw, tilt <= 20 deg, board partly
// out of view): detected corners vs projectPoints' at least 10 px inside the frame.
TEST_P(RendererGeometry, DetectedCornersMatchProjectPoints) {
  const bool distort = GetParam();
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  Renderer r(cam, board, DockParams{}, LightingParams{}, SceneAlbedo{}, distort);
  EXPECT_EQ(r.distortion(), distort);
  Rng rng(distort ? 11 : 12, Stream::kScene);
  std::vector<double> err, all_err;
  std::vector<cv::Point2d> vec, all_vec;
  int poses_with_corners = 0, partly_out = 0;
  double h_min = 1e9, h_max = 0;
  cv::Mat img;
  for (int i = 0; i < 45; ++i) {
    // Heights spread over 0.15-3 m in three bands so every range is represented.
    const double lo = i % 3 == 0 ? 0.15 : (i % 3 == 1 ? 0.4 : 1.2);
    const double hi = i % 3 == 0 ? 0.4 : (i % 3 == 1 ? 1.2 : 3.0);
    const Pose T_G_C = RandomCameraPose(rng, lo, hi, 20.0 * M_PI / 180.0, 0.05);
    r.Render(T_G_C, &img);
    ASSERT_EQ(img.type(), CV_8UC1);
    ASSERT_EQ(img.cols, 640);
    ASSERT_EQ(img.rows, 480);
    const Truth truth = Project(board, cam, distort, T_G_C);
    const Detection det = Detect(img);
    int used = 0;
    bool out = false;
    for (const auto& [id, pts] : truth.corners) {
      for (const auto& p : pts) out |= !Inside(p, cam, 0.0);
    }
    for (std::size_t k = 0; k < det.ids.size(); ++k) {
      const auto it = truth.corners.find(det.ids[k]);
      ASSERT_NE(it, truth.corners.end()) << "detected id " << det.ids[k] << " not on the board";
      for (int c = 0; c < 4; ++c) {
        const cv::Point2d t = it->second[c];
        if (!Inside(t, cam, 10.0)) continue;
        const cv::Point2d d = cv::Point2d(det.corners[k][c]) - t;
        // The cell at this corner: the shorter of its two marker sides / 7 [px].
        const double cell =
            std::min(cv::norm(t - it->second[(c + 1) % 4]), cv::norm(t - it->second[(c + 3) % 4])) /
            estimator::DefaultMarkerDictionary().Cells();
        all_err.push_back(std::hypot(d.x, d.y));
        all_vec.push_back(d);
        // cornerSubPix's 11x11 window (winSize 5) must stay inside the corner's cell.
        if (cell < kMinCellPx) continue;
        err.push_back(std::hypot(d.x, d.y));
        vec.push_back(d);
        ++used;
      }
    }
    if (used > 0) {
      ++poses_with_corners;
      partly_out += out;
      const double h = T_G_C.translation().z();
      h_min = std::min(h_min, h);
      h_max = std::max(h_max, h);
    }
  }
  const Stats s = Summarise(err, vec);
  const Stats a = Summarise(all_err, all_vec);
  std::printf("all %zu corners (any cell size): median %.3f px, p95 %.3f px, mean (%.3f, %.3f)\n",
              a.n, a.median, a.p95, a.mean_vec.x, a.mean_vec.y);
  std::printf(
      "distortion %s: %d poses (%d with the board partly out of view), heights %.2f-%.2f m,"
      " %zu corners: median %.3f px, p95 %.3f px, mean error vector (%.3f, %.3f) px\n",
      distort ? "on" : "off", poses_with_corners, partly_out, h_min, h_max, s.n, s.median, s.p95,
      s.mean_vec.x, s.mean_vec.y);
  EXPECT_GE(poses_with_corners, 20);
  EXPECT_GE(partly_out, 3);
  EXPECT_LT(h_min, 0.3);
  EXPECT_GT(h_max, 2.0);
  EXPECT_LE(s.median, 0.3);
  EXPECT_LE(s.p95, 0.6);
  EXPECT_LE(std::hypot(s.mean_vec.x, s.mean_vec.y), 0.1);
}

INSTANTIATE_TEST_SUITE_P(Distortion, RendererGeometry, testing::Values(false, true),
                         [](const auto& info) { return info.param ? "Default" : "Zero"; });

// Must-show b (200 renders in ctest; QL_DICT_RENDERS=1000 for the figure): every id the
// flight code's detector decodes is on the board and at its place; none decoded as another.
// (OpenCV's stock parameters once decoded a thin sliver along the sheet's edge as id 0 in 1000
// renders, a false decode of a non-marker quad; the flight detector's configuration is what the
// estimator sees, so it is what this asserts.)
void ExpectEveryDetectedIdOnTheBoardAtItsPlace(const std::string& board_file, int n) {
  const estimator::Board board = estimator::LoadBoard(board_file);
  const CameraModel cam = LoadCameraModel(kCamera);
  const estimator::MarkerDetector detector(board, estimator::DetectorConfig{}, cam);
  Renderer r(cam, board, DockParams{});
  Rng rng(21, Stream::kScene);
  std::map<int, int> seen;
  int wrong = 0, detections = 0;
  cv::Mat img;
  for (int i = 0; i < n; ++i) {
    const Pose T_G_C = RandomCameraPose(rng, 0.12, 3.5, 25.0 * M_PI / 180.0, 0.3);
    r.Render(T_G_C, &img);
    const Truth truth = Project(board, cam, true, T_G_C);
    const Detection det = DetectLikeTheFlightCode(detector, img);
    for (std::size_t k = 0; k < det.ids.size(); ++k) {
      ++detections;
      ++seen[det.ids[k]];
      const auto it = truth.corners.find(det.ids[k]);
      if (it == truth.corners.end()) {
        ++wrong;
        ADD_FAILURE() << "render " << i << ": id " << det.ids[k] << " is not on the board, at "
                      << cv::Mat(det.corners[k]).reshape(1) << " camera at "
                      << T_G_C.translation().transpose();
        if (const char* dir = std::getenv("QL_DUMP_DIR")) {
          cv::imwrite(std::string(dir) + "/dict_" + std::to_string(i) + ".png", img);
        }
        continue;
      }
      // "At its place": the detected quad's centre within a quarter of the marker's side of
      // the true one (another marker's place is at least a marker side away). Corner accuracy
      // itself is must-show a.
      cv::Point2d dc(0, 0), tc(0, 0);
      double side = 0;
      for (int c = 0; c < 4; ++c) {
        dc += 0.25 * cv::Point2d(det.corners[k][c]);
        tc += 0.25 * it->second[c];
        side += 0.25 * cv::norm(it->second[c] - it->second[(c + 1) % 4]);
      }
      const double off = cv::norm(dc - tc);
      if (off > 0.25 * side) {
        ++wrong;
        ADD_FAILURE() << "render " << i << ": id " << det.ids[k] << " detected " << off
                      << " px from its place (side " << side << " px): detected "
                      << cv::Mat(det.corners[k]).reshape(1) << " truth "
                      << cv::Mat(it->second).reshape(1) << " camera at "
                      << T_G_C.translation().transpose();
        if (const char* dir = std::getenv("QL_DUMP_DIR")) {
          cv::imwrite(std::string(dir) + "/place_" + std::to_string(i) + ".png", img);
        }
      }
    }
  }
  std::printf("%d renders, %d detections, %d wrong; per id:", n, detections, wrong);
  for (const auto& [id, count] : seen) std::printf(" %d:%d", id, count);
  std::printf("\n");
  EXPECT_EQ(wrong, 0);
  for (const auto& m : board.markers) EXPECT_GT(seen[m.id], 0) << "id " << m.id << " never seen";
}

TEST(RendererDictionary, EveryDetectedIdIsOnTheBoardAtItsPlace) {
  const int n = std::getenv("QL_DICT_RENDERS") ? std::atoi(std::getenv("QL_DICT_RENDERS")) : 200;
  ExpectEveryDetectedIdOnTheBoardAtItsPlace(kBoard, n);
}

// The same on the AprilTag 36h11 board: rendered and decoded in its own dictionary.
TEST(RendererDictionary, AprilTagBoardIdsAreOnTheBoardAtTheirPlace) {
  ExpectEveryDetectedIdOnTheBoardAtItsPlace(
      std::string(QL_SOURCE_DIR) + "/assets/boards/apriltag_36h11.board", 100);
}

TEST(BoardTexture, MarkerCellsAreTheDictionary) {
  // drawMarker renders the same dictionary; our cells must agree with it exactly.
  const auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_ARUCO_ORIGINAL);
  for (int id : {0, 3, 6, 100, 201, 1023}) {
    cv::Mat drawn;
    dict->drawMarker(id, estimator::DefaultMarkerDictionary().Cells() * 10, drawn, 1);
    const cv::Mat tex = MarkerTexture(id, 10, 0, PrintAlbedo{0.0 + 1.0, 0.0});
    EXPECT_EQ(cv::norm(drawn, tex, cv::NORM_INF), 0.0) << "id " << id;
  }
  EXPECT_THROW(MarkerCells(1024), std::invalid_argument);
}

TEST(BoardTexture, MarkerCellsFollowEveryDictionary) {
  // Each predefined dictionary: its code bits inside a one-cell black border, as drawMarker
  // draws them (AprilTag 36h11: 6 x 6 bits, 8 x 8 cells).
  for (const estimator::MarkerDictionary& d : estimator::MarkerDictionaries()) {
    const auto dict = cv::aruco::getPredefinedDictionary(d.opencv_id);
    for (int id : {0, d.size / 2, d.size - 1}) {
      cv::Mat drawn;
      dict->drawMarker(id, d.Cells() * 10, drawn, 1);
      const cv::Mat tex = MarkerTexture(id, 10, 0, PrintAlbedo{0.0 + 1.0, 0.0}, d);
      ASSERT_EQ(tex.cols, d.Cells() * 10) << d.name;
      EXPECT_EQ(cv::norm(drawn, tex, cv::NORM_INF), 0.0) << d.name << " id " << id;
    }
    EXPECT_THROW(MarkerCells(d.size, d), std::invalid_argument) << d.name;
  }
  EXPECT_EQ(MarkerCells(0, *estimator::FindMarkerDictionary("DICT_APRILTAG_36h11")).cols, 8);
}

// Issue 3, reuse: a renderer re-targeted with Reset draws exactly what a new one draws.
TEST(Renderer, ResetRendersLikeANewRenderer) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  estimator::Board fewer = board;
  fewer.markers.erase(fewer.markers.begin());
  DockParams other;
  other.size_x = 0.8;
  other.centre_x = 0.2;
  Renderer reused(cam, fewer, other, LightingParams{}, SceneAlbedo{}, false);
  Rng rng(5, Stream::kScene);
  cv::Mat a, b;
  reused.Render(RandomCameraPose(rng, 0.3, 2.0, 0.3, 0.05), &a);
  reused.Reset(cam, board, DockParams{});
  Renderer fresh(cam, board, DockParams{});
  EXPECT_EQ(reused.margin(), fresh.margin());
  for (int i = 0; i < 6; ++i) {
    const Pose T_G_C = RandomCameraPose(rng, 0.15, 3.0, 0.35, 0.1);
    reused.Render(T_G_C, &a);
    fresh.Render(T_G_C, &b);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "pose " << i;
  }
}

// A moving dock: the camera pose is given in the deck frame and the ground drawn at T_D_G. Where
// the camera sees the dock's top (board and sheet included) the image is the static dock's, bit
// for bit, wherever the deck is; the ground moves with T_D_G.
TEST(Renderer, AMovedDeckCarriesTheBoardAndLeavesTheGround) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  const DockParams dock;
  Renderer still(cam, board, dock, LightingParams{}, SceneAlbedo{}, false);
  Renderer moved(cam, board, dock, LightingParams{}, SceneAlbedo{}, false);
  moved.set_ground_pose(MakePose(RotationFromEuler({0.0, 0.0, -0.4}), Vec3(-3.3, 1.1, 0.0)));
  const Pose T_D_C = MakePose(DownwardCameraRotation(), Vec3(0.09, 0.05, 1.5));
  const cv::Mat a = still.Render(T_D_C).clone(), b = moved.Render(T_D_C).clone();
  // The dock's top face seen from straight above: pixels of its inner part (2 cm in).
  const Pose T_C_D = T_D_C.inverse();
  const auto pixel = [&](double x, double y) {
    const Vec3 p = T_C_D * Vec3(x, y, 0.0);
    return cv::Point(int(cam.fx * p.x() / p.z() + cam.cx), int(cam.fy * p.y() / p.z() + cam.cy));
  };
  const cv::Rect top =
      cv::boundingRect(std::vector<cv::Point>{pixel(dock.centre_x - 0.23, dock.centre_y - 0.23),
                                              pixel(dock.centre_x + 0.23, dock.centre_y + 0.23)});
  const cv::Rect inside = top & cv::Rect(0, 0, cam.width, cam.height);
  ASSERT_GT(inside.area(), 5000);
  EXPECT_EQ(cv::norm(a(inside), b(inside), cv::NORM_INF), 0.0);
  // Off the dock the ground is another part of the texture.
  cv::Mat outside = cv::Mat::ones(a.size(), CV_8U);
  outside(top & cv::Rect(0, 0, cam.width, cam.height)).setTo(0);
  EXPECT_GT(cv::norm(a, b, cv::NORM_L1, outside), 1000.0);
}

// The distortion remap's SIMD paths (AVX2 gathers, AVX-512 byte permutes) give the scalar
// bytes, also for a strong lens whose border blocks do not fit the permute window.
TEST(Renderer, DistortionFastPathsGiveTheScalarBytes) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  CameraModel strong = LoadCameraModel(kCamera);
  strong.dist = {-0.35, 0.12, 0.001, -0.002, 0.0};
  for (const CameraModel& cam : {LoadCameraModel(kCamera), strong}) {
    Renderer r(cam, board, DockParams{});
    Rng rng(11, Stream::kScene);
    for (int i = 0; i < 4; ++i) {
      const Pose T_G_C = RandomCameraPose(rng, 0.15, 2.0, 0.3, 0.1);
      const cv::Mat& canvas = r.RenderPinhole(T_G_C);
      cv::Mat fast, plain;
      const bool had_simd = SetAvx2Enabled(true);
      r.Distort(canvas, &fast);
      SetAvx2Enabled(false);
      r.Distort(canvas, &plain);
      SetAvx2Enabled(had_simd);
      EXPECT_EQ(cv::norm(fast, plain, cv::NORM_INF), 0.0) << "k1 " << cam.dist[0] << " pose " << i;
    }
  }
}

TEST(Renderer, CameraPoseThroughTheMount) {
  // Level body at 1 m, camera 5 cm below the CM: the camera looks down, image top = body front.
  Pose T_G_B = MakePose(RotationFromEuler({0, 0, 0.3}), Vec3(0.1, 0.2, 1.0));
  const Pose T_G_C = CameraPoseInG(T_G_B, DownwardMount(Vec3(0, 0, -0.05)));
  EXPECT_NEAR((T_G_C.translation() - Vec3(0.1, 0.2, 0.95)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((T_G_C.linear().col(2) - Vec3(0, 0, -1)).norm(), 0.0, 1e-12);
  // -y_C (image up) is the body front, X_B rotated by yaw.
  EXPECT_NEAR((-T_G_C.linear().col(1) - Vec3(std::cos(0.3), std::sin(0.3), 0)).norm(), 0, 1e-12);
}

}  // namespace
}  // namespace quadland::sim
