// The flight stack (see flight_stack.h).
#include "flight/flight_stack.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace quadland::flight {
namespace {

// Filtered attitudes older than this are dropped: longer than any latency a frame may have.
constexpr double kPriorHistory = 2.0;  // [s]

// A sample taken at t_sample is fresh at t when it is at most `gap` old and not from the future.
bool Fresh(double t, double t_sample, double gap) {
  return t - t_sample <= gap && t >= t_sample - 1e-9;
}

bool Finite(const controller::Trpy& u) {
  return std::isfinite(u.thrust) && std::isfinite(u.roll) && std::isfinite(u.pitch) &&
         std::isfinite(u.yaw_rate);
}

// The landing controller's parts: tuning, vehicle and pad from the configuration, the camera
// the calibration the stack is given.
controller::LandingParams LandingParamsOf(const FlightConfig& c, const CameraModel& camera) {
  return {c.controller.landing, c.vehicle, c.pad, camera};
}

// The stack's keys a scene may set too (its rates come from the trial and the vehicle).
void AddSceneStackFields(config::Schema<StackParams>& s) {
  using S = StackParams;
  s.Number("max_imu_gap", &S::max_imu_gap, "s", "(0, 5]",
           "IMU silence that stops commands and resets the fusion");
  s.Number("max_frame_lead", &S::max_frame_lead, "s", "[0, 5]",
           "a frame captured further past the latest IMU sample is stale");
  s.Number("max_specific_force_error", &S::max_specific_force_error, "m/s^2", "(0, 1000]",
           "a specific force further than this from hover's is not flight");
  s.Number("clock_step_tolerance", &S::clock_step_tolerance, "s", "(0, 1]",
           "a frame delay further than this from the established one may be a clock step");
  s.Integer("clock_step_frames", &S::clock_step_frames, "", "[1, 100]",
            "frames in a row that agree on a new delay: a camera clock step");
  s.Number("max_velocity_disagreement", &S::max_velocity_disagreement, "m/s", "[0, 100]",
           "over a still board, a fused velocity this far from the autopilot's resets the fusion; "
           "0 = off");
  s.Number("velocity_disagreement_time", &S::velocity_disagreement_time, "s", "(0, 10]",
           "for this long");
  s.Flag("blind_gnss", &S::blind_gnss,
         "blind flight over a still board holds over where it last saw the board on the "
         "autopilot's GNSS-aided position and velocity");
}

const config::Schema<StackParams>& SceneStackParamsSchema() {
  static const config::Schema<StackParams> schema = [] {
    config::Schema<StackParams> s("flight stack");
    AddSceneStackFields(s);
    s.Removed("control_rate", "a scene sets it with trial.control_rate");
    s.Removed("imu_rate", "a scene takes it from the vehicle asset's imu.rate");
    return s;
  }();
  return schema;
}

// The sections a flight file and a scene's `flight:` have alike.
void AddSharedSections(config::Schema<FlightConfig>& s) {
  using F = FlightConfig;
  s.Section("estimator", &F::estimator, estimator::EstimatorConfigSchema());
  s.Section("fusion", &F::fusion, estimator::FusionConfigSchema());
  s.Section("board_motion", &F::board_motion, estimator::BoardMotionConfigSchema());
  s.Section("controller", &F::controller, controller::ControllerParamsSchema());
}

}  // namespace

const config::Schema<StackParams>& StackParamsSchema() {
  using S = StackParams;
  static const config::Schema<S> schema = [] {
    config::Schema<S> s("flight stack");
    s.Number("control_rate", &S::control_rate, "Hz", "(0, 1000]", "controller steps");
    s.Number("imu_rate", &S::imu_rate, "Hz", "(0, 10000]",
             "nominal IMU rate (the first sample's interval)");
    AddSceneStackFields(s);
    return s;
  }();
  return schema;
}

