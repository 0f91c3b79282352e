// The onboard loop between the camera, the estimator, the controller and the autopilot link.
//
// It is a pure step machine on an explicit clock t [s] (the steady clock live, the video's
// timestamps in a replay): no clock, file or socket access here; quadland-onboard's main.cpp
// does the I/O. Per call:
//  - OnMavlink(t, frame): ATTITUDE (preferred) or HIGHRES_IMU (tilt from the accelerometer)
//    becomes the attitude prior for the estimator, converted to quadland's convention
//    (onboard/frames.h); a COMMAND_ACK for the disarm stops its repetition. ATTITUDE and
//    HIGHRES_IMU also go to the pose source as prediction input (PoseSource::OnInertial, the
//    fusion's IMU samples): ATTITUDE as roll/pitch with the body rates; HIGHRES_IMU (gyro and
//    accelerometer fields updated) as gyro and specific force, FRD -> FLU (x, -y, -z), with
//    the roll/pitch of AttitudePrior(t) when there is one.
//  - OnFrame(t_frame, image): runs the estimator on the frame with the prior when it is fresh
//    (younger than attitude_stale_after) and keeps the estimate.
//  - Tick(t): the MAVLink frames to send now:
//      HEARTBEAT every heartbeat_period (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID);
//      SET_ATTITUDE_TARGET when the latest estimate is valid, t - estimate.pose.t <= stale_after
//        and t - estimate.t_vision <= stale_after (a fused pose that only coasts on inertial
//        input since its last camera measurement is stale data too):
//        the controller's trpy (controller/types.h) converted to MAVLink: attitude quaternion
//        from (roll, -pitch, yaw_NED) where yaw_NED is the autopilot's own latest yaw (the
//        controller commands a yaw *rate*, so the quaternion's yaw is the current heading and
//        body_yaw_rate = -yaw_rate carries the command); type_mask = ignore body roll rate |
//        ignore body pitch rate; thrust normalised as hover_thrust * T / (mass g), clamped to
//        [0, 1] (linear thrust-to-throttle model anchored at the vehicle's hover throttle).
//      Nothing on a stale or invalid estimate: the autopilot's offboard-loss failsafe takes
//        over, rather than a command computed from old data.
//      After the controller's motor cut: the cut is latched; SET_ATTITUDE_TARGET with zero
//        thrust and level attitude at every tick (needs no estimate), and COMMAND_LONG
//        MAV_CMD_COMPONENT_ARM_DISARM (param1 = 0: disarm; param2 = 21196 only with
//        force_disarm) every disarm_period, confirmation counting up, until a COMMAND_ACK
//        accepts it or disarm_attempts are used up.
#pragma once

#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "common/geometry.h"
#include "controller/types.h"
#include "onboard/mavlink.h"

