// The simulated autopilot's side of its link to the flight computer, in lockstep with the world.
// It streams what PX4 streams to a companion computer - ATTITUDE and HIGHRES_IMU with every IMU
// sample, VFR_HUD (altitude and climb) at the barometer's rate, EXTENDED_SYS_STATE whenever the
// land detector changes - and takes what the flight
// computer's bridge (onboard/mavlink_bridge.h) sends: SET_ATTITUDE_TARGET (held until the next
// one) and the disarm COMMAND_LONG (rotors off, answered with an accepted COMMAND_ACK). With the
// autopilot's precision landing it also streams LOCAL_POSITION_NED and hands the bridge's
// LANDING_TARGET to that model (sim/precland.h).
// FlightLink::kMavlink encodes every message as MAVLink 2 bytes and parses them on the other side;
// kDirect hands the same message structs to the bridge's handlers. Message contents are float32
// in MAVLink's frames either way, so both modes give the same flight.
// Faults of the link: over faults.link_loss nothing passes either way. The autopilot's offboard
// failsafe (TrialParams: offboard_timeout, failsafe_land_after): without setpoints it first holds
// level at the altitude it had when the failsafe engaged, on its own altitude and climb estimate
// (VFR_HUD's source; a PI climb loop, as PX4's altitude hold, so a believed hover thrust that is
// off does not sink it), and takes the next setpoint; then it descends level and disarms when
// its land detector reports ground.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "controller/pid.h"
#include "controller/types.h"
#include "onboard/mavlink.h"
#include "onboard/mavlink_bridge.h"
#include "sim/gnss.h"
#include "sim/trial_params.h"
#include "sim/trial_world.h"

namespace quadland::sim {

// Everything the bridge is handed, in order (for the replay recording).
class BridgeInputObserver {
 public:
  virtual ~BridgeInputObserver() = default;
  virtual void OnMavlink(double t, const std::vector<std::uint8_t>& frame) = 0;
  virtual void OnFrame(double t, const flight::FrameEvent& frame) = 0;
  virtual void OnTick(double t) = 0;
};

struct AutopilotLinkParams {
  FlightLink mode = FlightLink::kDirect;
  double throttle_scale = 1.0;          // [N] per unit of normalised thrust (m g / hover throttle)
  double hover_thrust = 1.0;            // [N] the thrust the autopilot believes holds hover
  double offboard_timeout = 1.0;        // [s] (TrialParams)
  double failsafe_land_after = 5.0;     // [s]
  double failsafe_descent_speed = 0.7;  // [m/s]
  std::optional<FaultWindow> link_loss;
};

class AutopilotLink {
 public:
  // initial: the setpoint held until the first one arrives.
  AutopilotLink(const AutopilotLinkParams& params, onboard::MavlinkBridge* bridge,
                const controller::Trpy& initial, BridgeInputObserver* observer = nullptr);

  void SendSensors(const TrialWorld::Sensors& s, double t_arrival);
  void SendAltitude(const BarometerSample& s, double t_arrival);  // VFR_HUD
  void SendLanded(double t, bool landed);
  void SendFrame(double t, const flight::FrameEvent& frame);
  void SendLocalPosition(const onboard::mavlink::LocalPositionNed& m, double t_arrival);
  // LOCAL_POSITION_NED of the autopilot's navigation: x, y, vx, vy its GNSS-aided estimate (G
  // turned to NED by diag(1, -1, -1), as sim/precland.h), z and vz its baro-aided altitude and
  // climb (the last VFR_HUD's; z on the barometer's datum).
  void SendNavigation(const GnssSample& s, double t_arrival);
  // Where the LANDING_TARGET messages the bridge sends go (the autopilot's precision landing).
  using LandingTargetSink = std::function<void(const onboard::mavlink::LandingTarget&)>;
  void SetLandingTargetSink(LandingTargetSink sink) { landing_target_sink_ = std::move(sink); }
  // The bridge's tick at t and the autopilot taking what it sent.
  void Tick(double t);

  // The setpoint the autopilot flies at t: the flight computer's last, or its failsafe's.
  const controller::Trpy& Command(double t);
  bool armed() const { return armed_; }
  bool failsafe() const { return failsafe_; }  // the offboard failsafe has held or landed

 private:
  template <typename M>
  void ToBridge(double t, const M& m);
  void Take(double t, const onboard::BridgeOutput& out);

  AutopilotLinkParams p_;
  onboard::MavlinkBridge* bridge_;
  BridgeInputObserver* observer_;
  onboard::mavlink::Encoder autopilot_encoder_;  // the autopilot's messages (system 1, comp 1)
  onboard::mavlink::Encoder companion_encoder_;  // the bridge's
  onboard::mavlink::Parser to_bridge_, to_autopilot_;
  controller::Trpy command_;
  bool armed_ = true;
  double last_setpoint_t_ = 0.0;  // [s]
  double climb_ = 0.0;            // [m/s] the autopilot's climb estimate
  double alt_ = 0.0;              // [m] its altitude estimate
  bool failsafe_ = false;         // ever engaged
  bool failsafe_active_ = false;  // engaged now
  bool failsafe_land_ = false;
  double failsafe_alt_ = 0.0;       // [m] the altitude it holds
  double failsafe_t_ = 0.0;         // [s] its last step
  controller::Pid failsafe_climb_;  // climb error [m/s] -> thrust, relative to the hover thrust
  controller::Trpy failsafe_command_;
  LandingTargetSink landing_target_sink_;
};

}  // namespace quadland::sim
