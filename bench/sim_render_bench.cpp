// Issue 3 d and f: OSMesa camera render speed and memory.
//   LP_NUM_THREADS=1 build/sim_render_bench --benchmark_repetitions=5
//     --benchmark_report_aggregates_only=true
//     --benchmark_filter='Baseline|Bare|Distorted|Full|Renderer'   (speed; ~1 min)
//   LP_NUM_THREADS=1 QL_RSS_FRAMES=30000 build/sim_render_bench --benchmark_filter=Rss  (memory)
// Bare render = the pinhole render (OSMesa draw into the R8 framebuffer + glReadPixels), 640x480.
// Full pipeline = CameraSim::Expose with the default camera_sim parameters: distortion remap,
// gain, read + shot noise, motion blur; with the vehicle still (1 render) and moving, in both
// blur modes (image: 1 render + image-space blur, the default; subrender: 1 render per sample).
// Baseline in the same run: cv::warpPerspective of the printable board image into 640x480 (the
// cost of a plain 2D textured warp of the same view).
// BM_NewRendererFirstFrame / BM_ResetRendererFirstFrame: the cost per trial of a new Renderer
// (context, textures, distortion tables, shader compilation at the first frame) vs Reset.
// BM_Effects: the harsher camera's effects (rolling shutter, auto-exposure, the vehicle's shadow,
// glare, clutter, all) against none, moving at 150 mm/s.
// BM_Rss10000 renders 10,000 frames in one process and reports resident memory before and after.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "common/geometry.h"
#include "sim/board_texture.h"
#include "sim/camera_sim.h"
#include "sim/renderer.h"
#include "sim/vehicle.h"

namespace quadland::sim {
namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";
const std::string kVehicle = std::string(QL_SOURCE_DIR) + "/assets/vehicles/ux4001.yaml";

// A hovering camera at ~1 m: small tilt, yaw turning from frame to frame.
Pose HoverPose(int i) {
  const double yaw = 0.01 * i, tilt = 0.05 * std::sin(0.1 * i);
  const Mat3 R = RotationFromEuler({tilt, 0.5 * tilt, yaw}) * DownwardCameraRotation();
  return MakePose(R, Vec3(0.09 + 0.02 * std::sin(0.05 * i), 0.05, 1.0));
}

long RssKiB() {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmRSS:") {
      long kib = 0;
      in >> kib;
      return kib;
    }
    in.ignore(1 << 12, '\n');
  }
  return -1;
}

void BM_BaselineWarpPerspective(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const cv::Mat sheet = PrintableSheet(board, 2000.0);  // 0.5 mm per pixel
  cv::Mat out(480, 640, CV_8UC1);
  int i = 0;
  for (auto _ : state) {
    const double a = 0.01 * (i++);
    cv::Mat H = (cv::Mat_<double>(3, 3) << std::cos(a), -std::sin(a), 60, std::sin(a), std::cos(a),
                 20, 1e-5, 2e-5, 1);
    cv::warpPerspective(sheet, out, H, out.size(), cv::INTER_LINEAR);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_BaselineWarpPerspective)->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);

void BM_BareRender(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  Renderer r(cam, board, DockParams{}, LightingParams{}, SceneAlbedo{}, false);
  int i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(r.RenderPinhole(HoverPose(i++)).data);
}
BENCHMARK(BM_BareRender)->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);

void BM_RenderDistorted(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  Renderer r(cam, board, DockParams{});
  cv::Mat img;
  int i = 0;
  for (auto _ : state) r.Render(HoverPose(i++), &img);
}
BENCHMARK(BM_RenderDistorted)->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);

// Full pipeline. Args: camera speed [mm/s] along X_G during the 10 ms exposure (0: still),
// yaw rate [mrad/s], blur mode (0: image, the default; 1: subrender, the reference). Counter
// "samples": exposure samples per frame (renders in subrender mode).
void BM_FullPipeline(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  CameraSimParams params;
  params.blur_mode = state.range(2) == 0 ? BlurMode::kImage : BlurMode::kSubrender;
  CameraSim sim(params, cam, board, DockParams{}, 1);
  const double speed = state.range(0) * 1e-3;     // [m/s]
  const double yaw_rate = state.range(1) * 1e-3;  // [rad/s]
  cv::Mat img;
  int i = 0, samples = 0;
  for (auto _ : state) {
    const Pose a = HoverPose(i);
    Pose b = a;
    b.translation().x() += speed * sim.params().exposure;
    b.linear() =
        Eigen::AngleAxisd(yaw_rate * sim.params().exposure, Vec3::UnitZ()).toRotationMatrix() *
        a.linear();
    samples += sim.Expose(i++, a, b, &img);
  }
  state.counters["samples"] = static_cast<double>(samples) / std::max(i, 1);
}
BENCHMARK(BM_FullPipeline)
    ->MeasureProcessCPUTime()
    ->ArgNames({"mm_per_s", "mrad_per_s", "subrender"})
    ->Args({0, 0, 0})
    ->Args({150, 0, 0})
    ->Args({300, 0, 0})
    ->Args({0, 1000, 0})
    ->Args({150, 0, 1})
    ->Args({300, 0, 1})
    ->Args({0, 1000, 1})
    ->Unit(benchmark::kMillisecond);

