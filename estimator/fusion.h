// Pose fusion (the thesis' `pose_fusion` node, SPEC §5): the pose the controller uses, in the
// simulator and on the vehicle alike.
//
// An error-state-free (small, direct) extended Kalman filter over
//   x = [p_G_B (3) [m], v_G (3) [m/s], yaw psi [rad], b_a (3) [m/s^2] accelerometer bias in B]
// driven by IMU samples at their rate and corrected by vision (VBPEA/VBHEA) at camera rate.
// Roll and pitch are not states: they come with each IMU sample from the autopilot's attitude
// estimate (the thesis' Paparazzi autopilot reports them; SPEC §4 IMU/autopilot), and they
// rotate the specific force into G.
//
// Process model (Predict, one IMU sample held over [t, t + dt]):
//   R_G_B = Rz(psi) Ry(theta) Rx(phi),  a_G = R_G_B (f_B - b_a) + (0, 0, -g)
//   p += v dt + a_G dt^2 / 2,  v += a_G dt
//   psi += dt (q sin(phi) + r cos(phi)) / cos(theta)     (Z-Y-X Euler kinematics, gyro (p,q,r))
//   b_a: random walk.
// Process noise: accelerometer white noise (density, plus the attitude error of the roll/pitch
// input, which acts as a horizontal acceleration error g * sigma_tilt), gyro white noise on
// psi, bias random walk.
// Measurement (UpdateVision): z = [p_G_B; psi] with the caller's covariance, taken at the image
// capture time t_capture <= now. Latency is handled by a short history: every IMU step is
// stored with the state before it; a late measurement is applied at the stored step nearest
// its capture time and the IMU steps after it are re-applied (so the result equals a filter
// that had the measurement on time, up to the IMU period in timing). Dropped frames need
// nothing. Outliers: Mahalanobis gating of the innovation (chi-square, 4 dof); after
// `reset_after_rejections` consecutive rejections the filter re-initialises on the
// measurement (it has lost track rather than seeing outliers).
// Before the first vision measurement the filter only records IMU steps; the first measurement
// initialises p and psi (v = 0, b_a = 0, initial covariance from the config).
// Pure: no clock, no files; time enters only as the arguments.
#pragma once

#include <Eigen/Core>
#include <deque>
#include <optional>

#include "common/config.h"
#include "common/geometry.h"

namespace quadland::estimator {

struct FusionConfig {
  double gravity = 9.81;                  // [m/s^2] (0, 20]
  double accel_noise_density = 4e-3;      // [m/s^2/sqrt(Hz)] [0, 10] (RotorS default)
  double tilt_sigma = 0.005;              // [rad] error of the roll/pitch input [0, 0.5]
  double tilt_correlation_time = 1.0;     // [s] (0, 100] time over which that error changes
  double gyro_noise_density = 3.39e-4;    // [rad/s/sqrt(Hz)] [0, 10] (RotorS default)
  double accel_bias_random_walk = 6e-3;   // [m/s^3/sqrt(Hz)] [0, 10] (RotorS default)
  double initial_velocity_sigma = 1.0;    // [m/s] (0, 100]
  double initial_accel_bias_sigma = 0.2;  // [m/s^2] (0, 100]
  double gate_chi2 = 18.47;               // [-] (0, 1e6], 4 dof, p = 0.999
  int reset_after_rejections = 8;         // [-] 1..1000
  double history = 0.5;                   // [s] (0, 10] longest latency accepted
};

// Reads the fusion section (keys as the fields above); rejects unknown keys.
FusionConfig ParseFusionConfig(config::Map& m);

struct ImuSample {
  Vec3 gyro_B = Vec3::Zero();   // [rad/s] angular rate in B (p, q, r)
  Vec3 accel_B = Vec3::Zero();  // [m/s^2] specific force in B (hover: (0, 0, +g))
  double roll = 0.0;            // [rad] attitude estimate of the autopilot
  double pitch = 0.0;           // [rad]
};

struct VisionMeasurement {
  double t_capture = 0.0;                                           // [s] image capture time
  Vec3 p_G_B = Vec3::Zero();                                        // [m] body position in G
  double yaw = 0.0;                                                 // [rad] body yaw
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Identity() * 1e-4;  // of (p [m^2], yaw [rad^2])
};

enum class UpdateStatus { kAccepted, kInitialized, kRejected, kReset, kTooOld, kInvalid };
const char* ToString(UpdateStatus s);

struct FusionState {
  bool initialized = false;
  double t = 0.0;                    // [s] time the state refers to
  Vec3 p_G_B = Vec3::Zero();         // [m]
  Vec3 v_G = Vec3::Zero();           // [m/s]
  double yaw = 0.0;                  // [rad]
  Vec3 accel_bias_B = Vec3::Zero();  // [m/s^2]
  Eigen::Matrix<double, 10, 10> covariance = Eigen::Matrix<double, 10, 10>::Identity();
  double roll = 0.0, pitch = 0.0;  // [rad] the last IMU attitude input
  Mat3 R_G_B() const { return RotationFromEuler({roll, pitch, yaw}); }
  double PositionSigma() const;  // [m] sqrt(trace of the position covariance)
};

class PoseFusion {
 public:
  explicit PoseFusion(const FusionConfig& config = {});

  // Propagates over [t, t + dt] with the IMU sample taken at t. dt > 0 [s]. Afterwards the
  // filter's time is t + dt.
  void Predict(double t, double dt, const ImuSample& imu);
  // Applies a vision measurement (see the model above). Returns what happened.
  UpdateStatus UpdateVision(const VisionMeasurement& z);

  const FusionState& state() const { return state_; }
  double time() const { return now_; }
  int consecutive_rejections() const { return rejections_; }

 private:
  using Vec10 = Eigen::Matrix<double, 10, 1>;
  using Mat10 = Eigen::Matrix<double, 10, 10>;
  struct Step {
    double t, dt;
    ImuSample imu;
    bool initialized;
    Vec10 x;  // state before the step
    Mat10 P;
  };
  void Propagate(Vec10* x, Mat10* P, double dt, const ImuSample& imu) const;
  UpdateStatus Correct(Vec10* x, Mat10* P, bool* initialized, const VisionMeasurement& z,
                       bool force_reset);
  void Initialise(Vec10* x, Mat10* P, const VisionMeasurement& z) const;
  void Publish();

  FusionConfig config_;
  std::deque<Step> history_;
  Vec10 x_ = Vec10::Zero();
  Mat10 P_ = Mat10::Identity();
  bool initialized_ = false;
  double now_ = 0.0;
  bool has_time_ = false;
  ImuSample last_imu_;
  int rejections_ = 0;
  FusionState state_;
};

}  // namespace quadland::estimator
