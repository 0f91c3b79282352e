// Pose fusion (the thesis' `pose_fusion` node, SPEC §5): the pose the controller uses, in the
// simulator and on the vehicle alike.
//
// A small, direct extended Kalman filter over
//   x = [p_G_B (3) [m], v_G (3) [m/s], yaw psi [rad], b_a (3) [m/s^2] accelerometer bias in B,
//        b_gz [rad/s] gyro z (yaw-rate) bias in B]                       (indices 0-2, 3-5, 6,
//                                                                         7-9, 10)
// driven by IMU samples at their rate and corrected by vision (VBPEA/VBHEA) at camera rate.
// Roll and pitch are not states: they come with each IMU sample from the autopilot's attitude
// estimate (the thesis' Paparazzi autopilot reports them; SPEC §4 IMU/autopilot), and they
// rotate the specific force into G.
//
// Process model (Predict, one IMU sample held over [t, t + dt]):
//   R_G_B = Rz(psi) Ry(theta) Rx(phi),  a_G = R_G_B (f_B - b_a) - g Rz(psi) up_H - a_frame
//   (a_frame: ImuSample::frame_accel_G, the board's own acceleration when it moves, else 0;
//   up_H: ImuSample::up_H, the world's vertical, e_z unless the board tilts)
//   p += v dt + a_G dt^2 / 2,  v += a_G dt
//   psi += dt (q sin(phi) + (r - b_gz) cos(phi)) / cos(theta)   (Z-Y-X Euler kinematics, gyro
//                                                                 (p,q,r))
//   b_a, b_gz: random walks.
// The gyro-z bias is a state because a MEMS gyro's turn-on bias (sim/imu.h: sigma 8.7e-3
// rad/s) is ~25 times its white noise over one camera period: without it the yaw follows the
// bias between frames and the filter, believing its yaw to the gyro's white noise, stops
// trusting vision yaw. The x/y gyro biases enter yaw only through sin(phi), tan(theta) (small
// near hover) and are not modelled; gyro_bias_random_walk absorbs them.
// Process noise: accelerometer white noise (density, plus the attitude error of the roll/pitch
// input, which acts as a horizontal acceleration error g * sigma_tilt), gyro white noise on
// psi, bias random walks.
// Measurement (UpdateVision): z = [p_G_B; psi] with the caller's covariance, taken at the image
// capture time t_capture <= now. Latency is handled by a short history: every IMU step is
// stored with the state before it; a late measurement is applied at the stored step nearest
// its capture time and the IMU steps after it are re-applied (so the result equals a filter
// that had the measurement on time, up to the IMU period in timing). Dropped frames need
// nothing.
// Outliers: the position (3 dof) and the yaw (1 dof) innovations are gated separately
// (Mahalanobis, chi-square, each on the prior); the parts that pass are applied together, the
// others dropped, so a yaw outlier (e.g. a wrongly resolved marker orientation) does not cost
// the position update and a position outlier does not cost the yaw update.
// Resets: after `reset_after_rejections` consecutive rejections of one part, that part has
// lost track (rather than seeing outliers) and is re-initialised on the measurement alone:
//   position reset: p := z.p with the measurement's covariance; v keeps its value, its
//     covariance grows by y_p y_p^T / T^2 (y_p the position innovation, T the time since the
//     first of the rejected measurements, at least 50 ms: the unexplained
//     displacement bounds the velocity error that could have caused it); b_a, b_gz, yaw keep
//     their values and covariances.
//   yaw reset: psi := z.yaw with the measurement's variance; b_gz keeps its value, its
//     variance grows by (y_psi / T)^2 likewise; p, v, b_a unchanged.
// The cross-covariances of a reset state with all others are dropped. A kept bias must still
// be credible: finite and within 3 initial sigmas (initial_*_bias_sigma) per component;
// otherwise it restarts at 0 with its initial sigma. (The previous filter reset everything
// with v = 0 and b_a = 0, which threw away seconds of learnt bias at each reset.)
// Start: before it is initialised the filter only records IMU steps, and it starts only on
// `init_fixes` consecutive fixes that agree with each other, so one bad fix (a single marker read
// 12 cm high) cannot become a climb rate. From the third fix on, each must continue the
// constant-velocity line through the previous two (velocity-free: p_k - p_{k-1} - a (p_{k-1} -
// p_{k-2}), a = (t_k - t_{k-1}) / (t_{k-1} - t_{k-2}), gated with init_gate_chi2 on its
// covariance); the second must be within init_max_speed of the first (two fixes cannot tell motion
// from an outlier without a speed bound). A fix that disagrees starts a new run. The filter then
// initialises at the first fix of the run (p and psi from it, v = 0, b_a = 0, b_gz = 0, initial
// covariance from the config) and applies the others as updates, so the velocity comes from the
// whole run. Before that, UpdateVision answers kPending.
// Pure: no clock, no files; time enters only as the arguments.
#pragma once

