// The flight library behind the onboard loop's two narrow interfaces (flight_loop.h):
//  - VisionPoseSource: estimator::FrameEstimator (detection, VBPEA, VBHEA; estimator.h) per
//    camera frame. The pose is the frame's own: position = FrameEstimate::BestBodyPosition()
//    (IMU-aided VBHEA when the autopilot's attitude prior is fresh, else VBPEA), yaw from
//    VBPEA, roll/pitch from the prior when given (else VBPEA's). No velocity: the controller
//    differentiates successive estimates (hover.h).
//    TODO(issue 6, fusion): estimator::PoseFusion (fusion.h) needs IMU samples at IMU rate
//    with the autopilot's roll/pitch; HIGHRES_IMU carries them (FRD -> FLU: x, -y, -z). Not
//    wired yet: the onboard pose is the per-frame vision pose.
//  - LandingCommandSource: controller::LandingController (landing.h, thesis 3.4.3 + failsafes);
//    its motors_on = false becomes ControlOutput::motor_cut (-> disarm COMMAND_LONG).
#pragma once

#include <optional>

#include "controller/hover.h"
#include "controller/landing.h"
#include "estimator/estimator.h"
#include "onboard/flight_loop.h"

namespace quadland::onboard {

class VisionPoseSource : public PoseSource {
 public:
  explicit VisionPoseSource(estimator::FrameEstimator* estimator) : estimator_(estimator) {}
  OnboardEstimate Update(double t, const cv::Mat& image,
                         const std::optional<Euler>& attitude_prior) override;
  // The estimator's full result for the last frame (for logs).
  const estimator::FrameEstimate& last() const { return last_; }

 private:
  estimator::FrameEstimator* estimator_;
  estimator::FrameEstimate last_;
  double t_detection_ = -std::numeric_limits<double>::infinity();
};

class LandingCommandSource : public CommandSource {
 public:
  explicit LandingCommandSource(controller::LandingController* landing) : landing_(landing) {}
  ControlOutput Step(double t, double dt, const OnboardEstimate& est) override;
  const controller::LandingOutputs& last() const { return last_; }

 private:
  controller::LandingController* landing_;
  controller::LandingOutputs last_;
};

}  // namespace quadland::onboard
