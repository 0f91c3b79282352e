// Pinhole camera with plumb_bob distortion (thesis Eq. 2.29–2.32, SPEC §3.2).
//
// Pixels follow OpenCV: (0,0) is the centre of the top-left pixel. Calibration files are the
// YAML that ROS camera_calibration and OpenCV write:
//   image_width, image_height, camera_name (optional),
//   camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]},
//   distortion_model: plumb_bob,
//   distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]},
//   rectification_matrix, projection_matrix (optional, accepted and checked for shape).
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "common/config.h"
#include "common/geometry.h"

namespace quadland {

struct CameraModel {
  int width = 640;                               // [px]
  int height = 480;                              // [px]
  double fx = 772.5;                             // [px]
  double fy = 772.5;                             // [px]
  double cx = 319.5;                             // [px]
  double cy = 239.5;                             // [px]
  double skew = 0.0;                             // [px] gamma of Eq. 2.30
  std::array<double, 5> dist = {0, 0, 0, 0, 0};  // k1, k2, p1, p2, k3 (Eq. 2.32)
  // [s] rolling shutter: row v starts its exposure readout_time * v / (height - 1) after row 0
  // (0: a global shutter).
  double readout_time = 0.0;
  std::string name;

  Eigen::Matrix3d K() const;
  // Pixel of a point given in C (z > 0), with distortion. No bounds check.
  Eigen::Vector2d Project(const Vec3& p_C) const;
  // Pixel of a point given in C (z > 0) through the ideal pinhole (no distortion, no skew).
  Eigen::Vector2d ProjectPinhole(const Vec3& p_C) const;
  // Normalised undistorted image coordinates (x/z, y/z) of a distorted pixel (iterative).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& pixel) const;
};

namespace config {
template <class T>
class Schema;
}  // namespace config

// The calibration file's field table (common/schema.h; docs/config-keys.md): parsing, the
// checks below, dumping and the key reference.
const config::Schema<CameraModel>& CameraCalibrationSchema();

// Throws config::ConfigError (file, line, key, rule): missing keys, matrix of the wrong
// dimensions, fx/fy <= 0, skew != 0 (OpenCV ignores it), principal point outside the image,
// non-finite numbers, unknown keys, distortion_model other than plumb_bob.
CameraModel LoadCameraModel(const std::string& path);
// The same from an opened calibration mapping (errors name m.file()).
CameraModel ParseCameraModel(config::Map& m);

}  // namespace quadland
