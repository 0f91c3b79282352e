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
// Only the autopilot we command (target_system) is listened to.
// Outputs per Tick(t): HEARTBEAT every heartbeat_period; when the stack's step is due, its
// command as SET_ATTITUDE_TARGET (type_mask: attitude, body yaw rate and thrust used;
// thrust normalised so that the controller's m g is hover_thrust), nothing for an invalid
// command, and from the rotor cut on a zero-thrust setpoint plus disarm attempts every
// disarm_period until acknowledged or disarm_attempts are used.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "flight/flight_stack.h"
#include "onboard/mavlink.h"

namespace quadland::onboard {

struct BridgeParams {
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
  bool empty() const { return !heartbeat && !attitude_target && !command; }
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

  // A camera frame (timestamps on the same clock as t).
  const estimator::FrameEstimate& OnFrame(const flight::FrameEvent& frame);

  bool StepDue(double t) const { return stack_->StepDue(t); }
  double NextStepTime() const { return stack_->NextStepTime(); }
  BridgeOutput Tick(double t);
  // The messages of a tick as MAVLink 2 frames from `encoder`, in the order heartbeat, attitude
  // target, command.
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
  Stats stats_;
};

}  // namespace quadland::onboard
