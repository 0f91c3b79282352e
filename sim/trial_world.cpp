// The simulated world of a trial (see trial_world.h).
#include "sim/trial_world.h"

#include <cmath>
#include <opencv2/core.hpp>

#include "sim/renderer.h"
#include "sim/vehicle.h"

namespace quadland::sim {
namespace {

bool InIntervals(double t, const std::vector<std::pair<double, double>>& ivs) {
  for (const auto& [a, b] : ivs) {
    if (t >= a && t < b) return true;
  }
  return false;
}

// Rotor speed that gives a collective thrust [N].
RotorSpeeds HoverOmega(const VehicleParams& v, double thrust) {
  const double w = std::sqrt(thrust / (4.0 * v.rotors.b));
  return {w, w, w, w};
}

// The tilt (Z-Y-X Euler angles at heading yaw) whose thrust m g / cos holds the vehicle at rest
// against the drag c w of a steady wind w: the thrust vector is (-c w_x, -c w_y, m g) in G.
Euler RestAttitude(const Vec3& thrust_G, double yaw) {
  const Vec3 z_H = Eigen::AngleAxisd(-yaw, Vec3::UnitZ()) * thrust_G.normalized();
  Euler e;
  e.yaw = yaw;
  e.roll = std::asin(std::clamp(-z_H.y(), -1.0, 1.0));
  e.pitch = std::atan2(z_H.x(), z_H.z());
  return e;
}

// One camera simulation per thread, reset for each trial: a sweep worker runs its trials in
// sequence, and a new OSMesa renderer costs ~54 ms and ~280 KiB that a reset does not
// (sim/renderer.h Reset: images identical to a new renderer's).
CameraSim* ThreadCameraSim(const CameraSimParams& params, const CameraModel& camera,
                           const estimator::Board& board, const DockParams& dock,
                           std::uint64_t seed) {
  thread_local std::unique_ptr<CameraSim> cached;
  if (cached) {
    cached->Reset(params, camera, board, dock, seed);
  } else {
    cached = std::make_unique<CameraSim>(params, camera, board, dock, seed);
    // Warm-up: llvmpipe compiles its shaders on the first draw (~50 ms). Done here it counts
    // as setup, as it does once per sweep worker; the reset makes the trial's images those of
    // a fresh camera simulation.
    cv::Mat warm_up;
    const Pose T_G_C_warm = MakePose(DownwardCameraRotation(), Vec3(0.0, 0.0, 1.0));
    cached->Expose(0, T_G_C_warm, T_G_C_warm, &warm_up);
    cached->Reset(params, camera, board, dock, seed);
  }
  return cached.get();
}

}  // namespace

TrialWorld::TrialWorld(const Scene& scene, std::uint64_t seed, const CameraModel& camera,
                       const estimator::Board& board)
    : scene_(scene),
      faults_(scene.faults.InEffect()),
      dt_(scene.dt()),
      vehicle_(scene.vehicle, scene.World()),
      autopilot_(scene.vehicle.autopilot, scene.vehicle.rotors, scene.vehicle.inertia, seed),
      imu_(scene.vehicle.imu, seed),
      barometer_(scene.vehicle.barometer, seed),
      gnss_(scene.vehicle.gnss, seed),
      wind_(scene.wind, seed),
      mount_(TrueCameraMount(scene.errors, scene.vehicle.camera_mount())) {
  if (const auto R_B_I = ImuAxes(scene.errors)) R_I_B_ = R_B_I->transpose();
  // The vehicle starts unaccelerated, hovering: tilted against the drag of its airspeed.
  InitialState init = scene.Initial();
  const double c = scene.vehicle.linear_drag;
  const Vec3 air_G = scene.wind.mean_G - init.v_G;
  const Vec3 thrust_G(-c * air_G.x(), -c * air_G.y(), scene.vehicle.mass * scene.physics.gravity);
  initial_attitude_ = RestAttitude(thrust_G, scene.initial.yaw);
  initial_thrust_ = thrust_G.norm();
  init.R_G_B = RotationFromEuler(initial_attitude_);
  init.omega = HoverOmega(scene.vehicle, initial_thrust_);
  vehicle_.SetState(init);
  if (R_I_B_) {
    // The autopilot holds its own (the IMU's) attitude: the one the body at rest gives it.
    const Mat3 R_G_I = init.R_G_B * R_I_B_->transpose();
    const Euler e = EulerFromRotation(R_G_I);
    initial_attitude_.roll = e.roll;
    initial_attitude_.pitch = e.pitch;
    autopilot_.PrimeEstimate(R_G_I);
  } else {
    autopilot_.PrimeEstimate(init.R_G_B);
  }
  v_before_G_ = init.v_G;
  estimator::Board drawn = TrueBoard(board, scene.errors, seed);
  if (faults_.board_absent) drawn.markers.clear();
  camera_sim_ = ThreadCameraSim(scene.camera_sim.value_or(CameraSimParams{}), camera, drawn,
                                scene.dock, seed);
  camera_sim_->renderer().set_sheet_bow(TrueSheetBow(drawn, scene.errors));
  camera_sim_->renderer().set_shadow_caster(
      {VehicleSilhouette(scene.vehicle), mount_.T_B_C().inverse()});
}

void TrialWorld::Capture(double t) {
  CameraSim& cam = *camera_sim_;
  const VehicleState& st = vehicle_.state();
  const Pose T_G_B = MakePose(st.R_G_B, st.p_G_B);
  if (!exposure_start_ && t + 1e-12 >= cam.ExposureStart(next_frame_)) {
    exposure_start_ = RenderedCameraPose(T_G_B);
  }
  if (!exposure_start_ || t + 1e-12 < cam.ExposureEnd(next_frame_)) return;
  const std::int64_t k = next_frame_++;
  const double t_start = cam.ExposureStart(k);
  if (!Started(faults_.camera_dead_after, t_start) && !cam.Dropped(k)) {
    DeliveredFrame f;
    if (scene_.dock.motion.moving()) {
      const DockMotion& motion = scene_.dock.motion;
      cam.renderer().set_ground_pose(
          DeckAt(motion, 0.5 * (t_start + cam.ExposureEnd(k))).T_G_D.inverse());
    }
    cam.Expose(k, *exposure_start_, RenderedCameraPose(T_G_B), &f.event.image);
    // Timestamp: the middle of the exposure, where the blurred image is centred, on the
    // camera's clock.
    f.event.t_exposure_end = cam.ExposureEnd(k) + scene_.errors.time_offset;
    f.event.t_capture = 0.5 * (t_start + cam.ExposureEnd(k)) + scene_.errors.time_offset;
    f.t_deliver = cam.DeliveryTime(k) + scene_.trial.estimator_delay;
    if (InIntervals(f.event.t_capture, faults_.board_hidden)) {
      // Occluded view: the frame arrives but shows nothing to detect.
      f.event.image.setTo(cv::Scalar(cv::mean(f.event.image)[0]));
    }
    if (faults_.camera_frozen) {
      if (faults_.camera_frozen->Active(t_start) && !last_image_.empty()) {
        last_image_.copyTo(f.event.image);
      } else {
        f.event.image.copyTo(last_image_);
      }
    }
    if (Started(faults_.frame_time_jump, f.event.t_capture)) {
      f.event.t_capture += faults_.frame_time_jump->offset;
      f.event.t_exposure_end += faults_.frame_time_jump->offset;
    }
    pending_.push_back(std::move(f));
  }
  exposure_start_.reset();
}

Pose TrialWorld::RenderedCameraPose(const Pose& T_G_B) const {
  const Pose T_G_C = CameraPoseInG(T_G_B, mount_);
  if (!scene_.dock.motion.moving()) return T_G_C;
  return vehicle_.deck().T_G_D.inverse() * T_G_C;
}

std::vector<DeliveredFrame> TrialWorld::Deliver(double t) {
  std::vector<DeliveredFrame> out;
  while (!pending_.empty() && pending_.front().t_deliver <= t) {
    out.push_back(std::move(pending_.front()));
    pending_.pop_front();
  }
  return out;
}

std::optional<TrialWorld::Sensors> TrialWorld::SampleImu(double t) {
  const VehicleState& st = vehicle_.state();
  const auto s = R_I_B_ ? imu_.Step(t, dt_, *R_I_B_ * st.w_B, *R_I_B_ * st.f_B)
                        : imu_.Step(t, dt_, st.w_B, st.f_B);
  if (!s) return std::nullopt;
  if (ActiveAt(faults_.imu_stop, s->t)) return std::nullopt;
  Sensors out;
  out.t = s->t;
  out.attitude = autopilot_.output().estimate;
  out.gyro_B = s->gyro_B;
  out.accel_B = s->accel_B;
  if (Started(faults_.gyro_bias_step, s->t)) out.gyro_B += faults_.gyro_bias_step->rate_B;
  if (ActiveAt(faults_.accel_spike, s->t)) out.accel_B += faults_.accel_spike->accel_B;
  return out;
}

std::optional<BarometerSample> TrialWorld::SampleAltitude(double t) {
  const VehicleState& st = vehicle_.state();
  return barometer_.Step(t, st.p_G_B.z(), st.v_G.z());
}

std::optional<GnssSample> TrialWorld::SampleGnss(double t) {
  const VehicleState& st = vehicle_.state();
  return gnss_.Step(t, st.p_G_B, st.v_G);
}

RotorSpeeds TrialWorld::AutopilotStep(double t, double dt, const controller::Trpy& command,
                                      bool motors_on) {
  if (!motors_on) return RotorSpeeds{0, 0, 0, 0};
  const VehicleState& st = vehicle_.state();
  TrpyCommand cmd;
  cmd.thrust = command.thrust;
  cmd.roll = command.roll;
  cmd.pitch = command.pitch;
  cmd.yaw_rate = command.yaw_rate;
  if (Started(faults_.attitude_jump, t)) {
    autopilot_.SetEstimateOffset(faults_.attitude_jump->Offset());
  }
  RotorSpeeds omega =
      R_I_B_ ? autopilot_.Step(t, dt, cmd, st.R_G_B * R_I_B_->transpose(), *R_I_B_ * st.w_B).omega
             : autopilot_.Step(t, dt, cmd, st.R_G_B, st.w_B).omega;
  // Thrust goes with the square of the rotor speed.
  if (Started(faults_.rotor_loss, t)) {
    omega[faults_.rotor_loss->rotor] *= std::sqrt(1.0 - faults_.rotor_loss->fraction);
  }
  return omega;
}

void TrialWorld::Physics(double dt, const RotorSpeeds& omega_cmd) {
  const VehicleState& st = vehicle_.state();
  const double height = std::max(0.0, st.p_G_B.z() + scene_.dock.height);
  const Vec3 wind_G = wind_.Step(dt, height);
  // The wind acts through the same linear drag as the airspeed: F = c (w - v); VehicleSim
  // applies -c v itself, so the wind adds c w.
  const Vec3 f_wind_G = scene_.vehicle.linear_drag * wind_G;
  v_before_G_ = st.v_G;
  vehicle_.Step(dt, omega_cmd, f_wind_G);
}

}  // namespace quadland::sim
