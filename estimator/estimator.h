// The estimator's narrow public facade: one camera frame in, VBPEA + VBHEA out, and the
// measurement the fusion (fusion.h) takes. Used by `quadland estimate`, the simulator loop, the
// benchmarks and the onboard program alike.
//
// FrameEstimator keeps the last good camera pose (for the detector's region of interest and
// the VBPEA ambiguity choice when no IMU prior is given); Reset() forgets it. Process() is
// otherwise a pure function of its arguments.
#pragma once

#include <opencv2/core.hpp>
#include <optional>

#include "common/camera_model.h"
#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"
#include "estimator/attitude_filter.h"
#include "estimator/board.h"
#include "estimator/detector.h"
#include "estimator/fusion.h"
#include "estimator/vbhea.h"
#include "estimator/vbpea.h"

namespace quadland::estimator {

// Vision measurement noise for the fusion, as a function of the camera height h [m]:
// sigma = a + b * h (fitted to the envelope study, tests/sim/estimator_envelope_test.cpp).
struct VisionNoiseModel {
  double xy_base = 0.001;   // [m]
  double xy_per_m = 0.004;  // [m/m]
  double z_base = 0.001;    // [m]
  double z_per_m = 0.004;   // [m/m]
  double yaw = 0.01;        // [rad]
  // [-] [1, 100] factor on every sigma when the pose rests on one marker: its four corners
  // nearly determine the six pose parameters, so one misplaced corner (blur at the sheet's
  // edge) moves the pose by centimetres while the reprojection error stays small.
  double single_marker_factor = 5.0;
};

// Online estimate of the attitude prior's roll/pitch bias (the autopilot's drifting estimate,
// thesis 5.7 / Fig. 5.16). The gravity-aided pose trusts the prior to `vbpea.gravity_sigma`, so
// a prior 30 mrad off moves the horizontal estimate by 30 mm per metre of height. The
// vision-only VBPEA tilt is unbiased but noisy (the planar ambiguity, thesis 3.3.2); its
// difference from the prior, averaged over the last `frames` good frames (a running mean that
// becomes an exponential one of that length), is the bias. The prior is used with it removed:
//   b_k = b_{k-1} + (d_k - b_{k-1}) / min(k0 + k, frames),   d_k = prior_k - tilt_vision_k,
// b_0 = 0 (roll and pitch separately): `initial_frames` = k0 pseudo-frames of zero bias keep one
// noisy first frame from setting the bias alone (the autopilot's initial bias is ~5 mrad, a
// single frame's vision tilt noise a few mrad). A frame updates b only if its vision-only fit uses
// at least `min_markers` markers at an RMS of at most `max_rms_px`, and |d_k - b_{k-1}| <= `gate`
// (the other IPPE minimum, or a bad fit, must not enter the mean).
// On a board that tilts in G (`tilting_board`, a ship's deck) the difference is mostly the deck's
// roll and pitch, which swing over seconds: a mean lags them by half its length. Then b is a
// fading-memory tracker of d with a rate (the g-h filter of discount theta = 1 - 1/n, n as
// above: gains 1 - theta^2 and (1 - theta)^2 per frame, no lag on a ramp), the corrected prior
// is the attitude relative to the deck, and the fusion removes gravity along the uncorrected
// prior's vertical (flight/flight_stack.cpp), so an error in b rotates only the non-gravitational
// acceleration.
struct PriorBiasConfig {
  bool enabled = true;
  int frames = 90;             // [frames] averaging length
  int initial_frames = 10;     // [frames] weight of the zero initial bias
  double gate = 0.05;          // [rad] largest accepted |d_k - b|
  int min_markers = 2;         // [-] markers the vision-only fit must use
  double max_rms_px = 1.0;     // [px] its largest RMS reprojection error
  bool tilting_board = false;  // the board tilts in G: b tracks its tilt (see above)
  // [-] on a tilting board a frame updates b only if the other IPPE solution's RMS is at least
  // this times the chosen one's: where the two fit alike, the prior chose the tilt, and a tilt
  // the prior chose must not train the prior (it locks onto the wrong minimum).
  double ambiguity_ratio = 2.0;
};

struct EstimatorConfig {
  DetectorConfig detector;
  VbpeaConfig vbpea;
  VisionNoiseModel noise;
  PriorBiasConfig prior_bias;
  AttitudeFilterConfig attitude_filter;  // used by the flight stack, which feeds the prior
  RecoveryConfig recovery;               // missed markers looked for where the pose puts them
  bool track_previous_pose = true;       // ROI + ambiguity from the last good pose
};

const config::Schema<VisionNoiseModel>& VisionNoiseModelSchema();
const config::Schema<PriorBiasConfig>& PriorBiasConfigSchema();
const config::Schema<EstimatorConfig>& EstimatorConfigSchema();
// Reads {detector: {...}, vbpea: {...}, noise: {...}, prior_bias: {...},
// attitude_filter: {...}, track_previous_pose} (all optional); rejects unknown keys.
EstimatorConfig ParseEstimatorConfig(config::Map& m);

// The camera's motion during a frame, for a rolling shutter (CameraModel::readout_time > 0):
// each corner is moved to where it would have been seen at the middle row's instant, from the
// board plane through the first pose found, and the pose is found again from the moved corners.
// Row v is exposed readout_time (v / (height - 1) - 1/2) after the middle row.
struct FrameMotion {
  Vec3 w_B = Vec3::Zero();  // [rad/s] body angular velocity in B (the gyro)
  Vec3 v_G = Vec3::Zero();  // [m/s] the camera's velocity in G (relative to the board)
};

// The detections as the camera would have seen them at once at the middle row's instant: a
// corner of row v, at time tau = readout_time (v / (height - 1) - 1/2), is the ray to the board
// plane (z = 0 in G, depth from T_G_C) moved by X_mid = exp([w_C] tau) X + v_C tau.
Detections RollingShutterCorrected(const Detections& d, const CameraModel& camera,
                                   const CameraMount& mount, const Pose& T_G_C,
                                   const FrameMotion& motion);

struct FrameEstimate {
  Detections detections;
  VbpeaResult vbpea;
  std::optional<ReferencePixel> reference;
  VbheaResult vbhea_thesis;  // Eq. 3.5 (roll = pitch = 0)
  VbheaResult vbhea_imu;     // IMU-aided (only ok with an attitude prior)
  bool ok() const { return vbpea.ok; }
  // The best position of the body in G: the gravity-aided VBPEA pose when an attitude prior was
  // given, else IMU-aided VBHEA, else VBPEA.
  Vec3 BestBodyPosition() const;
  // The best body pose in G, by the same rule: T_G_B_aided when an attitude prior was given (the
  // IPPE solution chosen by gravity, refined with the prior), else the VBPEA pose. Straight above
  // the board the vision-only PnP tilt is noisy at 2-3 m (both IPPE minima lie a few degrees
  // off); the aided pose is the one to use (issue 4 b).
  Pose BestBodyPose() const;
};

class FrameEstimator {
 public:
  FrameEstimator(Board board, CameraModel camera, CameraMount mount, EstimatorConfig config);

