// quadland-onboard: the flight stack (flight/flight_stack.h) on the vehicle's onboard computer,
// behind its MAVLink bridge (onboard/mavlink_bridge.h). Camera frames in (V4L2 device, video file
// or image sequence), the autopilot's ATTITUDE / HIGHRES_IMU / EXTENDED_SYS_STATE in, attitude
// setpoints and the disarm command out (UDP or serial), or no link. With --output landing-target
// the autopilot flies its own precision landing and gets LANDING_TARGET instead.
//
//   quadland-onboard --camera SRC --board FILE --calibration FILE [--flight FILE] [--link SPEC]
//                    [--log FILE] [--mode land|hover] [--events FILE]
//                    [--output attitude|landing-target] [--target-frame local-ned|body-frd] ...
//
// With --events (a recording of `quadland land --video`, sim/replay_recording.h) the program
// replays the recorded inputs in order: MAVLink frames through the parser and the bridge, the
// video's frames at their recorded arrival, the control ticks at their recorded times. It then
// makes the simulator's decisions tick by tick (tests/app/onboard_replay_test.cpp).
//
// Exit status: 0 when the source ended (file, sequence) or the run was stopped (SIGINT/SIGTERM),
// 1 when a run fails (the link cannot be opened, a device stops delivering frames), 2 for bad
// input (options, unreadable or invalid files, a camera source that will not open).
// Live, a control tick runs at the stack's control rate; the clock is the steady clock for a
// device and the video's timestamps for a file or sequence (as fast as it can).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <thread>

#include "common/camera_model.h"
#include "common/config.h"
#include "common/crash_report.h"
#include "estimator/board.h"
#include "flight/flight_stack.h"
#include "flight/step_log.h"
#include "onboard/camera_input.h"
#include "onboard/link.h"
#include "onboard/mavlink.h"
#include "onboard/mavlink_bridge.h"
#include "onboard/replay_events.h"

