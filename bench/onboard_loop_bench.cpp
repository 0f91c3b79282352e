// Issue 6 e: onboard loop latency, camera frame in -> MAVLink command out, on one core.
//
// Each iteration hands one 640x480 camera frame (a synthetic view of the default board from a
// hover pose, with sensor noise) to the onboard FlightLoop — estimator::FrameEstimator
// (detection, VBPEA, VBHEA), the fusion (onboard/pipeline.h FusedPoseSource: PoseFusion
// UpdateVision, which re-applies the IMU steps since the capture), controller::
// LandingController, MAVLink encoding — and stops the clock when the SET_ATTITUDE_TARGET bytes
// are ready to send. Between frames (outside the timed part) the autopilot's HIGHRES_IMU at
// 200 Hz and ATTITUDE at 50 Hz are parsed and fed to the loop, as on the vehicle, so the
// fusion runs with its IMU history. Per-frame latencies give the median and p99 (counters
// median_ms, p99_ms). In the same run: the estimator alone (FrameEstimator::Process on the
// same frames) and the loop with each frame's own pose (VisionPoseSource, no fusion).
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
    // A hover: the same pose up to half a millimetre, new sensor noise in every frame (the
    // fusion, fed a still IMU, sees a consistent flight; a jumping pose would be gated out).
    for (int i = 0; i < 16; ++i) {
      o.seed = static_cast<std::uint64_t>(i + 1);
      const double a = 0.4 * i;
      const Pose T = estimator::testing::CameraPoseFromEuler(
          Vec3(0.01 + 0.0005 * std::cos(a), -0.01 + 0.0005 * std::sin(a), 0.9),
          Euler{0.02, 0.02, 0.3});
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

// The autopilot's messages over (t - 1/15 s, t]: HIGHRES_IMU at 200 Hz, ATTITUDE at 50 Hz.
void FeedAutopilot(double t, onboard::FlightLoop* loop, onboard::mavlink::Encoder* ap,
                   onboard::mavlink::Parser* parser) {
  const int per_frame = 200 / 15;
  for (int k = per_frame - 1; k >= 0; --k) {
    const double tk = t - k * 0.005;
    if (k % 4 == 0) {
      onboard::mavlink::Attitude a;
      a.time_boot_ms = static_cast<std::uint32_t>(std::max(0.0, tk) * 1e3);
      a.roll = 0.02f;  // the frames' attitude (quadland roll 0.02, pitch 0.02) in NED
      a.pitch = -0.02f;
      for (const auto& f : parser->Push(ap->Encode(a))) loop->OnMavlink(tk, f);
    }
    onboard::mavlink::HighresImu imu;
    imu.time_usec = static_cast<std::uint64_t>(std::max(0.0, tk) * 1e6);
    // Hover: the specific force of the frames' attitude, R_G_B^T (0, 0, g), FLU -> FRD.
    static const Vec3 f_B =
        RotationFromEuler(Euler{0.02, 0.02, 0.0}).transpose() * Vec3(0.0, 0.0, 9.81);
    imu.xacc = static_cast<float>(f_B.x());
    imu.yacc = static_cast<float>(-f_B.y());
    imu.zacc = static_cast<float>(-f_B.z());
    imu.fields_updated = 0x3F;
    for (const auto& f : parser->Push(ap->Encode(imu))) loop->OnMavlink(tk, f);
  }
}

template <bool kFused>
void BM_OnboardFrameToMavlink(benchmark::State& state) {
  const auto& frames = Frames();
  auto est = MakeEstimator();
  controller::LandingController landing(controller::HoverParams{}, controller::LandingParams{});
  onboard::VisionPoseSource frame_pose(&est);
  onboard::FusedPoseSource fused_pose(&est, onboard::FusedPoseParams{});
  onboard::PoseSource* pose = kFused ? static_cast<onboard::PoseSource*>(&fused_pose)
                                     : static_cast<onboard::PoseSource*>(&frame_pose);
  onboard::LandingCommandSource command(&landing);
  onboard::mavlink::Encoder enc(1, 191);
  onboard::mavlink::Encoder ap(1, 1);
  onboard::mavlink::Parser parser;
  onboard::FlightLoop loop(onboard::FlightLoopParams{}, pose, &command, &enc, 0.0);
  std::vector<double> ms, cpu;
  std::size_t i = 0, commands = 0, fused = 0;
  double t = 1.0;
  for (auto _ : state) {
    if (kFused) {
      state.PauseTiming();
      FeedAutopilot(t, &loop, &ap, &parser);
      state.ResumeTiming();
    }
    const double c0 = ThreadCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    loop.OnFrame(t, frames[i++ % frames.size()]);
    const auto out = loop.Tick(t);
    benchmark::DoNotOptimize(out);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(ThreadCpuMs() - c0);
    for (const auto& f : out) commands += f[7] == 82 ? 1 : 0;
    fused += loop.estimate().fused ? 1 : 0;
    t += 1.0 / 15.0;
  }
  if (commands < ms.size()) state.SkipWithError("a frame produced no SET_ATTITUDE_TARGET");
  if (kFused && fused < ms.size()) state.SkipWithError("a frame's pose was not the fusion's");
  Report(state, ms, cpu);
}
// Issue 6 e: the onboard program's path (fused pose).
BENCHMARK_TEMPLATE(BM_OnboardFrameToMavlink, true)
    ->Name("BM_OnboardFrameToMavlink")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);
BENCHMARK_TEMPLATE(BM_OnboardFrameToMavlink, false)
    ->Name("BM_OnboardFrameToMavlinkFramePose")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
