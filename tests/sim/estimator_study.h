// The estimator envelope study (issue 4 must-show a, b, c) on images from the real renderer
// (sim/renderer.h, OSMesa). Shared by tests/sim/estimator_envelope_test.cpp (small samples,
// asserted) and bench/sim_estimator_study_bench.cpp (the full tables for the note).
//
// Poses (a): camera height h uniform in the band, yaw uniform in (-pi, pi], body tilt uniform in
// [0, 15 deg] about a uniform azimuth, and the reference point's pixel uniform in the central
// 80 % of the image (u in [0.1 W, 0.9 W], v in [0.1 H, 0.9 H]); the camera position follows from
// those (the ray of that pixel meets the board plane at the origin). Three estimators per frame:
//   VBPEA      vision only (no prior, single frame: the IPPE solution of lower reprojection
//              error), camera position and height from the PnP pose;
//   VBHEA      thesis Eq. 3.5 (roll = pitch = 0) with VBPEA's Z and yaw;
//   IMU-aided  the attitude prior = true roll/pitch + N(0, 0.005 rad) each: it picks the IPPE
//              solution (gravity) and feeds IMU-aided VBHEA (undistorted ray); Z from VBPEA.
// Errors are of the camera position in G against the truth of the render.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "common/camera_model.h"
#include "common/geometry.h"
#include "common/rng.h"
#include "estimator/board.h"
#include "estimator/estimator.h"
#include "sim/renderer.h"