// The camera effects against the full pipeline without them, moving at 150 mm/s (image blur).
// Arg: 0 none, 1 rolling shutter (30 ms readout), 2 auto-exposure, 3 the vehicle's shadow, 4 all,
// 5 glare (its highlight in view), 6 clutter (20 look-alike markers and 20 squares, two leaves
// and a cable over the sheet), 7 the shadow under 5's sun (near the zenith: the shadow lies
// under the camera, all of it on the dock's top and in view, where 3's falls partly aside).
//   LP_NUM_THREADS=1 build/sim_render_bench --benchmark_filter=Effects --benchmark_repetitions=5
//     --benchmark_report_aggregates_only=true      (ratio of medians: effect / none)
// On a shared machine add --benchmark_enable_random_interleaving=true (load changes hit all).
void BM_Effects(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  const VehicleParams vehicle = LoadVehicle(kVehicle);
  const int effect = static_cast<int>(state.range(0));
  CameraSimParams params;
  params.exposure = 0.01;
  if (effect == 1 || effect == 4) params.readout_time = 0.03;
  if (effect == 2 || effect == 4) params.auto_exposure_tau = 0.5;
  if (effect == 3 || effect == 4 || effect == 7) params.lighting.shadow_depth = 0.7;
  if (effect == 5 || effect == 4 || effect == 7) {
    params.lighting.sun_direction_G = Vec3(0.05, 0.02, 1.0);  // the mirror point on the sheet
  }
  if (effect == 5 || effect == 4) params.lighting.gloss = 1.0;
  if (effect == 6 || effect == 4) params.clutter = {20, 20, 0.04, 0.2, 1.5, 2, 0.06, 1, 0.008};
  CameraSim sim(params, cam, board, DockParams{}, 1);
  sim.renderer().set_shadow_caster(
      {VehicleSilhouette(vehicle), vehicle.camera_mount().T_B_C().inverse()});
  const double window = params.exposure + params.readout_time;
  cv::Mat img;
  int i = 0;
  for (auto _ : state) {
    const Pose a = HoverPose(i);
    Pose b = a;
    b.translation().x() += 0.15 * window;
    sim.Expose(i++, a, b, &img);
  }
}
BENCHMARK(BM_Effects)
    ->MeasureProcessCPUTime()
    ->ArgName("effect")
    ->DenseRange(0, 7)
    ->Unit(benchmark::kMillisecond);

void BM_NewRendererFirstFrame(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  cv::Mat img;
  int i = 0;
  for (auto _ : state) {
    Renderer r(cam, board, DockParams{});
    r.Render(HoverPose(i++), &img);
  }
}
BENCHMARK(BM_NewRendererFirstFrame)->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);

void BM_ResetRendererFirstFrame(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  Renderer r(cam, board, DockParams{});
  cv::Mat img;
  int i = 0;
  for (auto _ : state) {
    r.Reset(cam, board, DockParams{});
    r.Render(HoverPose(i++), &img);
  }
}
BENCHMARK(BM_ResetRendererFirstFrame)->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);

void BM_Rss10000(benchmark::State& state) {
  const estimator::Board board = estimator::LoadBoard(kBoard);
  const CameraModel cam = LoadCameraModel(kCamera);
  for (auto _ : state) {
    CameraSim sim(CameraSimParams{}, cam, board, DockParams{}, 1);
    cv::Mat img;
    for (int i = 0; i < 100; ++i) sim.Expose(i, HoverPose(i), HoverPose(i), &img);  // warm-up
    // QL_RSS_FRAMES (default 10000): a longer run tells allocator growth (levels off) from a
    // leak (grows in proportion); RSS is recorded every 5000 frames.
    const char* env = std::getenv("QL_RSS_FRAMES");
    const int frames = env ? std::max(1000, std::atoi(env)) : 10000;
    const long start = RssKiB();
    state.counters["rss_start_KiB"] = static_cast<double>(start);
    for (int i = 0; i < frames; ++i) {
      sim.Expose(i, HoverPose(i), HoverPose(i + 1), &img);
      if (i == 999 || (i + 1) % 5000 == 0) {
        state.counters["rss_after_" + std::to_string(i + 1) + "_KiB"] =
            static_cast<double>(RssKiB());
      }
    }
    state.counters["rss_end_KiB"] = static_cast<double>(RssKiB());
    // Renderers made and destroyed: contexts and textures must be freed too.
    const long before_ctx = RssKiB();
    for (int k = 0; k < 50; ++k) {
      Renderer r(cam, board, DockParams{});
      r.Render(HoverPose(k), &img);
    }
    state.counters["rss_after_50_renderers_KiB"] = static_cast<double>(RssKiB());
    state.counters["rss_before_renderers_KiB"] = static_cast<double>(before_ctx);
  }
}
BENCHMARK(BM_Rss10000)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
}  // namespace quadland::sim

BENCHMARK_MAIN();