#include <Eigen/Core>
#include <deque>
#include <optional>
#include <vector>

#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"

namespace quadland::estimator {

struct FusionConfig {
  double gravity = 9.81;              // [m/s^2]
  double accel_noise_density = 4e-3;  // [m/s^2/sqrt(Hz)] (RotorS default)
  // The board's own vertical acceleration, which the process model leaves out (a ship's heave:
  // 0.3 m over 6 s is 0.33 m/s^2), as white noise on the vertical velocity relative to the board;
  // 0 for a board that does not heave.
  double heave_accel_noise_density = 0.0;  // [m/s^2/sqrt(Hz)]
  double tilt_sigma = 0.005;               // [rad] error of the roll/pitch input
  double tilt_correlation_time = 1.0;      // [s] time over which that error changes
  double gyro_noise_density = 3.39e-4;     // [rad/s/sqrt(Hz)] (RotorS default)
  double accel_bias_random_walk = 6e-3;    // [m/s^3/sqrt(Hz)] (RotorS default)
  // Gyro z bias random walk; 2.5x the RotorS ADIS16448 figure (3.88e-5) to absorb the
  // unmodelled x/y gyro biases that reach yaw through roll/pitch.
  double gyro_bias_random_walk = 1e-4;     // [rad/s^2/sqrt(Hz)]
  double initial_velocity_sigma = 1.0;     // [m/s]
  double initial_accel_bias_sigma = 0.2;   // [m/s^2]
  double initial_gyro_bias_sigma = 0.015;  // [rad/s] (> the IMU's turn-on sigma)
  // Gates (p = 0.999). The former joint 4-dof `gate_chi2` key is replaced by these two and is
  // rejected by the parser with that message.
  double gate_chi2_position = 16.27;  // [-] 3 dof
  double gate_chi2_yaw = 10.83;       // [-] 1 dof
  int reset_after_rejections = 8;     // [-] consecutive, per part (position, yaw)
  double history = 0.5;               // [s] longest latency accepted
  int init_fixes = 3;                 // [-] consistent fixes the start needs
  double init_gate_chi2 = 7.81;       // [-] start consistency, 3 dof (p = 0.95)
  double init_max_speed = 1.0;        // [m/s] speed bound between the first two fixes
};

const config::Schema<FusionConfig>& FusionConfigSchema();
// Reads the fusion section; rejects unknown keys.
FusionConfig ParseFusionConfig(config::Map& m);

struct ImuSample {
  Vec3 gyro_B = Vec3::Zero();   // [rad/s] angular rate in B (p, q, r)
  Vec3 accel_B = Vec3::Zero();  // [m/s^2] specific force in B (hover: (0, 0, +g))
  double roll = 0.0;            // [rad] attitude estimate of the autopilot
  double pitch = 0.0;           // [rad]
  // [m/s^2] acceleration in the world of the frame G itself (a moving board, in G's axes;
  // estimator/board_motion.h): the motion relative to G is the specific force's less it.
  Vec3 frame_accel_G = Vec3::Zero();
  // [-] the world's vertical in H, G's axes turned by -psi (roll and pitch above are relative
  // to G): +Z for a level board; on a board tilting in the world (roll and pitch relative to
  // it) R(roll, pitch, 0) R(world roll, world pitch, 0)^T e_z, where gravity points.
  Vec3 up_H = Vec3::UnitZ();
};

struct VisionMeasurement {
  double t_capture = 0.0;                                           // [s] image capture time
  Vec3 p_G_B = Vec3::Zero();                                        // [m] body position in G
  double yaw = 0.0;                                                 // [rad] body yaw
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Identity() * 1e-4;  // of (p [m^2], yaw [rad^2])
};

// What UpdateVision did. The returned value summarises the two parts: kInitialized on the
// first measurement; kReset if either part was re-initialised; otherwise the position part's
// outcome (kAccepted or kRejected), since position is what the controller needs; kPending
// while a start run is being collected. The parts are in PoseFusion::last_update().
enum class UpdateStatus { kAccepted, kInitialized, kRejected, kReset, kTooOld, kInvalid, kPending };
const char* ToString(UpdateStatus s);

struct UpdateParts {
  UpdateStatus position = UpdateStatus::kInvalid;  // kAccepted/kRejected/kReset/kInitialized...
  UpdateStatus yaw = UpdateStatus::kInvalid;
};

struct FusionState {
  static constexpr int kDim = 11;
  bool initialized = false;
  double t = 0.0;                    // [s] time the state refers to
  Vec3 p_G_B = Vec3::Zero();         // [m]
  Vec3 v_G = Vec3::Zero();           // [m/s]
  double yaw = 0.0;                  // [rad]
  Vec3 accel_bias_B = Vec3::Zero();  // [m/s^2]
  double gyro_bias_z = 0.0;          // [rad/s] yaw-rate (body z) gyro bias
  // Of the state in the order of the header comment (p, v, psi, b_a, b_gz).
  Eigen::Matrix<double, kDim, kDim> covariance = Eigen::Matrix<double, kDim, kDim>::Identity();
  double roll = 0.0, pitch = 0.0;  // [rad] the last IMU attitude input
  Mat3 R_G_B() const { return RotationFromEuler({roll, pitch, yaw}); }
  double PositionSigma() const;  // [m] sqrt(trace of the position covariance)
  double YawSigma() const;       // [rad]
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
  // The larger of the two per-part counts below.
  int consecutive_rejections() const;
  int consecutive_position_rejections() const { return rejections_p_.count; }
  int consecutive_yaw_rejections() const { return rejections_yaw_.count; }
  // The parts of the last UpdateVision call (kTooOld/kInvalid for both if it was refused).
  const UpdateParts& last_update() const { return last_parts_; }

