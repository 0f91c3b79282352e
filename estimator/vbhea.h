// VBHEA — vision-based horizontal estimation (thesis 3.3.2, Eq. 3.3–3.5; SPEC §5).
//
// The camera's horizontal position from the pixel of the reference point (the origin of G),
// given the camera height Z* and the yaw psi from VBPEA. With d_C the ray of the reference
// pixel in C and R_G_C the camera attitude, the reference point lies at p_G_C + s R_G_C d_C on
// the board plane Z_G = 0, so s = -Z* / (R_G_C d_C)_z and
//     p_G_C = (-s (R_G_C d_C)_x, -s (R_G_C d_C)_y, Z*).
//  - Mode kThesis: Eq. 3.5 exactly: roll = pitch = 0, R_G_C = Rz(psi) R_B_C, d_C = K^-1 (u,v,1)
//    with the raw (distorted) pixel; then (R_G_C d_C)_z = -1 and s = Z* = the thesis' lambda
//    (Eq. 3.4, with the thesis' X = 0 for the reference point). The thesis' frames differ from
//    SPEC §2 only by the fixed mount rotation, which R_B_C carries.
//  - Mode kImuAided (the thesis' future work): R_G_C = Rz(psi) Ry(theta) Rx(phi) R_B_C with roll
//    and pitch from the IMU, and d_C the *undistorted* normalised ray (lens model, Eq. 2.32).
//
// The reference point is not a marker corner (it lies between the two small markers), so its
// pixel is derived from the detected corners: the plane-to-image homography H (board X_G, Y_G
// -> undistorted normalised image coordinates) is fitted to all detected positioned corners
// (cv::findHomography, least squares, >= 4 points) and applied to (0, 0); for the thesis mode
// the result is distorted back to a pixel (what a pixel-level detector of the printed dot would
// report). A homography is exact for a plane under a pinhole, needs no pose and so does not
// inherit VBPEA's ambiguity, and uses every corner (the thesis does not say how its pixel was
// found; with ArUco the natural choice is the projection of the origin by the VBPEA pose, which
// for a plane agrees with H to within the corner noise). Body position: p_G_B = p_G_C - R_G_B
// p_B_C with the mode's R_G_B.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

#include "common/camera_model.h"
#include "common/geometry.h"
#include "estimator/board.h"
#include "estimator/detector.h"
#include "estimator/vbpea.h"

namespace quadland::estimator {

enum class VbheaMode { kThesis, kImuAided };
const char* ToString(VbheaMode m);

struct VbheaInput {
  double z_camera = 0.0;  // [m] Z* of the camera in G (VBPEA)
  double yaw = 0.0;       // [rad] body yaw psi (VBPEA)
  Euler attitude;         // [rad] roll, pitch used by kImuAided (yaw ignored)
};

struct VbheaResult {
  bool ok = false;
  std::string reason;
  Vec3 p_G_C = Vec3::Zero();             // [m] camera position in G
  Vec3 p_G_B = Vec3::Zero();             // [m] body position in G
  Mat3 R_G_B = Mat3::Identity();         // the attitude the mode assumed
  Eigen::Vector2d reference_px{0, 0};    // [px] pixel of the reference point (distorted)
  Eigen::Vector2d reference_norm{0, 0};  // undistorted normalised coordinates of it
};

// The reference point's pixel and normalised coordinates from the detected positioned corners
// (homography; see above). nullopt with fewer than 4 corners or a degenerate fit.
struct ReferencePixel {
  Eigen::Vector2d pixel;  // [px] distorted
  Eigen::Vector2d norm;   // undistorted normalised (x/z, y/z)
};
std::optional<ReferencePixel> FindReferencePixel(const Detections& detections, const Board& board,
                                                 const CameraModel& camera);

// Eq. 3.5 (kThesis) or its IMU-aided form. Pure.
VbheaResult EstimateHorizontal(const ReferencePixel& ref, const VbheaInput& in,
                               const CameraModel& camera, const CameraMount& mount, VbheaMode mode);

}  // namespace quadland::estimator
