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
//   Trial/<seed>  the frames a closed-loop landing trial handed its estimator (scenes/landing.yaml,
//                 `quadland land --seed <seed>`: noise, blur, vignetting, the descent from 1 m to
//                 touchdown, the trial's believed calibration and attitude priors), recorded
//                 losslessly (sim/replay_recording.h) and processed in order by one
//                 FrameEstimator with the scene's estimator config, as the trial does; the
//                 estimator is Reset at the start of each pass. Per-frame cost inside trials.
// Counters: markers = board markers detected per frame; pose_rate = fraction of frames with a
// pose; pyramid = mean downscale of the search image (0.5 with the split pyramid at 1 m). Run
// (Release, one core):
//   LP_NUM_THREADS=1 taskset -c 0 build/sim_estimator_bench --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true   (one command line)
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "sim/randomize.h"
#include "sim/trial.h"
#include "tests/sim/estimator_study.h"

using namespace quadland;

namespace {

struct Frames {
  estimator::Board board;
  CameraModel cam;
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
  f.cam = LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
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
  double markers = 0, poses = 0, n = 0, pyramid = 0;
  for (auto _ : state) {
    const estimator::FrameEstimate e = est.Process(f.images[k], f.att[k]);
    benchmark::DoNotOptimize(e.vbhea_imu.p_G_C);
    markers += e.detections.markers.size();
    poses += e.ok() && e.vbhea_imu.ok;
    pyramid += e.detections.pyramid_scale;
    ++n;
    k = (k + 1) % f.images.size();
  }
  state.counters["markers"] = markers / n;
  state.counters["pose_rate"] = poses / n;
  state.counters["pyramid"] = pyramid / n;  // mean downscale of the (first) search image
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

// The frames and priors of one landing trial (see the header), recorded once per seed.
struct TrialFrames {
  estimator::Board board;
  CameraModel cam;
  estimator::CameraMount mount;
  estimator::EstimatorConfig config;
  std::vector<cv::Mat> images;
  std::vector<Euler> priors;
};

const TrialFrames& TrialFramesFor(std::uint64_t seed) {
  static std::map<std::uint64_t, TrialFrames> cache;
  auto it = cache.find(seed);
  if (it != cache.end()) return it->second;
  namespace fs = std::filesystem;
  const std::string scene_path = std::string(QL_SOURCE_DIR) + "/scenes/landing.yaml";
  const sim::SampledScene scene = sim::LoadSampledScene(scene_path, seed);
  const fs::path dir =
      fs::temp_directory_path() / ("ql_estimator_bench_" + std::to_string(seed) + "_" +
                                   std::to_string(static_cast<long>(::getpid())));
  sim::TrialOptions opt;
  opt.replay_dir = (dir / "replay").string();
  sim::RunTrial(scene, seed, opt);
  TrialFrames f;
  f.board = estimator::LoadBoard(scene.scene.board_path);
  f.cam = LoadCameraModel((dir / "replay" / "calibration.yaml").string());
  f.mount.p_B_C = scene.scene.vehicle.p_B_C;
  f.config = scene.scene.estimator;
  cv::VideoCapture in((dir / "replay" / "frames.mkv").string(), cv::CAP_FFMPEG);
  cv::Mat frame;
  while (in.read(frame)) {
    cv::Mat grey;
    if (frame.channels() == 3) {
      cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
    } else {
      grey = frame.clone();
    }
    f.images.push_back(grey);
  }
  std::ifstream csv(dir / "replay" / "frames.csv");
  std::string line;
  std::getline(csv, line);  // header: frame,t_capture,t_deliver,prior_roll,prior_pitch,...
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> v;
    while (std::getline(ss, cell, ',') && v.size() < 5) v.push_back(std::stod(cell));
    if (v.size() == 5) f.priors.push_back(Euler{v[3], v[4], 0.0});
  }
  fs::remove_all(dir);
  if (f.images.empty() || f.images.size() != f.priors.size()) {
    throw std::runtime_error("trial replay: " + std::to_string(f.images.size()) + " frames, " +
                             std::to_string(f.priors.size()) + " priors");
  }
  return cache.emplace(seed, std::move(f)).first->second;
}

void BM_Trial(benchmark::State& state) {
  const TrialFrames& f = TrialFramesFor(static_cast<std::uint64_t>(state.range(0)));
  estimator::FrameEstimator est(f.board, f.cam, f.mount, f.config);
  std::size_t k = 0;
  double markers = 0, poses = 0, n = 0;
  for (auto _ : state) {
    if (k == 0) est.Reset();
    const estimator::FrameEstimate e = est.Process(f.images[k], f.priors[k]);
    benchmark::DoNotOptimize(e.vbpea.T_G_C);
    markers += e.detections.markers.size();
    poses += e.ok();
    ++n;
    k = (k + 1) % f.images.size();
  }
  state.counters["markers"] = markers / n;
  state.counters["pose_rate"] = poses / n;
  state.counters["frames"] = static_cast<double>(f.images.size());
}

}  // namespace

// range(0) = height in decimetres.
BENCHMARK(BM_Stock)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ours)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursDetectOnly)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursCold)->Arg(3)->Arg(10)->Arg(30)->Unit(benchmark::kMillisecond);
// range(0) = trial seed.
BENCHMARK(BM_Trial)->Arg(1)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
