#include "common/camera_model.h"

#include <cmath>

#include "common/config.h"
#include "common/schema.h"

namespace quadland {
namespace {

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

namespace {

// The distortion must be invertible over the image: every border pixel must undistort to a
// point that distorts back onto it (a calibration extrapolated past its valid radius folds back
// and would make the renderer and the estimator disagree).
bool DistortionInvertible(const CameraModel& cam) {
  for (int i = 0; i <= 64; ++i) {
    const double s = i / 64.0;
    const Eigen::Vector2d border[4] = {{s * (cam.width - 1), 0.0},
                                       {s * (cam.width - 1), cam.height - 1.0},
                                       {0.0, s * (cam.height - 1)},
                                       {cam.width - 1.0, s * (cam.height - 1)}};
    for (const auto& px : border) {
      const Eigen::Vector2d xu = cam.Undistort(px);
      const Eigen::Vector2d back = cam.Project(Vec3(xu.x(), xu.y(), 1.0));
      if (!xu.allFinite() || (back - px).norm() > 1e-6) return false;
    }
  }
  return true;
}

}  // namespace

const config::Schema<CameraModel>& CameraCalibrationSchema() {
  using P = CameraModel;
  using S = config::Schema<P>;
  static const S schema = [] {
    S s("camera calibration");
    s.Integer("image_width", &P::width, "px", "[16, 16384]", "image width").Required();
    s.Integer("image_height", &P::height, "px", "[16, 16384]", "image height").Required();
    s.Text("camera_name", &P::name, "name (ROS camera_calibration writes it)");
    s.Matrix("camera_matrix", 3, 3,
             {S::Member(&P::fx), S::Member(&P::skew), S::Member(&P::cx), S::Fixed(0),
              S::Member(&P::fy), S::Member(&P::cy), S::Fixed(0), S::Fixed(0), S::Fixed(1)},
             "px", "(-inf, inf)", "upper triangular [fx, s, cx, 0, fy, cy, 0, 0, 1]",
             "K (Eq. 2.30), {rows: 3, cols: 3, data: [fx, s, cx, 0, fy, cy, 0, 0, 1]}")
        .Required();
    s.Constant("distortion_model", "plumb_bob", "the distortion of Eq. 2.32");
    s.Number("readout_time", &P::readout_time, "s", "[0, 1]",
             "rolling shutter: first to last row's exposure start (0: global shutter; not a ROS "
             "key)");
    s.Matrix("distortion_coefficients", 1, 5,
             {S::Element(&P::dist, 0), S::Element(&P::dist, 1), S::Element(&P::dist, 2),
              S::Element(&P::dist, 3), S::Element(&P::dist, 4)},
             "", "[-100, 100]", "1x5", "{rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}")
        .Required();
    // Written by ROS for monocular cameras too: accepted and checked for shape only.
    s.Matrix("rectification_matrix", 3, 3, std::vector<S::Cell>(9, S::Free()), "", "(-inf, inf)",
             "", "3x3, ROS stereo rectification (shape checked, not used)");
    s.Matrix("projection_matrix", 3, 4, std::vector<S::Cell>(12, S::Free()), "", "(-inf, inf)", "",
             "3x4, ROS projection (shape checked, not used)");
    s.Rule({"camera_matrix"}, [](const P& c) {
      return c.fx > 0.0 && c.fy > 0.0
                 ? ""
                 : "focal lengths fx = data[0] and fy = data[4] must be > 0 [px]";
    });
    s.Rule({"camera_matrix"}, [](const P& c) {
      return c.skew == 0.0 ? ""
                           : "skew data[1] must be 0: OpenCV's projectPoints and solvePnP "
                             "ignore it, so the renderer and the estimator would disagree";
    });
    s.Rule({"camera_matrix"}, [](const P& c) {
      return c.cx > -0.5 && c.cx < c.width - 0.5 && c.cy > -0.5 && c.cy < c.height - 0.5
                 ? ""
                 : "principal point (cx, cy) must lie inside the image";
    });
    s.Rule({"distortion_coefficients"}, [](const P& c) {
      return DistortionInvertible(c)
                 ? ""
                 : "distortion is not invertible over the image (folds back near the border)";
    });
    return s;
  }();
  return schema;
}

CameraModel LoadCameraModel(const std::string& path) {
  config::Map m = config::LoadYamlFile(path);
  return ParseCameraModel(m);
}

CameraModel ParseCameraModel(config::Map& m) { return CameraCalibrationSchema().Parse(m); }

}  // namespace quadland