const config::Schema<FlightConfig>& FlightConfigSchema() {
  using F = FlightConfig;
  static const config::Schema<F> schema = [] {
    config::Schema<F> s("flight config");
    AddSharedSections(s);
    s.Section("vehicle", &F::vehicle, controller::VehicleGeometrySchema());
    s.Section("pad", &F::pad, controller::PadGeometrySchema());
    s.Section("stack", &F::stack, StackParamsSchema());
    s.Rule({"vehicle"},
           [](const F& f) { return controller::GearRule(f.controller.landing, f.vehicle); });
    s.Rule({"pad"}, [](const F& f) { return controller::PadRule(f.controller.landing, f.pad); });
    return s;
  }();
  return schema;
}

const config::Schema<FlightConfig>& SceneFlightConfigSchema() {
  using F = FlightConfig;
  static const config::Schema<F> schema = [] {
    config::Schema<F> s("flight config");
    AddSharedSections(s);
    s.Section("stack", &F::stack, SceneStackParamsSchema());
    s.Removed("vehicle", "a scene takes it from the vehicle asset (camera_mount, landing_gear)");
    s.Removed("pad", "a scene takes it from the dock");
    return s;
  }();
  return schema;
}

StackParams ParseStackParams(config::Map& m) { return StackParamsSchema().Parse(m); }

FlightConfig ParseFlightConfig(config::Map& m) { return FlightConfigSchema().Parse(m); }

FlightStack::FlightStack(const estimator::Board& board, const CameraModel& camera,
                         const FlightConfig& config)
    : config_(config),
      estimator_(board, camera, config_.vehicle.camera, config_.estimator),
      fusion_(config_.fusion),
      board_motion_(config_.board_motion),
      attitude_filter_(config_.estimator.attitude_filter),
      controller_(config_.controller.hover, LandingParamsOf(config_, camera)),
      control_period_(1.0 / config.stack.control_rate) {
  FlightConfigSchema().Validate(config_);
  record_.fusion = &fusion_.state();
  record_.frame = &last_frame_;
  record_.board_motion = &board_motion_.motion();
}

void FlightStack::ResetInertial() {
  if (fusion_.state().initialized || last_imu_t_) ++resets_;
  fusion_ = estimator::PoseFusion(config_.fusion);
  board_motion_.Reset();
  attitude_filter_.Reset();
  filtered_.clear();
  last_imu_t_.reset();
}

void FlightStack::OnAttitude(const AttitudeEvent& e) {
  if (!std::isfinite(e.t) || !std::isfinite(e.roll) || !std::isfinite(e.pitch)) return;
  attitude_ = e;
  if (config_.board_motion.enabled && std::isfinite(e.yaw)) {
    headings_.emplace_back(e.t, e.yaw);
    while (headings_.front().first < e.t - kPriorHistory) headings_.pop_front();
  }
}

void FlightStack::OnImu(const ImuEvent& e) {
  if (!attitude_ || !std::isfinite(e.t) || !e.gyro_B.allFinite() || !e.accel_B.allFinite()) return;
  if (last_imu_t_ && (e.t < *last_imu_t_ || e.t - *last_imu_t_ > config_.stack.max_imu_gap)) {
    ResetInertial();
  }
  const double dt = last_imu_t_ ? e.t - *last_imu_t_ : 1.0 / config_.stack.imu_rate;
  const Euler reference{attitude_->roll, attitude_->pitch, 0.0};
  attitude_filter_.Step(dt, e.gyro_B, reference);
  filtered_.push_back({e.t, attitude_filter_.attitude(), e.gyro_B});
  while (!filtered_.empty() && filtered_.front().t < e.t - kPriorHistory) filtered_.pop_front();
  // The fusion rotates the sample with the filtered attitude less the prior-bias estimate, the
  // same correction the vision prior gets.
  const Euler attitude = estimator_.CorrectedAttitude(attitude_filter_.attitude());
  estimator::ImuSample in;
  in.gyro_B = e.gyro_B;
  const Vec3 hover_B(0.0, 0.0, config_.fusion.gravity);
  if ((e.accel_B - hover_B).norm() <= config_.stack.max_specific_force_error || !last_accel_B_) {
    last_accel_B_ = e.accel_B;
  } else {
    ++implausible_imu_;
  }
  in.accel_B = *last_accel_B_;
  in.roll = attitude.roll;
  in.pitch = attitude.pitch;
  if (config_.estimator.prior_bias.tilting_board) {
    // The correction is the board's tilt: gravity points along the uncorrected attitude's vertical.
    const Euler& world = attitude_filter_.attitude();
    in.up_H = RotationFromEuler({attitude.roll, attitude.pitch, 0.0}) *
              RotationFromEuler({world.roll, world.pitch, 0.0}).transpose() * Vec3::UnitZ();
  }
  const estimator::BoardMotion& bm = board_motion_.motion();
  if (bm.valid && Fresh(e.t, bm.t, config_.board_motion.max_gap)) in.frame_accel_G = bm.a_D;
  fusion_.Predict(e.t, dt, in);
  last_imu_t_ = e.t;
  imu_since_frame_ = true;
  const estimator::FusionState& fs = fusion_.state();
  if (!fs.p_G_B.allFinite() || !fs.v_G.allFinite() || !fs.covariance.allFinite()) {
    ResetInertial();  // never keep a diverged filter
  }
}

