#include "sim/trial_params.h"

#include <string>

namespace quadland::sim {

using config::Range;

const config::Schema<TrialParams>& TrialParamsSchema() {
  using P = TrialParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("trial params");
    s.Number("control_rate", &P::control_rate, "Hz", "(0, 1000]",
             "controller and fusion output rate");
    s.Number("target_tolerance", &P::target_tolerance, "m", "(0, 10]",
             "touchdown error counted as on target");
    s.Number("max_contact_speed", &P::max_contact_speed, "m/s", "(0, 100]",
             "vertical speed at first contact above which: crash");
    s.Number("max_rest_tilt", &P::max_rest_tilt, "rad", "(0, pi]",
             "tilt at rest above which: crash (tipped over)");
    s.Number("max_flight_tilt", &P::max_flight_tilt, "rad", "(0, pi]",
             "tilt in flight above which: crash (lost control)");
    s.Number("rest_speed", &P::rest_speed, "m/s", "(0, 1]", "CM speed counted as at rest");
    s.Number("rest_time", &P::rest_time, "s", "(0, 10]", "at rest that long after the cut: over");
    s.Number("settle_timeout", &P::settle_timeout, "s", "(0, 60]",
             "after the cut, end the trial anyway");
    s.Number("hover_tolerance", &P::hover_tolerance, "m", "(0, 10]",
             "hover scenes: largest error (each axis) that counts as held");
    s.Number("hover_settle", &P::hover_settle, "s", "[0, 600]",
             "hover scenes: held from this long after acquisition");
    s.Number("estimator_delay", &P::estimator_delay, "s", "[0, 1]",
             "processing time added to a frame's delivery");
    s.Choice("flight_link", &P::flight_link,
             {{"direct", FlightLink::kDirect}, {"mavlink", FlightLink::kMavlink}},
             "MAVLink messages' contents in memory, or encoded as MAVLink 2 bytes");
    s.Choice("landing_control", &P::landing_control,
             {{"thesis", LandingControl::kThesis},
              {"autopilot_precland", LandingControl::kAutopilotPrecland}},
             "the flight stack's controller flies, or the autopilot's precision landing");
    s.Number("hover_throttle", &P::hover_throttle, "", "(0, 1)",
             "the autopilot's normalised throttle that gives the controller's m g");
    s.Number("calib_focal_error", &P::calib_focal_error, "", "[-0.5, 0.5]",
             "relative error of the fx and fy the flight code is told");
    s.Number("calib_cx_error", &P::calib_cx_error, "px", "[-100, 100]", "error of cx");
    s.Number("calib_cy_error", &P::calib_cy_error, "px", "[-100, 100]", "error of cy");
    s.Number("calib_k1_error", &P::calib_k1_error, "", "[-1, 1]", "error of k1");
    s.Number("offboard_timeout", &P::offboard_timeout, "s", "(0, 60]",
             "autopilot: no setpoint this long: hold level at zero climb");
    s.Number("failsafe_land_after", &P::failsafe_land_after, "s", "(0, 600]",
             "autopilot: no setpoint this long (from the last): land and disarm");
    s.Number("failsafe_descent_speed", &P::failsafe_descent_speed, "m/s", "(0, 5]",
             "autopilot's failsafe descent speed (PX4 MPC_LAND_SPEED)");
    return s;
  }();
  return schema;
}

TrialParams ParseTrialParams(config::Map& m) { return TrialParamsSchema().Parse(m); }

namespace {

// `at` and `duration` of a windowed fault (FaultWindow or a struct derived from it).
template <class W>
void WindowFields(config::Schema<W>& s) {
  s.Number("at", static_cast<double W::*>(&FaultWindow::at), "s", "[0, 1e6]", "start").Required();
  s.Number("duration", static_cast<double W::*>(&FaultWindow::duration), "s", "[0, 1e6]",
           "length of the window")
      .Required();
}

const config::Schema<FaultWindow>& FaultWindowSchema() {
  static const config::Schema<FaultWindow> schema = [] {
    config::Schema<FaultWindow> s("fault window");
    WindowFields(s);
    return s;
  }();
  return schema;
}

const config::Schema<GyroBiasStep>& GyroBiasStepSchema() {
  using P = GyroBiasStep;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("gyro bias step");
    s.Number("at", &P::at, "s", "[0, 1e6]", "start").Required();
    s.Vector("rate_B", &P::rate_B, "rad/s", "[-1, 1]", "bias added to the gyro from then on")
        .Required();
    return s;
  }();
  return schema;
}

