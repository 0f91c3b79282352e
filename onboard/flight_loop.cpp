// The onboard loop's step machine (see flight_loop.h).
#include "onboard/flight_loop.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "onboard/frames.h"

namespace quadland::onboard {
namespace {

void Check(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("flight loop: " + what);
}

}  // namespace

void ValidateFlightLoopParams(const FlightLoopParams& p) {
  Check(p.stale_after > 0 && p.stale_after <= 5, "stale_after must be in (0, 5] s");
  Check(p.attitude_stale_after > 0 && p.attitude_stale_after <= 5,
        "attitude_stale_after must be in (0, 5] s");
  Check(p.heartbeat_period > 0 && p.heartbeat_period <= 10,
        "heartbeat_period must be in (0, 10] s");
  Check(p.hover_thrust > 0 && p.hover_thrust < 1, "hover_thrust must be in (0, 1)");
  Check(p.mass > 0 && p.mass <= 100, "mass must be in (0, 100] kg");
  Check(p.gravity > 0 && p.gravity <= 20, "gravity must be in (0, 20] m/s^2");
  Check(p.disarm_period > 0 && p.disarm_period <= 5, "disarm_period must be in (0, 5] s");
  Check(p.disarm_attempts >= 1 && p.disarm_attempts <= 1000, "disarm_attempts must be 1..1000");
}

FlightLoop::FlightLoop(const FlightLoopParams& params, PoseSource* estimator,
                       CommandSource* commander, mavlink::Encoder* encoder, double t0)
    : params_(params), estimator_(estimator), commander_(commander), encoder_(encoder), t0_(t0) {
  ValidateFlightLoopParams(params_);
  if (estimator_ == nullptr || commander_ == nullptr || encoder_ == nullptr) {
    throw std::invalid_argument("flight loop: estimator, commander and encoder are required");
  }
}

void FlightLoop::OnMavlink(double t, const mavlink::Frame& frame) {
  // Only the autopilot we command speaks for the vehicle.
  if (frame.system_id != params_.target_system) return;
  if (auto att = mavlink::DecodeAttitude(frame)) {
    const Euler e{att->roll, att->pitch, att->yaw};
    const Vec3 rates_frd(att->rollspeed, att->pitchspeed, att->yawspeed);
    if (std::isfinite(e.roll) && std::isfinite(e.pitch) && std::isfinite(e.yaw)) {
      ap_attitude_ned_ = e;
      ap_attitude_t_ = t;
      ++stats_.attitude_messages;
      InertialSample s;
      const Euler q = SwapNedNwu(e);
      s.has_attitude = true;
      s.roll = q.roll;
      s.pitch = q.pitch;
      if (rates_frd.allFinite()) s.gyro_B = FrdToFlu(rates_frd);
      Forward(t, s);
    }
  } else if (auto imu = mavlink::DecodeHighresImu(frame)) {
    const Vec3 f(imu->xacc, imu->yacc, imu->zacc);
    const Vec3 w(imu->xgyro, imu->ygyro, imu->zgyro);
    // Bits 0..2 of fields_updated: xacc, yacc, zacc are new. A specific force far from 1 g
    // means the vehicle accelerates and the tilt formula does not hold.
    if ((imu->fields_updated & 0x7) == 0x7 && f.allFinite() &&
        std::abs(f.norm() - params_.gravity) < 0.2 * params_.gravity) {
      ap_tilt_ned_ = TiltFromSpecificForceFrd(f);
      ap_tilt_t_ = t;
      ++stats_.attitude_messages;
    }
    // Bits 0..5: accelerometer and gyro are new; a prediction needs both.
    if ((imu->fields_updated & 0x3F) == 0x3F && f.allFinite() && w.allFinite() &&
        f.norm() < 16.0 * params_.gravity) {
      InertialSample s;
      s.has_imu = true;
      s.accel_B = FrdToFlu(f);
      s.gyro_B = FrdToFlu(w);
      if (const auto prior = AttitudePrior(t)) {
        s.has_attitude = true;
        s.roll = prior->roll;
        s.pitch = prior->pitch;
      }
      Forward(t, s);
    }
  } else if (auto ack = mavlink::DecodeCommandAck(frame)) {
    if (ack->command == mavlink::kMavCmdComponentArmDisarm && cut_ &&
        ack->result == mavlink::kMavResultAccepted) {
      disarm_acked_ = true;
    }
  }
}

void FlightLoop::Forward(double t, const InertialSample& s) {
  ++stats_.inertial_samples;
  if (auto e = estimator_->OnInertial(t, s)) estimate_ = *e;
}

std::optional<Euler> FlightLoop::AttitudePrior(double t) const {
  const Euler* ned = nullptr;
  if (ap_attitude_ned_ && t - ap_attitude_t_ <= params_.attitude_stale_after &&
      t >= ap_attitude_t_ - 1e-9) {
    ned = &*ap_attitude_ned_;
  } else if (ap_tilt_ned_ && t - ap_tilt_t_ <= params_.attitude_stale_after &&
             t >= ap_tilt_t_ - 1e-9) {
    ned = &*ap_tilt_ned_;
  }
  if (ned == nullptr) return std::nullopt;
  Euler e = SwapNedNwu(*ned);
  e.yaw = 0.0;  // the autopilot's heading is not the board's
  return e;
}

const OnboardEstimate& FlightLoop::OnFrame(double t_frame, const cv::Mat& image) {
  ++stats_.frames;
  estimate_ = estimator_->Update(t_frame, image, AttitudePrior(t_frame));
  if (estimate_.pose.valid) ++stats_.valid_estimates;
  return estimate_;
}

std::uint32_t FlightLoop::BootMs(double t) const {
  const double ms = std::max(0.0, (t - t0_) * 1000.0);
  return static_cast<std::uint32_t>(std::fmod(ms, 4294967296.0));
}

std::vector<std::uint8_t> FlightLoop::AttitudeTarget(double t, double roll_ned, double pitch_ned,
                                                     double yaw_rate_frd, double thrust_norm) {
  mavlink::SetAttitudeTarget m;
  m.time_boot_ms = BootMs(t);
  const double yaw_ned = ap_attitude_ned_ ? ap_attitude_ned_->yaw : 0.0;
  m.q = QuaternionFromEulerNed(roll_ned, pitch_ned, yaw_ned);
  m.body_yaw_rate = static_cast<float>(yaw_rate_frd);
  m.thrust = static_cast<float>(std::clamp(thrust_norm, 0.0, 1.0));
  m.target_system = params_.target_system;
  m.target_component = params_.target_component;
  m.type_mask = mavlink::kIgnoreBodyRollRate | mavlink::kIgnoreBodyPitchRate;
  ++stats_.attitude_targets;
  return encoder_->Encode(m);
}

void FlightLoop::CutTick(double t, bool first, std::vector<std::vector<std::uint8_t>>* out) {
  out->push_back(AttitudeTarget(t, 0.0, 0.0, 0.0, 0.0));  // zero thrust, level
  if (disarm_sent_ >= params_.disarm_attempts) return;
  if (!first && t - last_disarm_t_ < params_.disarm_period) return;
  mavlink::CommandLong cmd;
  cmd.command = mavlink::kMavCmdComponentArmDisarm;
  cmd.param[0] = 0.0f;  // 0: disarm
  cmd.param[1] = params_.force_disarm ? 21196.0f : 0.0f;
  cmd.target_system = params_.target_system;
  cmd.target_component = params_.target_component;
  cmd.confirmation = static_cast<std::uint8_t>(std::min(disarm_sent_, 255));
  out->push_back(encoder_->Encode(cmd));
  ++disarm_sent_;
  last_disarm_t_ = t;
  ++stats_.disarm_commands;
}

std::vector<std::vector<std::uint8_t>> FlightLoop::Tick(double t) {
  ++stats_.ticks;
  std::vector<std::vector<std::uint8_t>> out;
  if (!heartbeat_sent_ || t - last_heartbeat_t_ >= params_.heartbeat_period) {
    mavlink::Heartbeat hb;
    hb.type = mavlink::kMavTypeOnboardController;
    hb.autopilot = mavlink::kMavAutopilotInvalid;
    hb.system_status = cut_ ? mavlink::kMavStateStandby : mavlink::kMavStateActive;
    out.push_back(encoder_->Encode(hb));
    heartbeat_sent_ = true;
    last_heartbeat_t_ = t;
    ++stats_.heartbeats;
  }

  if (cut_) {
    if (!disarm_acked_) CutTick(t, /*first=*/false, &out);
    return out;
  }

  const OnboardEstimate& est = estimate_;
  const double age = t - est.pose.t;
  const double vision_age = t - est.t_vision;
  if (!est.pose.valid || !(age <= params_.stale_after) || age < -1e-6 ||
      !(vision_age <= params_.stale_after) || vision_age < -1e-6) {
    ++stats_.stale_ticks;
    last_step_t_.reset();  // the controller restarts its derivatives after a gap
    return out;
  }
  const double dt = last_step_t_ ? std::max(0.0, t - *last_step_t_) : 0.0;
  last_step_t_ = t;
  const ControlOutput c = commander_->Step(t, dt, est);
  last_output_ = c;
  if (c.motor_cut) {
    cut_ = true;
    CutTick(t, /*first=*/true, &out);  // the first disarm attempt goes out in this very tick
    return out;
  }
  const controller::Trpy& u = c.trpy;
  if (!(std::isfinite(u.thrust) && std::isfinite(u.roll) && std::isfinite(u.pitch) &&
        std::isfinite(u.yaw_rate))) {
    ++stats_.stale_ticks;  // a non-finite command is never sent
    return out;
  }
  // As the trial runner: the autopilot holds its own estimate at the command, so the command
  // carries that estimate's error as the pose source sees it.
  const Euler offset = estimator_->CommandOffset();
  const Euler ned = SwapNedNwu(Euler{u.roll + offset.roll, u.pitch + offset.pitch, 0.0});
  const double thrust_norm = params_.hover_thrust * u.thrust / (params_.mass * params_.gravity);
  out.push_back(AttitudeTarget(t, ned.roll, ned.pitch, -u.yaw_rate, thrust_norm));
  return out;
}

}  // namespace quadland::onboard
