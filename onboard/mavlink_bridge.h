// The flight stack's edge to the autopilot: MAVLink messages in, converted once to quadland's
// frames (onboard/frames.h) and handed to flight::FlightStack as events; the stack's command out
// as SET_ATTITUDE_TARGET, its rotor cut as a disarm COMMAND_LONG repeated until acknowledged.
// quadland-onboard runs it on the vehicle and the simulator runs it against its autopilot model,
// so both fly the same conversions, the same stack and the same command encoding.
//
// Inputs (time t [s] is when the message reached the flight computer, the clock of the camera's
// timestamps):
//   ATTITUDE            roll/pitch: the attitude filter's reference; yaw: kept for the command's
//                       quaternion (the autopilot's heading, not the board's).
//   HIGHRES_IMU         gyro + accelerometer (fields_updated bits 0..5), one IMU event each.
//   VFR_HUD             alt and climb: the autopilot's baro-aided vertical estimate, for flight
//                       without the board (PX4's VFR_HUD stream and ArduPilot's send_vfr_hud).
//   EXTENDED_SYS_STATE  landed_state ON_GROUND: the land detector (PX4 commander and ArduPilot
//                       GCS_MAVLINK both send it; see the README).
//   COMMAND_ACK         for the disarm command.
//   LOCAL_POSITION_NED  the autopilot's local position (output landing-target, frame local NED)
//                       and its velocity, turned to X north, Z up: the stack's OnNavigation.
// Only the autopilot we command (target_system) is listened to.
// Output kAttitude (the default), per Tick(t): HEARTBEAT every heartbeat_period; when the stack's
// step is due, its command as SET_ATTITUDE_TARGET (type_mask: attitude, body yaw rate and thrust
// used; thrust normalised so that the controller's m g is hover_thrust), nothing for an invalid
// command, and from the rotor cut on a zero-thrust setpoint plus disarm attempts every
// disarm_period until acknowledged or disarm_attempts are used.
// Output kLandingTarget: the autopilot flies its own precision landing (PX4 precland, ArduPilot
// AC_PrecLand) and the bridge only reports the target: each camera frame with a board pose gives
// one LANDING_TARGET (time_usec = the frame's capture time), sent with the next tick; the stack
// still steps (its log), but no setpoint and no disarm go out. In target_frame kLocalNed (PX4)
// x, y, z are the board's reference point in the autopilot's local NED frame: its position
// (LOCAL_POSITION_NED, extrapolated with its velocity to the capture time) plus the
// vision's target offset (gravity-aligned, in the board's frame) turned by the difference of
// its heading (ATTITUDE yaw at the capture time) and the vision's; no message
// before the first LOCAL_POSITION_NED. In kBodyFrd (ArduPilot) x, y, z are the offset from the
// CM in body FRD. Both fill angle_x/angle_y (camera frame), distance, q (the board's orientation,
// x toward its printed top, z down, in that frame), type vision fiducial, position_valid 1.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "flight/flight_stack.h"
#include "onboard/mavlink.h"