const FlightStack::ImuHistory* FlightStack::HistoryBefore(double t) const {
  for (auto it = filtered_.rbegin(); it != filtered_.rend(); ++it) {
    if (it->t < t - 1e-9) return &*it;
  }
  return nullptr;
}

std::optional<Euler> FlightStack::PriorBefore(double t) const {
  if (const ImuHistory* h = HistoryBefore(t)) return h->filtered;
  if (attitude_) return Euler{attitude_->roll, attitude_->pitch, 0.0};
  return std::nullopt;
}

std::optional<estimator::FrameMotion> FlightStack::MotionAt(double t) const {
  const ImuHistory* h = HistoryBefore(t);
  if (!fusion_.state().initialized || !h) return std::nullopt;
  return estimator::FrameMotion{h->gyro_B, fusion_.state().v_G};
}

std::optional<Pose> FlightStack::PredictedCamera(double t) const {
  const estimator::FusionState& fs = fusion_.state();
  const ImuHistory* h = HistoryBefore(t);
  if (!fs.initialized || !h || !last_prior_ ||
      !(t - t_detection_ <= estimator_.config().recovery.max_prediction_age))
    return std::nullopt;
  // Back from the filter's time to the capture: position along the fused velocity, yaw along the
  // gyro (the body rate about z stands for the yaw rate at the small tilts of a hover).
  const double dt = fusion_.time() - t;
  Euler e = estimator_.CorrectedAttitude(*last_prior_);
  e.yaw = fs.yaw - h->gyro_B.z() * dt;
  const Pose T_G_B = MakePose(RotationFromEuler(e), fs.p_G_B - fs.v_G * dt);
  return estimator_.mount().T_G_C(T_G_B);
}

double FlightStack::HeadingAt(double t) const {
  for (auto it = headings_.rbegin(); it != headings_.rend(); ++it) {
    if (it->first <= t) return it->second;
  }
  return headings_.front().second;
}

bool FlightStack::Stale(const FrameEvent& e) {
  if (!std::isfinite(e.t_capture) || (last_frame_t_ && e.t_capture <= *last_frame_t_)) return true;
  if (last_imu_t_ && (e.t_capture > *last_imu_t_ + config_.stack.max_frame_lead ||
                      e.t_capture < *last_imu_t_ - config_.fusion.history)) {
    return true;
  }
  const cv::Mat& a = e.image;
  const cv::Mat& b = last_image_;
  if (a.size == b.size && a.type() == b.type() && a.isContinuous() && b.isContinuous() &&
      std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0) {
    return true;
  }
  last_frame_t_ = e.t_capture;
  a.copyTo(last_image_);
  return false;
}

