// Adapters from the flight library to the onboard loop (see pipeline.h).
#include "onboard/pipeline.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace quadland::onboard {
namespace {

// The frame's own pose (VisionPoseSource, and FusedPoseSource without inertial input).
OnboardEstimate FramePose(double t, const estimator::FrameEstimate& e,
                          const std::optional<Euler>& attitude_prior, double t_detection) {
  OnboardEstimate out;
  out.pose.t = t;
  out.markers = static_cast<int>(e.detections.markers.size());
  out.t_detection = t_detection;
  if (e.reference) {
    out.has_ref_pixel = true;
    out.ref_pixel = e.reference->pixel;
  }
  if (!e.ok()) return out;  // pose.valid stays false
  const Euler vision = EulerFromRotation(e.vbpea.T_G_B.linear());
  const Vec3 p = e.BestBodyPosition();
  if (!p.allFinite() || !std::isfinite(vision.yaw)) return out;
  out.pose.valid = true;
  out.t_vision = t;
  out.pose.p_G_B = p;
  out.pose.yaw = vision.yaw;
  out.pose.roll = attitude_prior ? attitude_prior->roll : vision.roll;
  out.pose.pitch = attitude_prior ? attitude_prior->pitch : vision.pitch;
  return out;
}

bool Took(estimator::UpdateStatus s) {
  return s == estimator::UpdateStatus::kAccepted || s == estimator::UpdateStatus::kInitialized ||
         s == estimator::UpdateStatus::kReset;
}

}  // namespace

OnboardEstimate VisionPoseSource::Update(double t, const cv::Mat& image,
                                         const std::optional<Euler>& attitude_prior) {
  last_ = estimator_->Process(image, attitude_prior);
  if (!last_.detections.markers.empty()) t_detection_ = t;
  return FramePose(t, last_, attitude_prior, t_detection_);
}

FusedPoseSource::FusedPoseSource(estimator::FrameEstimator* estimator,
                                 const FusedPoseParams& params)
    : estimator_(estimator), params_(params), fusion_(params.imu) {
  if (estimator_ == nullptr) throw std::invalid_argument("fused pose: estimator is required");
  attitude_filter_ = estimator::AttitudeFilter(estimator_->config().attitude_filter);
  if (!(params.imu_timeout > 0 && params.imu_timeout <= 5)) {
    throw std::invalid_argument("fused pose: imu_timeout must be in (0, 5] s");
  }
  if (!(params.max_gap > 0 && params.max_gap <= 5)) {
    throw std::invalid_argument("fused pose: max_gap must be in (0, 5] s");
  }
}

void FusedPoseSource::Reset(Mode mode) {
  if (mode_ != Mode::kNone || fusion_.state().initialized) ++resets_;
  mode_ = mode;
  fusion_ =
      estimator::PoseFusion(mode == Mode::kAttitudeOnly ? params_.attitude_only : params_.imu);
  last_input_t_.reset();
  attitude_filter_.Reset();
  t_vision_ = -std::numeric_limits<double>::infinity();
}

Euler FusedPoseSource::CommandOffset() const {
  if (mode_ != Mode::kImu) return {};
  return attitude_filter_.AutopilotCommandOffset();
}

OnboardEstimate FusedPoseSource::FusedEstimate(double t) const {
  OnboardEstimate out;
  const estimator::FusionState& fs = fusion_.state();
  out.fused = true;
  out.pose.t = t;
  out.pose.valid = fs.initialized && std::isfinite(t_vision_) && fs.p_G_B.allFinite() &&
                   fs.v_G.allFinite() && std::isfinite(fs.yaw);
  out.pose.p_G_B = fs.p_G_B;
  out.pose.has_velocity = out.pose.valid;
  out.pose.v_G_B = fs.v_G;
  out.pose.roll = fs.roll;
  out.pose.pitch = fs.pitch;
  out.pose.yaw = fs.yaw;
  out.t_vision = t_vision_;
  out.t_detection = t_detection_;
  out.markers = static_cast<int>(last_.detections.markers.size());
  if (params_.use_reference_pixel && last_.reference) {
    out.has_ref_pixel = true;
    out.ref_pixel = last_.reference->pixel;
  }
  return out;
}

