// The flight stack: everything between the vehicle's sensors and the command for its autopilot,
// one piece of code for the simulator and the vehicle (as PX4's SITL runs its own modules).
//
// Inputs are timestamped events, all on one clock [s]:
//   OnAttitude  the autopilot's roll/pitch estimate (B in G, SPEC §2), the attitude filter's
//               reference; it must precede the IMU sample it goes with.
//   OnImu       a gyro + specific-force sample in B. It steps the attitude filter (gyro, with the
//               latest autopilot attitude) and predicts the fusion. The first sample after a
//               start or a reset is held over one nominal IMU period (imu_rate), later ones over
//               the interval since the previous sample.
//   OnFrame     a camera frame as it reaches the flight computer, with its capture time (middle
//               of the exposure) and the end of its exposure. The frame's attitude prior is the
//               filtered attitude after the last IMU sample taken before the exposure ended (a
//               short history is kept, so the prior does not depend on the latency). A frame with
//               a pose updates the fusion at its capture time and becomes the latest detection
//               (time and reference-point pixel) for the controller.
//   OnAltitude  the autopilot's altitude and climb rate (its barometer): the vertical reference of
//               flight without the board.
//   OnNavigation the autopilot's GNSS-aided position and velocity (LOCAL_POSITION_NED, in its
//               local frame turned to X north, Z up): with board_motion.enabled, the board's own
//               motion (estimator/board_motion.h), fed forward to the controller, and the blind
//               flight's velocity hold; with blind_gnss alone, blind flight holds the vehicle
//               where it last saw the board; ignored otherwise.
//   OnLanded    the land detector (the gear's contact switch in the simulator, the autopilot's
//               landed state on the vehicle).
// Step(t) runs the landing controller when StepDue(t) (control_rate, scheduled by the stack) and
// returns the command with the autopilot offset applied (estimator/attitude_filter.h) and a record
// of the step.
//
// One staleness policy, here only: before the first IMU sample, and while both the IMU samples and
// the autopilot's altitude are older than max_imu_gap, Step returns an invalid command (send
// nothing: the autopilot's own offboard failsafe takes over) and the controller is not stepped.
// With stale IMU samples but a fresh altitude the controller steps without a pose (the board is
// lost to it) and flies blind on the autopilot's climb rate, which the autopilot, flying on its
// own IMU, still executes. An IMU gap longer than max_imu_gap (or a
// clock that runs back) resets the fusion and the attitude filter; the fusion then re-initialises
// on the next vision fix. A stale frame is never used: one whose capture time is not after the
// previous frame's, lies more than max_frame_lead ahead of the latest IMU sample or further
// behind it than the fusion's history, or whose pixels equal the previous frame's (a frozen
// camera repeating its buffer: a live sensor's noise never repeats a frame exactly); it is
// counted and otherwise ignored, so to the controller it is a frame without the board. A camera
// clock that steps (back or forward) changes every later frame's apparent delay by the same
// amount: the frames are stale until clock_step_frames of them agree, then the step is taken out
// of their capture times (as a time-sync service re-syncs after a jump).
// Everything else - a board that is lost, a pose that ages, the first
// pose - is the landing state machine's (controller/landing.h), which runs the same way in the
// simulator and on the vehicle. A non-finite command is never valid.
//
// Pure: no clock, no files; the same event sequence gives the same outputs.
#pragma once

#include <cstdint>
#include <deque>
#include <limits>
#include <opencv2/core.hpp>
#include <optional>

#include "common/camera_model.h"
#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"
#include "controller/landing.h"
#include "controller/params.h"
#include "estimator/attitude_filter.h"
#include "estimator/board.h"
#include "estimator/board_motion.h"
#include "estimator/estimator.h"
#include "estimator/fusion.h"

