// Onboard latency, camera frame in -> MAVLink setpoint out, on one core.
//
// Each iteration hands one 640x480 camera frame (a synthetic view of the default board from a
// hover pose, with sensor noise) to the MAVLink bridge around the flight stack - detection,
// VBPEA, VBHEA, the fusion update (which re-applies the IMU steps since the capture), the
// landing controller, the SET_ATTITUDE_TARGET encoding - and stops the clock when its bytes are
// ready to send. Between frames (outside the timed part) the autopilot's HIGHRES_IMU and
// ATTITUDE at 200 Hz are parsed and fed to the bridge, as on the vehicle. Per-frame latencies
// give the median and p99 (counters median_ms, p99_ms). In the same run: the estimator alone
// (FrameEstimator::Process on the same frames), the baseline.
// Run on one core:  taskset -c 0 build/onboard_loop_bench --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <opencv2/core.hpp>
#include <vector>

#include "estimator/estimator.h"
#include "flight/flight_stack.h"
#include "onboard/mavlink_bridge.h"
#include "tests/estimator/synthetic_view.h"

namespace {

using namespace quadland;

const std::vector<cv::Mat>& Frames() {
  static const std::vector<cv::Mat> frames = [] {
    cv::setNumThreads(1);
    const auto board = estimator::LoadBoard(QL_SOURCE_DIR "/assets/boards/default.board");
    const auto cam = LoadCameraModel(QL_SOURCE_DIR "/assets/cameras/quickcam_messenger.yaml");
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
      LoadCameraModel(QL_SOURCE_DIR "/assets/cameras/quickcam_messenger.yaml"),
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

// The autopilot's messages over (t - 1/15 s, t]: HIGHRES_IMU and ATTITUDE at 200 Hz.
void FeedAutopilot(double t, onboard::MavlinkBridge* bridge, onboard::mavlink::Encoder* ap,
                   onboard::mavlink::Parser* parser) {
  const int per_frame = 200 / 15;
  for (int k = per_frame - 1; k >= 0; --k) {
    const double tk = t - k * 0.005;
    onboard::mavlink::Attitude a;
    a.time_boot_ms = static_cast<std::uint32_t>(std::max(0.0, tk) * 1e3);
    a.roll = 0.02f;  // the frames' attitude (quadland roll 0.02, pitch 0.02) in NED
    a.pitch = -0.02f;
    for (const auto& f : parser->Push(ap->Encode(a))) bridge->OnMavlink(tk, f);
    onboard::mavlink::HighresImu imu;
    imu.time_usec = static_cast<std::uint64_t>(std::max(0.0, tk) * 1e6);
    // Hover: the specific force of the frames' attitude, R_G_B^T (0, 0, g), FLU -> FRD.
    static const Vec3 f_B =
        RotationFromEuler(Euler{0.02, 0.02, 0.0}).transpose() * Vec3(0.0, 0.0, 9.81);
    imu.xacc = static_cast<float>(f_B.x());
    imu.yacc = static_cast<float>(-f_B.y());
    imu.zacc = static_cast<float>(-f_B.z());
    imu.fields_updated = 0x3F;
    for (const auto& f : parser->Push(ap->Encode(imu))) bridge->OnMavlink(tk, f);
  }
}

void BM_OnboardFrameToMavlink(benchmark::State& state) {
  const auto& frames = Frames();
  flight::FlightStack stack(
      estimator::LoadBoard(QL_SOURCE_DIR "/assets/boards/default.board"),
      LoadCameraModel(QL_SOURCE_DIR "/assets/cameras/quickcam_messenger.yaml"),
      flight::FlightConfig{});
  onboard::MavlinkBridge bridge(onboard::BridgeParams{}, &stack, 0.0);
  onboard::mavlink::Encoder enc(1, 191);
  onboard::mavlink::Encoder ap(1, 1);
  onboard::mavlink::Parser parser;
  std::vector<double> ms, cpu;
  std::size_t i = 0, commands = 0, fused = 0;
  double t = 1.0;
  for (auto _ : state) {
    state.PauseTiming();
    FeedAutopilot(t, &bridge, &ap, &parser);
    state.ResumeTiming();
    const double c0 = ThreadCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    flight::FrameEvent e;
    e.t_capture = e.t_exposure_end = t;
    e.image = frames[i++ % frames.size()];
    bridge.OnFrame(e);
    const auto out = onboard::MavlinkBridge::Encode(bridge.Tick(t), &enc);
    benchmark::DoNotOptimize(out);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(ThreadCpuMs() - c0);
    for (const auto& f : out) commands += f[7] == 82 ? 1 : 0;
    fused += stack.fusion().state().initialized ? 1 : 0;
    t += 1.0 / 15.0;
  }
  if (commands < ms.size()) state.SkipWithError("a frame produced no SET_ATTITUDE_TARGET");
  if (fused < ms.size()) state.SkipWithError("a frame found the fusion not initialised");
  Report(state, ms, cpu);
}
BENCHMARK(BM_OnboardFrameToMavlink)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