namespace quadland::onboard {

// What the bridge sends the autopilot: attitude setpoints (the thesis' controller flies) or the
// landing target (the autopilot's precision landing flies).
enum class OutputMode { kAttitude, kLandingTarget };
// The MAV_FRAME of LANDING_TARGET's position: local NED (what PX4 reads) or body FRD (ArduPilot).
enum class TargetFrame { kLocalNed, kBodyFrd };

// "attitude" | "landing-target" and "local-ned" | "body-frd"; std::invalid_argument otherwise.
OutputMode ParseOutputMode(const std::string& name);
TargetFrame ParseTargetFrame(const std::string& name);

struct BridgeParams {
  OutputMode output = OutputMode::kAttitude;
  TargetFrame target_frame = TargetFrame::kLocalNed;
  double heartbeat_period = 1.0;      // [s] (0, 10]
  double hover_thrust = 0.5;          // [-] normalised throttle that holds hover, (0, 1)
  std::uint8_t target_system = 1;     // the autopilot's MAVLink system id
  std::uint8_t target_component = 1;  // and component id (1 = MAV_COMP_ID_AUTOPILOT1)
  double disarm_period = 0.2;         // [s] between disarm attempts, (0, 5]
  int disarm_attempts = 25;           // [-] 1..1000
  bool force_disarm = false;          // param2 = 21196: disarm even if not detected landed
};

// Throws std::invalid_argument when a value is outside the ranges above.
void ValidateBridgeParams(const BridgeParams& p);

// What one tick sends, before encoding.
struct BridgeOutput {
  std::optional<mavlink::Heartbeat> heartbeat;
  std::optional<mavlink::SetAttitudeTarget> attitude_target;
  std::optional<mavlink::CommandLong> command;
  std::optional<mavlink::LandingTarget> landing_target;
  bool empty() const { return !heartbeat && !attitude_target && !command && !landing_target; }
};

class MavlinkBridge {
 public:
  struct Stats {
    std::uint64_t frames = 0;
    std::uint64_t ticks = 0;
    std::uint64_t steps = 0;
    std::uint64_t attitude_targets = 0;  // SET_ATTITUDE_TARGET sent (zero-thrust ones included)
    std::uint64_t no_command_steps = 0;  // steps whose command was invalid (nothing sent)
    std::uint64_t heartbeats = 0;
    std::uint64_t disarm_commands = 0;
    std::uint64_t attitude_messages = 0;
    std::uint64_t imu_messages = 0;
    std::uint64_t landed_messages = 0;
    std::uint64_t altitude_messages = 0;
    std::uint64_t local_position_messages = 0;
    std::uint64_t landing_targets = 0;           // LANDING_TARGET sent
    std::uint64_t targets_without_position = 0;  // poses not sent: no LOCAL_POSITION_NED yet
  };

  // stack must outlive the bridge. t0: the clock's value at boot (for time_boot_ms).
  MavlinkBridge(const BridgeParams& params, flight::FlightStack* stack, double t0);

  // A checked frame from the link: decoded and handed to the handlers below.
  void OnMavlink(double t, const mavlink::Frame& frame);
  void OnAttitude(double t, const mavlink::Attitude& m);
  void OnHighresImu(double t, const mavlink::HighresImu& m);
  void OnExtendedSysState(double t, const mavlink::ExtendedSysState& m);
  void OnVfrHud(double t, const mavlink::VfrHud& m);
  void OnCommandAck(double t, const mavlink::CommandAck& m);
  void OnLocalPositionNed(double t, const mavlink::LocalPositionNed& m);

  // A camera frame (timestamps on the same clock as t).
  const estimator::FrameEstimate& OnFrame(const flight::FrameEvent& frame);

  bool StepDue(double t) const { return stack_->StepDue(t); }
  double NextStepTime() const { return stack_->NextStepTime(); }
  BridgeOutput Tick(double t);
  // The messages of a tick as MAVLink 2 frames from `encoder`, in the order heartbeat, attitude
  // target, command, landing target.
  static std::vector<std::vector<std::uint8_t>> Encode(const BridgeOutput& out,
                                                       mavlink::Encoder* encoder);

  const flight::FlightStack& stack() const { return *stack_; }
  bool motor_cut() const { return cut_; }
  bool disarm_acknowledged() const { return disarm_acked_; }
  const Stats& stats() const { return stats_; }

 private:
  std::uint32_t BootMs(double t) const;
  mavlink::SetAttitudeTarget AttitudeTarget(double t, const controller::Trpy& u) const;
  void CutTick(double t, bool first, BridgeOutput* out);
  void TargetFromFrame(double t_capture, const estimator::FrameEstimate& e);
  std::optional<Vec3> LocalPositionAt(double t) const;  // [m] NED
  double HeadingAt(double t) const;                     // [rad] the autopilot's yaw (NED)

  struct TimedAttitude {
    double t;
    Euler ned;
  };
  struct TimedPosition {
    double t;
    Vec3 p_ned, v_ned;
  };

  BridgeParams params_;
  flight::FlightStack* stack_;
  double t0_;
  double yaw_ned_ = 0.0;  // [rad] the autopilot's heading (last ATTITUDE)
  double last_heartbeat_t_ = 0.0;
  bool heartbeat_sent_ = false;
  bool cut_ = false;
  bool disarm_acked_ = false;
  int disarm_sent_ = 0;
  double last_disarm_t_ = 0.0;
  std::deque<TimedAttitude> attitudes_;  // output kLandingTarget: the last second of ATTITUDE
  std::deque<TimedPosition> positions_;  // and of LOCAL_POSITION_NED
  std::optional<mavlink::LandingTarget> pending_target_;
  Stats stats_;
};

}  // namespace quadland::onboard
