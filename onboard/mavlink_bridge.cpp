// The flight stack's MAVLink edge (see mavlink_bridge.h).
#include "onboard/mavlink_bridge.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "onboard/frames.h"

namespace quadland::onboard {
namespace {

void Check(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("mavlink bridge: " + what);
}

// Keeps the samples of the last `span` seconds before t.
template <typename T>
void TrimHistory(std::deque<T>* h, double t, double span = 1.0) {
  while (!h->empty() && (h->front().t < t - span || h->front().t > t)) h->pop_front();
}

// The latest sample at or before t (the oldest if all are later); nullptr when empty.
template <typename T>
const T* SampleAt(const std::deque<T>& h, double t) {
  if (h.empty()) return nullptr;
  for (auto it = h.rbegin(); it != h.rend(); ++it) {
    if (it->t <= t) return &*it;
  }
  return &h.front();
}

// F = diag(1, -1, -1): G (NWU) <-> NED and FLU <-> FRD (onboard/frames.h).
Mat3 Flip() { return Vec3(1.0, -1.0, -1.0).asDiagonal(); }

std::array<float, 4> ToQuaternion(const Mat3& R) {
  const Quat q(R);
  return {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
          static_cast<float>(q.z())};
}

}  // namespace

OutputMode ParseOutputMode(const std::string& name) {
  if (name == "attitude") return OutputMode::kAttitude;
  if (name == "landing-target") return OutputMode::kLandingTarget;
  throw std::invalid_argument("unknown --output mode '" + name +
                              "': use attitude (SET_ATTITUDE_TARGET, the default) or "
                              "landing-target (LANDING_TARGET)");
}

TargetFrame ParseTargetFrame(const std::string& name) {
  if (name == "local-ned") return TargetFrame::kLocalNed;
  if (name == "body-frd") return TargetFrame::kBodyFrd;
  throw std::invalid_argument("unknown --target-frame '" + name +
                              "': use local-ned (PX4) or body-frd (ArduPilot)");
}

void ValidateBridgeParams(const BridgeParams& p) {
  Check(p.heartbeat_period > 0 && p.heartbeat_period <= 10,
        "heartbeat_period must be in (0, 10] s");
  Check(p.hover_thrust > 0 && p.hover_thrust < 1, "hover_thrust must be in (0, 1)");
  Check(p.disarm_period > 0 && p.disarm_period <= 5, "disarm_period must be in (0, 5] s");
  Check(p.disarm_attempts >= 1 && p.disarm_attempts <= 1000, "disarm_attempts must be 1..1000");
}

MavlinkBridge::MavlinkBridge(const BridgeParams& params, flight::FlightStack* stack, double t0)
    : params_(params), stack_(stack), t0_(t0) {
  ValidateBridgeParams(params_);
  if (stack_ == nullptr) throw std::invalid_argument("mavlink bridge: a flight stack is required");
}

void MavlinkBridge::OnMavlink(double t, const mavlink::Frame& frame) {
  if (frame.system_id != params_.target_system) return;
  if (auto m = mavlink::DecodeAttitude(frame)) {
    OnAttitude(t, *m);
  } else if (auto m = mavlink::DecodeHighresImu(frame)) {
    OnHighresImu(t, *m);
  } else if (auto m = mavlink::DecodeVfrHud(frame)) {
    OnVfrHud(t, *m);
  } else if (auto m = mavlink::DecodeExtendedSysState(frame)) {
    OnExtendedSysState(t, *m);
  } else if (auto m = mavlink::DecodeCommandAck(frame)) {
    OnCommandAck(t, *m);
  } else if (auto m = mavlink::DecodeLocalPositionNed(frame)) {
    OnLocalPositionNed(t, *m);
  }
}

void MavlinkBridge::OnAttitude(double t, const mavlink::Attitude& m) {
  if (!std::isfinite(m.roll) || !std::isfinite(m.pitch) || !std::isfinite(m.yaw)) return;
  ++stats_.attitude_messages;
  yaw_ned_ = m.yaw;
  if (params_.output == OutputMode::kLandingTarget) {
    attitudes_.push_back({t, Euler{m.roll, m.pitch, m.yaw}});
    TrimHistory(&attitudes_, t);
  }
  const Euler e = SwapNedNwu(Euler{m.roll, m.pitch, m.yaw});
  stack_->OnAttitude({t, e.roll, e.pitch, e.yaw});
}

void MavlinkBridge::OnHighresImu(double t, const mavlink::HighresImu& m) {
  // Bits 0..5 of fields_updated: accelerometer and gyro are new; a prediction needs both.
  if ((m.fields_updated & 0x3F) != 0x3F) return;
  ++stats_.imu_messages;
  flight::ImuEvent e;
  e.t = t;
  e.accel_B = FrdToFlu(Vec3(m.xacc, m.yacc, m.zacc));
  e.gyro_B = FrdToFlu(Vec3(m.xgyro, m.ygyro, m.zgyro));
  stack_->OnImu(e);
}

void MavlinkBridge::OnExtendedSysState(double t, const mavlink::ExtendedSysState& m) {
  ++stats_.landed_messages;
  stack_->OnLanded(t, m.landed_state == mavlink::kMavLandedStateOnGround);
}

void MavlinkBridge::OnVfrHud(double t, const mavlink::VfrHud& m) {
  if (!std::isfinite(m.alt) || !std::isfinite(m.climb)) return;
  ++stats_.altitude_messages;
  stack_->OnAltitude({t, m.alt, m.climb});
}

void MavlinkBridge::OnCommandAck(double t, const mavlink::CommandAck& m) {
  if (m.command == mavlink::kMavCmdComponentArmDisarm && cut_ &&
      m.result == mavlink::kMavResultAccepted) {
    disarm_acked_ = true;
  }
}

void MavlinkBridge::OnLocalPositionNed(double t, const mavlink::LocalPositionNed& m) {
  const Vec3 p(m.x, m.y, m.z), v(m.vx, m.vy, m.vz);
  if (!p.allFinite() || !v.allFinite()) return;
  ++stats_.local_position_messages;
  positions_.push_back({t, p, v});
  TrimHistory(&positions_, t);
  stack_->OnNavigation({t, FrdToFlu(p), FrdToFlu(v)});  // NED -> X north, Y west, Z up
}

const estimator::FrameEstimate& MavlinkBridge::OnFrame(const flight::FrameEvent& frame) {
  ++stats_.frames;
  const estimator::FrameEstimate& e = stack_->OnFrame(frame);
  if (params_.output == OutputMode::kLandingTarget && e.ok()) TargetFromFrame(frame.t_capture, e);
  return e;
}

std::optional<Vec3> MavlinkBridge::LocalPositionAt(double t) const {
  const TimedPosition* s = SampleAt(positions_, t);
  if (s == nullptr) return std::nullopt;
  return s->p_ned + s->v_ned * (t - s->t);
}

double MavlinkBridge::HeadingAt(double t) const {
  const TimedAttitude* s = SampleAt(attitudes_, t);
  return s == nullptr ? 0.0 : s->ned.yaw;
}

void MavlinkBridge::TargetFromFrame(double t_capture, const estimator::FrameEstimate& e) {
  // The board's reference point (G's origin) and orientation seen from the body.
  const Pose T_G_B = e.BestBodyPose();
  const Mat3 R_B_G = T_G_B.linear().transpose();
  const Vec3 p_B_T = -(R_B_G * T_G_B.translation());
  const Vec3 p_frd = FrdToFlu(p_B_T);
  const Mat3 R_frd_T = Flip() * R_B_G * Flip();  // target frame: x board top, z down
  const CameraMount& mount = stack_->config().vehicle.camera;
  const Vec3 p_C_T = mount.R_B_C.transpose() * (p_B_T - mount.p_B_C);

  mavlink::LandingTarget m;
  const double us = std::max(0.0, (t_capture - t0_) * 1e6);
  m.time_usec = static_cast<std::uint64_t>(std::llround(us));
  m.angle_x = static_cast<float>(std::atan2(p_C_T.x(), p_C_T.z()));
  m.angle_y = static_cast<float>(std::atan2(p_C_T.y(), p_C_T.z()));
  m.distance = static_cast<float>(p_B_T.norm());
  m.type = mavlink::kLandingTargetTypeVisionFiducial;
  m.position_valid = 1;
  Vec3 p = p_frd;
  Mat3 R = R_frd_T;
  if (params_.target_frame == TargetFrame::kBodyFrd) {
    m.frame = mavlink::kMavFrameBodyFrd;
  } else {
    const std::optional<Vec3> p_ned_B = LocalPositionAt(t_capture);
    if (!p_ned_B) {
      ++stats_.targets_without_position;
      return;
    }
    // Board frame to local NED: a turn about the vertical by the heading difference (the vision's
    // offset is gravity-aligned already, so the autopilot's roll and pitch errors stay out).
    const double yaw_G = EulerFromRotation(T_G_B.linear()).yaw;
    const Mat3 R_ned_T = RotationFromEuler(Euler{0.0, 0.0, HeadingAt(t_capture) + yaw_G});
    m.frame = mavlink::kMavFrameLocalNed;
    p = *p_ned_B + R_ned_T * Flip() * -T_G_B.translation();
    R = R_ned_T;
  }
  m.x = static_cast<float>(p.x());
  m.y = static_cast<float>(p.y());
  m.z = static_cast<float>(p.z());
  m.q = ToQuaternion(R);
  pending_target_ = m;
}

std::uint32_t MavlinkBridge::BootMs(double t) const {
  const double ms = std::max(0.0, (t - t0_) * 1000.0);
  return static_cast<std::uint32_t>(std::fmod(ms, 4294967296.0));
}

mavlink::SetAttitudeTarget MavlinkBridge::AttitudeTarget(double t,
                                                         const controller::Trpy& u) const {
  const controller::HoverParams& hover = stack_->config().controller.hover;
  const Euler ned = SwapNedNwu(Euler{u.roll, u.pitch, 0.0});
  mavlink::SetAttitudeTarget m;
  m.time_boot_ms = BootMs(t);
  m.q = QuaternionFromEulerNed(ned.roll, ned.pitch, yaw_ned_);
  m.body_yaw_rate = static_cast<float>(-u.yaw_rate);  // FLU -> FRD
  const double thrust = params_.hover_thrust * u.thrust / (hover.mass * hover.gravity);
  m.thrust = static_cast<float>(std::clamp(thrust, 0.0, 1.0));
  m.target_system = params_.target_system;
  m.target_component = params_.target_component;
  m.type_mask = mavlink::kIgnoreBodyRollRate | mavlink::kIgnoreBodyPitchRate;
  return m;
}

void MavlinkBridge::CutTick(double t, bool first, BridgeOutput* out) {
  out->attitude_target = AttitudeTarget(t, controller::Trpy{});  // zero thrust, level
  ++stats_.attitude_targets;
  if (disarm_sent_ >= params_.disarm_attempts) return;
  if (!first && t - last_disarm_t_ < params_.disarm_period) return;
  mavlink::CommandLong cmd;
  cmd.command = mavlink::kMavCmdComponentArmDisarm;
  cmd.param[0] = 0.0f;  // 0: disarm
  cmd.param[1] = params_.force_disarm ? 21196.0f : 0.0f;
  cmd.target_system = params_.target_system;
  cmd.target_component = params_.target_component;
  cmd.confirmation = static_cast<std::uint8_t>(std::min(disarm_sent_, 255));
  out->command = cmd;
  ++disarm_sent_;
  last_disarm_t_ = t;
  ++stats_.disarm_commands;
}

BridgeOutput MavlinkBridge::Tick(double t) {
  ++stats_.ticks;
  BridgeOutput out;
  if (!heartbeat_sent_ || t - last_heartbeat_t_ >= params_.heartbeat_period) {
    mavlink::Heartbeat hb;
    hb.type = mavlink::kMavTypeOnboardController;
    hb.autopilot = mavlink::kMavAutopilotInvalid;
    hb.system_status = cut_ ? mavlink::kMavStateStandby : mavlink::kMavStateActive;
    out.heartbeat = hb;
    heartbeat_sent_ = true;
    last_heartbeat_t_ = t;
    ++stats_.heartbeats;
  }
  if (!stack_->StepDue(t)) return out;
  ++stats_.steps;
  const flight::Command& c = stack_->Step(t).command;
  if (params_.output == OutputMode::kLandingTarget) {
    out.landing_target = pending_target_;
    if (pending_target_) ++stats_.landing_targets;
    pending_target_.reset();
    return out;
  }
  if (cut_) {
    if (!disarm_acked_) CutTick(t, /*first=*/false, &out);
  } else if (!c.valid) {
    ++stats_.no_command_steps;
  } else if (!c.motors_on) {
    cut_ = true;
    CutTick(t, /*first=*/true, &out);  // the first disarm attempt goes out in this very tick
  } else {
    out.attitude_target = AttitudeTarget(t, c.trpy);
    ++stats_.attitude_targets;
  }
  return out;
}

std::vector<std::vector<std::uint8_t>> MavlinkBridge::Encode(const BridgeOutput& out,
                                                             mavlink::Encoder* encoder) {
  std::vector<std::vector<std::uint8_t>> frames;
  if (out.heartbeat) frames.push_back(encoder->Encode(*out.heartbeat));
  if (out.attitude_target) frames.push_back(encoder->Encode(*out.attitude_target));
  if (out.command) frames.push_back(encoder->Encode(*out.command));
  if (out.landing_target) frames.push_back(encoder->Encode(*out.landing_target));
  return frames;
}

}  // namespace quadland::onboard
