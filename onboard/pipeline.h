// The flight library behind the onboard loop's two narrow interfaces (flight_loop.h):
//  - FusedPoseSource: the pose the controller uses on the vehicle, made exactly as the
//    simulator's trial runner makes it (sim/trial.cpp): estimator::FrameEstimator (detection,
//    VBPEA, VBHEA; estimator.h) per camera frame, its FrameEstimator::Measurement(estimate,
//    t_capture) into estimator::PoseFusion::UpdateVision, and the autopilot's inertial
//    messages into PoseFusion::Predict (fusion.h, issue 4 build item 4). Prediction input, as
//    the flight loop forwards it (InertialSample):
//      HIGHRES_IMU: gyro and specific force with the autopilot's roll/pitch, one Predict per
//        sample, held over [t, t + dt] with dt the interval since the previous one (the trial
//        runner's convention); FusedPoseParams::imu is the fusion configuration.
//      ATTITUDE alone (no HIGHRES_IMU for imu_timeout): roll/pitch and body rates; the specific
//        force is taken as that of unaccelerated flight, f_B = R_G_B^T (0, 0, g), so the
//        prediction is constant-velocity and FusedPoseParams::attitude_only (a much larger
//        accelerometer noise density) carries the unknown acceleration.
//      A change between the two, or a gap longer than max_gap between inputs, resets the
//      fusion: it re-initialises on the next camera measurement (fusion.h). So does a
//      non-finite state. Impossible samples (|gyro| > 35 rad/s, |accel| > 16 g, tilt > 90 deg)
//      are ignored.
//    Without inertial input (none within max_gap of the frame, e.g. a replay without an
//    attitude log) there is nothing to fuse: the pose is the frame's own, as VisionPoseSource
//    gives it, with fused = false.
//    The pose: p_G_B, v_G, yaw of the fusion; roll/pitch of its last inertial input; pose.t the
//    newest input's time; t_vision the capture time of the newest measurement the fusion
//    accepted (kAccepted, kInitialized or kReset), so a pose coasting on the IMU after the
//    camera lost the board goes stale in the flight loop (issue 6 f). As in the trial runner,
//    the controller gets the reference point's pixel of the latest detection
//    (use_reference_pixel, default on; off: it projects the reference point through the pose,
//    Eq. 2.31).
//  - VisionPoseSource: the frame's own pose, no fusion: position = FrameEstimate::
//    BestBodyPosition(), yaw from VBPEA, roll/pitch from the prior when given (else VBPEA's).
//    No velocity (the controller differentiates successive estimates, hover.h).
//  - LandingCommandSource: controller::LandingController (landing.h, thesis 3.4.3 + failsafes);
//    its motors_on = false becomes ControlOutput::motor_cut (-> disarm COMMAND_LONG).
#pragma once

#include <optional>

#include "controller/hover.h"
#include "controller/landing.h"
#include "estimator/estimator.h"
#include "estimator/fusion.h"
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

struct FusedPoseParams {
  estimator::FusionConfig imu;            // with HIGHRES_IMU (the scene's fusion: section)
  estimator::FusionConfig attitude_only;  // ATTITUDE alone: see the header comment
  double imu_timeout = 0.1;               // [s] (0, 5] HIGHRES_IMU silence before ATTITUDE leads
  double max_gap = 0.25;                  // [s] (0, 5] longest gap between inertial inputs
  bool use_reference_pixel = true;        // pass FrameEstimate::reference to the controller
  FusedPoseParams() { attitude_only.accel_noise_density = 1.0; }  // [m/s^2/sqrt(Hz)]
};

class FusedPoseSource : public PoseSource {
 public:
  enum class Mode { kNone, kImu, kAttitudeOnly };

  // Throws std::invalid_argument for parameters outside their ranges.
  FusedPoseSource(estimator::FrameEstimator* estimator, const FusedPoseParams& params);
  OnboardEstimate Update(double t, const cv::Mat& image,
                         const std::optional<Euler>& attitude_prior) override;
  std::optional<OnboardEstimate> OnInertial(double t, const InertialSample& sample) override;
  // The attitude filter's AutopilotCommandOffset() while HIGHRES_IMU flows (and the
  // estimator's attitude_filter.command_offset is on), else zero. The filter runs on the
  // measured gyro only; with ATTITUDE alone the autopilot's attitude is used as it is.
  Euler CommandOffset() const override;

  const estimator::FrameEstimate& last() const { return last_; }
  // What the fusion did with the last frame (kInvalid also when it was not run).
  estimator::UpdateStatus last_status() const { return last_status_; }
  bool last_frame_fused() const { return last_frame_fused_; }
  Mode mode() const { return mode_; }
  const estimator::PoseFusion& fusion() const { return fusion_; }
  int resets() const { return resets_; }

 private:
  void Reset(Mode mode);
  OnboardEstimate FusedEstimate(double t) const;

  estimator::FrameEstimator* estimator_;
  FusedPoseParams params_;
  estimator::PoseFusion fusion_;
  estimator::AttitudeFilter attitude_filter_;  // gyro + autopilot roll/pitch, as sim/trial.cpp
  Mode mode_ = Mode::kNone;
  std::optional<double> last_input_t_;  // [s] previous inertial input of the current mode
  double last_imu_t_ = -std::numeric_limits<double>::infinity();  // [s] last HIGHRES_IMU
  double t_vision_ = -std::numeric_limits<double>::infinity();
  double t_detection_ = -std::numeric_limits<double>::infinity();
  estimator::FrameEstimate last_;
  estimator::UpdateStatus last_status_ = estimator::UpdateStatus::kInvalid;
  bool last_frame_fused_ = false;
  int resets_ = 0;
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
