// Estimator cost per frame (issue 4 must-show e) on 640x480 renders of the default board
// (sim/renderer.h, OSMesa; rendering is outside the timed loop) at 0.3, 1 and 3 m.
// Each height is a closed loop of 16 frames (camera on a 1 cm circle, tilt wobbling by 1 deg,
// yaw turning by 2 deg), sensor noise 2 grey levels; frames are processed in order, cyclically.
//   Ours/<h>      detection (pyramid, one threshold window, ROI from the previous pose, edge
//                 refinement) + VBPEA (IPPE both solutions, gravity choice, LM) + VBHEA (thesis
//                 and IMU-aided) through estimator::FrameEstimator, attitude prior given.
//   OursCold/<h>  the same without the previous pose (full frame each time, no tracking).
//   Stock/<h>     OpenCV 4.6 cv::aruco::detectMarkers with default DetectorParameters +
//                 cv::aruco::estimatePoseBoard over the board's positioned markers.
// Counters: markers = board markers detected per frame; pose_rate = fraction of frames with a
// pose. Run (Release, one core):
//   LP_NUM_THREADS=1 taskset -c 0 build/sim_estimator_bench --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true   (one command line)
#include <benchmark/benchmark.h>

#include <opencv2/aruco.hpp>

#include "tests/sim/estimator_study.h"

using namespace quadland;

namespace {

struct Frames {
  estimator::Board board;
  estimator::CameraModel cam;
  std::vector<cv::Mat> images;
  std::vector<Euler> att;
  std::vector<Pose> poses;  // T_G_C of each image
};

const Frames& FramesAt(double h) {
  static std::map<double, Frames> cache;
  auto it = cache.find(h);
  if (it != cache.end()) return it->second;
  Frames f;
  f.board = estimator::LoadBoard(study::AssetBoard("default.board"));
  f.cam = estimator::LoadCameraModel(std::string(QL_SOURCE_DIR) +
                                     "/assets/cameras/quickcam_messenger.yaml");
  sim::Renderer r(f.cam, f.board, study::DockFor(f.board));
  Rng noise(7, Stream::kCamera);
  // Centre the view on the board's middle at 3 m, on the reference point lower down.
  const Vec3 centre = h > 2.0 ? Vec3(0.09, 0.05, 0.0) : Vec3(0.0, 0.0, 0.0);
  for (int k = 0; k < 16; ++k) {
    const double a = 2 * M_PI * k / 16.0;
    const Euler e{0.0175 * std::sin(a), 0.0175 * std::cos(a), 0.3 + 0.035 * std::sin(a)};
    const Vec3 p = centre + Vec3(0.01 * std::cos(a), 0.01 * std::sin(a), h);
    f.poses.push_back(study::CameraPose(p, RotationFromEuler(e)));
    f.images.push_back(study::Capture(r, f.poses.back(), 2.0, noise));
    f.att.push_back(e);
  }
  return cache.emplace(h, std::move(f)).first->second;
}

void Ours(benchmark::State& state, bool tracking) {
  const double h = state.range(0) / 10.0;
  const Frames& f = FramesAt(h);
  estimator::EstimatorConfig cfg;
  cfg.track_previous_pose = tracking;
  estimator::FrameEstimator est(f.board, f.cam, estimator::CameraMount{}, cfg);
  std::size_t k = 0;
  double markers = 0, poses = 0, n = 0;
  for (auto _ : state) {
    const estimator::FrameEstimate e = est.Process(f.images[k], f.att[k]);
    benchmark::DoNotOptimize(e.vbhea_imu.p_G_C);
    markers += e.detections.markers.size();
    poses += e.ok() && e.vbhea_imu.ok;
    ++n;
    k = (k + 1) % f.images.size();
  }
  state.counters["markers"] = markers / n;
  state.counters["pose_rate"] = poses / n;
}

// The split of Ours: detection alone (ROI and pyramid from the true pose of the frame, as the
// tracked steady state gives them), and the whole FrameEstimator on the same frames.
void BM_OursDetectOnly(benchmark::State& state) {
  const double h = state.range(0) / 10.0;
  const Frames& f = FramesAt(h);
  const estimator::EstimatorConfig cfg;
  estimator::MarkerDetector det(f.board, cfg.detector, f.cam);
  std::vector<std::optional<cv::Rect>> rois;
  std::vector<double> sides;
  for (const Pose& T : f.poses) {
    double side = 0.0;
    rois.push_back(estimator::PredictBoardRoi(f.board, f.cam, T, cfg.detector, &side));
    sides.push_back(side);
  }
  std::size_t k = 0;
  double markers = 0, n = 0;
  for (auto _ : state) {
    const estimator::Detections d = det.Detect(f.images[k], rois[k], sides[k]);
    benchmark::DoNotOptimize(d.markers.data());
    markers += d.markers.size();
    ++n;
    k = (k + 1) % f.images.size();
  }
  state.counters["markers"] = markers / n;
}

void BM_Ours(benchmark::State& state) { Ours(state, true); }
void BM_OursCold(benchmark::State& state) { Ours(state, false); }

void BM_Stock(benchmark::State& state) {
  const double h = state.range(0) / 10.0;
  const Frames& f = FramesAt(h);
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<int> board_ids;
  for (const auto& m : f.board.markers) {
    if (!m.p_G) continue;
    std::vector<cv::Point3f> c;
    for (const Vec3& p : m.CornersG()) c.emplace_back(p.x(), p.y(), p.z());
    obj.push_back(c);
    board_ids.push_back(m.id);
  }
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_ARUCO_ORIGINAL);
  auto board = cv::aruco::Board::create(obj, dict, board_ids);
  auto params = cv::aruco::DetectorParameters::create();
  const cv::Mat K = estimator::CameraMatrix(f.cam), D = estimator::DistortionVector(f.cam);
  std::size_t k = 0;
  double markers = 0, poses = 0, n = 0;
  for (auto _ : state) {
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(f.images[k], dict, corners, ids, params);
    cv::Vec3d rvec, tvec;
    const int used =
        ids.empty() ? 0 : cv::aruco::estimatePoseBoard(corners, ids, board, K, D, rvec, tvec);
    benchmark::DoNotOptimize(tvec);
    for (int id : ids) markers += f.board.Find(id) != nullptr;
    poses += used > 0;
    ++n;
    k = (k + 1) % f.images.size();
  }
  state.counters["markers"] = markers / n;
  state.counters["pose_rate"] = poses / n;
}

}  // namespace

// range(0) = height in decimetres.
BENCHMARK(BM_Stock)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ours)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursDetectOnly)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursCold)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