namespace quadland::flight {

struct StackParams {
  double control_rate = 50.0;    // [Hz] controller steps
  double imu_rate = 200.0;       // [Hz] nominal IMU rate (the first sample's interval)
  double max_imu_gap = 0.25;     // [s] IMU silence that stops commands and resets the fusion
  double max_frame_lead = 0.05;  // [s] capture time past the latest IMU sample
  // [m/s^2]: a specific force further than this from hover's (0, 0, g) is not flight
  // (a multirotor's thrust stays within about 0.5 g of hover; a spike, a knock is more); the
  // fusion predicts that sample with the last plausible one.
  double max_specific_force_error = 10.0;
  // A frame's apparent delay is the latest IMU sample's time at its arrival less its capture
  // time. A delay further than clock_step_tolerance from the established one holds the frame
  // stale; clock_step_frames such frames in a row that agree with each other are a step of the
  // camera clock, and later capture times are corrected by it.
  double clock_step_tolerance = 0.02;  // [s]
  int clock_step_frames = 5;
  // Blind flight over a board that does not move (board_motion off) holds the vehicle over the
  // point where it last saw the board (else where blind flight began) on the autopilot's
  // GNSS-aided position and velocity (OnNavigation), instead of drifting with the wind on the
  // learnt trim. With board_motion on the velocity is always used.
  bool blind_gnss = false;
  // Over a still board, a fused velocity further than max_velocity_disagreement from the
  // autopilot's own for velocity_disagreement_time is a fusion started or kept on wrong fixes
  // (seen: three fixes from 4 m under a cable started it descending at 2.5 m/s and the vehicle
  // climbed to 13 m): the fusion is reset and starts again on new fixes. Vertically against the
  // baro-aided climb rate (OnAltitude), horizontally against the GNSS velocity when the stack
  // takes it (blind_gnss). 0 = off.
  double max_velocity_disagreement = 0.0;   // [m/s]
  double velocity_disagreement_time = 0.3;  // [s]
};

// Everything the flight code is configured with, besides the board and the camera calibration.
// vehicle.camera is the camera mount T_B_C of the estimator and the controller alike; the
// controller projects through the calibration the stack is given.
struct FlightConfig {
  estimator::EstimatorConfig estimator;
  estimator::FusionConfig fusion;
  estimator::BoardMotionConfig board_motion;
  controller::ControllerParams controller;
  controller::VehicleGeometry vehicle;
  controller::PadGeometry pad;
  StackParams stack;
};

// Reads {estimator: {...}, fusion: {...}, controller: {hover, landing}, vehicle: {...}, pad: {...},
// stack: {control_rate, imu_rate, max_imu_gap}} (each optional, the keys of the headers that parse
// them) and calls m.Finish(). Throws config::ConfigError (file, line, key).
const config::Schema<FlightConfig>& FlightConfigSchema();
const config::Schema<StackParams>& StackParamsSchema();
// A scene's `flight:` section: the same without `vehicle` and `pad` (the vehicle asset and the
// dock give them) and without stack.control_rate and stack.imu_rate (trial.control_rate and the
// vehicle's imu.rate set them).
const config::Schema<FlightConfig>& SceneFlightConfigSchema();
FlightConfig ParseFlightConfig(config::Map& m);
StackParams ParseStackParams(config::Map& m);

struct ImuEvent {
  double t = 0.0;               // [s] sample time
  Vec3 gyro_B = Vec3::Zero();   // [rad/s]
  Vec3 accel_B = Vec3::Zero();  // [m/s^2] specific force (hover: (0, 0, +g))
};

struct AttitudeEvent {
  double t = 0.0;                  // [s]
  double roll = 0.0, pitch = 0.0;  // [rad] the autopilot's estimate, B in G
  double yaw = 0.0;                // [rad] its heading (its own reference, not the board's)
};

// The autopilot's own vertical estimate (baro-aided): altitude on an unknown datum, climb rate.
struct AltitudeEvent {
  double t = 0.0;      // [s]
  double alt = 0.0;    // [m] up
  double climb = 0.0;  // [m/s] up
};

// The autopilot's GNSS-aided estimate in its local frame A (X north, Y west, Z up; the position
// on its local datum).
struct NavigationEvent {
  double t = 0.0;             // [s]
  Vec3 p_A_B = Vec3::Zero();  // [m]
  Vec3 v_A_B = Vec3::Zero();  // [m/s]
};

struct FrameEvent {
  double t_capture = 0.0;       // [s] middle of the exposure
  double t_exposure_end = 0.0;  // [s] end of the exposure (>= t_capture)
  cv::Mat image;                // 8-bit grey or BGR, the calibration's size
};

struct Command {
  bool valid = false;  // false: send nothing this step
  controller::Trpy trpy;
  bool motors_on = true;  // false: cut the rotors (disarm)
};

// What one control step saw and did (a trace row).
struct StepRecord {
  double t = 0.0;
  Command command;
  bool stepped = false;  // the controller ran (else: inputs missing or stale)
  controller::LandingOutputs landing;
  const estimator::FusionState* fusion = nullptr;        // the fusion state the step used
  const estimator::FrameEstimate* frame = nullptr;       // the latest frame's estimate
  const estimator::BoardMotion* board_motion = nullptr;  // the board-motion estimate
  bool has_ref_pixel = false;
  Eigen::Vector2d ref_pixel = Eigen::Vector2d::Zero();   // [px] latest detection's
  std::int64_t frames_used = 0;                          // frames with a pose so far
  double prior_bias_roll = 0.0, prior_bias_pitch = 0.0;  // [rad] estimator's prior bias
};

class FlightStack {
 public:
  // Throws std::invalid_argument for invalid parameters.
  FlightStack(const estimator::Board& board, const CameraModel& camera, const FlightConfig& config);
  FlightStack(const FlightStack&) = delete;  // the step record points into the stack
  FlightStack& operator=(const FlightStack&) = delete;