namespace quadland::onboard {

// The pose estimate as the loop and the controller see it.
struct OnboardEstimate {
  // pose.t = the time of the newest input in it (a frame's capture time, or an inertial
  // sample's arrival); pose.valid false: none.
  controller::PoseEstimate pose;
  // [s] capture time of the newest camera measurement the pose contains.
  double t_vision = -std::numeric_limits<double>::infinity();
  bool fused = false;  // the fusion's pose (else a single frame's)
  double t_detection = -std::numeric_limits<double>::infinity();  // [s] last board detection
  bool has_ref_pixel = false;
  Eigen::Vector2d ref_pixel = Eigen::Vector2d::Zero();  // [px] reference point in the frame
  int markers = 0;                                      // board markers detected
};

// One prediction input from the autopilot's messages, in quadland's convention (B = FLU,
// Euler angles of B in G, SPEC §2).
struct InertialSample {
  bool has_imu = false;         // gyro_B and accel_B measured (HIGHRES_IMU)
  Vec3 gyro_B = Vec3::Zero();   // [rad/s] body rates (HIGHRES_IMU gyro or ATTITUDE rates)
  Vec3 accel_B = Vec3::Zero();  // [m/s^2] specific force, hover (0, 0, +g); has_imu only
  bool has_attitude = false;    // roll and pitch valid
  double roll = 0, pitch = 0;   // [rad] the autopilot's attitude estimate
};

// What the loop needs from the estimator: camera frames (and inertial samples) in, the pose
// estimate out.
class PoseSource {
 public:
  virtual ~PoseSource() = default;
  // image captured at t [s]; attitude_prior: body roll and pitch [rad] (quadland convention,
  // yaw unused) when the autopilot's attitude is fresh.
  virtual OnboardEstimate Update(double t, const cv::Mat& image,
                                 const std::optional<Euler>& attitude_prior) = 0;
  // An inertial sample that arrived at t [s]. Returns the updated estimate when the sample
  // changed it (a fusion's prediction), nullopt otherwise (the default: frames only).
  virtual std::optional<OnboardEstimate> OnInertial(double t, const InertialSample& sample) {
    return std::nullopt;
  }
  // Roll/pitch [rad] to add to the attitude commands: the error of the autopilot's own attitude
  // estimate as the source sees it (estimator/attitude_filter.h); zero by default.
  virtual Euler CommandOffset() const { return Euler{}; }
};

struct ControlOutput {
  controller::Trpy trpy;
  bool motor_cut = false;  // the landing state machine cuts the rotors (thesis 3.4.3)
};

// What the loop needs from the controller: a valid, fresh estimate in, the command out.
class CommandSource {
 public:
  virtual ~CommandSource() = default;
  // dt [s] since the previous Step (0 on the first).
  virtual ControlOutput Step(double t, double dt, const OnboardEstimate& est) = 0;
};

struct FlightLoopParams {
  double stale_after = 0.25;          // [s] oldest estimate a command may use, (0, 5]
  double attitude_stale_after = 0.5;  // [s] oldest autopilot attitude used as a prior, (0, 5]
  double heartbeat_period = 1.0;      // [s] (0, 10]
  double hover_thrust = 0.5;          // [-] normalised throttle that holds hover, (0, 1)
  double mass = 1.0;                  // [kg] for the thrust normalisation, (0, 100]
  double gravity = 9.81;              // [m/s^2]
  std::uint8_t target_system = 1;     // the autopilot's MAVLink system id
  std::uint8_t target_component = 1;  // and component id (1 = MAV_COMP_ID_AUTOPILOT1)
  double disarm_period = 0.2;         // [s] between disarm attempts, (0, 5]
  int disarm_attempts = 25;           // [-] 1..1000
  bool force_disarm = false;          // param2 = 21196: disarm even if not detected landed
};

// Throws std::invalid_argument when a value is outside the ranges above.
void ValidateFlightLoopParams(const FlightLoopParams& p);

class FlightLoop {
 public:
  struct Stats {
    std::uint64_t frames = 0;
    std::uint64_t valid_estimates = 0;
    std::uint64_t ticks = 0;
    std::uint64_t attitude_targets = 0;  // SET_ATTITUDE_TARGET sent (zero-thrust ones included)
    std::uint64_t stale_ticks = 0;       // ticks that sent no command: estimate stale/invalid
    std::uint64_t heartbeats = 0;
    std::uint64_t disarm_commands = 0;
    std::uint64_t attitude_messages = 0;  // ATTITUDE / HIGHRES_IMU taken
    std::uint64_t inertial_samples = 0;   // handed to the pose source (OnInertial)
  };

  // The estimator, commander and encoder must outlive the loop.
  FlightLoop(const FlightLoopParams& params, PoseSource* estimator, CommandSource* commander,
             mavlink::Encoder* encoder, double t0);

  void OnMavlink(double t, const mavlink::Frame& frame);
  const OnboardEstimate& OnFrame(double t_frame, const cv::Mat& image);
  std::vector<std::vector<std::uint8_t>> Tick(double t);

  // The prior OnFrame would use at t (quadland convention), if any.
  std::optional<Euler> AttitudePrior(double t) const;
  const OnboardEstimate& estimate() const { return estimate_; }
  const std::optional<ControlOutput>& last_output() const { return last_output_; }
  bool motor_cut() const { return cut_; }
  bool disarm_acknowledged() const { return disarm_acked_; }
  const Stats& stats() const { return stats_; }

 private:
  std::uint32_t BootMs(double t) const;
  void Forward(double t, const InertialSample& s);
  void CutTick(double t, bool first, std::vector<std::vector<std::uint8_t>>* out);
  std::vector<std::uint8_t> AttitudeTarget(double t, double roll_ned, double pitch_ned,
                                           double yaw_rate_frd, double thrust_norm);

  FlightLoopParams params_;
  PoseSource* estimator_;
  CommandSource* commander_;
  mavlink::Encoder* encoder_;
  double t0_;
  OnboardEstimate estimate_;
  std::optional<ControlOutput> last_output_;
  // Autopilot attitude (MAVLink convention) and when it arrived.
  std::optional<Euler> ap_attitude_ned_;
  double ap_attitude_t_ = 0.0;
  std::optional<Euler> ap_tilt_ned_;  // from HIGHRES_IMU
  double ap_tilt_t_ = 0.0;
  double last_heartbeat_t_ = 0.0;
  bool heartbeat_sent_ = false;
  std::optional<double> last_step_t_;
  bool cut_ = false;
  bool disarm_acked_ = false;
  int disarm_sent_ = 0;
  double last_disarm_t_ = 0.0;
  Stats stats_;
};

}  // namespace quadland::onboard
