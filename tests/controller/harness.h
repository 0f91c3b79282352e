// Test-only closed-loop harness for the controller: a point-mass vehicle with a second-order
// attitude lag standing in for the autopilot (SPEC §4: rise ~250 ms, ~20 % overshoot, constant
// pitch drift), first-order thrust and yaw-rate lags, linear drag, constant wind force, and a
// camera that delivers noisy pose fixes at 15 fps with latency. Eigen only; no Bullet, no
// OpenCV: this checks the control logic, the real trial runner checks the full loop.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "common/geometry.h"
#include "common/rng.h"
#include "controller/landing.h"

namespace quadland::controller::harness {

struct PlantConfig {
  double mass = 1.0;                // [kg] true mass
  double gravity = 9.81;            // [m/s^2]
  double att_wn = 7.0;              // [rad/s] attitude loop natural frequency
  double att_zeta = 0.45;           // attitude loop damping (overshoot ~20 %)
  double pitch_drift = 0.02;        // [rad] autopilot pitch bias at t = 0
  double pitch_drift_rate = 0.0;    // [rad/s] its growth (SPEC autopilot: 0.0005 rad/s)
  double pitch_drift_limit = 0.03;  // [rad] bound on |bias| when it grows
  double roll_drift = 0.0;          // [rad]
  double att_noise = 0.003;         // [rad] white noise on the attitude target (per ms sample)
  double motor_tau = 0.03;          // [s] thrust lag
  double yaw_tau = 0.1;             // [s] yaw-rate lag
  double drag = 0.1;                // [N s/m]
  Vec3 wind_force = Vec3::Zero();   // [N] in G
  double thrust_gain = 1.0;         // actual/commanded thrust (thrust model error)
};

struct CameraConfig {
  double period = 1.0 / 15.0;     // [s]
  double latency = 0.08;          // [s] capture to delivery
  double noise_xy_per_m = 0.003;  // [m/m] position noise std per metre of camera height
  double noise_z_per_m = 0.01;    // [m/m]
  double noise_yaw = 0.005;       // [rad]
  double pixel_noise = 0.5;       // [px] on the reference pixel
  bool provide_velocity = false;  // give the controller a (noisy) velocity too
  bool provide_pixel = true;      // give the reference pixel (else the controller projects)
  // Board detected at capture time t? (in addition to the geometric visibility).
  std::function<bool(double)> board_shown = [](double) { return true; };
};

struct RunConfig {
  Vec3 p0 = Vec3(0.0, 0.0, 1.5);  // [m] initial CM position in G
  double yaw0 = 0.0;              // [rad]
  double t_max = 90.0;            // [s]
  double physics_dt = 0.001;      // [s]
  double control_dt = 0.02;       // [s]
  std::uint64_t seed = 1;
  bool touchdown_detector = true;  // feed touchdown_detected after contact
};

struct Transition {
  double t;
  LandingState state;
  std::string reason;
};

struct Sample {
  double t;
  LandingState state;
  Vec3 p;           // truth [m]
  Vec3 v;           // truth [m/s]
  double z_d;       // [m]
  double gear_est;  // [m]
  Trpy cmd;
  DescentConditions cond;
};

struct RunResult {
  std::vector<Sample> trace;            // one per control step
  std::vector<Transition> transitions;  // every state entered, in order
  LandingState final_state = LandingState::kAcquire;
  bool contact = false;                  // the gear reached the surface
  double t_contact = NAN;                // [s]
  Vec3 p_contact = Vec3::Constant(NAN);  // [m] CM at contact
  double xy_error = NAN;                 // [m] horizontal distance CM-to-reference point at contact
  double vz_contact = NAN;               // [m/s] vertical speed at contact (negative = down)
  double vh_contact = NAN;               // [m/s] horizontal speed at contact
  double motors_cut_t = NAN;             // [s]
  double max_tilt = 0.0;                 // [rad] over the flight
  double max_hold_error = 0.0;           // [m] max |p - p_d| after hold_from (hover tests)
  double max_hold_error_z = 0.0;         // [m]
  int retries_used = 0;
  bool all_finite = true;
  bool within_limits = true;
  double t_end = 0.0;
};

inline bool Visited(const RunResult& r, LandingState s) {
  return std::any_of(r.transitions.begin(), r.transitions.end(),
                     [&](const Transition& x) { return x.state == s; });
}

// Runs the closed loop. hold_from: time after which max_hold_error is measured against the
// controller's target (hover tests).
inline RunResult RunFlight(const ControllerParams& params, const PlantConfig& plant,
                           const CameraConfig& cam, const RunConfig& run, double hold_from = 1e9) {
  LandingParams L;  // the default vehicle, no pad, the default camera
  L.tuning = params.landing;
  LandingController ctl(params.hover, L);
  Rng att_rng(run.seed, Stream::kAutopilot);
  Rng cam_rng(run.seed, Stream::kCamera);

  // Truth.
  Vec3 p = run.p0, v = Vec3::Zero();
  double roll = 0, pitch = 0, roll_rate = 0, pitch_rate = 0, yaw = run.yaw0, yaw_rate = 0;
  double thrust = plant.mass * plant.gravity;  // start in hover
  bool motors = true;

  // Camera pipeline: fixes captured at t_c are delivered at t_c + latency.
  struct Fix {
    double t_capture;
    PoseEstimate pose;
    bool detected;
    Eigen::Vector2d pixel;
  };
  std::vector<Fix> in_flight;
  double next_capture = 0.0;
  LandingInputs inputs;
  Trpy cmd;
  cmd.thrust = thrust;
  RunResult res;
  LandingState last_state = ctl.state();
  res.transitions.push_back({0.0, last_state, "start"});

  const Mat3 R_B_C = DownwardCameraRotation();
  // Pixel of a point of G through the true pose; false when behind the camera.
  auto project_truth = [&](const Vec3& p_G, Eigen::Vector2d* px) {
    const Mat3 R_G_B = RotationFromEuler({roll, pitch, yaw});
    const Vec3 p_cam = p + R_G_B * L.vehicle.camera.p_B_C;
    const Vec3 p_C = (R_G_B * R_B_C).transpose() * (p_G - p_cam);
    if (p_C.z() < 0.02) return false;
    *px = L.camera.ProjectPinhole(p_C);
    return true;
  };
  auto in_image = [&](const Eigen::Vector2d& px) {
    return px.x() >= 0 && px.x() <= L.camera.width - 1 && px.y() >= 0 &&
           px.y() <= L.camera.height - 1;
  };
  // The board is detected when the centre of any marker of the SPEC §3.1 default board is in
  // the image (the estimator needs one marker); the reference pixel may lie outside.
  const Vec3 marker_centres[] = {Vec3(0.1525, 0.0545, 0), Vec3(0, 0.094, 0), Vec3(0.028, 0, 0),
                                 Vec3(-0.028, 0, 0)};
  auto detect = [&](Eigen::Vector2d* ref_px) {
    if (!project_truth(Vec3::Zero(), ref_px)) return false;
    for (const Vec3& c : marker_centres) {
      Eigen::Vector2d px;
      if (project_truth(c, &px) && in_image(px)) return true;
    }
    return false;
  };

  const int control_every = std::max(1, int(std::lround(run.control_dt / run.physics_dt)));
  const int n_steps = int(run.t_max / run.physics_dt);
  for (int k = 0; k <= n_steps; ++k) {
    const double t = k * run.physics_dt;
    // Camera capture.
    if (t + 1e-12 >= next_capture) {
      next_capture += cam.period;
      Fix f;
      f.t_capture = t;
      Eigen::Vector2d px;
      f.detected = cam.board_shown(t) && detect(&px);
      if (f.detected) {
        const double h_cam = std::max(0.05, p.z() - 0.05);
        f.pose.valid = true;
        f.pose.t = t;
        f.pose.p_G_B = p + Vec3(cam_rng.Normal(0, cam.noise_xy_per_m * h_cam),
                                cam_rng.Normal(0, cam.noise_xy_per_m * h_cam),
                                cam_rng.Normal(0, cam.noise_z_per_m * h_cam));
        f.pose.yaw = WrapAngle(yaw + cam_rng.Normal(0, cam.noise_yaw));
        f.pose.roll = roll;  // IMU attitude
        f.pose.pitch = pitch;
        if (cam.provide_velocity) {
          f.pose.has_velocity = true;
          f.pose.v_G_B =
              v + Vec3(cam_rng.Normal(0, 0.02), cam_rng.Normal(0, 0.02), cam_rng.Normal(0, 0.02));
        }
        f.pixel = px + Eigen::Vector2d(cam_rng.Normal(0, cam.pixel_noise),
                                       cam_rng.Normal(0, cam.pixel_noise));
        in_flight.push_back(f);
      }
    }
    // Deliveries.
    while (!in_flight.empty() && in_flight.front().t_capture + cam.latency <= t + 1e-12) {
      const Fix& f = in_flight.front();
      inputs.pose = f.pose;
      inputs.t_detection = f.t_capture;
      inputs.has_ref_pixel = cam.provide_pixel;
      inputs.ref_pixel = f.pixel;
      in_flight.erase(in_flight.begin());
    }
    // Control.
    if (k % control_every == 0) {
      const LandingOutputs out = ctl.Step(t, run.control_dt, inputs);
      cmd = out.trpy;
      if (!(std::isfinite(cmd.thrust) && std::isfinite(cmd.roll) && std::isfinite(cmd.pitch) &&
            std::isfinite(cmd.yaw_rate))) {
        res.all_finite = false;
      }
      const HoverParams& H = params.hover;
      if (std::abs(cmd.roll) > H.max_tilt + 1e-12 || std::abs(cmd.pitch) > H.max_tilt + 1e-12 ||
          std::abs(cmd.yaw_rate) > H.max_yaw_rate + 1e-12 ||
          (out.motors_on &&
           (cmd.thrust < H.thrust_min - 1e-9 || cmd.thrust > H.thrust_max + 1e-9))) {
        res.within_limits = false;
      }
      if (out.state != last_state) {
        res.transitions.push_back({t, out.state, out.reason});
        last_state = out.state;
      }
      if (motors && !out.motors_on) {
        motors = false;
        res.motors_cut_t = t;
      }
      res.retries_used = out.retries_used;
      res.trace.push_back(
          {t, out.state, p, v, out.target.p_G_d.z(), out.gear_height, cmd, out.conditions});
      if (t >= hold_from) {
        const Vec3 e = p - out.target.p_G_d;
        res.max_hold_error = std::max(res.max_hold_error, e.head<2>().norm());
        res.max_hold_error_z = std::max(res.max_hold_error_z, std::abs(e.z()));
      }
      if (res.contact) break;  // one control step after contact (land detector), then stop
    }
    if (res.contact) continue;
    // Plant.
    const double dt = run.physics_dt;
    const double w = plant.att_wn, z = plant.att_zeta;
    const double roll_target = cmd.roll + plant.roll_drift + att_rng.Normal(0, plant.att_noise);
    double drift = plant.pitch_drift;
    if (plant.pitch_drift_rate != 0.0) {
      drift = std::clamp(drift + plant.pitch_drift_rate * t, -plant.pitch_drift_limit,
                         plant.pitch_drift_limit);
    }
    const double pitch_target = cmd.pitch + drift + att_rng.Normal(0, plant.att_noise);
    roll_rate += dt * (w * w * (roll_target - roll) - 2 * z * w * roll_rate);
    pitch_rate += dt * (w * w * (pitch_target - pitch) - 2 * z * w * pitch_rate);
    roll += dt * roll_rate;
    pitch += dt * pitch_rate;
    yaw_rate += dt / plant.yaw_tau * (cmd.yaw_rate - yaw_rate);
    yaw = WrapAngle(yaw + dt * yaw_rate);
    const double thrust_cmd = motors ? plant.thrust_gain * cmd.thrust : 0.0;
    thrust = motors ? thrust + dt / plant.motor_tau * (thrust_cmd - thrust) : 0.0;
    const Mat3 R = RotationFromEuler({roll, pitch, yaw});
    const Vec3 f = R * Vec3(0, 0, thrust) - Vec3(0, 0, plant.mass * plant.gravity) -
                   plant.drag * v + plant.wind_force;
    v += dt * f / plant.mass;
    p += dt * v;
    res.max_tilt = std::max(res.max_tilt, TiltAngle(R));
    if (p.z() - L.vehicle.gear_below_cm() <= 0.0) {
      res.contact = true;
      res.t_contact = t;
      res.p_contact = p;
      res.xy_error = p.head<2>().norm();
      res.vz_contact = v.z();
      res.vh_contact = v.head<2>().norm();
      inputs.touchdown_detected = run.touchdown_detector;
    }
    res.t_end = t;
  }
  res.final_state = ctl.state();
  if (res.transitions.back().state != res.final_state) {
    res.transitions.push_back({res.t_end, res.final_state, "end"});
  }
  return res;
}

inline std::string Describe(const RunResult& r) {
  std::string s;
  char buf[200];
  for (const auto& x : r.transitions) {
    std::snprintf(buf, sizeof buf, "  t=%6.2f %-14s (%s)\n", x.t, ToString(x.state),
                  x.reason.c_str());
    s += buf;
  }
  std::snprintf(
      buf, sizeof buf, "  contact=%d t=%.2f xy_err=%.4f vz=%.3f vh=%.3f max_tilt=%.3f retries=%d\n",
      r.contact, r.t_contact, r.xy_error, r.vz_contact, r.vh_contact, r.max_tilt, r.retries_used);
  return s + buf;
}

}  // namespace quadland::controller::harness