namespace quadland::study {

using estimator::Board;

// Camera image for T_G_C: the renderer plus sensor noise. (A stand-in Gaussian noise of
// `noise_sigma` grey levels until sim/camera_sim's default post-processing is wired in.)
inline cv::Mat Capture(sim::Renderer& r, const Pose& T_G_C, double noise_sigma, Rng& rng) {
  cv::Mat img = r.Render(T_G_C).clone();
  if (noise_sigma > 0) {
    for (int v = 0; v < img.rows; ++v) {
      unsigned char* row = img.ptr<unsigned char>(v);
      for (int u = 0; u < img.cols; ++u) {
        row[u] = cv::saturate_cast<unsigned char>(row[u] + rng.Normal(0.0, noise_sigma));
      }
    }
  }
  return img;
}

inline Pose CameraPose(const Vec3& p_G_C, const Mat3& R_G_B) {
  Pose T = Pose::Identity();
  T.linear() = R_G_B * DownwardCameraRotation();
  T.translation() = p_G_C;
  return T;
}

// The camera pose dt [s] from T_G_C, moving at v_G and turning at w_G (both in G).
inline Pose MovedBy(const Pose& T_G_C, const Vec3& v_G, const Vec3& w_G, double dt) {
  Pose T = T_G_C;
  T.translation() += v_G * dt;
  if (w_G.norm() > 0) {
    T.linear() = Eigen::AngleAxisd(w_G.norm() * dt, w_G.normalized()) * T_G_C.linear();
  }
  return T;
}

struct Sample {
  double h = 0;  // [m] camera height
  Euler att;     // true body attitude
  Pose T_G_C;
};

// One random envelope pose in [h_lo, h_hi] (see the header comment).
inline Sample RandomPose(Rng& rng, const CameraModel& cam, double h_lo, double h_hi,
                         double max_tilt = 15.0 * M_PI / 180.0) {
  Sample s;
  s.h = rng.Uniform(h_lo, h_hi);
  const double yaw = rng.Uniform(-M_PI, M_PI);
  const double tilt = rng.Uniform(0.0, max_tilt);
  const double az = rng.Uniform(-M_PI, M_PI);
  const Mat3 R_tilt =
      Eigen::AngleAxisd(tilt, Vec3(std::cos(az), std::sin(az), 0)).toRotationMatrix();
  const Mat3 R_G_B = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix() * R_tilt;
  s.att = EulerFromRotation(R_G_B);
  const double u = rng.Uniform(0.1 * cam.width, 0.9 * cam.width);
  const double v = rng.Uniform(0.1 * cam.height, 0.9 * cam.height);
  const Eigen::Vector2d n = cam.Undistort(Eigen::Vector2d(u, v));
  const Vec3 d_G = R_G_B * DownwardCameraRotation() * Vec3(n.x(), n.y(), 1.0);
  const double t = -s.h / d_G.z();  // origin = p + t d_G, p.z = h
  s.T_G_C = CameraPose(-t * d_G, R_G_B);
  return s;
}

struct FrameErrors {
  bool detected = false;      // VBPEA ok (vision only)
  bool detected_imu = false;  // VBPEA ok with the IMU prior
  double z_pct = 0, xy_vbpea = 0, xy_thesis = 0, xy_imu = 0, z_pct_imu = 0;
  double xy_aided = 0, z_pct_aided = 0;  // gravity-aided PnP (VbpeaResult::T_G_C_aided)
  double tilt_err = 0, yaw_err = 0;      // [rad] VBPEA with the prior
  int markers = 0;
  std::string reason;  // why VBPEA failed
  std::vector<int> ids_seen;
};

// Runs the three estimators on one image (fresh estimators: single frames, no tracking).
// motion: the camera's during the frame, for a rolling shutter (cam.readout_time > 0).
inline FrameErrors Evaluate(const cv::Mat& img, const Sample& s, const Board& board,
                            const CameraModel& cam, Rng& imu_rng, double imu_sigma = 0.005,
                            const std::optional<estimator::FrameMotion>& motion = std::nullopt) {
  FrameErrors e;
  estimator::EstimatorConfig cfg;
  cfg.track_previous_pose = false;
  estimator::FrameEstimator plain(board, cam, estimator::CameraMount{}, cfg);
  const estimator::FrameEstimate a = plain.Process(img, std::nullopt, motion);
  const Vec3 p = s.T_G_C.translation();
  for (const auto& m : a.detections.markers) e.ids_seen.push_back(m.id);
  if (!a.ok()) e.reason = a.vbpea.reason;
  if (a.ok()) {
    e.detected = true;
    e.markers = a.vbpea.markers_used;
    e.z_pct = 100.0 * std::abs(a.vbpea.T_G_C.translation().z() - p.z()) / p.z();
    e.xy_vbpea = (a.vbpea.T_G_C.translation() - p).head<2>().norm();
    e.xy_thesis = a.vbhea_thesis.ok ? (a.vbhea_thesis.p_G_C - p).head<2>().norm() : 1e9;
  }
  const Euler prior{s.att.roll + imu_rng.Normal(0, imu_sigma),
                    s.att.pitch + imu_rng.Normal(0, imu_sigma), 0.0};
  estimator::FrameEstimator aided(board, cam, estimator::CameraMount{}, cfg);
  const estimator::FrameEstimate b = aided.Process(img, prior, motion);
  if (b.ok()) {
    e.detected_imu = true;
    e.z_pct_imu = 100.0 * std::abs(b.vbpea.T_G_C.translation().z() - p.z()) / p.z();
    e.xy_imu = b.vbhea_imu.ok ? (b.vbhea_imu.p_G_C - p).head<2>().norm() : 1e9;
    e.xy_aided = b.vbpea.aided_ok ? (b.vbpea.T_G_C_aided.translation() - p).head<2>().norm() : 1e9;
    e.z_pct_aided = b.vbpea.aided_ok
                        ? 100.0 * std::abs(b.vbpea.T_G_C_aided.translation().z() - p.z()) / p.z()
                        : 1e9;
    const Mat3 R_G_B_true = RotationFromEuler(s.att);
    const Mat3 R_G_B = b.vbpea.T_G_B.linear();
    // Tilt error: angle between the estimated and true body Z axes; yaw error wrapped.
    e.tilt_err = std::acos(std::clamp(R_G_B.col(2).dot(R_G_B_true.col(2)), -1.0, 1.0));
    e.yaw_err = std::abs(WrapAngle(EulerFromRotation(R_G_B).yaw - s.att.yaw));
  }
  return e;
}

inline double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - i;
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

struct BandStats {
  double h_lo = 0, h_hi = 0;
  int n = 0, detected = 0, detected_imu = 0;
  std::vector<double> z_pct, xy_vbpea, xy_thesis, xy_imu, z_pct_imu, xy_aided, z_pct_aided;
  void Add(const FrameErrors& e) {
    ++n;
    if (e.detected) {
      ++detected;
      z_pct.push_back(e.z_pct);
      xy_vbpea.push_back(e.xy_vbpea);
      xy_thesis.push_back(e.xy_thesis);
    }
    if (e.detected_imu) {
      ++detected_imu;
      z_pct_imu.push_back(e.z_pct_imu);
      xy_imu.push_back(e.xy_imu);
      xy_aided.push_back(e.xy_aided);
      z_pct_aided.push_back(e.z_pct_aided);
    }
  }
  double rate() const { return n ? static_cast<double>(detected) / n : 0.0; }
  double rate_imu() const { return n ? static_cast<double>(detected_imu) / n : 0.0; }
};

inline void PrintBand(const BandStats& b) {
  std::printf(
      "| %.2f-%.2f m | %d | %.1f %% | VBPEA Z %.2f / %.2f %% | XY: VBPEA %.1f / %.1f cm, "
      "VBHEA %.1f / %.1f cm, IMU-aided %.2f / %.2f cm (Z %.2f / %.2f %%) |\n",
      b.h_lo, b.h_hi, b.n, 100.0 * b.rate(), Quantile(b.z_pct, 0.5), Quantile(b.z_pct, 0.95),
      100 * Quantile(b.xy_vbpea, 0.5), 100 * Quantile(b.xy_vbpea, 0.95),
      100 * Quantile(b.xy_thesis, 0.5), 100 * Quantile(b.xy_thesis, 0.95),
      100 * Quantile(b.xy_imu, 0.5), 100 * Quantile(b.xy_imu, 0.95), Quantile(b.z_pct_imu, 0.5),
      Quantile(b.z_pct_imu, 0.95));
  std::printf("    gravity-aided PnP: XY %.2f / %.2f cm, Z %.3f / %.3f %%\n",
              100 * Quantile(b.xy_aided, 0.5), 100 * Quantile(b.xy_aided, 0.95),
              Quantile(b.z_pct_aided, 0.5), Quantile(b.z_pct_aided, 0.95));
}

// Boards of the thesis' experiments (4.4.1, 4.4.3), written under assets/boards/.
inline std::string AssetBoard(const std::string& name) {
  return std::string(QL_SOURCE_DIR) + "/assets/boards/" + name;
}

inline sim::DockParams DockFor(const Board& b) {
  sim::DockParams d;
  d.size_x = std::max(0.5, b.sheet.extent_x + 0.1);
  d.size_y = std::max(0.5, b.sheet.extent_y + 0.1);
  d.centre_x = b.sheet.centre_G.x();
  d.centre_y = b.sheet.centre_G.y();
  return d;
}

}  // namespace quadland::study
