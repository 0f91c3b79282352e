// The simulated world of a landing trial: the vehicle (Bullet), its motors and autopilot, the
// IMU, the wind and the camera, with the scene's faults of the world (faults:, sim/trial_params.h;
// the link's are the autopilot link's). It knows nothing of the flight
// code: it emits sensor events (flight/flight_stack.h) and takes the autopilot command.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <vector>

#include "common/camera_model.h"
#include "estimator/board.h"
#include "flight/flight_stack.h"
#include "sim/autopilot.h"
#include "sim/barometer.h"
#include "sim/camera_sim.h"
#include "sim/dynamics.h"
#include "sim/imu.h"
#include "sim/scene.h"
#include "sim/vehicle.h"
#include "sim/wind.h"

namespace quadland::sim {

// A frame on its way to the flight computer.
struct DeliveredFrame {
  double t_deliver = 0.0;  // [s] when it reaches the flight computer
  flight::FrameEvent event;
};

class TrialWorld {
 public:
  // camera: the true calibration (the renderer's); board: the board file, which the world
  // prints and mounts with the scene's errors (sim/error_budget.h). Throws config::ConfigError
  // for bad assets.
  TrialWorld(const Scene& scene, std::uint64_t seed, const CameraModel& camera,
             const estimator::Board& board);

  // Per physics step at t, in this order: Capture (renders a frame whose exposure ended),
  // Deliver (frames whose latency has passed), SampleImu, then AutopilotStep and Physics.
  void Capture(double t);
  std::vector<DeliveredFrame> Deliver(double t);
  // The IMU sample taken at t, if one is due, with the autopilot's attitude estimate of now.
  struct Sensors {
    double t = 0.0;               // [s] sample time
    Euler attitude;               // [rad] the autopilot's estimate (B in G)
    Vec3 gyro_B = Vec3::Zero();   // [rad/s]
    Vec3 accel_B = Vec3::Zero();  // [m/s^2] specific force
  };
  std::optional<Sensors> SampleImu(double t);
  // The autopilot's altitude and climb rate (sim/barometer.h), when a sample is due.
  std::optional<BarometerSample> SampleAltitude(double t);
  // The autopilot's GNSS-aided horizontal position and velocity (sim/gnss.h), when a sample is due.
  std::optional<GnssSample> SampleGnss(double t);
  // The attitude and thrust [N] that hold the vehicle at rest at the start (against the mean
  // wind): the autopilot's setpoint before the flight computer's first.
  const Euler& initial_attitude() const { return initial_attitude_; }
  double initial_thrust() const { return initial_thrust_; }
  // The autopilot's rotor commands for one step dt flying `command` (all zero when !motors_on).
  RotorSpeeds AutopilotStep(double t, double dt, const controller::Trpy& command, bool motors_on);
  // Wind and Bullet over one step dt with those rotor commands.
  void Physics(double dt, const RotorSpeeds& omega_cmd);

  const VehicleState& state() const { return vehicle_.state(); }
  const DeckState& deck() const { return vehicle_.deck(); }  // the dock's deck now
  const Vec3& v_before() const { return v_before_G_; }       // [m/s] velocity before the last step
  const AutopilotOutput& autopilot() const { return autopilot_.output(); }
  double dt() const { return dt_; }

 private:
  const Scene& scene_;
  const FaultParams faults_;  // the scene's faults in effect (faults.select applied)
  double dt_;
  VehicleSim vehicle_;
  Autopilot autopilot_;
  Imu imu_;
  Barometer barometer_;
  Gnss gnss_;
  Wind wind_;
  CameraSim* camera_sim_;
  std::deque<DeliveredFrame> pending_;
  std::int64_t next_frame_ = 0;  // index of the next frame to expose
  // The camera at the start of the current exposure: T_G_C, or T_D_C when the dock moves.
  std::optional<Pose> exposure_start_;
  Vec3 v_before_G_ = Vec3::Zero();
  CameraMount mount_;          // the camera as mounted (with the mount error)
  std::optional<Mat3> R_I_B_;  // the IMU's misalignment, when it has one
  cv::Mat last_image_;         // the last frame's pixels (faults.camera_frozen)
  // The camera pose the renderer takes at t: in G, or in the deck frame when the dock moves.
  Pose RenderedCameraPose(const Pose& T_G_B) const;

  Euler initial_attitude_;
  double initial_thrust_ = 0.0;
};

}  // namespace quadland::sim
