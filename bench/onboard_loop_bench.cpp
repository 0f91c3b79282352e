// Issue 6 e: onboard loop latency, camera frame in -> MAVLink command out, on one core.
//
// Each iteration hands one 640x480 camera frame (a synthetic view of the default board from a
// hover pose, with sensor noise) to the onboard FlightLoop — estimator::FrameEstimator
// (detection, VBPEA, VBHEA), controller::LandingController, MAVLink encoding — and stops the
// clock when the SET_ATTITUDE_TARGET bytes are ready to send. Per-frame latencies give the
// median and p99 (counters median_ms, p99_ms). Baseline in the same run: the estimator alone
// (FrameEstimator::Process on the same frames), so loop_overhead = onboard / estimator.
// Run on one core:  taskset -c 0 build/onboard_loop_bench --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <opencv2/core.hpp>
#include <vector>

#include "controller/landing.h"
#include "estimator/estimator.h"
#include "onboard/flight_loop.h"
#include "onboard/pipeline.h"
#include "tests/estimator/synthetic_view.h"

namespace {

using namespace quadland;

const std::vector<cv::Mat>& Frames() {
  static const std::vector<cv::Mat> frames = [] {
    cv::setNumThreads(1);
    const auto board = estimator::LoadBoard(QL_SOURCE_DIR "/assets/boards/default.board");
    const auto cam =
        estimator::LoadCameraModel(QL_SOURCE_DIR "/assets/cameras/quickcam_messenger.yaml");
    std::vector<cv::Mat> out;
    estimator::testing::SyntheticViewOptions o;
    o.supersample = 2;
    o.distort = true;
    o.noise_sigma = 2.0;
    for (int i = 0; i < 16; ++i) {
      o.seed = static_cast<std::uint64_t>(i + 1);
      const double a = 0.4 * i;
      const Pose T = estimator::testing::CameraPoseFromEuler(
          Vec3(0.03 * std::cos(a), 0.03 * std::sin(a), 0.9 - 0.02 * i),
          Euler{0.02 * std::sin(a), -0.02 * std::cos(a), 0.05 * i});
      out.push_back(estimator::testing::RenderSyntheticView(board, cam, T, o));
    }
    return out;
  }();
  return frames;
}

estimator::FrameEstimator MakeEstimator() {
  return estimator::FrameEstimator(
      estimator::LoadBoard(QL_SOURCE_DIR "/assets/boards/default.board"),
      estimator::LoadCameraModel(QL_SOURCE_DIR "/assets/cameras/quickcam_messenger.yaml"),
      estimator::CameraMount{}, estimator::EstimatorConfig{});
}

// Thread CPU time [ms]: on a loaded machine the wall-clock latency includes waiting for the
// core; CPU time is what the loop itself costs.
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

void Report(benchmark::State& state, std::vector<double> ms, std::vector<double> cpu_ms) {
  if (ms.empty()) return;
  auto q = [](std::vector<double>& v, double p) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<std::size_t>(p * v.size()))];
  };
  state.counters["median_ms"] = q(ms, 0.5);
  state.counters["p99_ms"] = q(ms, 0.99);
  state.counters["median_cpu_ms"] = q(cpu_ms, 0.5);
  state.counters["p99_cpu_ms"] = q(cpu_ms, 0.99);
}

void BM_EstimatorOnly(benchmark::State& state) {
  const auto& frames = Frames();
  auto est = MakeEstimator();
  std::vector<double> ms, cpu;
  std::size_t i = 0;
  for (auto _ : state) {
    const double c0 = ThreadCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    auto e = est.Process(frames[i++ % frames.size()], std::nullopt);
    benchmark::DoNotOptimize(e);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(ThreadCpuMs() - c0);
  }
  Report(state, ms, cpu);
}
BENCHMARK(BM_EstimatorOnly)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_OnboardFrameToMavlink(benchmark::State& state) {
  const auto& frames = Frames();
  auto est = MakeEstimator();
  controller::LandingController landing(controller::HoverParams{}, controller::LandingParams{});
  onboard::VisionPoseSource pose(&est);
  onboard::LandingCommandSource command(&landing);
  onboard::mavlink::Encoder enc(1, 191);
  onboard::FlightLoop loop(onboard::FlightLoopParams{}, &pose, &command, &enc, 0.0);
  std::vector<double> ms, cpu;
  std::size_t i = 0, commands = 0;
  double t = 0.0;
  for (auto _ : state) {
    const double c0 = ThreadCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    loop.OnFrame(t, frames[i++ % frames.size()]);
    const auto out = loop.Tick(t);
    benchmark::DoNotOptimize(out);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(ThreadCpuMs() - c0);
    for (const auto& f : out) commands += f[7] == 82 ? 1 : 0;
    t += 1.0 / 15.0;
  }
  if (commands < ms.size()) state.SkipWithError("a frame produced no SET_ATTITUDE_TARGET");
  Report(state, ms, cpu);
}
BENCHMARK(BM_OnboardFrameToMavlink)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
