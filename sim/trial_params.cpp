#include "sim/trial_params.h"

#include <cmath>
#include <iterator>
#include <string>

namespace quadland::sim {

using config::Range;

TrialParams ParseTrialParams(config::Map& m) {
  TrialParams p;
  p.control_rate = m.Number("control_rate", p.control_rate, Range{0, 1000, true, false});
  p.target_tolerance = m.Number("target_tolerance", p.target_tolerance, Range::Positive(10));
  p.max_contact_speed = m.Number("max_contact_speed", p.max_contact_speed, Range::Positive(100));
  p.max_rest_tilt = m.Number("max_rest_tilt", p.max_rest_tilt, Range::Positive(M_PI));
  p.max_flight_tilt = m.Number("max_flight_tilt", p.max_flight_tilt, Range::Positive(M_PI));
  p.rest_speed = m.Number("rest_speed", p.rest_speed, Range::Positive(1));
  p.rest_time = m.Number("rest_time", p.rest_time, Range::Positive(10));
  p.settle_timeout = m.Number("settle_timeout", p.settle_timeout, Range::Positive(60));
  p.hover_tolerance = m.Number("hover_tolerance", p.hover_tolerance, Range::Positive(10));
  p.hover_settle = m.Number("hover_settle", p.hover_settle, Range::Closed(0, 600));
  p.estimator_delay = m.Number("estimator_delay", p.estimator_delay, Range::Closed(0, 1));
  const std::string link = m.Choice("flight_link", {"direct", "mavlink"}, "direct");
  p.flight_link = link == "mavlink" ? FlightLink::kMavlink : FlightLink::kDirect;
  const std::string control =
      m.Choice("landing_control", {"thesis", "autopilot_precland"}, "thesis");
  p.landing_control =
      control == "thesis" ? LandingControl::kThesis : LandingControl::kAutopilotPrecland;
  p.hover_throttle = m.Number("hover_throttle", p.hover_throttle, Range{0, 1, true, true});
  p.calib_focal_error = m.Number("calib_focal_error", 0.0, Range::Closed(-0.5, 0.5));
  p.calib_cx_error = m.Number("calib_cx_error", 0.0, Range::Closed(-100, 100));
  p.calib_cy_error = m.Number("calib_cy_error", 0.0, Range::Closed(-100, 100));
  p.calib_k1_error = m.Number("calib_k1_error", 0.0, Range::Closed(-1, 1));
  p.offboard_timeout = m.Number("offboard_timeout", p.offboard_timeout, Range::Positive(60));
  p.failsafe_land_after =
      m.Number("failsafe_land_after", p.failsafe_land_after, Range::Positive(600));
  p.failsafe_descent_speed =
      m.Number("failsafe_descent_speed", p.failsafe_descent_speed, Range::Positive(5));
  m.Finish();
  return p;
}

FaultParams ParseFaultParams(config::Map& m) {
  FaultParams f;
  if (m.Has("board_hidden")) {
    const YAML::Node list = m.Raw("board_hidden");
    if (!list.IsSequence() || list.size() > 1000) {
      m.FailAt(list, "board_hidden", "must be a list of [t0, t1] intervals [s]");
    }
    for (const auto& iv : list) {
      double t0 = 0, t1 = 0;
      bool ok = iv.IsSequence() && iv.size() == 2;
      if (ok) {
        try {
          t0 = iv[0].as<double>();
          t1 = iv[1].as<double>();
        } catch (const YAML::Exception&) {
          ok = false;
        }
      }
      if (!ok || !std::isfinite(t0) || !std::isfinite(t1) || !(t0 >= 0) || !(t1 > t0)) {
        m.FailAt(iv, "board_hidden", "each interval must be [t0, t1] with 0 <= t0 < t1 [s]");
      }
      f.board_hidden.emplace_back(t0, t1);
    }
  }
  if (m.Has("camera_dead_after")) {
    f.camera_dead_after = m.Number("camera_dead_after", Range::NonNegative(1e9));
  }
  f.board_absent = m.Boolean("board_absent", f.board_absent);
  const auto at = [](config::Map& s) { return s.Number("at", Range::NonNegative(1e6)); };
  const auto window = [&](config::Map& s) {
    FaultWindow w;
    w.at = at(s);
    w.duration = s.Number("duration", Range::NonNegative(1e6));
    return w;
  };
  if (auto s = m.OptionalSubMap("gyro_bias_step")) {
    f.gyro_bias_step.at = at(*s);
    f.gyro_bias_step.rate_B = s->Vec3("rate_B", Range::Closed(-1, 1));
    s->Finish();
  }
  if (auto s = m.OptionalSubMap("accel_spike")) {
    f.accel_spike.window = window(*s);
    f.accel_spike.accel_B = s->Vec3("accel_B", Range::Closed(-200, 200));
    s->Finish();
  }
  if (auto s = m.OptionalSubMap("imu_stop")) {
    f.imu_stop = window(*s);
    s->Finish();
  }
  if (auto s = m.OptionalSubMap("attitude_jump")) {
    f.attitude_jump.at = at(*s);
    f.attitude_jump.offset.roll = s->Number("roll", 0.0, Range::Closed(-0.5, 0.5));
    f.attitude_jump.offset.pitch = s->Number("pitch", 0.0, Range::Closed(-0.5, 0.5));
    f.attitude_jump.offset.yaw = s->Number("yaw", 0.0, Range::Closed(-M_PI, M_PI));
    s->Finish();
  }
  if (auto s = m.OptionalSubMap("rotor_loss")) {
    f.rotor_loss.at = at(*s);
    f.rotor_loss.rotor = s->Integer("rotor", Range::Closed(0, 3));
    f.rotor_loss.fraction = s->Number("fraction", Range::Closed(0, 1));
    s->Finish();
  }
  if (auto s = m.OptionalSubMap("camera_frozen")) {
    f.camera_frozen = window(*s);
    s->Finish();
  }
  if (auto s = m.OptionalSubMap("frame_time_jump")) {
    f.frame_time_jump.at = at(*s);
    f.frame_time_jump.offset = s->Number("offset", Range::Closed(-10, 10));
    s->Finish();
  }
  if (auto s = m.OptionalSubMap("link_loss")) {
    f.link_loss = window(*s);
    s->Finish();
  }
  constexpr int kFaults = static_cast<int>(std::size(kFaultNames));
  const int select = m.Integer("select", 0, Range::Closed(0, kFaults));
  m.Finish();
  // Keep only the selected fault (a sweep draws `select` per trial).
  const auto keep = [&](const char* name) {
    return select == 0 || std::string(kFaultNames[select - 1]) == name;
  };
  if (!keep("gyro_bias_step")) f.gyro_bias_step.at = kNever;
  if (!keep("accel_spike")) f.accel_spike.window.at = kNever;
  if (!keep("imu_stop")) f.imu_stop.at = kNever;
  if (!keep("attitude_jump")) f.attitude_jump.at = kNever;
  if (!keep("rotor_loss")) f.rotor_loss.at = kNever;
  if (!keep("camera_frozen")) f.camera_frozen.at = kNever;
  if (!keep("frame_time_jump")) f.frame_time_jump.at = kNever;
  if (!keep("link_loss")) f.link_loss.at = kNever;
  return f;
}

}  // namespace quadland::sim
