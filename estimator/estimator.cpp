#include "estimator/estimator.h"

#include <algorithm>
#include <stdexcept>

namespace quadland::estimator {

const config::Schema<VisionNoiseModel>& VisionNoiseModelSchema() {
  using N = VisionNoiseModel;
  static const config::Schema<N> schema = [] {
    config::Schema<N> s("vision noise model");
    s.Number("xy_base", &N::xy_base, "m", "[0, 1]", "horizontal sigma at height 0");
    s.Number("xy_per_m", &N::xy_per_m, "m/m", "[0, 1]", "its growth per metre of height");
    s.Number("z_base", &N::z_base, "m", "[0, 1]", "vertical sigma at height 0");
    s.Number("z_per_m", &N::z_per_m, "m/m", "[0, 1]", "its growth per metre of height");
    s.Number("yaw", &N::yaw, "rad", "(0, 1]", "yaw sigma");
    s.Number("single_marker_factor", &N::single_marker_factor, "", "[1, 100]",
             "factor on every sigma when the pose rests on one marker");
    return s;
  }();
  return schema;
}

const config::Schema<PriorBiasConfig>& PriorBiasConfigSchema() {
  using B = PriorBiasConfig;
  static const config::Schema<B> schema = [] {
    config::Schema<B> s("prior bias config");
    s.Flag("enabled", &B::enabled, "estimate and remove the attitude prior's bias");
    s.Integer("frames", &B::frames, "frames", "[1, 100000]", "averaging length");
    s.Integer("initial_frames", &B::initial_frames, "frames", "[0, frames]",
              "weight of the zero initial bias");
    s.Number("gate", &B::gate, "rad", "(0, 1]", "largest accepted |d_k - b|");
    s.Integer("min_markers", &B::min_markers, "", "[1, 100]",
              "markers the vision-only fit must use");
    s.Number("max_rms_px", &B::max_rms_px, "px", "(0, 50]", "its largest RMS reprojection error");
    s.Flag("tilting_board", &B::tilting_board,
           "the board tilts in G (a ship's deck): the bias tracks its tilt with a rate");
    s.Number("ambiguity_ratio", &B::ambiguity_ratio, "", "[1, 1000]",
             "tilting board: the other IPPE solution's RMS over the chosen one's a frame needs");
    return s;
  }();
  return schema;
}

const config::Schema<EstimatorConfig>& EstimatorConfigSchema() {
  using E = EstimatorConfig;
  static const config::Schema<E> schema = [] {
    config::Schema<E> s("estimator config");
    s.Flag("track_previous_pose", &E::track_previous_pose,
           "region of interest and ambiguity choice from the last good pose");
    s.Section("detector", &E::detector, DetectorConfigSchema());
    s.Section("vbpea", &E::vbpea, VbpeaConfigSchema());
    s.Section("noise", &E::noise, VisionNoiseModelSchema());
    s.Section("prior_bias", &E::prior_bias, PriorBiasConfigSchema());
    s.Section("attitude_filter", &E::attitude_filter, AttitudeFilterConfigSchema());
    s.Section("recovery", &E::recovery, RecoveryConfigSchema());
    return s;
  }();
  return schema;
}

EstimatorConfig ParseEstimatorConfig(config::Map& m) { return EstimatorConfigSchema().Parse(m); }

Vec3 FrameEstimate::BestBodyPosition() const {
  if (vbpea.aided_ok) return vbpea.T_G_B_aided.translation();
  if (vbhea_imu.ok) return vbhea_imu.p_G_B;
  return vbpea.T_G_B.translation();
}

Pose FrameEstimate::BestBodyPose() const {
  return vbpea.aided_ok ? vbpea.T_G_B_aided : vbpea.T_G_B;
}

FrameEstimator::FrameEstimator(Board board, CameraModel camera, CameraMount mount,
                               EstimatorConfig config)
    : board_(std::move(board)),
      camera_(std::move(camera)),
      mount_(mount),
      config_(config),
      detector_(board_, config_.detector, camera_) {}

Euler FrameEstimator::CorrectedAttitude(const Euler& prior) const {
  Euler e = prior;
  e.roll -= bias_roll_;
  e.pitch -= bias_pitch_;
  return e;
}

Detections RollingShutterCorrected(const Detections& d, const CameraModel& camera,
                                   const CameraMount& mount, const Pose& T_G_C,
                                   const FrameMotion& motion) {
  const Mat3 R_C_G = T_G_C.linear().transpose();
  const Vec3 p_G_C = T_G_C.translation();
  const Vec3 w_C = mount.R_B_C.transpose() * motion.w_B;
  const Vec3 v_C = R_C_G * motion.v_G;
  const double row_time = camera.readout_time / std::max(1, camera.height - 1);
  Detections out = d;
  for (MarkerDetection& m : out.markers) {
    for (cv::Point2f& c : m.corners) {
      const Eigen::Vector2d n = camera.Undistort(Eigen::Vector2d(c.x, c.y));
      const Vec3 ray_C(n.x(), n.y(), 1.0);
      const double ray_z_G = (T_G_C.linear() * ray_C).z();
      if (ray_z_G >= -1e-9) continue;  // the ray does not meet the board plane
      const Vec3 X_C = ray_C * (-p_G_C.z() / ray_z_G);
      const double tau = row_time * (c.y - 0.5 * (camera.height - 1));
      const Vec3 X_mid =
          (w_C.norm() > 0 ? Mat3(Eigen::AngleAxisd(w_C.norm() * tau, w_C.normalized()))
                          : Mat3::Identity()) *
              X_C +
          v_C * tau;
      if (X_mid.z() <= 1e-9) continue;
      const Eigen::Vector2d px = camera.Project(X_mid);
      c = cv::Point2f(static_cast<float>(px.x()), static_cast<float>(px.y()));
    }
  }
  return out;
}

void FrameEstimator::UpdateBias(const VbpeaResult& vbpea, const Euler& raw_attitude) {
  const PriorBiasConfig& pb = config_.prior_bias;
  const Euler vision = EulerFromRotation(vbpea.T_G_B.linear());
  const double d_roll = WrapAngle(raw_attitude.roll - vision.roll);
  const double d_pitch = WrapAngle(raw_attitude.pitch - vision.pitch);
  if (!pb.tilting_board) {
    const double e_roll = d_roll - bias_roll_, e_pitch = d_pitch - bias_pitch_;
    if (std::abs(e_roll) > pb.gate || std::abs(e_pitch) > pb.gate) return;
    bias_count_ = std::min(std::max(bias_count_, pb.initial_frames) + 1, pb.frames);
    bias_roll_ += e_roll / bias_count_;
    bias_pitch_ += e_pitch / bias_count_;
    return;
  }
  const bool ambiguous =
      vbpea.rms_other_px >= 0.0 && vbpea.rms_other_px < pb.ambiguity_ratio * vbpea.rms_px;
  if (ambiguous) return;
  // The residual against the bias predicted one frame on.
  const double e_roll = d_roll - (bias_roll_ + bias_rate_roll_);
  const double e_pitch = d_pitch - (bias_pitch_ + bias_rate_pitch_);
  if (std::abs(e_roll) > pb.gate || std::abs(e_pitch) > pb.gate) return;
  bias_count_ = std::min(std::max(bias_count_, pb.initial_frames) + 1, pb.frames);
  const double theta = 1.0 - 1.0 / bias_count_;
  const double g = 1.0 - theta * theta, h = (1.0 - theta) * (1.0 - theta);
  bias_roll_ += bias_rate_roll_ + g * e_roll;
  bias_pitch_ += bias_rate_pitch_ + g * e_pitch;
  bias_rate_roll_ += h * e_roll;
  bias_rate_pitch_ += h * e_pitch;
}

void FrameEstimator::RecoverMissing(const cv::Mat& image, const VbpeaPrior& prior,
                                    const std::optional<Pose>& predicted_T_G_C,
                                    FrameEstimate* e) const {
  const RecoveryConfig& rc = config_.recovery;
  // Adds what Recover finds from `from` and solves again; false when it found nothing.
  const auto add = [&](const Pose& from) {
    const std::vector<MarkerDetection> more = detector_.Recover(image, e->detections, from, rc);
    if (more.empty()) return false;
    e->detections.markers.insert(e->detections.markers.end(), more.begin(), more.end());
    std::sort(e->detections.markers.begin(), e->detections.markers.end(),
              [](const MarkerDetection& a, const MarkerDetection& b) { return a.id < b.id; });
    e->vbpea = EstimatePose(e->detections, board_, camera_, mount_, config_.vbpea, prior);
    return true;
  };
  if (e->vbpea.ok) {
    add(e->vbpea.T_G_C);
    return;
  }
  // A vision pose a frame or three old before the fused one: in a gust the fusion's dead
  // reckoning drifts by centimetres within a few frames (40 px at 0.3 m), the vehicle less.
  const std::optional<Pose> from =
      frames_since_recent_ < rc.max_frames && recent_ ? recent_ : predicted_T_G_C;
  // From an earlier pose, a second pass follows from the pose the first one gave.
  if (from && add(*from) && e->vbpea.ok) add(e->vbpea.T_G_C);
  if (e->vbpea.ok || rc.close_max < 3) return;
  // Still no pose: a cable over the markers, closed away, may leave them to ArUco.
  Detections closed = detector_.DetectClosed(image, rc.close_max);
  if (closed.markers.empty()) return;
  const VbpeaResult vbpea = EstimatePose(closed, board_, camera_, mount_, config_.vbpea, prior);
  if (!vbpea.ok) return;
  e->detections = std::move(closed);
  e->vbpea = vbpea;
  add(e->vbpea.T_G_C);
}

FrameEstimate FrameEstimator::Process(const cv::Mat& image,
                                      const std::optional<Euler>& raw_attitude,
                                      const std::optional<FrameMotion>& motion,
                                      const std::optional<Pose>& predicted_T_G_C) {
  std::optional<Euler> attitude;
  if (raw_attitude) attitude = CorrectedAttitude(*raw_attitude);
  if (image.empty()) throw std::invalid_argument("empty image");
  if (image.cols != camera_.width || image.rows != camera_.height) {
    throw std::invalid_argument("image is " + std::to_string(image.cols) + "x" +
                                std::to_string(image.rows) + ", the camera model is " +
                                std::to_string(camera_.width) + "x" +
                                std::to_string(camera_.height));
  }
  FrameEstimate e;
  std::optional<cv::Rect> roi;
  double min_side = 0.0;
  if (config_.track_previous_pose && previous_) {
    roi = PredictBoardRoi(board_, camera_, *previous_, config_.detector, &min_side);
  }
  e.detections = detector_.Detect(image, roi, min_side);
  VbpeaPrior prior;
  prior.attitude = attitude;
  if (config_.track_previous_pose) prior.T_G_C_previous = previous_;
  e.vbpea = EstimatePose(e.detections, board_, camera_, mount_, config_.vbpea, prior);
  if (config_.recovery.enabled) RecoverMissing(image, prior, predicted_T_G_C, &e);
  if (e.vbpea.ok) {
    recent_ = e.vbpea.T_G_C;
    frames_since_recent_ = 0;
  } else {
    ++frames_since_recent_;
  }
  if (e.vbpea.ok && motion && camera_.readout_time > 0.0) {
    e.detections = RollingShutterCorrected(e.detections, camera_, mount_, e.vbpea.T_G_C, *motion);
    e.vbpea = EstimatePose(e.detections, board_, camera_, mount_, config_.vbpea, prior);
  }
  if (!e.vbpea.ok) {
    previous_.reset();
    return e;
  }
  previous_ = e.vbpea.T_G_C;
  const PriorBiasConfig& pb = config_.prior_bias;
  if (pb.enabled && raw_attitude && e.vbpea.markers_used >= pb.min_markers &&
      e.vbpea.rms_px <= pb.max_rms_px) {
    UpdateBias(e.vbpea, *raw_attitude);
  }
  if (e.vbpea.dropped_ids.empty()) {
    e.reference = FindReferencePixel(e.detections, board_, camera_);
  } else {
    // The homography must not use the marker VBPEA found inconsistent.
    Detections used = e.detections;
    used.markers.erase(std::remove_if(used.markers.begin(), used.markers.end(),
                                      [&](const MarkerDetection& m) {
                                        return std::find(e.vbpea.dropped_ids.begin(),
                                                         e.vbpea.dropped_ids.end(),
                                                         m.id) != e.vbpea.dropped_ids.end();
                                      }),
                       used.markers.end());
    e.reference = FindReferencePixel(used, board_, camera_);
  }
  if (!e.reference) return e;
  VbheaInput in;
  in.z_camera = e.vbpea.T_G_C.translation().z();
  in.yaw = EulerFromRotation(e.vbpea.T_G_B.linear()).yaw;
  e.vbhea_thesis = EstimateHorizontal(*e.reference, in, camera_, mount_, VbheaMode::kThesis);
  if (attitude) {
    in.attitude = *attitude;
    e.vbhea_imu = EstimateHorizontal(*e.reference, in, camera_, mount_, VbheaMode::kImuAided);
  } else {
    e.vbhea_imu.reason = "no attitude prior";
  }
  return e;
}

VisionMeasurement FrameEstimator::Measurement(const FrameEstimate& e, double t_capture) const {
  VisionMeasurement z;
  z.t_capture = t_capture;
  z.p_G_B = e.BestBodyPosition();
  z.yaw = EulerFromRotation(e.BestBodyPose().linear()).yaw;
  const double h = std::max(0.0, e.vbpea.T_G_C.translation().z());
  const VisionNoiseModel& n = config_.noise;
  double s_xy = n.xy_base + n.xy_per_m * h;
  if (!e.vbpea.aided_ok && !e.vbhea_imu.ok)
    s_xy *= 10.0;  // VBPEA alone: the planar ambiguity (thesis 3.3.2)
  double s_z = n.z_base + n.z_per_m * h;
  double s_yaw = n.yaw;
  if (e.vbpea.markers_used == 1) {
    s_xy *= n.single_marker_factor;
    s_z *= n.single_marker_factor;
    s_yaw *= n.single_marker_factor;
  }
  z.covariance.setZero();
  z.covariance(0, 0) = z.covariance(1, 1) = s_xy * s_xy;
  z.covariance(2, 2) = s_z * s_z;
  z.covariance(3, 3) = s_yaw * s_yaw;
  return z;
}

}  // namespace quadland::estimator
