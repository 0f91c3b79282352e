// MarkerDetector::Recover on rendered views with leaves and a cable over the sheet: over 70 % of
// the board markers ArUco drops are found again where a camera pose a few pixels off puts them,
// their corners within 0.35 px on average (at most 1 in 12 over 1 px, near an occluder's
// crossing) of ArUco's on the same view without the occluders; where the pose puts no board
// (0.3 m off) nothing is found, look-alike markers around the dock included.
// MarkerDetector::DetectClosed: with a cable over the sheet and no pose, the closed frame gives
// ArUco board markers it found none of, at ArUco's corners on the clean view, and never an id
// that is not where the board is.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/rng.h"
#include "estimator/detector.h"
#include "estimator/estimator.h"
#include "sim/camera_sim.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

const estimator::MarkerDetection* FindId(const estimator::Detections& d, int id) {
  for (const estimator::MarkerDetection& m : d.markers)
    if (m.id == id) return &m;
  return nullptr;
}

double MaxCornerError(const estimator::MarkerDetection& a, const estimator::MarkerDetection& b) {
  double e = 0.0;
  for (int k = 0; k < 4; ++k)
    e = std::max(e, static_cast<double>(cv::norm(a.corners[k] - b.corners[k])));
  return e;
}

CameraSimParams Clean() {
  CameraSimParams p;
  p.motion_blur = false;
  return p;
}

CameraSimParams Covered(int leaves) {
  CameraSimParams p = Clean();
  p.clutter.leaves = leaves;
  p.clutter.cables = 1;
  p.clutter.markers = 12;  // look-alikes around the dock
  p.clutter.radius = 0.6;
  return p;
}

// Random views of the board, each rendered clean and with occluders (laid out from its seed).
struct Views {
  estimator::Board board = estimator::LoadBoard(kBoard);
  CameraModel cam = LoadCameraModel(kCamera);
  DockParams dock;
  CameraSimParams clean = Clean(), covered;
  CameraSim plain_sim, covered_sim;
  Rng rng;

  Views(int leaves, std::uint64_t rng_seed)
      : covered(Covered(leaves)),
        plain_sim(clean, cam, board, dock, 1),
        covered_sim(covered, cam, board, dock, 1),
        rng(rng_seed, Stream::kScene) {}

  // A view from h_min..h_max above the board, up to 0.15 rad tilted, any heading.
  Pose Render(std::uint64_t seed, double h_min, double h_max, cv::Mat* plain, cv::Mat* occluded) {
    plain_sim.Reset(clean, cam, board, dock, seed);
    covered_sim.Reset(covered, cam, board, dock, seed);
    const double h = rng.Uniform(h_min, h_max);
    const Euler e{rng.Uniform(-0.15, 0.15), rng.Uniform(-0.15, 0.15), rng.Uniform(-3.14, 3.14)};
    const Vec3 p_G_C(rng.Uniform(0.0, 0.18), rng.Uniform(-0.02, 0.13), h);
    const Pose T_G_C = MakePose(RotationFromEuler(e) * DownwardCameraRotation(), p_G_C);
    plain_sim.Expose(0, T_G_C, T_G_C, plain);
    covered_sim.Expose(0, T_G_C, T_G_C, occluded);
    return T_G_C;
  }
};

