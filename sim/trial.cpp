#include "sim/trial.h"

#include <chrono>
#include <cmath>
#include <deque>
#include <fstream>
#include <iomanip>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/rng.h"
#include "controller/landing.h"
#include "estimator/board.h"
#include "estimator/camera_model.h"
#include "estimator/estimator.h"
#include "estimator/fusion.h"
#include "sim/autopilot.h"
#include "sim/camera_sim.h"
#include "sim/dynamics.h"
#include "sim/imu.h"
#include "sim/renderer.h"
#include "sim/replay_recording.h"
#include "sim/wind.h"

namespace quadland::sim {
namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// A frame captured and on its way to the estimator (latency).
struct PendingFrame {
  double t_capture = 0;  // [s]
  double t_deliver = 0;  // [s]
  cv::Mat image;
  Euler attitude_prior;  // the autopilot's attitude estimate at capture [rad]
};

bool InIntervals(double t, const std::vector<std::pair<double, double>>& ivs) {
  for (const auto& [a, b] : ivs) {
    if (t >= a && t < b) return true;
  }
  return false;
}

// Rotor speed that holds U1 = m g level.
RotorSpeeds HoverOmega(const VehicleParams& v, double g) {
  const double w = std::sqrt(v.mass * g / (4.0 * v.rotors.b));
  return {w, w, w, w};
}

// The controller's view of the vehicle's geometry and camera comes from the same assets the
// onboard configuration would be written from.
controller::ControllerParams ControllerFor(const Scene& s, const estimator::CameraModel& cam) {
  controller::ControllerParams c = s.controller;
  c.landing.SetCamera(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, s.vehicle.p_B_C);
  c.landing.gear_below_camera = s.vehicle.gear.drop;
  // The cut rule keeps the feet on the dock's top face (controller/landing.h).
  c.landing.SetGear(s.vehicle.gear.spread, s.vehicle.gear.foot_radius);
  c.landing.SetPad({s.dock.centre_x - 0.5 * s.dock.size_x, s.dock.centre_y - 0.5 * s.dock.size_y},
                   {s.dock.centre_x + 0.5 * s.dock.size_x, s.dock.centre_y + 0.5 * s.dock.size_y});
  return c;
}

class TraceWriter {
 public:
  explicit TraceWriter(const std::string& path) {
    if (path.empty()) return;
    out_.open(path);
    if (!out_) throw std::runtime_error("cannot write " + path);
    out_ << std::setprecision(9);
    out_ << "t,x,y,z,roll,pitch,yaw,vx,vy,vz,est_valid,est_x,est_y,est_z,est_yaw,est_sigma,"
            "vbpea_x,vbpea_y,vbpea_z,vbhea_x,vbhea_y,vbhea_z,cmd_thrust,cmd_roll,cmd_pitch,"
            "cmd_yaw_rate,ap_roll_est,ap_pitch_est,state,z_d,stable,centered,image_slow,"
            "height_ok,yaw_ok,motors_on,frames_used,in_contact,ref_u,ref_v,image_speed,est_vx,est_"
            "vy,est_vz,prior_bias_roll,prior_bias_pitch,ap_pitch_bias\n";
  }
  bool enabled() const { return out_.is_open(); }
  std::ofstream& out() { return out_; }

 private:
  std::ofstream out_;
};

}  // namespace

