// quadland-onboard: the flight library on the vehicle's onboard computer. Camera frames in
// (V4L2 device, video file or image sequence), the estimator and the landing controller,
// MAVLink 2 attitude commands out to the autopilot (UDP or serial), or no link for a replay.
//
//   quadland-onboard --camera SRC --board FILE --calibration FILE [--link SPEC] [--rate HZ]
//                    [--log FILE] [--controller FILE] [--mode land|hover]
//                    [--estimator FILE] [--fusion FILE] [--pose fused|frame]
//                    [--attitude-log FILE] ...
//
// The pose the controller gets is the fusion's (onboard/pipeline.h FusedPoseSource: the
// trial runner's estimator::PoseFusion, predicted with the autopilot's ATTITUDE/HIGHRES_IMU),
// or with --pose frame each frame's own.
// Replay (issue 6, build item 4): --camera file:frames.mkv --attitude-log frames.csv --link off
// runs a recording of `quadland land --video` (sim/replay_recording.h; its onboard_args.txt
// holds the options): frame i gets row i's capture time, an ATTITUDE message with row i's
// roll/pitch arrives at that time (the vehicle's path for the attitude prior), and the loop
// processes the frame at row i's delivery time. --log then holds the estimator's per-frame
// result beside the fused pose.
//
// Exit status: 0 when the source ended (file, sequence) or the run was stopped (SIGINT/SIGTERM),
// 1 when a run fails (the link cannot be opened, a device stops delivering frames), 2 for bad
// input (options, unreadable or invalid files, a camera source that will not open).
// Loop (flight_loop.h): a control tick runs right after each frame's estimate (so a command
// leaves as soon as it can) and at least every 1/rate between frames; a stale estimate sends
// nothing but HEARTBEAT. For a file or sequence the clock is the video's timestamps and the
// program runs as fast as it can; for a device it is the steady clock.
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

#include "common/config.h"
#include "controller/params.h"
#include "estimator/board.h"
#include "estimator/camera_model.h"
#include "estimator/estimator.h"
#include "onboard/camera_input.h"
#include "onboard/flight_loop.h"
#include "onboard/frames.h"
#include "onboard/link.h"
#include "onboard/mavlink.h"
#include "onboard/pipeline.h"
#include "onboard/replay_log.h"

