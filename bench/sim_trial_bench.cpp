// Throughput of a vision-in-the-loop trial against the bare render of its frames, in one run on
// one core. Each iteration of BM_TrialVsBareRender/<seed>:
//  1. runs the closed-loop trial of scenes/landing.yaml with that seed exactly as a sweep worker
//     does (sim::RunTrial, no trace, no video; the worker's camera simulation kept from the
//     previous trial), and takes its loop time (TrialTiming total - setup) and parts;
//  2. renders the same trial's frames bare: the OSMesa pinhole render (draw + glReadPixels,
//     640x480, no distortion, blur, exposure or noise; sim/renderer.h RenderPinhole) at each
//     frame's mid-exposure camera pose, taken from the trial's truth trace (recorded once,
//     before timing, at 50 Hz and interpolated).
//  3. runs the trial's camera pipeline alone (sim::CameraSim::Expose with the scene's
//     camera_sim: render, motion blur, distortion, exposure, noise, quantisation) on the same
//     frames, from the poses at the start and end of each exposure.
// Counters, per rendered frame of the trial [ms]: bare_ms (2), loop_ms (1) and ratio =
// loop_ms / bare_ms (the target: <= 2.0), and loop_ms split into render_ms (3),
// estimator_ms (detection, VBPEA, VBHEA and the fusion update of a frame), physics_ms (wind and
// Bullet) and rest_ms (IMU, barometer, fusion prediction, controller, autopilot, the loop).
// Times are CPU time of the process: the wall clock of a machine shared with other work also
// counts waiting for a core, and llvmpipe draws on a thread of its own, whose hand-offs a loaded
// machine stretches. The loop's CPU time less render_ms is split into the other parts in the
// proportions of the trial's own wall-clock TrialTiming; its setup (TrialTiming::setup, in the
// same way) is left out. All three are timed in every iteration; report medians of
// repetitions:
//   LP_NUM_THREADS=1 taskset -c 0 build/sim_trial_bench --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true   (one command line; ~1 min)
// OpenCV runs single-threaded here (cv::setNumThreads(1)) so that every part is one core's.
#include <benchmark/benchmark.h>
#include <time.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/geometry.h"
#include "sim/camera_sim.h"
#include "sim/randomize.h"
#include "sim/renderer.h"
#include "sim/trial.h"

using namespace quadland;

namespace {

const std::string kScene = std::string(QL_SOURCE_DIR) + "/scenes/landing.yaml";

// Truth body pose rows of a trace.csv (t, x, y, z, roll, pitch, yaw).
struct TraceRow {
  double t = 0.0;
  Vec3 p_G_B = Vec3::Zero();
  Euler e;
};

std::vector<TraceRow> ReadTrace(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(path + ": empty trace");
  std::vector<std::string> names;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) names.push_back(cell);
  }
  const auto col = [&](const std::string& name) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] == name) return i;
    }
    throw std::runtime_error(path + ": no column " + name);
  };
  const std::size_t it = col("t"), ix = col("x"), iy = col("y"), iz = col("z");
  const std::size_t ir = col("roll"), ip = col("pitch"), iw = col("yaw");
  std::vector<TraceRow> rows;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) v.push_back(std::strtod(cell.c_str(), nullptr));
    if (v.size() != names.size()) continue;
    TraceRow r;
    r.t = v[it];
    r.p_G_B = Vec3(v[ix], v[iy], v[iz]);
    r.e = Euler{v[ir], v[ip], v[iw]};
    rows.push_back(r);
  }
  if (rows.size() < 2) throw std::runtime_error(path + ": fewer than two rows");
  return rows;
}

// The truth body pose at t, linear between trace rows (enough for a render's cost).
Pose BodyPoseAt(const std::vector<TraceRow>& rows, double t) {
  std::size_t i = 1;
  while (i + 1 < rows.size() && rows[i].t < t) ++i;
  const TraceRow& a = rows[i - 1];
  const TraceRow& b = rows[i];
  const double f = std::clamp((t - a.t) / std::max(1e-9, b.t - a.t), 0.0, 1.0);
  const Euler e{a.e.roll + f * (b.e.roll - a.e.roll), a.e.pitch + f * (b.e.pitch - a.e.pitch),
                a.e.yaw + f * WrapAngle(b.e.yaw - a.e.yaw)};
  return MakePose(RotationFromEuler(e), a.p_G_B + f * (b.p_G_B - a.p_G_B));
}

// One seed's trial: the scene and the camera poses of the frames its loop renders.
struct TrialFrames {
  sim::SampledScene scene;
  CameraModel camera;
  estimator::Board board;
  std::vector<Pose> T_G_C;                   // mid-exposure camera pose of each rendered frame
  std::vector<std::int64_t> index;           // its frame index k
  std::vector<Pose> T_G_C_start, T_G_C_end;  // camera poses at the start and end of its exposure
};