namespace {

using namespace quadland;
using namespace quadland::onboard;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

struct Options {
  std::string camera;
  std::string board;
  std::string calibration;
  std::string flight;
  std::string link = "off";
  std::string log;
  std::string mode;
  std::string events;
  std::string output = "attitude";
  std::string target_frame = "local-ned";
  double fps = 0.0;
  BridgeParams bridge;
  int sysid = 1;
  int compid = 191;  // MAV_COMP_ID_ONBOARD_COMPUTER
  int target_system = 1;
  int target_component = 1;
  long max_frames = 0;
};

// Latest-frame mailbox between the device's capture thread and the loop.
class FrameMailbox {
 public:
  void Put(CameraFrame f) {
    std::lock_guard<std::mutex> lock(m_);
    frame_ = std::move(f);
    has_ = true;
    cv_.notify_one();
  }
  void End() {
    std::lock_guard<std::mutex> lock(m_);
    ended_ = true;
    cv_.notify_one();
  }
  // Waits up to timeout_s for a frame. Returns true with *f set.
  bool Wait(double timeout_s, CameraFrame* f, bool* ended) {
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait_for(lock, std::chrono::duration<double>(std::max(0.0, timeout_s)),
                 [&] { return has_ || ended_; });
    *ended = ended_ && !has_;
    if (!has_) return false;
    *f = std::move(frame_);
    has_ = false;
    return true;
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  CameraFrame frame_;
  bool has_ = false;
  bool ended_ = false;
};

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  return v[i];
}

int Run(const Options& o) {
  // Inputs first: every bad file or option is reported before anything opens.
  const estimator::Board board = estimator::LoadBoard(o.board);
  const CameraModel camera = LoadCameraModel(o.calibration);
  const LinkSpec link_spec = ParseLinkSpec(o.link);
  CameraSpec camera_spec = ParseCameraSpec(o.camera);
  if (o.fps > 0) camera_spec.fps = o.fps;
  flight::FlightConfig config;
  if (!o.flight.empty()) {
    config::Map m = config::LoadYamlFile(o.flight);
    config = flight::ParseFlightConfig(m);
  }
  if (o.mode == "hover") config.controller.landing.mode = controller::Mode::kHover;
  if (o.mode == "land") config.controller.landing.mode = controller::Mode::kLand;
  std::vector<ReplayEvent> events;
  if (!o.events.empty()) {
    if (camera_spec.kind == CameraSpec::Kind::kDevice) {
      throw std::invalid_argument(
          "--events replays a recording: give a file or images camera, "
          "not a device");
    }
    events = LoadReplayEvents(o.events);
  }
  BridgeParams bp = o.bridge;
  bp.output = ParseOutputMode(o.output);
  bp.target_frame = ParseTargetFrame(o.target_frame);
  bp.target_system = static_cast<std::uint8_t>(o.target_system);
  bp.target_component = static_cast<std::uint8_t>(o.target_component);
  ValidateBridgeParams(bp);

  std::unique_ptr<CameraInput> cam;
  try {
    cam = std::make_unique<CameraInput>(camera_spec);
  } catch (const CameraError& e) {
    std::cerr << "quadland-onboard: " << e.what() << "\n";
    return 2;
  }
  if (cam->width() != camera.width || cam->height() != camera.height) {
    std::cerr << "quadland-onboard: camera '" << o.camera << "' gives " << cam->width() << "x"
              << cam->height() << " frames but the calibration " << o.calibration << " is for "
              << camera.width << "x" << camera.height << "\n";
    return 2;
  }
  std::unique_ptr<Link> link;
  try {
    link = OpenLink(link_spec);
  } catch (const LinkError& e) {
    std::cerr << "quadland-onboard: " << e.what() << "\n";
    return 1;
  }
  std::ofstream log;
  if (!o.log.empty()) {
    log.open(o.log);
    if (!log) {
      std::cerr << "quadland-onboard: cannot write the log file " << o.log << "\n";
      return 2;
    }
    log.precision(9);
    flight::WriteCsvHeader(log, flight::StepColumns(), true);
    log << '\n';
  }

  flight::FlightStack stack(board, camera, config);
  const bool device = camera_spec.kind == CameraSpec::Kind::kDevice;
  MavlinkBridge bridge(bp, &stack, device ? SteadySeconds() : 0.0);
  mavlink::Encoder encoder(static_cast<std::uint8_t>(o.sysid), static_cast<std::uint8_t>(o.compid));
  mavlink::Parser parser;

  std::cerr << "quadland-onboard: camera " << cam->Describe() << ", link "
            << (link ? link->Describe() : std::string("off")) << ", control rate "
            << config.stack.control_rate << " Hz\n";

  std::uint64_t send_failures = 0;
  std::vector<double> latency_ms;  // frame in -> first command out after it (wall clock)
  double frame_wall_in = -1.0;
  auto tick = [&](double t) {
    const std::uint64_t steps = bridge.stats().steps;
    const BridgeOutput out = bridge.Tick(t);
    for (const auto& f : MavlinkBridge::Encode(out, &encoder)) {
      if (link && !link->Send(f)) ++send_failures;
    }
    if ((out.attitude_target || out.landing_target) && frame_wall_in >= 0) {
      latency_ms.push_back((SteadySeconds() - frame_wall_in) * 1e3);
      frame_wall_in = -1.0;
    }
    if (log && bridge.stats().steps != steps) {
      flight::WriteCsvRow(log, flight::StepColumns(), stack.last_step(), true);
      log << '\n';
    }
  };
  auto poll_link = [&](double t_now) {
    if (!link) return;
    std::vector<std::uint8_t> bytes;
    bool datagram = false;
    for (int i = 0; i < 64 && link->Receive(&bytes, 0, &datagram) > 0; ++i) {
      const auto frames = datagram ? parser.PushDatagram(bytes.data(), bytes.size())
                                   : parser.Push(bytes.data(), bytes.size());
      for (const auto& f : frames) bridge.OnMavlink(t_now, f);
      bytes.clear();
    }
  };
  auto on_frame = [&](const CameraFrame& frame, double t_capture, double t_exposure_end) {
    frame_wall_in = SteadySeconds();
    flight::FrameEvent e;
    e.t_capture = t_capture;
    e.t_exposure_end = t_exposure_end;
    e.image = frame.image;
    bridge.OnFrame(e);
  };

  int status = 0;
  long n = 0;
  if (!events.empty()) {
    // Replay: the recorded inputs in their order.
    CameraFrame frame;
    for (const ReplayEvent& e : events) {
      if (g_stop) break;
      switch (e.kind) {
        case ReplayEvent::Kind::kMavlink:
          for (const auto& f : parser.Push(e.bytes)) bridge.OnMavlink(e.t, f);
          break;
        case ReplayEvent::Kind::kTick:
          tick(e.t);
          break;
        case ReplayEvent::Kind::kFrame:
          if (!cam->Read(&frame)) {
            std::cerr << "quadland-onboard: " << o.events << " names more frames than the "
                      << cam->frames_read() << " of " << o.camera << "\n";
            return 2;
          }
          on_frame(frame, e.t_capture, e.t_exposure_end);
          ++n;
          break;
      }
      if (o.max_frames > 0 && n >= o.max_frames) break;
    }
    if (!g_stop && o.max_frames == 0 && cam->Read(&frame)) {
      std::cerr << "quadland-onboard: " << o.camera << " has more frames than " << o.events
                << " names\n";
      status = 2;
    }
  } else if (!device) {
    // A file or sequence on its own clock: ticks between frames at the control rate.
    CameraFrame frame;
    while (!g_stop && cam->Read(&frame)) {
      while (bridge.NextStepTime() < frame.t - 1e-9) {
        const double t = bridge.NextStepTime();
        poll_link(t);
        tick(t);
      }
      poll_link(frame.t);
      on_frame(frame, frame.t, frame.t);
      if (o.max_frames > 0 && ++n >= o.max_frames) break;
    }
    std::cerr << "quadland-onboard: " << o.camera << " ended after " << cam->frames_read()
              << " frames\n";
  } else {
    FrameMailbox mailbox;
    std::thread capture([&] {
      CameraFrame f;
      while (!g_stop && cam->Read(&f)) mailbox.Put(f);
      mailbox.End();
    });
    while (!g_stop) {
      CameraFrame frame;
      bool ended = false;
      const double now0 = SteadySeconds();
      const bool got = mailbox.Wait(std::min(bridge.NextStepTime() - now0, 0.02), &frame, &ended);
      const double now = SteadySeconds();
      poll_link(now);
      if (got) {
        on_frame(frame, frame.t, frame.t);
        if (o.max_frames > 0 && ++n >= o.max_frames) break;
      }
      if (bridge.StepDue(now)) tick(now);
      if (ended) {
        std::cerr << "quadland-onboard: the camera " << o.camera << " stopped delivering frames"
                  << " after " << cam->frames_read() << "\n";
        status = 1;
        break;
      }
    }
    g_stop = true;
    capture.join();
  }

  const auto& s = bridge.stats();
  std::fprintf(stderr,
               "quadland-onboard: %llu frames, %llu ticks, %llu control steps, %llu attitude "
               "targets, %llu steps without command, %llu heartbeats, %llu disarm commands, "
               "%llu ATTITUDE, %llu HIGHRES_IMU, %llu EXTENDED_SYS_STATE, %llu LOCAL_POSITION_NED, "
               "%llu landing targets (%llu poses without a local position), %llu send failures, "
               "%d fusion resets; parser: %llu frames, %llu bad checksums, %llu unknown ids\n",
               (unsigned long long)s.frames, (unsigned long long)s.ticks,
               (unsigned long long)s.steps, (unsigned long long)s.attitude_targets,
               (unsigned long long)s.no_command_steps, (unsigned long long)s.heartbeats,
               (unsigned long long)s.disarm_commands, (unsigned long long)s.attitude_messages,
               (unsigned long long)s.imu_messages, (unsigned long long)s.landed_messages,
               (unsigned long long)s.local_position_messages, (unsigned long long)s.landing_targets,
               (unsigned long long)s.targets_without_position, (unsigned long long)send_failures,
               stack.resets(), (unsigned long long)parser.stats().frames,
               (unsigned long long)parser.stats().bad_checksum,
               (unsigned long long)parser.stats().unknown_message);
  if (!latency_ms.empty()) {
    std::fprintf(stderr,
                 "quadland-onboard: latency frame in -> next setpoint out: median %.3f ms, p99 "
                 "%.3f ms over %zu frames\n",
                 Percentile(latency_ms, 0.5), Percentile(latency_ms, 0.99), latency_ms.size());
  }
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  quadland::InstallCrashReport("quadland-onboard");
  CLI::App app{"quadland-onboard: camera and autopilot in, flight stack, MAVLink setpoints out"};
  Options o;
  app.add_option("--camera", o.camera,
                 "v4l2:DEVICE[:WxH[@FPS]], file:VIDEO or images:PATTERN (e.g. f/%04d.png)")
      ->required();
  app.add_option("--board", o.board, "marker board file (thesis Table 3.2 format)")->required();
  app.add_option("--calibration", o.calibration, "camera calibration YAML (ROS/OpenCV)")
      ->required();
  app.add_option("--flight", o.flight,
                 "flight configuration YAML: {estimator, fusion, controller, stack} "
                 "(flight/flight_stack.h)");
  app.add_option("--link", o.link, "udp:HOST:PORT[:LOCAL_PORT], serial:DEVICE:BAUD or off")
      ->capture_default_str();
  app.add_option("--log", o.log, "CSV log, one line per control step (flight/step_log.h)");
  app.add_option("--mode", o.mode, "land or hover (overrides the flight file)")
      ->check(CLI::IsMember({"land", "hover"}));
  app.add_option("--events", o.events,
                 "replay: the event log (events.csv of quadland land --video) of the video in "
                 "--camera");
  app.add_option("--output", o.output,
                 "attitude (SET_ATTITUDE_TARGET: quadland's controller flies) or landing-target "
                 "(LANDING_TARGET: the autopilot's precision landing flies)")
      ->capture_default_str();
  app.add_option("--target-frame", o.target_frame,
                 "LANDING_TARGET position frame: local-ned (PX4; needs LOCAL_POSITION_NED) or "
                 "body-frd (ArduPilot)")
      ->capture_default_str();
  app.add_option("--fps", o.fps, "timestamp rate of a file or image sequence [1/s]")
      ->check(CLI::Range(0.1, 1000.0));
  app.add_option("--hover-thrust", o.bridge.hover_thrust,
                 "normalised throttle that holds hover (0, 1)")
      ->check(CLI::Range(0.01, 0.99))
      ->capture_default_str();
  app.add_flag("--force-disarm", o.bridge.force_disarm,
               "disarm with param2 = 21196 (even if the autopilot has not detected landing)");
  app.add_option("--sysid", o.sysid, "our MAVLink system id")->check(CLI::Range(1, 255));
  app.add_option("--compid", o.compid, "our MAVLink component id")->check(CLI::Range(1, 255));
  app.add_option("--target-system", o.target_system, "the autopilot's system id")
      ->check(CLI::Range(1, 255));
  app.add_option("--target-component", o.target_component, "the autopilot's component id")
      ->check(CLI::Range(0, 255));
  app.add_option("--max-frames", o.max_frames, "stop after this many frames (0: no limit)")
      ->check(CLI::Range(0L, 1000000000L));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  try {
    return Run(o);
  } catch (const config::ConfigError& e) {
    std::cerr << "quadland-onboard: " << e.what() << "\n";
    return 2;
  } catch (const std::invalid_argument& e) {
    std::cerr << "quadland-onboard: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "quadland-onboard: " << e.what() << "\n";
    return 1;
  }
}