 private:
  static constexpr int N = FusionState::kDim;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  struct Step {
    double t, dt;
    ImuSample imu;
    bool initialized;
    VecN x;  // state before the step
    MatN P;
  };
  struct Rejections {
    int count = 0;
    double first_t = 0.0;  // [s] capture time of the first of the run
  };
  void Propagate(VecN* x, MatN* P, double dt, const ImuSample& imu) const;
  // Gates both parts on the prior and applies those that pass; the flags say which failed.
  // Returns false if the innovation covariance is unusable.
  bool Correct(VecN* x, MatN* P, const VisionMeasurement& z, bool* reject_p,
               bool* reject_yaw) const;
  void Initialise(VecN* x, MatN* P, const VisionMeasurement& z) const;
  void ResetPosition(VecN* x, MatN* P, const VisionMeasurement& z, double window) const;
  void ResetYaw(VecN* x, MatN* P, const VisionMeasurement& z, double window) const;
  void KeepCredibleBiases(VecN* x, MatN* P) const;
  // Whether z continues the start run (see the header comment).
  bool ContinuesStartRun(const VisionMeasurement& z) const;
  // Applies one measurement at its capture time (initialising if the filter was not yet) and
  // re-applies the IMU steps after it.
  UpdateStatus Apply(const VisionMeasurement& z);
  void Publish();

  FusionConfig config_;
  std::deque<Step> history_;
  VecN x_ = VecN::Zero();
  MatN P_ = MatN::Identity();
  bool initialized_ = false;
  double now_ = 0.0;
  bool has_time_ = false;
  ImuSample last_imu_;
  Rejections rejections_p_, rejections_yaw_;
  UpdateParts last_parts_;
  std::vector<VisionMeasurement> start_run_;  // consistent fixes before the start
  FusionState state_;
};

}  // namespace quadland::estimator