OnboardEstimate FusedPoseSource::Update(double t, const cv::Mat& image,
                                        const std::optional<Euler>& attitude_prior) {
  const bool inertial =
      mode_ != Mode::kNone && last_input_t_ && std::abs(t - *last_input_t_) <= params_.max_gap;
  // As the trial runner: the prior is the gyro-filtered attitude while inertial input flows.
  std::optional<Euler> prior = attitude_prior;
  if (prior && inertial && mode_ == Mode::kImu && attitude_filter_.initialized()) {
    prior = attitude_filter_.attitude();
  }
  last_ = estimator_->Process(image, prior);
  if (!last_.detections.markers.empty()) t_detection_ = t;
  last_status_ = estimator::UpdateStatus::kInvalid;
  last_frame_fused_ = false;
  if (!inertial) {
    // Nothing to fuse with: the frame's own pose (see pipeline.h).
    if (mode_ != Mode::kNone) Reset(Mode::kNone);
    return FramePose(t, last_, attitude_prior, t_detection_);
  }
  if (last_.ok()) {
    // As the trial runner: the frame's measurement at its capture time (fusion.h handles a
    // capture time before the last inertial sample through its history).
    last_status_ = fusion_.UpdateVision(estimator_->Measurement(last_, t));
    last_frame_fused_ = true;
    if (Took(last_status_)) t_vision_ = t;
  }
  return FusedEstimate(std::max(t, *last_input_t_));
}

std::optional<OnboardEstimate> FusedPoseSource::OnInertial(double t, const InertialSample& s) {
  if (!std::isfinite(t) || !s.has_attitude) return std::nullopt;
  // Physically impossible samples (a corrupt message that passed the CRC) are ignored: beyond
  // a gyro's range (2000 deg/s), an accelerometer's (16 g), or a tilt past 90 deg.
  if (!s.gyro_B.allFinite() || s.gyro_B.norm() > 35.0 || !s.accel_B.allFinite() ||
      s.accel_B.norm() > 16.0 * params_.imu.gravity || !(std::abs(s.roll) <= M_PI / 2) ||
      !(std::abs(s.pitch) <= M_PI / 2)) {
    return std::nullopt;
  }
  Mode mode;
  if (s.has_imu) {
    mode = Mode::kImu;
    last_imu_t_ = t;
  } else {
    // ATTITUDE while HIGHRES_IMU flows: its roll/pitch reach the IMU samples through the
    // flight loop's attitude prior; it is no prediction input of its own.
    if (t - last_imu_t_ <= params_.imu_timeout) return std::nullopt;
    mode = Mode::kAttitudeOnly;
  }
  if (mode != mode_) Reset(mode);
  if (last_input_t_ && (t < *last_input_t_ || t - *last_input_t_ > params_.max_gap)) {
    Reset(mode);  // the inertial input was lost (or the clock jumped): start again
  }
  estimator::ImuSample in;
  in.gyro_B = s.gyro_B;
  // As the trial runner: the autopilot's attitude through the gyro filter (only with a measured
  // gyro: ATTITUDE's rates come from the autopilot's own estimate, and a replay sends none),
  // less the estimator's prior-bias estimate.
  Euler filtered{s.roll, s.pitch, 0.0};
  if (mode == Mode::kImu) {
    attitude_filter_.Step(last_input_t_ ? t - *last_input_t_ : 0.0, s.gyro_B, filtered);
    filtered = attitude_filter_.attitude();
  }
  const Euler attitude = estimator_->CorrectedAttitude(filtered);
  in.roll = attitude.roll;
  in.pitch = attitude.pitch;
  if (s.has_imu) {
    in.accel_B = s.accel_B;
  } else {
    // Unaccelerated flight: f_B = R_G_B^T (0, 0, g).
    const Mat3 R_G_B = RotationFromEuler(Euler{attitude.roll, attitude.pitch, 0.0});
    in.accel_B = R_G_B.transpose() * Vec3(0.0, 0.0, params_.attitude_only.gravity);
  }
  // The trial runner's convention: the sample taken at t, held for the interval since the
  // previous one. The first sample of a run only starts the clock.
  if (last_input_t_ && t > *last_input_t_) fusion_.Predict(t, t - *last_input_t_, in);
  last_input_t_ = t;
  const estimator::FusionState& fs = fusion_.state();
  if (!fs.p_G_B.allFinite() || !fs.v_G.allFinite() || !fs.covariance.allFinite()) {
    Reset(mode);  // never keep a diverged filter: re-initialise on the next measurement
    last_input_t_ = t;
  }
  return FusedEstimate(t);
}

ControlOutput LandingCommandSource::Step(double t, double dt, const OnboardEstimate& est) {
  controller::LandingInputs in;
  in.pose = est.pose;
  in.t_detection = est.t_detection;
  in.has_ref_pixel = est.has_ref_pixel;
  in.ref_pixel = est.ref_pixel;
  // LandingController::Step wants dt > 0; the first step of a run has no previous one.
  last_ = landing_->Step(t, dt > 0.0 ? dt : 1e-3, in);
  ControlOutput out;
  out.trpy = last_.trpy;
  out.motor_cut = !last_.motors_on;
  return out;
}

}  // namespace quadland::onboard
