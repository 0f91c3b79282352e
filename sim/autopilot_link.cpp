// The simulated autopilot's link (see autopilot_link.h).
#include "sim/autopilot_link.h"

#include <algorithm>
#include <cmath>

#include "onboard/frames.h"

namespace quadland::sim {
namespace mav = onboard::mavlink;

namespace {

// The failsafe's climb loop (PX4 altitude-hold style): a PI on the climb error in units of g,
// around the believed hover thrust, within half to one and a half of it.
controller::PidGains FailsafeClimbGains() {
  constexpr double kG = 9.81;
  controller::PidGains g = controller::MakeGains(2.0 / kG, 1.0 / kG, 0.0, 2.0 / kG);
  g.out_min = -0.5;
  g.out_max = 0.5;
  return g;
}

constexpr std::uint8_t kAutopilotSystem = 1;
constexpr std::uint8_t kAutopilotComponent = 1;
constexpr std::uint8_t kCompanionComponent = 191;  // MAV_COMP_ID_ONBOARD_COMPUTER

void Dispatch(onboard::MavlinkBridge* bridge, double t, const mav::Attitude& m) {
  bridge->OnAttitude(t, m);
}
void Dispatch(onboard::MavlinkBridge* bridge, double t, const mav::HighresImu& m) {
  bridge->OnHighresImu(t, m);
}
void Dispatch(onboard::MavlinkBridge* bridge, double t, const mav::ExtendedSysState& m) {
  bridge->OnExtendedSysState(t, m);
}
void Dispatch(onboard::MavlinkBridge* bridge, double t, const mav::VfrHud& m) {
  bridge->OnVfrHud(t, m);
}
void Dispatch(onboard::MavlinkBridge* bridge, double t, const mav::CommandAck& m) {
  bridge->OnCommandAck(t, m);
}
void Dispatch(onboard::MavlinkBridge* bridge, double t, const mav::LocalPositionNed& m) {
  bridge->OnLocalPositionNed(t, m);
}

}  // namespace

AutopilotLink::AutopilotLink(const AutopilotLinkParams& params, onboard::MavlinkBridge* bridge,
                             const controller::Trpy& initial, BridgeInputObserver* observer)
    : p_(params),
      bridge_(bridge),
      observer_(observer),
      autopilot_encoder_(kAutopilotSystem, kAutopilotComponent),
      companion_encoder_(kAutopilotSystem, kCompanionComponent),
      failsafe_climb_(FailsafeClimbGains()) {
  command_ = initial;
}

template <typename M>
void AutopilotLink::ToBridge(double t, const M& m) {
  if (ActiveAt(p_.link_loss, t)) return;
  if (p_.mode == FlightLink::kDirect && observer_ == nullptr) {
    Dispatch(bridge_, t, m);
    return;
  }
  const std::vector<std::uint8_t> bytes = autopilot_encoder_.Encode(m);
  if (observer_ != nullptr) observer_->OnMavlink(t, bytes);
  if (p_.mode == FlightLink::kDirect) {
    Dispatch(bridge_, t, m);
    return;
  }
  for (const mav::Frame& f : to_bridge_.Push(bytes)) bridge_->OnMavlink(t, f);
}

void AutopilotLink::SendSensors(const TrialWorld::Sensors& s, double t_arrival) {
  const std::uint64_t usec = static_cast<std::uint64_t>(std::llround(s.t * 1e6));
  // ATTITUDE: the autopilot's estimate in NED, its rates (the gyro) in FRD.
  const Euler ned = onboard::SwapNedNwu(s.attitude);
  const Vec3 rates_frd = onboard::FrdToFlu(s.gyro_B);
  mav::Attitude a;
  a.time_boot_ms = static_cast<std::uint32_t>(usec / 1000);
  a.roll = static_cast<float>(ned.roll);
  a.pitch = static_cast<float>(ned.pitch);
  a.yaw = static_cast<float>(ned.yaw);
  a.rollspeed = static_cast<float>(rates_frd.x());
  a.pitchspeed = static_cast<float>(rates_frd.y());
  a.yawspeed = static_cast<float>(rates_frd.z());
  ToBridge(t_arrival, a);
  const Vec3 accel_frd = onboard::FrdToFlu(s.accel_B);
  mav::HighresImu imu;
  imu.time_usec = usec;
  imu.xacc = static_cast<float>(accel_frd.x());
  imu.yacc = static_cast<float>(accel_frd.y());
  imu.zacc = static_cast<float>(accel_frd.z());
  imu.xgyro = static_cast<float>(rates_frd.x());
  imu.ygyro = static_cast<float>(rates_frd.y());
  imu.zgyro = static_cast<float>(rates_frd.z());
  imu.fields_updated = 0x3F;  // accelerometer and gyro
  ToBridge(t_arrival, imu);
}

void AutopilotLink::SendAltitude(const BarometerSample& s, double t_arrival) {
  climb_ = s.climb;
  alt_ = s.alt;
  mav::VfrHud m;
  m.alt = static_cast<float>(s.alt);
  m.climb = static_cast<float>(s.climb);
  ToBridge(t_arrival, m);
}

void AutopilotLink::SendLanded(double t, bool landed) {
  if (failsafe_land_ && landed) armed_ = false;  // the autopilot's own land detector disarms
  mav::ExtendedSysState m;
  m.landed_state = landed ? mav::kMavLandedStateOnGround : mav::kMavLandedStateInAir;
  ToBridge(t, m);
}

void AutopilotLink::SendLocalPosition(const mav::LocalPositionNed& m, double t_arrival) {
  ToBridge(t_arrival, m);
}

void AutopilotLink::SendNavigation(const GnssSample& s, double t_arrival) {
  mav::LocalPositionNed m;
  m.time_boot_ms = static_cast<std::uint32_t>(std::llround(s.t * 1e3));
  m.x = static_cast<float>(s.p_G.x());
  m.y = static_cast<float>(-s.p_G.y());
  m.z = static_cast<float>(-alt_);
  m.vx = static_cast<float>(s.v_G.x());
  m.vy = static_cast<float>(-s.v_G.y());
  m.vz = static_cast<float>(-climb_);
  ToBridge(t_arrival, m);
}

void AutopilotLink::SendFrame(double t, const flight::FrameEvent& frame) {
  if (observer_ != nullptr) observer_->OnFrame(t, frame);
  bridge_->OnFrame(frame);
}

void AutopilotLink::Tick(double t) {
  if (observer_ != nullptr) observer_->OnTick(t);
  const onboard::BridgeOutput out = bridge_->Tick(t);
  if (ActiveAt(p_.link_loss, t)) return;
  if (p_.mode == FlightLink::kDirect) {
    Take(t, out);
    return;
  }
  // The bridge's bytes, parsed as the autopilot would.
  onboard::BridgeOutput parsed;
  for (const auto& bytes : onboard::MavlinkBridge::Encode(out, &companion_encoder_)) {
    for (const mav::Frame& f : to_autopilot_.Push(bytes)) {
      if (auto m = mav::DecodeHeartbeat(f)) parsed.heartbeat = *m;
      if (auto m = mav::DecodeSetAttitudeTarget(f)) parsed.attitude_target = *m;
      if (auto m = mav::DecodeCommandLong(f)) parsed.command = *m;
      if (auto m = mav::DecodeLandingTarget(f)) parsed.landing_target = *m;
    }
  }
  Take(t, parsed);
}

void AutopilotLink::Take(double t, const onboard::BridgeOutput& out) {
  if (out.landing_target && landing_target_sink_) landing_target_sink_(*out.landing_target);
  if (const auto& m = out.attitude_target;
      m && m->target_system == kAutopilotSystem && armed_ && !failsafe_land_) {
    const Euler e = onboard::SwapNedNwu(onboard::EulerNedFromQuaternion(m->q));
    command_.roll = e.roll;
    command_.pitch = e.pitch;
    command_.yaw_rate = -static_cast<double>(m->body_yaw_rate);  // FRD -> FLU
    command_.thrust = static_cast<double>(m->thrust) * p_.throttle_scale;
    last_setpoint_t_ = t;
  }
  if (const auto& m = out.command;
      m && m->target_system == kAutopilotSystem && m->command == mav::kMavCmdComponentArmDisarm) {
    if (m->param[0] == 0.0f) armed_ = false;
    mav::CommandAck ack;
    ack.command = m->command;
    ack.result = mav::kMavResultAccepted;
    ToBridge(t, ack);
  }
}

const controller::Trpy& AutopilotLink::Command(double t) {
  const double silent = t - last_setpoint_t_;
  if (!armed_ || silent <= p_.offboard_timeout) {
    failsafe_active_ = false;
    return command_;
  }
  if (!failsafe_active_) {
    failsafe_active_ = true;
    failsafe_alt_ = alt_;
    failsafe_t_ = t;
    failsafe_climb_.Reset();
  }
  failsafe_ = true;
  if (silent > p_.failsafe_land_after) failsafe_land_ = true;
  // Level; climb rate from the altitude error (1 / s, at most 0.5 m/s), or the descent speed.
  constexpr double kAltGain = 1.0;
  const double dt = std::clamp(t - failsafe_t_, 0.0, 0.1);
  failsafe_t_ = t;
  const double climb_d = failsafe_land_ ? -p_.failsafe_descent_speed
                                        : std::clamp(kAltGain * (failsafe_alt_ - alt_), -0.5, 0.5);
  failsafe_command_ = controller::Trpy{};
  failsafe_command_.thrust = p_.hover_thrust * (1.0 + failsafe_climb_.Step(climb_d, climb_, dt));
  return failsafe_command_;
}

}  // namespace quadland::sim