  // image: 8-bit grey or BGR, the camera's size (std::invalid_argument otherwise).
  // attitude: IMU roll/pitch prior [rad] (yaw ignored), or nullopt. It is used as
  // CorrectedAttitude(attitude), and the frame updates the prior-bias estimate.
  // motion: the camera's during the frame; used only with a rolling shutter.
  // predicted_T_G_C: the camera pose the caller expects (the flight stack's fused pose), where
  // the recovery looks for missed markers when this frame has no pose of its own and no vision
  // pose of the last recovery.max_frames frames is at hand.
  FrameEstimate Process(const cv::Mat& image, const std::optional<Euler>& attitude,
                        const std::optional<FrameMotion>& motion = std::nullopt,
                        const std::optional<Pose>& predicted_T_G_C = std::nullopt);
  // Forgets the last pose and the prior-bias estimate.
  void Reset() {
    previous_.reset();
    recent_.reset();
    bias_roll_ = bias_pitch_ = 0.0;
    bias_rate_roll_ = bias_rate_pitch_ = 0.0;
    bias_count_ = 0;
  }

  // The attitude prior with the estimated bias removed (yaw unchanged); the same prior with the
  // bias estimate off or not yet updated. Feed the fusion's IMU samples this too.
  Euler CorrectedAttitude(const Euler& prior) const;
  double prior_bias_roll() const { return bias_roll_; }    // [rad] estimated prior - truth
  double prior_bias_pitch() const { return bias_pitch_; }  // [rad]

  // The fusion measurement of a good estimate taken at t_capture [s]: BestBodyPosition() and the
  // yaw of BestBodyPose().
  VisionMeasurement Measurement(const FrameEstimate& e, double t_capture) const;

  const Board& board() const { return board_; }
  const CameraModel& camera() const { return camera_; }
  const CameraMount& mount() const { return mount_; }
  const EstimatorConfig& config() const { return config_; }

 private:
  Board board_;
  CameraModel camera_;
  CameraMount mount_;
  EstimatorConfig config_;
  MarkerDetector detector_;
  std::optional<Pose> previous_;  // T_G_C of the last good frame
  std::optional<Pose> recent_;    // the same, kept over failed frames for the recovery
  int frames_since_recent_ = 0;   // [frames] processed since recent_
  double bias_roll_ = 0.0;        // [rad] prior-bias estimate (PriorBiasConfig)
  double bias_pitch_ = 0.0;       // [rad]
  double bias_rate_roll_ = 0.0;   // [rad/frame] its rate on a tilting board
  double bias_rate_pitch_ = 0.0;  // [rad/frame]
  int bias_count_ = 0;            // [-] frames averaged so far, capped at prior_bias.frames
  // One good frame's prior less its vision-only tilt, d_k, into the bias estimate.
  void UpdateBias(const VbpeaResult& vbpea, const Euler& raw_attitude);
  // Adds the markers MarkerDetector::Recover finds where this frame's pose, or without one the
  // caller's prediction or a recent frame's, puts them, and solves the pose again with them.
  void RecoverMissing(const cv::Mat& image, const VbpeaPrior& prior,
                      const std::optional<Pose>& predicted_T_G_C, FrameEstimate* e) const;
};

}  // namespace quadland::estimator