const config::Schema<AccelSpike>& AccelSpikeSchema() {
  using P = AccelSpike;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("accel spike");
    WindowFields(s);
    s.Vector("accel_B", &P::accel_B, "m/s^2", "[-200, 200]", "specific force added over the window")
        .Required();
    return s;
  }();
  return schema;
}

const config::Schema<AttitudeJump>& AttitudeJumpSchema() {
  using P = AttitudeJump;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("attitude jump");
    s.Number("at", &P::at, "s", "[0, 1e6]", "time of the jump").Required();
    s.Number("roll", &P::roll, "rad", "[-0.5, 0.5]", "roll error of the autopilot's estimate");
    s.Number("pitch", &P::pitch, "rad", "[-0.5, 0.5]", "pitch error of the autopilot's estimate");
    s.Number("yaw", &P::yaw, "rad", "[-pi, pi]", "yaw error of the autopilot's estimate");
    return s;
  }();
  return schema;
}

const config::Schema<RotorLoss>& RotorLossSchema() {
  using P = RotorLoss;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("rotor loss");
    s.Number("at", &P::at, "s", "[0, 1e6]", "start").Required();
    s.Integer("rotor", &P::rotor, "", "[0, 3]", "the rotor that loses thrust").Required();
    s.Number("fraction", &P::fraction, "", "[0, 1]", "share of its thrust lost").Required();
    return s;
  }();
  return schema;
}

const config::Schema<FrameTimeJump>& FrameTimeJumpSchema() {
  using P = FrameTimeJump;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("frame time jump");
    s.Number("at", &P::at, "s", "[0, 1e6]", "start").Required();
    s.Number("offset", &P::offset, "s", "[-10, 10]", "error of the frame timestamps from then on")
        .Required();
    return s;
  }();
  return schema;
}

}  // namespace

const config::Schema<FaultParams>& FaultParamsSchema() {
  using P = FaultParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("fault params");
    s.Intervals("board_hidden", &P::board_hidden, 1000, "s", "[0, 1e9]",
                "intervals [t0, t1) in which frames show no board");
    s.OptionalNumber("camera_dead_after", &P::camera_dead_after, "s", "[0, 1e9]",
                     "from then on the camera delivers no frame");
    s.Flag("board_absent", &P::board_absent, "the board is not on the dock");
    s.OptionalSection("gyro_bias_step", &P::gyro_bias_step, GyroBiasStepSchema());
    s.OptionalSection("accel_spike", &P::accel_spike, AccelSpikeSchema());
    s.OptionalSection("imu_stop", &P::imu_stop, FaultWindowSchema());
    s.OptionalSection("attitude_jump", &P::attitude_jump, AttitudeJumpSchema());
    s.OptionalSection("rotor_loss", &P::rotor_loss, RotorLossSchema());
    s.OptionalSection("camera_frozen", &P::camera_frozen, FaultWindowSchema());
    s.OptionalSection("frame_time_jump", &P::frame_time_jump, FrameTimeJumpSchema());
    s.OptionalSection("link_loss", &P::link_loss, FaultWindowSchema());
    s.Numbered("select", &P::select, kFaultCount,
               "the one fault kept: 1 gyro_bias_step, 2 accel_spike, 3 imu_stop, 4 "
               "attitude_jump, 5 rotor_loss, 6 camera_frozen, 7 frame_time_jump, 8 link_loss "
               "(0: all)");
    return s;
  }();
  return schema;
}

FaultParams ParseFaultParams(config::Map& m) { return FaultParamsSchema().Parse(m); }

FaultParams FaultParams::InEffect() const {
  FaultParams f = *this;
  if (select == Fault::kAll) return f;
  const auto keep = [&](auto& fault, Fault which) {
    if (select != which) fault.reset();
  };
  keep(f.gyro_bias_step, Fault::kGyroBiasStep);
  keep(f.accel_spike, Fault::kAccelSpike);
  keep(f.imu_stop, Fault::kImuStop);
  keep(f.attitude_jump, Fault::kAttitudeJump);
  keep(f.rotor_loss, Fault::kRotorLoss);
  keep(f.camera_frozen, Fault::kCameraFrozen);
  keep(f.frame_time_jump, Fault::kFrameTimeJump);
  keep(f.link_loss, Fault::kLinkLoss);
  f.select = Fault::kAll;
  return f;
}

}  // namespace quadland::sim
