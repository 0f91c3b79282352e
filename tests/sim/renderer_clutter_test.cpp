// Clutter: look-alike markers (ids not on the board) and squares on the ground and the dock.
// Over 1000 renders at random poses and seeds the detector decodes the look-alikes, but never
// as a board marker: every board detection lies on that marker's true place.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string>

#include "common/rng.h"
#include "estimator/detector.h"
#include "sim/camera_sim.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

ClutterParams Lookalikes() {
  ClutterParams c;
  c.markers = 24;
  c.squares = 24;
  c.size_min = 0.03;
  c.size_max = 0.20;
  c.radius = 1.2;
  return c;
}

// A board with every id of its dictionary leaves none for a look-alike marker: only the
// squares are placed (the layout ends).
TEST(RendererClutter, NoFreeIdPlacesNoLookalikeMarker) {
  estimator::Board board;
  board.dictionary = *estimator::FindMarkerDictionary("DICT_4X4_50");
  for (int id = 0; id < board.dictionary.size; ++id) {
    estimator::BoardMarker m;
    m.id = id;
    m.size = 0.05;
    board.markers.push_back(m);
  }
  const auto items = LayOutClutter(Lookalikes(), board, DockParams{}, 7);
  EXPECT_FALSE(items.empty());
  for (const ClutterItem& c : items) EXPECT_EQ(c.id, -1);
}

TEST(RendererClutter, LayoutKeepsOffTheSheetAndOffBoardIds) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const DockParams dock;
  ClutterParams near = Lookalikes();
  near.radius = 0.4;  // small and near: some fit on the dock's top around the sheet
  near.size_max = 0.06;
  const auto items = LayOutClutter(near, board, dock, 7);
  ASSERT_EQ(items.size(), 48u);
  const auto again = LayOutClutter(near, board, dock, 7);  // seeded
  for (std::size_t i = 0; i < items.size(); ++i) {
    EXPECT_EQ(items[i].p_G, again[i].p_G);
    EXPECT_EQ(items[i].id, again[i].id);
  }
  int on_top = 0;
  const estimator::BoardSheet& sh = board.sheet;
  for (const ClutterItem& c : items) {
    if (c.id >= 0) {
      EXPECT_EQ(board.Find(c.id), nullptr) << c.id;
    }
    if (c.p_G.z() == 0.0) {
      ++on_top;
      const double half = 0.75 * std::sqrt(2.0) * c.side;  // with the border
      EXPECT_TRUE(std::abs(c.p_G.x() - sh.centre_G.x()) > 0.5 * sh.extent_x + half ||
                  std::abs(c.p_G.y() - sh.centre_G.y()) > 0.5 * sh.extent_y + half);
    } else {
      EXPECT_EQ(c.p_G.z(), -dock.height);
    }
  }
  std::printf("%d of %zu on the dock's top\n", on_top, items.size());
  EXPECT_GT(on_top, 0);
}

TEST(RendererClutter, LookalikesAreNeverTakenForBoardMarkers) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  const DockParams dock;
  CameraSimParams params;
  params.motion_blur = false;
  params.clutter = Lookalikes();
  const estimator::MarkerDetector detector(board, estimator::DetectorConfig{}, cam);
  CameraSim sim(params, cam, board, dock, 1);
  Rng rng(42, Stream::kScene);
  int board_hits = 0, lookalike_hits = 0, misplaced = 0, strangers = 0, on_board_ids = 0;
  cv::Mat image;
  for (int trial = 0; trial < 1000; ++trial) {
    const std::uint64_t seed = 1000 + trial;
    sim.Reset(params, cam, board, dock, seed);
    std::set<int> laid;
    for (const ClutterItem& c : LayOutClutter(params.clutter, board, dock, seed)) {
      laid.insert(c.id);
      if (c.id >= 0 && board.Find(c.id) != nullptr) ++on_board_ids;
    }
    const double h = rng.Uniform(0.3, 3.0);
    const Euler e{rng.Uniform(-0.25, 0.25), rng.Uniform(-0.25, 0.25), rng.Uniform(-3.14, 3.14)};
    const Vec3 p_G_C(rng.Uniform(-0.4, 0.6), rng.Uniform(-0.45, 0.55), h);
    const Pose T_G_C = MakePose(RotationFromEuler(e) * DownwardCameraRotation(), p_G_C);
    sim.Expose(0, T_G_C, T_G_C, &image);
    const estimator::Detections d = detector.Detect(image);
    const Pose T_C_G = T_G_C.inverse();
    for (const estimator::MarkerDetection& m : d.markers) {
      ++board_hits;
      const Vec3 p_C = T_C_G * *board.Find(m.id)->p_G;
      const Eigen::Vector2d truth = cam.Project(p_C);
      Eigen::Vector2d centre(0, 0);
      for (const auto& c : m.corners) centre += Eigen::Vector2d(c.x, c.y) / 4.0;
      if ((centre - truth).norm() > 5.0) ++misplaced;
    }
    for (const int id : d.unknown_ids) {
      ++lookalike_hits;
      if (!laid.count(id)) ++strangers;  // a false decode (of a square, say): harmless
    }
  }
  std::printf("board detections %d (misplaced %d), look-alike decodes %d (not laid out %d)\n",
              board_hits, misplaced, lookalike_hits, strangers);
  EXPECT_GT(board_hits, 1000);
  EXPECT_GT(lookalike_hits, 1000);  // the look-alikes are seen and decoded
  EXPECT_EQ(misplaced, 0);
  EXPECT_EQ(on_board_ids, 0);
}