const TrialFrames& FramesFor(std::uint64_t seed) {
  static std::map<std::uint64_t, TrialFrames> cache;
  auto found = cache.find(seed);
  if (found != cache.end()) return found->second;
  namespace fs = std::filesystem;
  TrialFrames f{sim::LoadSampledScene(kScene, seed), {}, {}, {}, {}, {}, {}};
  const sim::Scene& s = f.scene.scene;
  f.camera = LoadCameraModel(s.camera_path);
  f.board = estimator::LoadBoard(s.board_path);
  const fs::path dir = fs::temp_directory_path() / ("ql_trial_bench_" + std::to_string(seed) + "_" +
                                                    std::to_string(static_cast<long>(::getpid())));
  fs::create_directories(dir);
  sim::TrialOptions opt;
  opt.trace_csv = (dir / "trace.csv").string();
  const sim::TrialRun run = sim::RunTrial(f.scene, seed, opt);
  const std::vector<TraceRow> rows = ReadTrace(opt.trace_csv);
  fs::remove_all(dir);
  // The frames TrialWorld::Capture renders: exposure ended within the trial, camera alive at
  // its start, not dropped (sim/camera_sim.h).
  const sim::CameraSim cam(s.camera_sim.value_or(sim::CameraSimParams{}), f.camera, f.board, s.dock,
                           seed);
  for (std::int64_t k = 0; cam.ExposureEnd(k) <= run.timing.simulated + 1e-9; ++k) {
    if (sim::Started(s.faults.camera_dead_after, cam.ExposureStart(k)) || cam.Dropped(k)) continue;
    const auto camera_at = [&](double t) {
      return sim::CameraPoseInG(BodyPoseAt(rows, t), s.vehicle.camera_mount());
    };
    f.T_G_C.push_back(camera_at(0.5 * (cam.ExposureStart(k) + cam.ExposureEnd(k))));
    f.index.push_back(k);
    f.T_G_C_start.push_back(camera_at(cam.ExposureStart(k)));
    f.T_G_C_end.push_back(camera_at(cam.ExposureEnd(k)));
  }
  if (f.T_G_C.empty()) throw std::runtime_error("trial rendered no frame");
  return cache.emplace(seed, std::move(f)).first->second;
}

// CPU time of the whole process [s]: llvmpipe may draw on a thread of its own, and on a machine
// shared with other work the wall clock also counts the time this process waits for a core.
double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void BM_TrialVsBareRender(benchmark::State& state) {
  cv::setNumThreads(1);
  const std::uint64_t seed = static_cast<std::uint64_t>(state.range(0));
  const TrialFrames& f = FramesFor(seed);
  const sim::Scene& s = f.scene.scene;
  const sim::CameraSimParams cam_params = s.camera_sim.value_or(sim::CameraSimParams{});
  sim::Renderer bare(f.camera, f.board, s.dock, cam_params.lighting, sim::SceneAlbedo{}, false);
  for (const Pose& T : f.T_G_C) bare.RenderPinhole(T);  // warm-up (llvmpipe's shaders)
  sim::RunTrial(f.scene, seed, {});  // warm-up: the worker's camera simulation exists
  // The trial's whole camera pipeline (sim/camera_sim.h Expose), as its worker has it.
  sim::CameraSim pipeline(cam_params, f.camera, f.board, s.dock, seed);
  cv::Mat image;
  double bare_s = 0, loop_s = 0, pipeline_s = 0, estimator_s = 0, physics_s = 0;
  double frames = 0;
  for (auto _ : state) {
    double c0 = ProcessCpuSeconds();
    const sim::TrialRun run = sim::RunTrial(f.scene, seed, {});
    const double trial_cpu = ProcessCpuSeconds() - c0;
    // The trial's own wall-clock split (TrialTiming) apportions its CPU time to the parts.
    const sim::TrialTiming& tm = run.timing;
    const double wall_loop = tm.total - tm.setup;
    const double loop_cpu = tm.total > 0 ? trial_cpu * wall_loop / tm.total : 0.0;
    loop_s += loop_cpu;
    c0 = ProcessCpuSeconds();
    for (const Pose& T : f.T_G_C) benchmark::DoNotOptimize(bare.RenderPinhole(T).data);
    bare_s += ProcessCpuSeconds() - c0;
    c0 = ProcessCpuSeconds();
    for (std::size_t i = 0; i < f.T_G_C.size(); ++i) {
      pipeline.Expose(f.index[i], f.T_G_C_start[i], f.T_G_C_end[i], &image);
    }
    const double pipeline_cpu = ProcessCpuSeconds() - c0;
    pipeline_s += pipeline_cpu;
    // The rest of the loop's CPU time, split as its wall clock splits.
    const double others_wall = wall_loop - tm.render;
    if (others_wall > 0) {
      const double rest_cpu = std::max(0.0, loop_cpu - pipeline_cpu);
      estimator_s += rest_cpu * tm.estimator / others_wall;
      physics_s += rest_cpu * tm.physics / others_wall;
    }
    frames += static_cast<double>(f.T_G_C.size());
  }
  const double ms = 1e3 / std::max(1.0, frames);
  state.counters["frames"] = static_cast<double>(f.T_G_C.size());
  state.counters["bare_ms"] = bare_s * ms;
  state.counters["loop_ms"] = loop_s * ms;
  state.counters["ratio"] = bare_s > 0 ? loop_s / bare_s : 0.0;
  state.counters["render_ms"] = pipeline_s * ms;
  state.counters["estimator_ms"] = estimator_s * ms;
  state.counters["physics_ms"] = physics_s * ms;
  state.counters["rest_ms"] = std::max(0.0, loop_s - pipeline_s - estimator_s - physics_s) * ms;
}
BENCHMARK(BM_TrialVsBareRender)
    ->ArgName("seed")
    ->Arg(1)
    ->Arg(2)
    ->Arg(3)
    ->Iterations(3)
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