namespace {

using namespace quadland;
using namespace quadland::onboard;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

struct Options {
  std::string camera;
  std::string board;
  std::string calibration;
  std::string link = "off";
  double rate = 50.0;  // [Hz]
  std::string log;
  std::string controller;
  std::string mode;
  std::string estimator;
  std::string fusion;
  std::string pose = "fused";
  std::string attitude_log;
  std::vector<double> camera_offset = {0.0, 0.0, -0.05};  // [m] p_B_C
  double fps = 0.0;
  FlightLoopParams loop;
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
    if (has_) ++dropped_;
    frame_ = std::move(f);
    has_ = true;
    cv_.notify_one();
  }
  void End() {
    std::lock_guard<std::mutex> lock(m_);
    ended_ = true;
    cv_.notify_one();
  }
  // Waits until `deadline` (steady seconds) for a frame. Returns true with *f set.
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
  long dropped() const { return dropped_; }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  CameraFrame frame_;
  bool has_ = false;
  bool ended_ = false;
  long dropped_ = 0;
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
  const estimator::CameraModel camera = estimator::LoadCameraModel(o.calibration);
  const LinkSpec link_spec = ParseLinkSpec(o.link);
  CameraSpec camera_spec = ParseCameraSpec(o.camera);
  if (o.fps > 0) camera_spec.fps = o.fps;
  controller::ControllerParams cp;
  if (!o.controller.empty()) {
    config::Map m = config::LoadYamlFile(o.controller);
    cp = controller::ParseControllerParams(m);
  }
  estimator::EstimatorConfig estimator_config;
  if (!o.estimator.empty()) {
    config::Map m = config::LoadYamlFile(o.estimator);
    estimator_config = estimator::ParseEstimatorConfig(m);
  }
  FusedPoseParams fused_params;
  if (!o.fusion.empty()) {
    config::Map m = config::LoadYamlFile(o.fusion);
    fused_params.imu = estimator::ParseFusionConfig(m);
    const double accel = fused_params.attitude_only.accel_noise_density;
    fused_params.attitude_only = fused_params.imu;
    fused_params.attitude_only.accel_noise_density = accel;
  }
  std::vector<AttitudeLogRow> attitude_log;
  if (!o.attitude_log.empty()) {
    if (camera_spec.kind == CameraSpec::Kind::kDevice) {
      throw std::invalid_argument(
          "--attitude-log replays a recording: give a file or images "
          "camera, not a device");
    }
    attitude_log = LoadAttitudeLog(o.attitude_log);
  }
  if (o.mode == "hover") cp.landing.mode = controller::Mode::kHover;
  if (o.mode == "land") cp.landing.mode = controller::Mode::kLand;
  estimator::CameraMount mount;
  mount.p_B_C = Vec3(o.camera_offset[0], o.camera_offset[1], o.camera_offset[2]);
  cp.landing.SetCamera(camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy,
                       mount.p_B_C);
  FlightLoopParams lp = o.loop;
  lp.target_system = static_cast<std::uint8_t>(o.target_system);
  lp.target_component = static_cast<std::uint8_t>(o.target_component);
  lp.mass = cp.hover.mass;
  lp.gravity = cp.hover.gravity;
  ValidateFlightLoopParams(lp);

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
    log << "frame,t,valid,x,y,z,roll,pitch,yaw,markers,state,commanded,fused,t_vision,"
           "fusion_status,ok,vbpea_x,vbpea_y,vbpea_z,vbpea_roll,vbpea_pitch,vbpea_yaw,best_x,"
           "best_y,best_z,vbhea_x,vbhea_y,vbhea_z\n";
    log.precision(12);
  }

  estimator::FrameEstimator frame_estimator(board, camera, mount, estimator_config);
  controller::LandingController landing(cp.hover, cp.landing);
  VisionPoseSource frame_source(&frame_estimator);
  FusedPoseSource fused_source(&frame_estimator, fused_params);
  const bool fused = o.pose == "fused";
  PoseSource* pose_source = fused ? static_cast<PoseSource*>(&fused_source) : &frame_source;
  auto last_frame_estimate = [&]() -> const estimator::FrameEstimate& {
    return fused ? fused_source.last() : frame_source.last();
  };
  LandingCommandSource command_source(&landing);
  mavlink::Encoder encoder(static_cast<std::uint8_t>(o.sysid), static_cast<std::uint8_t>(o.compid));
  mavlink::Parser parser;
  const bool device = camera_spec.kind == CameraSpec::Kind::kDevice;
  const double t0 = device ? SteadySeconds() : 0.0;
  FlightLoop loop(lp, pose_source, &command_source, &encoder, t0);
  // The replay's autopilot: ATTITUDE messages from the attitude log, through the parser as on
  // the vehicle.
  mavlink::Encoder replay_autopilot(lp.target_system, lp.target_component);
  mavlink::Parser replay_parser;
  const double period = 1.0 / o.rate;

  std::cerr << "quadland-onboard: camera " << cam->Describe() << ", link "
            << (link ? link->Describe() : std::string("off")) << ", control rate " << o.rate
            << " Hz\n";

  std::uint64_t send_failures = 0;
  std::vector<double> latency_ms;  // frame in -> MAVLink command out (wall clock)
  auto send_all = [&](const std::vector<std::vector<std::uint8_t>>& frames) {
    bool command = false;
    for (const auto& f : frames) {
      const std::uint32_t id = static_cast<std::uint32_t>(f[7]) | (f[8] << 8) | (f[9] << 16);
      if (id == mavlink::SetAttitudeTarget::kId || id == mavlink::CommandLong::kId) command = true;
      if (link && !link->Send(f)) ++send_failures;
    }
    return command;
  };
  auto poll_link = [&](double t_now) {
    if (!link) return;
    std::vector<std::uint8_t> bytes;
    bool datagram = false;
    for (int i = 0; i < 64 && link->Receive(&bytes, 0, &datagram) > 0; ++i) {
      const auto frames = datagram ? parser.PushDatagram(bytes.data(), bytes.size())
                                   : parser.Push(bytes.data(), bytes.size());
      for (const auto& f : frames) loop.OnMavlink(t_now, f);
      bytes.clear();
    }
  };
  auto on_frame = [&](const CameraFrame& frame, double t_now, double wall_in) {
    poll_link(t_now);
    loop.OnFrame(frame.t, frame.image);
    const bool commanded = send_all(loop.Tick(t_now));
    if (commanded) latency_ms.push_back((SteadySeconds() - wall_in) * 1e3);
    if (log) {
      const auto& e = loop.estimate();
      const estimator::FrameEstimate& fe = last_frame_estimate();
      const bool ok = fe.ok();
      const Vec3 nan3 = Vec3::Constant(NAN);
      const Vec3 pv = ok ? Vec3(fe.vbpea.T_G_B.translation()) : nan3;
      const Euler ev = ok ? EulerFromRotation(fe.vbpea.T_G_B.linear()) : Euler{NAN, NAN, NAN};
      const Vec3 pb = ok ? fe.BestBodyPosition() : nan3;
      const Vec3 ph = fe.vbhea_imu.ok ? fe.vbhea_imu.p_G_B : nan3;
      const char* status = !fused ? "none"
                           : fused_source.last_frame_fused()
                               ? estimator::ToString(fused_source.last_status())
                               : "not_fused";
      log << frame.index << ',' << frame.t << ',' << (e.pose.valid ? 1 : 0) << ','
          << e.pose.p_G_B.x() << ',' << e.pose.p_G_B.y() << ',' << e.pose.p_G_B.z() << ','
          << e.pose.roll << ',' << e.pose.pitch << ',' << e.pose.yaw << ',' << e.markers << ','
          << controller::ToString(command_source.last().state) << ',' << (commanded ? 1 : 0) << ','
          << (e.fused ? 1 : 0) << ',' << e.t_vision << ',' << status << ',' << (ok ? 1 : 0) << ','
          << pv.x() << ',' << pv.y() << ',' << pv.z() << ',' << ev.roll << ',' << ev.pitch << ','
          << ev.yaw << ',' << pb.x() << ',' << pb.y() << ',' << pb.z() << ',' << ph.x() << ','
          << ph.y() << ',' << ph.z() << '\n';
    }
  };

  int status = 0;
  if (!device) {
    // Replay on the video's clock: ticks between frames at the control rate, then the frame.
    CameraFrame frame;
    double next_tick = 0.0;
    long n = 0;
    while (!g_stop && cam->Read(&frame)) {
      double t_now = frame.t;  // when the loop gets the frame
      const AttitudeLogRow* row = nullptr;
      if (!attitude_log.empty()) {
        if (frame.index >= static_cast<std::int64_t>(attitude_log.size())) {
          std::cerr << "quadland-onboard: " << o.camera << " has more frames than the "
                    << attitude_log.size() << " rows of the attitude log " << o.attitude_log
                    << "\n";
          status = 2;
          break;
        }
        row = &attitude_log[frame.index];
        frame.t = row->t_capture;
        t_now = row->t_deliver;
      }
      for (; next_tick < t_now - 1e-9; next_tick += period) {
        poll_link(next_tick);
        send_all(loop.Tick(next_tick));
      }
      if (row != nullptr) {
        mavlink::Attitude a;
        a.time_boot_ms = static_cast<std::uint32_t>(std::max(0.0, row->t_capture * 1e3));
        const Euler ned = SwapNedNwu(Euler{row->roll, row->pitch, 0.0});
        a.roll = static_cast<float>(ned.roll);
        a.pitch = static_cast<float>(ned.pitch);
        for (const auto& f : replay_parser.Push(replay_autopilot.Encode(a))) {
          loop.OnMavlink(row->t_capture, f);
        }
      }
      const double wall_in = SteadySeconds();
      on_frame(frame, t_now, wall_in);
      next_tick = t_now + period;
      if (o.max_frames > 0 && ++n >= o.max_frames) break;
    }
    if (cam->ended()) {
      std::cerr << "quadland-onboard: " << o.camera << " ended after " << cam->frames_read()
                << " frames\n";
      if (!attitude_log.empty() &&
          cam->frames_read() != static_cast<std::int64_t>(attitude_log.size())) {
        std::cerr << "quadland-onboard: the attitude log " << o.attitude_log << " has "
                  << attitude_log.size() << " rows for " << cam->frames_read() << " frames\n";
        status = 2;
      }
    }
  } else {
    FrameMailbox mailbox;
    std::thread capture([&] {
      CameraFrame f;
      while (!g_stop && cam->Read(&f)) mailbox.Put(f);
      mailbox.End();
    });
    double next_tick = SteadySeconds() + period;
    long n = 0;
    while (!g_stop) {
      CameraFrame frame;
      bool ended = false;
      const bool got = mailbox.Wait(next_tick - SteadySeconds(), &frame, &ended);
      const double now = SteadySeconds();
      if (got) {
        on_frame(frame, now, now);
        next_tick = now + period;
        if (o.max_frames > 0 && ++n >= o.max_frames) break;
      } else if (now >= next_tick) {
        poll_link(now);
        send_all(loop.Tick(now));
        next_tick += period;
        if (next_tick < now) next_tick = now + period;
      }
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

  const auto& s = loop.stats();
  std::fprintf(stderr,
               "quadland-onboard: %llu frames, %llu valid estimates, %llu ticks, %llu attitude "
               "targets, %llu ticks without command (stale/invalid estimate), %llu heartbeats, "
               "%llu disarm commands, %llu autopilot attitude messages, %llu send failures, "
               "%d fusion resets; "
               "parser: %llu frames, %llu bad checksums, %llu unknown ids\n",
               (unsigned long long)s.frames, (unsigned long long)s.valid_estimates,
               (unsigned long long)s.ticks, (unsigned long long)s.attitude_targets,
               (unsigned long long)s.stale_ticks, (unsigned long long)s.heartbeats,
               (unsigned long long)s.disarm_commands, (unsigned long long)s.attitude_messages,
               (unsigned long long)send_failures, fused_source.resets(),
               (unsigned long long)parser.stats().frames,
               (unsigned long long)parser.stats().bad_checksum,
               (unsigned long long)parser.stats().unknown_message);
  if (!latency_ms.empty()) {
    std::fprintf(stderr,
                 "quadland-onboard: latency frame in -> command out: median %.3f ms, p99 %.3f ms "
                 "over %zu commanded frames\n",
                 Percentile(latency_ms, 0.5), Percentile(latency_ms, 0.99), latency_ms.size());
  }
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"quadland-onboard: camera in, estimator and landing controller, MAVLink out"};
  Options o;
  app.add_option("--camera", o.camera,
                 "v4l2:DEVICE[:WxH[@FPS]], file:VIDEO or images:PATTERN (e.g. f/%04d.png)")
      ->required();
  app.add_option("--board", o.board, "marker board file (thesis Table 3.2 format)")->required();
  app.add_option("--calibration", o.calibration, "camera calibration YAML (ROS/OpenCV)")
      ->required();
  app.add_option("--link", o.link, "udp:HOST:PORT[:LOCAL_PORT], serial:DEVICE:BAUD or off")
      ->capture_default_str();
  app.add_option("--rate", o.rate, "control rate [Hz]")
      ->check(CLI::Range(1.0, 500.0))
      ->capture_default_str();
  app.add_option("--log", o.log, "CSV log, one line per frame");
  app.add_option("--controller", o.controller,
                 "controller YAML: {hover: {...}, landing: {...}} (controller/params.h)");
  app.add_option("--mode", o.mode, "land or hover (overrides the controller file)")
      ->check(CLI::IsMember({"land", "hover"}));
  app.add_option("--estimator", o.estimator,
                 "estimator YAML: {detector, vbpea, noise, track_previous_pose} (estimator.h)");
  app.add_option("--fusion", o.fusion, "fusion YAML: the keys of estimator/fusion.h");
  app.add_option("--pose", o.pose,
                 "the controller's pose: fused (PoseFusion with the autopilot's ATTITUDE/"
                 "HIGHRES_IMU) or frame (each frame's own)")
      ->check(CLI::IsMember({"fused", "frame"}))
      ->capture_default_str();
  app.add_option("--attitude-log", o.attitude_log,
                 "replay: per-frame CSV (frames.csv of quadland land --video): capture and "
                 "delivery times, attitude prior");
  app.add_option("--camera-offset", o.camera_offset, "camera centre p_B_C in B [m]: x y z")
      ->expected(3)
      ->capture_default_str();
  app.add_option("--fps", o.fps, "timestamp rate of a file or image sequence [1/s]")
      ->check(CLI::Range(0.1, 1000.0));
  app.add_option("--stale-after", o.loop.stale_after, "oldest estimate a command uses [s]")
      ->check(CLI::Range(0.001, 5.0))
      ->capture_default_str();
  app.add_option("--hover-thrust", o.loop.hover_thrust,
                 "normalised throttle that holds hover (0, 1)")
      ->check(CLI::Range(0.01, 0.99))
      ->capture_default_str();
  app.add_flag("--force-disarm", o.loop.force_disarm,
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
