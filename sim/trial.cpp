#include "sim/trial.h"

#include <chrono>
#include <cmath>
#include <optional>

#include "common/camera_model.h"
#include "estimator/board.h"
#include "flight/flight_stack.h"
#include "onboard/mavlink_bridge.h"
#include "sim/autopilot_link.h"
#include "sim/precland.h"
#include "sim/replay_recording.h"
#include "sim/trial_monitor.h"
#include "sim/trial_observers.h"
#include "sim/trial_world.h"

namespace quadland::sim {
namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

CameraModel BelievedCamera(const Scene& scene, const CameraModel& truth) {
  CameraModel c = truth;
  c.fx *= 1.0 + scene.trial.calib_focal_error;
  c.fy *= 1.0 + scene.trial.calib_focal_error;
  c.cx += scene.trial.calib_cx_error;
  c.cy += scene.trial.calib_cy_error;
  c.dist[0] += scene.trial.calib_k1_error;
  // The sensor's readout, as its datasheet gives it (no error term).
  c.readout_time = scene.camera_sim ? scene.camera_sim->readout_time : 0.0;
  return c;
}

flight::FlightConfig FlightConfigFor(const Scene& s) {
  flight::FlightConfig c = s.flight;
  c.vehicle.camera = s.vehicle.camera_mount();
  c.vehicle.gear_below_camera = s.vehicle.gear.drop;
  // The cut rule keeps the feet on the dock's top face (controller/landing.h).
  c.vehicle.gear_spread = s.vehicle.gear.spread;
  c.vehicle.foot_radius = s.vehicle.gear.foot_radius;
  c.pad = controller::Pad(
      {s.dock.centre_x - 0.5 * s.dock.size_x, s.dock.centre_y - 0.5 * s.dock.size_y},
      {s.dock.centre_x + 0.5 * s.dock.size_x, s.dock.centre_y + 0.5 * s.dock.size_y});
  c.stack.control_rate = s.trial.control_rate;
  c.stack.imu_rate = s.vehicle.imu.rate_hz;
  return c;
}

TrialRun RunTrial(const SampledScene& sampled, std::uint64_t seed, const TrialOptions& options) {
  const Scene& scene = sampled.scene;
  const auto t_wall0 = Clock::now();
  TrialRun run;
  run.result.seed = seed;
  for (const auto& [path, value] : sampled.sampled) run.result.sampled[path] = value;

  const CameraModel camera = LoadCameraModel(scene.camera_path);
  // What the flight code is told (with the scene's calibration error).
  const CameraModel believed = BelievedCamera(scene, camera);
  const estimator::Board board = estimator::LoadBoard(scene.board_path);
  TrialWorld world(scene, seed, camera, board);
  const flight::FlightConfig flight_config = FlightConfigFor(scene);
  flight::FlightStack stack(board, believed, flight_config);
  const controller::HoverParams& hover = flight_config.controller.hover;
  // The autopilot's own precision landing, fed LANDING_TARGET by the bridge, or none (thesis).
  std::optional<PrecLandAutopilot> precland;
  if (scene.trial.landing_control == LandingControl::kAutopilotPrecland) {
    precland.emplace(scene.precland, hover.mass, hover.gravity, scene.vehicle.barometer.datum,
                     flight_config.controller.landing.target_yaw, scene.vehicle.gnss, seed);
  }
  onboard::BridgeParams bridge_params;
  bridge_params.hover_thrust = scene.trial.hover_throttle;
  if (precland) bridge_params.output = onboard::OutputMode::kLandingTarget;
  onboard::MavlinkBridge bridge(bridge_params, &stack, 0.0);
  TrialMonitor monitor(scene);

  TraceWriter trace(options.trace_csv, scene.dock.motion.moving());
  const double fps = scene.camera_sim.value_or(CameraSimParams{}).rate;
  VideoWriter video(options.video_path, fps, camera.width, camera.height);
  std::optional<ReplayRecorder> replay;
  if (!options.replay_dir.empty()) {
    replay.emplace(options.replay_dir, sampled, flight_config, believed, scene.trial.hover_throttle,
                   fps);
  }
  controller::Trpy initial_setpoint;  // what holds the vehicle at rest at the start
  initial_setpoint.roll = world.initial_attitude().roll;
  initial_setpoint.pitch = world.initial_attitude().pitch;
  initial_setpoint.thrust = world.initial_thrust();
  AutopilotLinkParams link_params;
  link_params.mode = scene.trial.flight_link;
  link_params.hover_thrust = hover.mass * hover.gravity;
  link_params.throttle_scale = link_params.hover_thrust / scene.trial.hover_throttle;
  link_params.offboard_timeout = scene.trial.offboard_timeout;
  link_params.failsafe_land_after = scene.trial.failsafe_land_after;
  link_params.failsafe_descent_speed = scene.trial.failsafe_descent_speed;
  link_params.link_loss = scene.faults.InEffect().link_loss;
  AutopilotLink link(link_params, &bridge, initial_setpoint, replay ? &*replay : nullptr);
  if (precland) link.SetLandingTargetSink([&](const auto& m) { precland->OnLandingTarget(m); });

  const double dt = world.dt();
  bool landed = false;
  const std::int64_t n_steps = static_cast<std::int64_t>(std::ceil(scene.duration / dt));
  TrialTiming& timing = run.timing;
  timing.setup = Since(t_wall0);
  for (std::int64_t k = 0; k < n_steps && !monitor.ended(); ++k) {
    const double t = k * dt;

    auto t0 = Clock::now();
    world.Capture(t);
    timing.render += Since(t0);

    for (DeliveredFrame& f : world.Deliver(t)) {
      t0 = Clock::now();
      link.SendFrame(t, f.event);
      timing.estimator += Since(t0);
      video.Write(f.event, stack.last_frame(),
                  controller::ToString(stack.last_step().landing.state), world.state().p_G_B.z());
    }

    t0 = Clock::now();
    if (const auto s = world.SampleImu(t)) link.SendSensors(*s, t);
    if (const auto s = world.SampleAltitude(t)) {
      link.SendAltitude(*s, t);
      if (precland) precland->OnAltitude(*s);
    }
    // The navigation stream the board-motion estimate and the blind velocity hold need (the
    // precision landing sends its own).
    if ((flight_config.board_motion.enabled || flight_config.stack.blind_gnss) && !precland) {
      if (const auto s = world.SampleGnss(t)) link.SendNavigation(*s, t);
    }
    timing.fusion += Since(t0);

    if (bridge.StepDue(t)) {
      t0 = Clock::now();
      link.Tick(t);
      const flight::StepRecord& r = stack.last_step();
      if (precland) {
        const VehicleState& st = world.state();
        precland->Step(t, {st.p_G_B, st.v_G}, world.autopilot().estimate);
        link.SendLocalPosition(precland->LocalPosition(), t);
        monitor.OnControl(t, controller::LandingOutputs{}, precland->armed());
      } else {
        monitor.OnControl(t, r.landing, link.armed());
      }
      timing.controller += Since(t0);
      trace.Write(world.state(), world.autopilot(), r, world.deck());
    }

    t0 = Clock::now();
    const RotorSpeeds omega =
        precland ? world.AutopilotStep(t, dt, precland->command(), precland->armed())
                 : world.AutopilotStep(t, dt, link.Command(t), link.armed());
    timing.autopilot += Since(t0);
    t0 = Clock::now();
    world.Physics(dt, omega);
    timing.physics += Since(t0);

    monitor.AfterStep(t, dt, world.state(), world.v_before(), world.deck());
    if (monitor.gear_contact() != landed) {
      landed = monitor.gear_contact();
      link.SendLanded(t + dt, landed);
      if (precland) precland->OnLanded(landed);
    }
  }

  trace.Finish();
  if (replay) replay->Finish();
  monitor.Finish(world.state(), world.deck(), &run);
  if (precland) run.final_state = ToString(precland->state());
  run.result.frames_used = stack.frames_used();
  run.result.stale_frames = stack.stale_frames();
  run.result.camera_clock_steps = stack.clock_steps();
  run.result.autopilot_failsafe = link.failsafe();
  timing.total = Since(t_wall0);
  return run;
}

TrialResult RunLandingTrial(const std::string& scene_path, std::uint64_t seed) {
  return RunTrial(LoadSampledScene(scene_path, seed), seed, {}).result;
}

}  // namespace quadland::sim
