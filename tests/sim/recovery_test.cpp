// MarkerDetector::Recover on rendered views with leaves and a cable over the sheet: over half of
// the board markers ArUco drops are found again where a camera pose a few pixels off puts them,
// their corners within 0.3 px on average (at most 1 in 20 over 1 px) of ArUco's on the same view
// without the occluders; where the pose puts no board (0.3 m off) nothing is found, look-alike
// markers around the dock included.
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

TEST(Recovery, FindsOccludedMarkersWhereThePoseSaysAndNowhereElse) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  const DockParams dock;
  const estimator::MarkerDetector detector(board, estimator::DetectorConfig{}, cam);
  estimator::RecoveryConfig rc;
  rc.enabled = true;
  CameraSimParams clean;
  clean.motion_blur = false;
  CameraSimParams covered = clean;
  covered.clutter.leaves = 2;
  covered.clutter.cables = 1;
  covered.clutter.markers = 12;  // look-alikes around the dock
  covered.clutter.radius = 0.6;
  CameraSim plain_sim(clean, cam, board, dock, 1), covered_sim(covered, cam, board, dock, 1);
  Rng rng(7, Stream::kScene);
  int missed = 0, recovered = 0, compared = 0, wrong = 0, false_finds = 0;
  double worst = 0.0, sum = 0.0;
  cv::Mat plain_img, covered_img;
  for (int trial = 0; trial < 300; ++trial) {
    const std::uint64_t seed = 500 + trial;
    plain_sim.Reset(clean, cam, board, dock, seed);
    covered_sim.Reset(covered, cam, board, dock, seed);
    const double h = rng.Uniform(0.5, 3.5);
    const Euler e{rng.Uniform(-0.15, 0.15), rng.Uniform(-0.15, 0.15), rng.Uniform(-3.14, 3.14)};
    const Vec3 p_G_C(rng.Uniform(0.0, 0.18), rng.Uniform(-0.02, 0.13), h);
    const Pose T_G_C = MakePose(RotationFromEuler(e) * DownwardCameraRotation(), p_G_C);
    plain_sim.Expose(0, T_G_C, T_G_C, &plain_img);
    covered_sim.Expose(0, T_G_C, T_G_C, &covered_img);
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
  EXPECT_GE(recovered, missed / 2);
  ASSERT_GT(compared, 0);
  EXPECT_LE(sum / compared, 0.3);
  EXPECT_LE(wrong, compared / 20);  // a corner near a cable's crossing, 1-3 px off
  EXPECT_EQ(false_finds, 0);
}

}  // namespace
}  // namespace quadland::sim