// A leaf and a cable over the sheet darken (or change) exactly the pixels their outlines
// project to: none more than 1.5 px outside, all more than 1.5 px inside.
TEST(RendererClutter, OccludersCoverThePixelsTheirGeometrySays) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  const DockParams dock;
  Occluder leaf, cable;
  leaf.p_G = Vec3(0.15, 0.06, 0.002);
  leaf.length = 0.08, leaf.width = 0.04, leaf.yaw = 0.6;
  cable.p_G = Vec3(0.0, 0.05, 0.006);
  cable.cable = true, cable.length = 2.0, cable.width = 0.01, cable.yaw = -0.3;
  Renderer plain(cam, board, dock, LightingParams{}, SceneAlbedo{}, false);
  Renderer covered(cam, board, dock, LightingParams{}, SceneAlbedo{}, false);
  covered.set_occluders({leaf, cable});
  for (const double h : {0.5, 1.5, 3.0}) {
    const Pose T_G_C = MakePose(RotationFromEuler({0.05, -0.04, 0.4}) * DownwardCameraRotation(),
                                Vec3(0.09, 0.05, h));
    const Pose T_C_G = T_G_C.inverse();
    cv::Mat predicted(cam.height, cam.width, CV_8U, cv::Scalar(0));
    for (const Occluder& o : {leaf, cable}) {
      std::vector<cv::Point> px;
      for (const Vec3& p_G : o.Outline()) {
        const Vec3 p = T_C_G * p_G;
        px.emplace_back(cvRound((cam.fx * p.x() / p.z() + cam.cx) * 256.0),
                        cvRound((cam.fy * p.y() / p.z() + cam.cy) * 256.0));
      }
      cv::fillPoly(predicted, std::vector<std::vector<cv::Point>>{px}, cv::Scalar(255), cv::LINE_8,
                   8);
    }
    // Where the occluders' shade differs from what they cover by at least 10 DN.
    cv::Mat diff;
    cv::absdiff(covered.Render(T_G_C), plain.Render(T_G_C), diff);
    const cv::Mat changed = diff >= 10;
    cv::Mat outside, inside;
    cv::distanceTransform(~predicted, outside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    cv::distanceTransform(predicted, inside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    const int stray = cv::countNonZero(changed & (outside > 1.5f));
    // Inside, the occluder's grey (~0.3 or 0.08 of the light) against the paper's (~0.85) or
    // the ink's (~0.05): only over paper, or the dock, is the change certain.
    const cv::Mat paper_under = plain.Render(T_G_C) > 120;
    const int missed = cv::countNonZero(~changed & (inside > 1.5f) & paper_under);
    const int covered_px = cv::countNonZero(predicted);
    std::printf("h %.1f m: predicted %d px, stray %d, missed %d\n", h, covered_px, stray, missed);
    EXPECT_GT(covered_px, 200) << h;
    EXPECT_EQ(stray, 0) << h;
    EXPECT_EQ(missed, 0) << h;
  }
}

TEST(RendererClutter, OccludersLieOnTheSheet) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  ClutterParams p;
  p.leaves = 5;
  p.cables = 2;
  const auto o = LayOutOccluders(p, board, 3);
  ASSERT_EQ(o.size(), 7u);
  for (const Occluder& x : o) {
    EXPECT_LE(std::abs(x.p_G.x() - board.sheet.centre_G.x()), 0.5 * board.sheet.extent_x);
    EXPECT_LE(std::abs(x.p_G.y() - board.sheet.centre_G.y()), 0.5 * board.sheet.extent_y);
    EXPECT_GT(x.p_G.z(), board.sheet.centre_G.z());
  }
  EXPECT_EQ(std::count_if(o.begin(), o.end(), [](const Occluder& x) { return x.cable; }), 2);
}

}  // namespace
}  // namespace quadland::sim