TEST(Recovery, FindsOccludedMarkersWhereThePoseSaysAndNowhereElse) {
  Views views(2, 7);
  const estimator::MarkerDetector detector(views.board, estimator::DetectorConfig{}, views.cam);
  estimator::RecoveryConfig rc;
  rc.enabled = true;
  int missed = 0, recovered = 0, compared = 0, wrong = 0, false_finds = 0;
  double worst = 0.0, sum = 0.0;
  cv::Mat plain_img, covered_img;
  for (int trial = 0; trial < 300; ++trial) {
    const Pose T_G_C = views.Render(500 + trial, 0.5, 3.5, &plain_img, &covered_img);
    const double h = T_G_C.translation().z();
    const estimator::Detections truth = detector.Detect(plain_img);
    const estimator::Detections seen = detector.Detect(covered_img);
    // A prediction a few pixels off: the camera 1 % of its height aside.
    Pose T_pred = T_G_C;
    T_pred.translation() += Vec3(0.01 * h, -0.005 * h, 0.0);
    const auto found = detector.Recover(covered_img, seen, T_pred, rc);
    for (const estimator::MarkerDetection& m : found) {
      const estimator::MarkerDetection* t = FindId(truth, m.id);
      if (t == nullptr) continue;  // ArUco misses it even without occluders
      const double err = MaxCornerError(m, *t);
      worst = std::max(worst, err);
      sum += err;
      ++compared;
      if (err > 1.0) ++wrong;
    }
    for (const estimator::MarkerDetection& t : truth.markers) {
      if (FindId(seen, t.id) != nullptr) continue;
      ++missed;
      for (const estimator::MarkerDetection& m : found) recovered += m.id == t.id;
    }
    // Nothing where the pose puts no board.
    Pose T_off = T_G_C;
    T_off.translation() += Vec3(0.3, -0.3, 0.0);
    false_finds += static_cast<int>(detector.Recover(covered_img, seen, T_off, rc).size());
  }
  std::printf(
      "ArUco missed %d board markers under the occluders, recovered %d (corner error mean "
      "%.2f px, worst %.2f px, %d over 1 px); %d found where the pose puts no board\n",
      missed, recovered, compared > 0 ? sum / compared : 0.0, worst, wrong, false_finds);
  EXPECT_GT(missed, 300);
  EXPECT_GE(recovered, missed * 7 / 10);
  ASSERT_GT(compared, 0);
  EXPECT_LE(sum / compared, 0.35);
  EXPECT_LE(wrong, compared / 12);  // a corner near an occluder's crossing, 1-3 px off
  EXPECT_EQ(false_finds, 0);
}

TEST(Recovery, ClosingACableAwayGivesArUcoTheBoardWithoutAPose) {
  Views views(0, 11);
  const estimator::MarkerDetector detector(views.board, estimator::DetectorConfig{}, views.cam);
  const int close_max = estimator::RecoveryConfig{}.close_max;
  int blind = 0, found = 0, compared = 0, wrong = 0, false_ids = 0;
  double sum = 0.0, worst = 0.0;
  cv::Mat plain_img, covered_img;
  for (int trial = 0; trial < 200; ++trial) {
    views.Render(900 + trial, 1.5, 3.5, &plain_img, &covered_img);
    if (!detector.Detect(covered_img).markers.empty()) continue;
    ++blind;
    const estimator::Detections truth = detector.Detect(plain_img);
    const estimator::Detections closed = detector.DetectClosed(covered_img, close_max);
    found += !closed.markers.empty();
    for (const estimator::MarkerDetection& m : closed.markers) {
      const estimator::MarkerDetection* t = FindId(truth, m.id);
      if (t == nullptr) {
        ++false_ids;  // a board id the clean view does not show
        continue;
      }
      const double err = MaxCornerError(m, *t);
      worst = std::max(worst, err);
      sum += err;
      ++compared;
      if (err > 1.0) ++wrong;
    }
  }
  std::printf(
      "ArUco found no board marker in %d views with a cable; closed, %d gave markers (corner "
      "error mean %.2f px, worst %.2f px, %d over 1 px); %d ids not in the clean view\n",
      blind, found, compared > 0 ? sum / compared : 0.0, worst, wrong, false_ids);
  EXPECT_GE(blind, 10);
  EXPECT_GE(found, blind / 3);
  ASSERT_GT(compared, 0);
  EXPECT_LE(sum / compared, 0.5);
  EXPECT_LE(wrong, compared / 10);
  EXPECT_EQ(false_ids, 0);
}

}  // namespace
}  // namespace quadland::sim