bool FlightStack::TrackFrameClock(FrameEvent* e) {
  // The delay is measurable only with an IMU sample since the previous frame (not in an IMU gap).
  const bool measurable = imu_since_frame_ && last_imu_t_ && std::isfinite(e->t_capture);
  imu_since_frame_ = false;
  if (measurable) {
    const StackParams& s = config_.stack;
    const double delay = *last_imu_t_ - (e->t_capture + clock_correction_);
    if (!frame_delay_) {
      if (delay >= -s.max_frame_lead && delay <= config_.fusion.history) frame_delay_ = delay;
    } else if (std::abs(delay - *frame_delay_) <= s.clock_step_tolerance) {
      *frame_delay_ += 0.05 * (delay - *frame_delay_);  // follows a slow drift between clocks
      step_delay_.reset();
    } else {
      if (step_delay_ && std::abs(delay - *step_delay_) <= s.clock_step_tolerance) {
        ++step_frames_;
      } else {
        step_delay_ = delay;
        step_frames_ = 1;
      }
      if (step_frames_ < s.clock_step_frames) return false;
      clock_correction_ += delay - *frame_delay_;
      ++clock_steps_;
      step_delay_.reset();
    }
  }
  e->t_capture += clock_correction_;
  e->t_exposure_end += clock_correction_;
  return true;
}

const estimator::FrameEstimate& FlightStack::OnFrame(const FrameEvent& raw) {
  FrameEvent e = raw;  // shares the pixels
  if (!TrackFrameClock(&e) || Stale(e)) {
    ++stale_frames_;
    last_frame_ = estimator::FrameEstimate{};
    last_frame_.vbpea.reason = "stale frame";
    return last_frame_;
  }
  last_prior_ = PriorBefore(e.t_exposure_end);
  if (last_prior_) last_prior_->yaw = 0.0;
  const std::optional<estimator::FrameMotion> motion =
      estimator_.camera().readout_time > 0.0 ? MotionAt(e.t_capture) : std::nullopt;
  const std::optional<Pose> predicted =
      estimator_.config().recovery.enabled ? PredictedCamera(e.t_capture) : std::nullopt;
  last_frame_ = estimator_.Process(e.image, last_prior_, motion, predicted);
  if (last_frame_.ok()) {
    ++frames_used_;
    t_detection_ = e.t_capture;
    if (last_frame_.reference) {
      ref_pixel_ = last_frame_.reference->pixel;
    } else {
      ref_pixel_.reset();
    }
    const estimator::VisionMeasurement z = estimator_.Measurement(last_frame_, e.t_capture);
    fusion_.UpdateVision(z);
    if (config_.board_motion.enabled && !headings_.empty() &&
        fusion_.last_update().yaw == estimator::UpdateStatus::kAccepted) {
      board_motion_.UpdateHeading(e.t_capture, HeadingAt(e.t_capture) - z.yaw);
    }
  }
  return last_frame_;
}

void FlightStack::OnLanded(double t, bool landed) { landed_ = landed; }

void FlightStack::OnAltitude(const AltitudeEvent& e) {
  if (std::isfinite(e.t) && std::isfinite(e.alt) && std::isfinite(e.climb)) altitude_ = e;
}

void FlightStack::OnNavigation(const NavigationEvent& e) {
  const bool moving = config_.board_motion.enabled;
  if (!moving && !config_.stack.blind_gnss) return;
  if (std::isfinite(e.t) && e.p_A_B.allFinite() && e.v_A_B.allFinite()) navigation_ = e;
  if (moving) board_motion_.UpdateVelocity(e.t, e.v_A_B, fusion_.state());
}

bool FlightStack::NavigationFresh(double t) const {
  return navigation_ && Fresh(t, navigation_->t, config_.board_motion.max_gap);
}

void FlightStack::CheckFusionVelocity(double t) {
  const double max = config_.stack.max_velocity_disagreement;
  const estimator::FusionState& fs = fusion_.state();
  if (!(max > 0.0) || config_.board_motion.enabled || !fs.initialized) {
    disagree_since_.reset();
    return;
  }
  const double gap = config_.stack.max_imu_gap;
  bool disagree = false;
  if (altitude_ && Fresh(t, altitude_->t, gap)) {
    disagree = std::abs(fs.v_G.z() - altitude_->climb) > max;
  }
  if (attitude_ && NavigationFresh(t)) {
    // A's velocity turned into G by the heading difference (the board stands still in A).
    const Eigen::Vector2d v_G =
        Eigen::Rotation2Dd(fs.yaw - attitude_->yaw) * navigation_->v_A_B.head<2>();
    disagree = disagree || (fs.v_G.head<2>() - v_G).norm() > max;
  }
  if (!disagree) {
    disagree_since_.reset();
    return;
  }
  if (!disagree_since_) disagree_since_ = t;
  if (t - *disagree_since_ < config_.stack.velocity_disagreement_time) return;
  fusion_ = estimator::PoseFusion(config_.fusion);
  ++resets_;
  disagree_since_.reset();
}

