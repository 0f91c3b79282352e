#include "sim/trial_params.h"

#include <cmath>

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
  m.Finish();
  return f;
}

}  // namespace quadland::sim
