#include "estimator/vbhea.h"

#include <cmath>
#include <opencv2/calib3d.hpp>

namespace quadland::estimator {

const char* ToString(VbheaMode m) { return m == VbheaMode::kThesis ? "thesis" : "imu_aided"; }

std::optional<ReferencePixel> FindReferencePixel(const Detections& detections, const Board& board,
                                                 const CameraModel& camera) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  BoardCorrespondences(detections, board, &obj, &img, nullptr);
  if (img.size() < 4) return std::nullopt;
  std::vector<cv::Point2d> plane(obj.size()), norm;
  for (std::size_t i = 0; i < obj.size(); ++i) plane[i] = cv::Point2d(obj[i].x, obj[i].y);
  cv::undistortPoints(img, norm, CameraMatrix(camera), DistortionVector(camera), cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 1e-9));
  // Points of one marker are 4 — exactly determined; more markers over-determine it. Scale the
  // plane coordinates to unit order for conditioning (findHomography normalises internally too).
  cv::Mat H = cv::findHomography(plane, norm, 0);
  if (H.empty() || H.rows != 3 || H.cols != 3) return std::nullopt;
  const double w = H.at<double>(2, 2);
  if (!std::isfinite(w) || std::abs(w) < 1e-12) return std::nullopt;
  ReferencePixel r;
  r.norm = Eigen::Vector2d(H.at<double>(0, 2) / w, H.at<double>(1, 2) / w);
  if (!r.norm.allFinite()) return std::nullopt;
  r.pixel = camera.Project(Vec3(r.norm.x(), r.norm.y(), 1.0));
  return r;
}

VbheaResult EstimateHorizontal(const ReferencePixel& ref, const VbheaInput& in,
                               const CameraModel& camera, const CameraMount& mount,
                               VbheaMode mode) {
  VbheaResult r;
  r.reference_px = ref.pixel;
  r.reference_norm = ref.norm;
  Vec3 d_C;
  if (mode == VbheaMode::kThesis) {
    r.R_G_B = RotationFromEuler({0.0, 0.0, in.yaw});
    // K^-1 (u, v, 1) of the raw pixel (Eq. 3.5 ignores distortion).
    const double y = (ref.pixel.y() - camera.cy) / camera.fy;
    const double x = (ref.pixel.x() - camera.cx - camera.skew * y) / camera.fx;
    d_C = Vec3(x, y, 1.0);
  } else {
    r.R_G_B = RotationFromEuler({in.attitude.roll, in.attitude.pitch, in.yaw});
    d_C = Vec3(ref.norm.x(), ref.norm.y(), 1.0);
  }
  const Mat3 R_G_C = r.R_G_B * mount.R_B_C;
  const Vec3 d_G = R_G_C * d_C;
  if (!(d_G.z() < -1e-6) || !(in.z_camera > 0.0) || !std::isfinite(in.z_camera)) {
    r.reason = "reference ray does not meet the board plane";
    return r;
  }
  const double s = -in.z_camera / d_G.z();  // Eq. 3.4: lambda (= Z* when roll = pitch = 0)
  r.p_G_C = Vec3(-s * d_G.x(), -s * d_G.y(), in.z_camera);
  r.p_G_B = r.p_G_C - r.R_G_B * mount.p_B_C;
  if (!r.p_G_C.allFinite()) {
    r.reason = "non-finite position";
    return r;
  }
  r.ok = true;
  return r;
}

}  // namespace quadland::estimator