const StepRecord& FlightStack::Step(double t) {
  next_step_ += control_period_;
  if (next_step_ <= t) next_step_ = t + control_period_;  // a late caller: no burst of steps
  StepRecord& r = record_;
  r.t = t;
  r.stepped = false;
  r.command.valid = false;
  const double gap = config_.stack.max_imu_gap;
  const bool imu_fresh = last_imu_t_ && Fresh(t, *last_imu_t_, gap);
  const bool altitude_fresh = altitude_ && Fresh(t, altitude_->t, gap);
  CheckFusionVelocity(t);
  if (imu_fresh || (last_imu_t_ && altitude_fresh)) {
    // The controller's step: the nominal period on schedule, else the real interval.
    double dt = control_period_;
    if (last_step_t_) {
      const double interval = t - *last_step_t_;
      if (std::abs(interval - control_period_) > 0.5 * control_period_ && interval > 0) {
        dt = interval;
      }
    }
    last_step_t_ = t;
    controller::LandingInputs in;
    const estimator::FusionState& fs = fusion_.state();
    in.pose.valid = fs.initialized && imu_fresh;
    in.pose.t = fusion_.time();
    in.pose.p_G_B = fs.p_G_B;
    in.pose.has_velocity = in.pose.valid;
    in.pose.v_G_B = fs.v_G;
    in.pose.roll = fs.roll;
    in.pose.pitch = fs.pitch;
    in.pose.yaw = fs.yaw;
    in.t_detection = t_detection_;
    in.has_ref_pixel = ref_pixel_.has_value();
    if (ref_pixel_) in.ref_pixel = *ref_pixel_;
    in.touchdown_detected = landed_;
    const estimator::BoardMotion& bm = board_motion_.motion();
    if (bm.valid && Fresh(t, bm.t, config_.board_motion.max_gap)) {
      in.has_board_motion = true;
      in.board_accel_G = bm.a_D;
    }
    if (NavigationFresh(t)) {
      in.has_navigation_A = true;
      in.p_A_B = navigation_->p_A_B.head<2>();
      in.v_A_B = navigation_->v_A_B.head<2>();
      in.board_still_A = !config_.board_motion.enabled;
    }
    if (altitude_fresh) {
      in.has_altitude = true;
      in.altitude = altitude_->alt;
      in.climb_rate = altitude_->climb;
    }
    if (attitude_) {
      // The attitude the autopilot holds now (for the blind trim and heading).
      const Euler a = attitude_filter_.initialized() ? attitude_filter_.attitude()
                                                     : Euler{attitude_->roll, attitude_->pitch, 0};
      in.has_attitude = true;
      in.attitude_roll = a.roll;
      in.attitude_pitch = a.pitch;
      in.attitude_yaw = attitude_->yaw;
    }
    r.landing = controller_.Step(t, dt, in);
    r.stepped = true;
    controller::Trpy u = r.landing.trpy;
    const Euler offset = attitude_filter_.AutopilotCommandOffset();
    u.roll += offset.roll;
    u.pitch += offset.pitch;
    r.command.trpy = u;
    r.command.motors_on = r.landing.motors_on;
    r.command.valid = Finite(u);
  }
  r.has_ref_pixel = ref_pixel_.has_value();
  r.ref_pixel = ref_pixel_.value_or(Eigen::Vector2d::Constant(NAN));
  r.frames_used = frames_used_;
  r.prior_bias_roll = estimator_.prior_bias_roll();
  r.prior_bias_pitch = estimator_.prior_bias_pitch();
  return r;
}

}  // namespace quadland::flight
