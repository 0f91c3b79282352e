// Test helper (flight-library tests, no simulator): an exact, anti-aliased pinhole view of a
// marker board, made from the ArUco dictionary itself. Every image pixel is supersampled
// (n x n points); each point's ray (undistorted through the camera model when `distort`) is cut
// with the board plane Z_G = 0 and coloured by the marker cell, the white sheet or the grey
// ground it lands on. Pixel (0,0) is the centre of the top-left pixel (OpenCV).
#pragma once

#include <algorithm>
#include <cmath>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <vector>

#include "common/camera_model.h"
#include "common/geometry.h"
#include "common/rng.h"
#include "estimator/board.h"

namespace quadland::estimator::testing {

struct SyntheticViewOptions {
  int supersample = 3;       // points per pixel side
  double ground = 90.0;      // [grey] beyond the dock
  double dock = 160.0;       // [grey] top of the dock around the sheet
  double dock_size = 0.5;    // [m] square dock top, centred on the sheet
  double white = 230.0;      // [grey] sheet
  double black = 25.0;       // [grey] marker cells
  double noise_sigma = 0.0;  // [grey] additive Gaussian noise
  std::uint64_t seed = 1;
  bool distort = false;  // apply the camera's plumb_bob distortion
};

inline cv::Mat RenderSyntheticView(const Board& board, const CameraModel& cam, const Pose& T_G_C,
                                   const SyntheticViewOptions& o = {}) {
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_ARUCO_ORIGINAL);
  struct M {
    double x_top, y_left, s;  // G coordinates of the top-left corner, side
    cv::Mat cells;            // 7x7, 0 black / 255 white
  };
  std::vector<M> ms;
  for (const BoardMarker& bm : board.markers) {
    if (!bm.p_G) continue;
    M m{bm.p_G->x() + bm.size / 2, bm.p_G->y() + bm.size / 2, bm.size, {}};
    cv::aruco::drawMarker(dict, bm.id, 7, m.cells, 1);
    ms.push_back(m);
  }
  const BoardSheet& sh = board.sheet;
  const int n = std::max(1, o.supersample);
  const int W = cam.width, H = cam.height;
  // Normalised undistorted coordinates of every sample point.
  std::vector<cv::Point2f> pts;
  pts.reserve(static_cast<std::size_t>(W) * H * n * n);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
          pts.emplace_back(static_cast<float>(u - 0.5 + (i + 0.5) / n),
                           static_cast<float>(v - 0.5 + (j + 0.5) / n));
  // The undistortion of every sample point is the slow part; it depends on the camera only.
  static std::vector<cv::Point2f> cache;
  static std::vector<double> cache_key;
  std::vector<double> key = {cam.fx,    cam.fy,    cam.cx,
                             cam.cy,    cam.skew,  double(W),
                             double(H), double(n), o.distort ? 1.0 : 0.0};
  for (double d : cam.dist) key.push_back(d);
  std::vector<cv::Point2f> norm(pts.size());
  if (key == cache_key) {
    norm = cache;
  } else if (o.distort) {
    cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, cam.skew, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
    cv::Mat D(1, 5, CV_64F);
    for (int k = 0; k < 5; ++k) D.at<double>(k) = cam.dist[k];
    cv::undistortPoints(
        pts, norm, K, D, cv::noArray(), cv::noArray(),
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-10));
  } else {
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const double y = (pts[k].y - cam.cy) / cam.fy;
      norm[k] = cv::Point2f(static_cast<float>((pts[k].x - cam.cx - cam.skew * y) / cam.fx),
                            static_cast<float>(y));
    }
  }
  cache = norm;
  cache_key = key;
  const Mat3 R = T_G_C.linear();
  const Vec3 c = T_G_C.translation();
  cv::Mat img(H, W, CV_8UC1);
  Rng rng(o.seed, Stream::kCamera);
  std::size_t k = 0;
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      double acc = 0.0;
      for (int s = 0; s < n * n; ++s, ++k) {
        const Vec3 d = R * Vec3(norm[k].x, norm[k].y, 1.0);
        double g = o.ground;
        if (d.z() < 0.0) {
          const double t = -c.z() / d.z();
          const double X = c.x() + t * d.x(), Y = c.y() + t * d.y();
          if (std::abs(X - sh.centre_G.x()) <= o.dock_size / 2 &&
              std::abs(Y - sh.centre_G.y()) <= o.dock_size / 2) {
            g = o.dock;
          }
          if (std::abs(X - sh.centre_G.x()) <= sh.extent_x / 2 &&
              std::abs(Y - sh.centre_G.y()) <= sh.extent_y / 2) {
            g = o.white;
            for (const M& m : ms) {
              const double r = (m.x_top - X) / m.s * 7.0, q = (m.y_left - Y) / m.s * 7.0;
              if (r >= 0 && r < 7 && q >= 0 && q < 7) {
                g = m.cells.at<unsigned char>(static_cast<int>(r), static_cast<int>(q)) ? o.white
                                                                                        : o.black;
                break;
              }
            }
          }
        }
        acc += g;
      }
      double val = acc / (n * n);
      if (o.noise_sigma > 0) val += rng.Normal(0.0, o.noise_sigma);
      img.at<unsigned char>(v, u) = cv::saturate_cast<unsigned char>(val);
    }
  }
  return img;
}

// Camera pose in G for a body pose (roll, pitch, yaw, camera position) with the SPEC mount.
inline Pose CameraPoseFromEuler(const Vec3& p_G_C, const Euler& e) {
  Pose T;
  T.linear() = RotationFromEuler(e) * DownwardCameraRotation();
  T.translation() = p_G_C;
  return T;
}

}  // namespace quadland::estimator::testing