  void OnAttitude(const AttitudeEvent& e);
  void OnImu(const ImuEvent& e);
  // Returns the frame's estimate (also kept for the next step's record).
  const estimator::FrameEstimate& OnFrame(const FrameEvent& e);
  void OnLanded(double t, bool landed);
  void OnAltitude(const AltitudeEvent& e);
  void OnNavigation(const NavigationEvent& e);

  bool StepDue(double t) const { return t + 1e-12 >= next_step_; }
  double NextStepTime() const { return next_step_; }
  const StepRecord& Step(double t);

  const FlightConfig& config() const { return config_; }
  const estimator::FrameEstimator& estimator() const { return estimator_; }
  const estimator::PoseFusion& fusion() const { return fusion_; }
  const estimator::BoardMotion& board_motion() const { return board_motion_.motion(); }
  const StepRecord& last_step() const { return record_; }
  const estimator::FrameEstimate& last_frame() const { return last_frame_; }
  // The attitude prior the last frame was given (nullopt: none).
  const std::optional<Euler>& last_prior() const { return last_prior_; }
  int resets() const { return resets_; }
  std::int64_t frames_used() const { return frames_used_; }          // frames with a pose so far
  std::int64_t stale_frames() const { return stale_frames_; }        // frames refused as stale
  std::int64_t implausible_imu() const { return implausible_imu_; }  // specific forces held
  int clock_steps() const { return clock_steps_; }                   // camera clock steps corrected
  double clock_correction() const { return clock_correction_; }      // [s] added to capture times

 private:
  void ResetInertial();
  // Whether e is stale (see the header comment); remembers it as the previous frame if not.
  bool Stale(const FrameEvent& e);
  // Tracks the frame's apparent delay and corrects e's times by the camera clock's steps;
  // false while a candidate step is being confirmed (the frame is stale).
  bool TrackFrameClock(FrameEvent* e);
  struct ImuHistory {
    double t;        // [s] IMU sample time
    Euler filtered;  // the filtered attitude after it
    Vec3 gyro_B;     // [rad/s] its gyro
  };
  // The latest IMU history entry before t, or null.
  const ImuHistory* HistoryBefore(double t) const;
  std::optional<Euler> PriorBefore(double t) const;
  // The camera's motion at t for a rolling shutter: the gyro of the last IMU sample before t and
  // the fusion's velocity; nullopt without either.
  std::optional<estimator::FrameMotion> MotionAt(double t) const;
  // The camera pose the fused state puts at capture time t (estimator recovery), within
  // recovery.max_prediction_age of the latest detection.
  std::optional<Pose> PredictedCamera(double t) const;
  // The autopilot's heading at t (the latest before it in the short history).
  double HeadingAt(double t) const;
  // Resets the fusion when its velocity has disagreed with the autopilot's for
  // velocity_disagreement_time (StackParams::max_velocity_disagreement).
  void CheckFusionVelocity(double t);
  // A navigation sample (OnNavigation) no older than board_motion.max_gap at t.
  bool NavigationFresh(double t) const;

  FlightConfig config_;
  estimator::FrameEstimator estimator_;
  estimator::PoseFusion fusion_;
  estimator::BoardMotionEstimator board_motion_;
  estimator::AttitudeFilter attitude_filter_;
  controller::LandingController controller_;
  double control_period_;

  std::optional<AttitudeEvent> attitude_;           // latest autopilot attitude
  std::deque<std::pair<double, double>> headings_;  // (t, autopilot yaw), with board_motion
  std::optional<double> last_imu_t_;                // [s]
  std::optional<Vec3> last_accel_B_;                // [m/s^2] last plausible specific force
  std::int64_t implausible_imu_ = 0;
  std::deque<ImuHistory> filtered_;
  estimator::FrameEstimate last_frame_;
  std::optional<Euler> last_prior_;
  double t_detection_ = -std::numeric_limits<double>::infinity();
  std::optional<Eigen::Vector2d> ref_pixel_;
  std::int64_t frames_used_ = 0;
  std::int64_t stale_frames_ = 0;
  std::optional<double> last_frame_t_;  // [s] capture time of the last frame taken
  cv::Mat last_image_;                  // its pixels
  bool imu_since_frame_ = false;        // an IMU sample arrived since the last frame
  std::optional<double> frame_delay_;   // [s] established apparent delay
  double clock_correction_ = 0.0;       // [s] added to capture times
  std::optional<double> step_delay_;    // [s] a candidate step's apparent delay
  int step_frames_ = 0;                 // frames in a row that agree with it
  int clock_steps_ = 0;
  bool landed_ = false;
  std::optional<AltitudeEvent> altitude_;
  std::optional<NavigationEvent> navigation_;  // the latest (board_motion or blind_gnss)
  double next_step_ = 0.0;
  std::optional<double> last_step_t_;
  int resets_ = 0;
  std::optional<double> disagree_since_;  // [s] start of the present velocity disagreement
  StepRecord record_;
};

}  // namespace quadland::flight
