// Adapters from the flight library to the onboard loop (see pipeline.h).
#include "onboard/pipeline.h"

#include <cmath>

namespace quadland::onboard {

OnboardEstimate VisionPoseSource::Update(double t, const cv::Mat& image,
                                         const std::optional<Euler>& attitude_prior) {
  OnboardEstimate out;
  out.pose.t = t;
  last_ = estimator_->Process(image, attitude_prior);
  out.markers = static_cast<int>(last_.detections.markers.size());
  if (out.markers > 0) t_detection_ = t;
  out.t_detection = t_detection_;
  if (last_.reference) {
    out.has_ref_pixel = true;
    out.ref_pixel = last_.reference->pixel;
  }
  if (!last_.ok()) return out;  // pose.valid stays false
  const Euler vision = EulerFromRotation(last_.vbpea.T_G_B.linear());
  const Vec3 p = last_.BestBodyPosition();
  if (!p.allFinite() || !std::isfinite(vision.yaw)) return out;
  out.pose.valid = true;
  out.pose.p_G_B = p;
  out.pose.yaw = vision.yaw;
  out.pose.roll = attitude_prior ? attitude_prior->roll : vision.roll;
  out.pose.pitch = attitude_prior ? attitude_prior->pitch : vision.pitch;
  return out;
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