TrialRun RunTrial(const SampledScene& sampled, std::uint64_t seed, const TrialOptions& options) {
  const Scene& scene = sampled.scene;
  const auto t_wall0 = Clock::now();
  TrialRun run;
  TrialResult& res = run.result;
  res.seed = seed;
  for (const auto& [path, value] : sampled.sampled) res.sampled[path] = value;

  const estimator::CameraModel camera = estimator::LoadCameraModel(scene.camera_path);
  estimator::CameraModel believed = camera;  // what the flight code is told (calibration error)
  believed.fx *= 1.0 + scene.trial.calib_focal_error;
  believed.fy *= 1.0 + scene.trial.calib_focal_error;
  believed.cx += scene.trial.calib_cx_error;
  believed.cy += scene.trial.calib_cy_error;
  believed.dist[0] += scene.trial.calib_k1_error;
  const estimator::Board board = estimator::LoadBoard(scene.board_path);
  estimator::Board drawn_board = board;
  if (scene.faults.board_absent) drawn_board.markers.clear();

  const double dt = scene.dt();
  const double g = scene.physics.gravity;
  VehicleSim vehicle(scene.vehicle, scene.World());
  InitialState init = scene.Initial();
  init.omega = HoverOmega(scene.vehicle, g);
  vehicle.SetState(init);

  Autopilot autopilot(scene.vehicle.autopilot, scene.vehicle.rotors, scene.vehicle.inertia, seed);
  Imu imu(scene.vehicle.imu, seed);
  Wind wind(scene.wind, seed);
  CameraSimParams cam_params = scene.camera_sim.value_or(CameraSimParams{});
  // One camera simulation per thread, reset for each trial: a sweep worker runs its trials in
  // sequence, and a new OSMesa renderer costs ~54 ms and ~280 KiB that a reset does not
  // (sim/renderer.h Reset: images identical to a new renderer's).
  thread_local std::unique_ptr<CameraSim> cached_camera_sim;
  if (cached_camera_sim) {
    cached_camera_sim->Reset(cam_params, camera, drawn_board, scene.dock, seed);
  } else {
    cached_camera_sim =
        std::make_unique<CameraSim>(cam_params, camera, drawn_board, scene.dock, seed);
    // Warm-up: llvmpipe compiles its shaders on the first draw (~50 ms). Done here it counts
    // as setup, as it does once per sweep worker; the reset makes the trial's images those of
    // a fresh camera simulation.
    cv::Mat warm_up;
    const Pose T_G_C_warm = MakePose(DownwardCameraRotation(), Vec3(0.0, 0.0, 1.0));
    cached_camera_sim->Expose(0, T_G_C_warm, T_G_C_warm, &warm_up);
    cached_camera_sim->Reset(cam_params, camera, drawn_board, scene.dock, seed);
  }
  CameraSim& camera_sim = *cached_camera_sim;

  estimator::CameraMount mount;
  mount.p_B_C = scene.vehicle.p_B_C;
  estimator::FrameEstimator frame_estimator(board, believed, mount, scene.estimator);
  estimator::PoseFusion fusion(scene.fusion);
  estimator::AttitudeFilter attitude_filter(scene.estimator.attitude_filter);
  const controller::ControllerParams ctl_params = ControllerFor(scene, believed);
  controller::LandingController controller(ctl_params.hover, ctl_params.landing);

  run.hover_mode = ctl_params.landing.mode == controller::Mode::kHover;
  TraceWriter trace(options.trace_csv);
  cv::VideoWriter video;
  if (!options.video_path.empty()) {
    video.open(options.video_path, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), cam_params.rate,
               cv::Size(camera.width, camera.height), true);
    if (!video.isOpened()) throw std::runtime_error("cannot write video " + options.video_path);
  }
  std::optional<ReplayRecorder> replay;
  if (!options.replay_dir.empty()) {
    replay.emplace(options.replay_dir, believed, scene.vehicle.p_B_C, scene.board_path,
                   cam_params.rate);
  }

  std::deque<PendingFrame> pending;
  std::int64_t next_frame = 0;         // index of the next frame to expose
  std::optional<Pose> exposure_start;  // T_G_C at the start of the current exposure
  const double control_period = 1.0 / scene.trial.control_rate;
  double next_control = 0.0;
  double last_imu_t = -1.0;
  double t_detection = -std::numeric_limits<double>::infinity();
  std::optional<Eigen::Vector2d> ref_pixel;
  estimator::FrameEstimate last_estimate;
  controller::LandingOutputs ctl_out;
  controller::Trpy trpy;
  trpy.thrust = scene.vehicle.mass * g;
  bool motors_on = true;
  double contact_time = 0.0;  // [s] continuous gear contact so far
  bool had_contact = false;
  double t_cut = -1.0;       // [s] motors cut
  double rest_since = -1.0;  // [s] at rest since
  double abort_since = -1.0;
  Vec3 v_before_G = init.v_G;  // [m/s] velocity before the current step (contact speed)
  std::int64_t frames_used = 0;
  const std::int64_t n_steps = static_cast<std::int64_t>(std::ceil(scene.duration / dt));
  std::string end_reason = "time limit";
  bool ended = false;
  bool crashed_in_flight = false;

  run.timing.setup = Since(t_wall0);
  for (std::int64_t k = 0; k < n_steps && !ended; ++k) {
    const double t = k * dt;
    const VehicleState& st = vehicle.state();

    // Camera capture: render what the camera sees now; deliver after the latency.
    auto t0 = Clock::now();
    const Pose T_G_B = MakePose(st.R_G_B, st.p_G_B);
    if (!exposure_start && t + 1e-12 >= camera_sim.ExposureStart(next_frame)) {
      exposure_start = CameraPoseInG(T_G_B, scene.vehicle.p_B_C);
    }
    if (exposure_start && t + 1e-12 >= camera_sim.ExposureEnd(next_frame)) {
      const std::int64_t kf = next_frame++;
      const double t_start = camera_sim.ExposureStart(kf);
      if (t_start < scene.faults.camera_dead_after && !camera_sim.Dropped(kf)) {
        PendingFrame f;
        // Rendered straight into the frame's own image (no copy).
        camera_sim.Expose(kf, *exposure_start, CameraPoseInG(T_G_B, scene.vehicle.p_B_C), &f.image);
        // Timestamp: the middle of the exposure, where the blurred image is centred.
        f.t_capture = 0.5 * (t_start + camera_sim.ExposureEnd(kf));
        f.t_deliver = camera_sim.DeliveryTime(kf) + scene.trial.estimator_delay;
        if (InIntervals(f.t_capture, scene.faults.board_hidden)) {
          // Occluded view: the frame arrives but shows nothing to detect.
          f.image.setTo(cv::Scalar(cv::mean(f.image)[0]));
        }
        f.attitude_prior = attitude_filter.initialized() ? attitude_filter.attitude()
                                                         : autopilot.output().estimate;
        pending.push_back(std::move(f));
      }
      exposure_start.reset();
    }
    run.timing.render += Since(t0);

    // Frames reaching the estimator.
    while (!pending.empty() && pending.front().t_deliver <= t) {
      PendingFrame f = std::move(pending.front());
      pending.pop_front();
      t0 = Clock::now();
      Euler prior = f.attitude_prior;
      prior.yaw = 0.0;
      last_estimate = frame_estimator.Process(f.image, prior);
      run.timing.estimator += Since(t0);
      if (last_estimate.ok()) {
        ++frames_used;
        t_detection = f.t_capture;
        if (last_estimate.reference) {
          ref_pixel = last_estimate.reference->pixel;
        } else {
          ref_pixel.reset();
        }
        t0 = Clock::now();
        fusion.UpdateVision(frame_estimator.Measurement(last_estimate, f.t_capture));
        run.timing.fusion += Since(t0);
      }
      if (video.isOpened()) {
        cv::Mat bgr;
        cv::cvtColor(f.image, bgr, cv::COLOR_GRAY2BGR);
        for (const auto& m : last_estimate.detections.markers) {
          for (int i = 0; i < 4; ++i) {
            cv::line(bgr, m.corners[i], m.corners[(i + 1) % 4], cv::Scalar(0, 255, 0), 1,
                     cv::LINE_AA);
          }
          cv::putText(bgr, std::to_string(m.id), m.corners[0], cv::FONT_HERSHEY_SIMPLEX, 0.4,
                      cv::Scalar(0, 0, 255), 1);
        }
        std::ostringstream label;
        label << std::fixed << std::setprecision(2) << "t " << f.t_capture << " s  "
              << controller::ToString(ctl_out.state) << "  z " << st.p_G_B.z();
        cv::putText(bgr, label.str(), cv::Point(8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                    cv::Scalar(0, 255, 255), 1);
        video.write(bgr);
      }
      if (replay) {
        replay->Write(f.image, f.t_capture, f.t_deliver, prior, last_estimate, fusion.state());
      }
    }

    // IMU into the fusion's prediction.
    t0 = Clock::now();
    if (auto s = imu.Step(t, dt, st.w_B, st.f_B)) {
      estimator::ImuSample in;
      in.gyro_B = s->gyro_B;
      in.accel_B = s->accel_B;
      // The autopilot's attitude through the gyro filter (estimator/attitude_filter.h), less the
      // estimator's prior-bias estimate (the same correction the vision prior gets).
      const double imu_dt = last_imu_t < 0 ? 1.0 / scene.vehicle.imu.rate_hz : s->t - last_imu_t;
      attitude_filter.Step(imu_dt, s->gyro_B, autopilot.output().estimate);
      const Euler attitude = frame_estimator.CorrectedAttitude(attitude_filter.attitude());
      in.roll = attitude.roll;
      in.pitch = attitude.pitch;
      fusion.Predict(s->t, imu_dt, in);
      last_imu_t = s->t;
    }
    run.timing.fusion += Since(t0);

    // Controller.
    if (t + 1e-12 >= next_control) {
      next_control += control_period;
      t0 = Clock::now();
      controller::LandingInputs in;
      const estimator::FusionState& fs = fusion.state();
      in.pose.valid = fs.initialized;
      in.pose.t = fusion.time();
      in.pose.p_G_B = fs.p_G_B;
      in.pose.has_velocity = fs.initialized;
      in.pose.v_G_B = fs.v_G;
      in.pose.roll = fs.roll;
      in.pose.pitch = fs.pitch;
      in.pose.yaw = fs.yaw;
      in.t_detection = t_detection;
      // Conditions (b) and (c) use the reference point's pixel in the latest detection (Eq. 3.11
      // over consecutive detections); a frame without it falls back to the projection of the
      // reference point through the fused pose (Eq. 2.31), inside the controller.
      in.has_ref_pixel = ref_pixel.has_value();
      if (ref_pixel) in.ref_pixel = *ref_pixel;
      // The gear's contact switch: a land detector the real vehicle would have too.
      in.touchdown_detected = contact_time >= 0.05;
      ctl_out = controller.Step(t, control_period, in);
      trpy = ctl_out.trpy;
      // The autopilot holds its own estimate at the command; shift the command by that
      // estimate's error as the filter sees it (estimator/attitude_filter.h).
      const Euler offset = attitude_filter.AutopilotCommandOffset();
      trpy.roll += offset.roll;
      trpy.pitch += offset.pitch;
      if (motors_on && !ctl_out.motors_on) t_cut = t;
      motors_on = ctl_out.motors_on;
      run.timing.controller += Since(t0);
      if (trace.enabled()) {
        const Euler e = EulerFromRotation(st.R_G_B);
        auto& o = trace.out();
        o << t << ',' << st.p_G_B.x() << ',' << st.p_G_B.y() << ',' << st.p_G_B.z() << ',' << e.roll
          << ',' << e.pitch << ',' << e.yaw << ',' << st.v_G.x() << ',' << st.v_G.y() << ','
          << st.v_G.z() << ',' << (fs.initialized ? 1 : 0) << ',' << fs.p_G_B.x() << ','
          << fs.p_G_B.y() << ',' << fs.p_G_B.z() << ',' << fs.yaw << ',' << fs.PositionSigma();
        const Vec3 nan3 = Vec3::Constant(NAN);
        const Vec3 pp =
            last_estimate.vbpea.ok ? Vec3(last_estimate.vbpea.T_G_B.translation()) : nan3;
        const Vec3 ph = last_estimate.vbhea_imu.ok      ? last_estimate.vbhea_imu.p_G_B
                        : last_estimate.vbhea_thesis.ok ? last_estimate.vbhea_thesis.p_G_B
                                                        : nan3;
        o << ',' << pp.x() << ',' << pp.y() << ',' << pp.z() << ',' << ph.x() << ',' << ph.y()
          << ',' << ph.z() << ',' << trpy.thrust << ',' << trpy.roll << ',' << trpy.pitch << ','
          << trpy.yaw_rate << ',' << autopilot.output().estimate.roll << ','
          << autopilot.output().estimate.pitch << ',' << controller::ToString(ctl_out.state) << ','
          << ctl_out.target.p_G_d.z() << ',' << ctl_out.conditions.stable << ','
          << ctl_out.conditions.centered << ',' << ctl_out.conditions.image_slow << ','
          << ctl_out.conditions.height_ok << ',' << ctl_out.conditions.yaw_ok << ',' << motors_on
          << ',' << frames_used << ',' << st.in_contact << ',' << (ref_pixel ? ref_pixel->x() : NAN)
          << ',' << (ref_pixel ? ref_pixel->y() : NAN) << ',' << ctl_out.conditions.image_speed
          << ',' << fs.v_G.x() << ',' << fs.v_G.y() << ',' << fs.v_G.z() << ','
          << frame_estimator.prior_bias_roll() << ',' << frame_estimator.prior_bias_pitch() << ','
          << autopilot.output().pitch_bias << '\n';
      }
    }

    // Autopilot and physics.
    t0 = Clock::now();
    RotorSpeeds omega_cmd{0, 0, 0, 0};
    if (motors_on) {
      TrpyCommand cmd;
      cmd.thrust = trpy.thrust;
      cmd.roll = trpy.roll;
      cmd.pitch = trpy.pitch;
      cmd.yaw_rate = trpy.yaw_rate;
      omega_cmd = autopilot.Step(t, dt, cmd, st.R_G_B, st.w_B).omega;
    }
    run.timing.autopilot += Since(t0);
    t0 = Clock::now();
    const double height = std::max(0.0, st.p_G_B.z() + scene.dock.height);
    const Vec3 wind_G = wind.Step(dt, height);
    // The wind acts through the same linear drag as the airspeed: F = c (w - v); VehicleSim
    // applies -c v itself, so the wind adds c w.
    const Vec3 f_wind_G = scene.vehicle.linear_drag * wind_G;
    v_before_G = st.v_G;
    vehicle.Step(dt, omega_cmd, f_wind_G);
    run.timing.physics += Since(t0);

    // Monitors.
    const VehicleState& now = vehicle.state();
    const double tilt = TiltAngle(now.R_G_B);
    res.max_tilt_rad = std::max(res.max_tilt_rad, tilt);
    if (now.in_contact) {
      contact_time += dt;
      if (!had_contact) {
        had_contact = true;
        res.v_vertical_contact_mps = -v_before_G.z();
        res.v_horizontal_contact_mps = v_before_G.head<2>().norm();
      }
    } else {
      contact_time = 0.0;
    }
    if (!had_contact && tilt > scene.trial.max_flight_tilt) {
      crashed_in_flight = true;
      end_reason = "tilt over the flight limit";
      ended = true;
    }
    if (!motors_on) {
      const bool at_rest = now.v_G.norm() < scene.trial.rest_speed && now.w_B.norm() < 0.1;
      if (at_rest) {
        if (rest_since < 0) rest_since = t;
      } else {
        rest_since = -1.0;
      }
      if (rest_since >= 0 && t - rest_since >= scene.trial.rest_time) {
        end_reason = "at rest after the cut";
        ended = true;
      } else if (t - t_cut >= scene.trial.settle_timeout) {
        end_reason = "settle timeout after the cut";
        ended = true;
      }
    }
    if (run.hover_mode && ctl_out.state == controller::LandingState::kAlign &&
        t - ctl_out.state_entry_t >= scene.trial.hover_settle) {
      const Vec3 err = (now.p_G_B - ctl_out.target.p_G_d).cwiseAbs();
      run.hover_max_abs_error = run.hover_max_abs_error.cwiseMax(err);
      run.hover_time += dt;
    }
    if (ctl_out.state == controller::LandingState::kAbortHover) {
      if (abort_since < 0) abort_since = t;
      if (t - abort_since >= 2.0) {
        end_reason = "failsafe: hover (last resort)";
        ended = true;
      }
    }
    run.timing.simulated = t + dt;
  }

  // Outcome.
  const VehicleState& fin = vehicle.state();
  res.frames_used = frames_used;
  const double rest_tilt = TiltAngle(fin.R_G_B);
  const bool cut = !motors_on;
  if (crashed_in_flight) {
    res.outcome = Outcome::kCrash;
  } else if (ctl_out.state == controller::LandingState::kAbortHover) {
    res.outcome = Outcome::kAbortedBoardLost;
  } else if (!cut) {
    res.outcome = Outcome::kTimeout;
  } else {
    res.touchdown_xy_G_m = std::array<double, 2>{fin.p_G_B.x(), fin.p_G_B.y()};
    res.touchdown_error_m = fin.p_G_B.head<2>().norm();
    res.yaw_error_rad = WrapAngle(EulerFromRotation(fin.R_G_B).yaw - ctl_params.landing.target_yaw);
    res.time_to_land_s = t_cut;
    const bool fast = res.v_vertical_contact_mps.value_or(0.0) > scene.trial.max_contact_speed;
    const double half_x = 0.5 * scene.dock.size_x, half_y = 0.5 * scene.dock.size_y;
    const bool on_dock = std::abs(fin.p_G_B.x() - scene.dock.centre_x) <= half_x &&
                         std::abs(fin.p_G_B.y() - scene.dock.centre_y) <= half_y &&
                         fin.p_G_B.z() > -0.5 * scene.dock.height;
    if (fast || rest_tilt > scene.trial.max_rest_tilt) {
      res.outcome = Outcome::kCrash;
    } else if (on_dock && *res.touchdown_error_m <= scene.trial.target_tolerance) {
      res.outcome = Outcome::kLandedOnTarget;
    } else {
      res.outcome = Outcome::kLandedOffTarget;
    }
  }
  run.hover_ok = run.hover_mode && run.hover_time > 0 &&
                 run.hover_max_abs_error.maxCoeff() <= scene.trial.hover_tolerance;
  run.final_state = controller::ToString(ctl_out.state);
  run.end_reason = end_reason;
  run.timing.total = Since(t_wall0);
  return run;
}

TrialResult RunLandingTrial(const std::string& scene_path, std::uint64_t seed) {
  return RunTrial(LoadSampledScene(scene_path, seed), seed, {}).result;
}

}  // namespace quadland::sim
