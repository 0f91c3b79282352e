#include "common/camera_model.h"

#include <cmath>

#include "common/config.h"

namespace quadland {
namespace {

using config::ConfigError;
using config::Range;

// Reads {rows, cols, data} and checks the shape.
std::vector<double> ReadMatrix(config::Map& parent, const std::string& key, int rows, int cols,
                               Range range) {
  config::Map m = parent.SubMap(key);
  const int r = m.Integer("rows", Range::Closed(1, 16));
  const int c = m.Integer("cols", Range::Closed(1, 16));
  if (r != rows || c != cols) {
    m.Fail("rows", "must be a " + std::to_string(rows) + "x" + std::to_string(cols) +
                       " matrix, got " + std::to_string(r) + "x" + std::to_string(c));
  }
  std::vector<double> data = m.Numbers("data", static_cast<std::size_t>(rows * cols), range);
  m.Finish();
  return data;
}

// Eq. 2.32b: normalised undistorted (x, y) -> normalised distorted (x', y').
Eigen::Vector2d Distort(const std::array<double, 5>& d, double x, double y) {
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  return {x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x),
          y * radial + 2.0 * d[3] * x * y + d[2] * (r2 + 2.0 * y * y)};
}

}  // namespace

Eigen::Matrix3d CameraModel::K() const {
  Eigen::Matrix3d k;
  k << fx, skew, cx, 0.0, fy, cy, 0.0, 0.0, 1.0;
  return k;
}

Eigen::Vector2d CameraModel::Project(const Vec3& p_C) const {
  const Eigen::Vector2d xd = Distort(dist, p_C.x() / p_C.z(), p_C.y() / p_C.z());
  return {fx * xd.x() + skew * xd.y() + cx, fy * xd.y() + cy};
}

Eigen::Vector2d CameraModel::ProjectPinhole(const Vec3& p_C) const {
  return {fx * p_C.x() / p_C.z() + cx, fy * p_C.y() / p_C.z() + cy};
}

Eigen::Vector2d CameraModel::Undistort(const Eigen::Vector2d& pixel) const {
  const double yd = (pixel.y() - cy) / fy;
  const double xd = (pixel.x() - cx - skew * yd) / fx;
  // Newton on Distort(x) = xd with a numeric-free analytic Jacobian; starts at the distorted
  // point, converges in a few steps for any calibration whose distortion is monotonic over the
  // image (checked at load).
  Eigen::Vector2d x(xd, yd);
  const auto& d = dist;
  for (int it = 0; it < 30; ++it) {
    const double u = x.x(), v = x.y();
    const double r2 = u * u + v * v;
    const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
    const double dradial = d[0] + r2 * (2.0 * d[1] + 3.0 * r2 * d[4]);  // d radial / d r2
    const Eigen::Vector2d f = Distort(d, u, v) - Eigen::Vector2d(xd, yd);
    Eigen::Matrix2d J;
    J(0, 0) = radial + 2.0 * u * u * dradial + 2.0 * d[2] * v + 6.0 * d[3] * u;
    J(0, 1) = 2.0 * u * v * dradial + 2.0 * d[2] * u + 2.0 * d[3] * v;
    J(1, 0) = 2.0 * u * v * dradial + 2.0 * d[3] * v + 2.0 * d[2] * u;
    J(1, 1) = radial + 2.0 * v * v * dradial + 2.0 * d[3] * u + 6.0 * d[2] * v;
    const Eigen::Vector2d step = J.inverse() * f;
    x -= step;
    if (step.norm() < 1e-14) break;
  }
  return x;
}

CameraModel LoadCameraModel(const std::string& path) {
  config::Map m = config::LoadYamlFile(path);
  return ParseCameraModel(m);
}

CameraModel ParseCameraModel(config::Map& m) {
  CameraModel cam;
  cam.width = m.Integer("image_width", Range::Closed(16, 16384));
  cam.height = m.Integer("image_height", Range::Closed(16, 16384));
  cam.name = m.String("camera_name", "");
  const std::vector<double> k = ReadMatrix(m, "camera_matrix", 3, 3, Range::Any());
  auto fail_k = [&](const std::string& rule) { m.Fail("camera_matrix", rule); };
  if (!(k[0] > 0.0) || !(k[4] > 0.0)) {
    fail_k("focal lengths fx = data[0] and fy = data[4] must be > 0 [px]");
  }
  if (k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0) {
    fail_k("must be upper triangular [fx, s, cx, 0, fy, cy, 0, 0, 1]");
  }
  if (k[1] != 0.0) {
    fail_k(
        "skew data[1] must be 0: OpenCV's projectPoints and solvePnP ignore it, so the "
        "renderer and the estimator would disagree");
  }
  cam.fx = k[0];
  cam.skew = k[1];
  cam.cx = k[2];
  cam.fy = k[4];
  cam.cy = k[5];
  if (!(cam.cx > -0.5 && cam.cx < cam.width - 0.5 && cam.cy > -0.5 && cam.cy < cam.height - 0.5)) {
    fail_k("principal point (cx, cy) must lie inside the image");
  }
  m.Choice("distortion_model", {"plumb_bob"});
  const std::vector<double> d =
      ReadMatrix(m, "distortion_coefficients", 1, 5, Range::Closed(-100.0, 100.0));
  for (int i = 0; i < 5; ++i) cam.dist[i] = d[i];
  // Written by ROS for monocular cameras too; accepted and checked for shape only.
  if (m.Has("rectification_matrix")) ReadMatrix(m, "rectification_matrix", 3, 3, Range::Any());
  if (m.Has("projection_matrix")) ReadMatrix(m, "projection_matrix", 3, 4, Range::Any());
  m.OptionalSubMap("rectification_matrix");  // marks the optional keys as known
  m.OptionalSubMap("projection_matrix");
  m.Finish();

  // The distortion must be invertible over the image: every border pixel must undistort to a
  // point that distorts back onto it (a calibration extrapolated past its valid radius folds
  // back and would make the renderer and the estimator disagree).
  for (int i = 0; i <= 64; ++i) {
    const double s = i / 64.0;
    const Eigen::Vector2d border[4] = {{s * (cam.width - 1), 0.0},
                                       {s * (cam.width - 1), cam.height - 1.0},
                                       {0.0, s * (cam.height - 1)},
                                       {cam.width - 1.0, s * (cam.height - 1)}};
    for (const auto& px : border) {
      const Eigen::Vector2d xu = cam.Undistort(px);
      const Eigen::Vector2d back = cam.Project(Vec3(xu.x(), xu.y(), 1.0));
      if (!xu.allFinite() || (back - px).norm() > 1e-6) {
        m.Fail("distortion_coefficients",
               "distortion is not invertible over the image (folds back near the border)");
      }
    }
  }
  return cam;
}

}  // namespace quadland
