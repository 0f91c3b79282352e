// VBPEA — vision-based pose estimation (thesis 3.3.1, Table 3.3, Eq. 3.2; SPEC §5).
//
// One PnP over all corners of all detected *positioned* board markers (N x 4 2-D/3-D
// correspondences, the 3-D points built as Table 3.3: each marker's corners at its board
// position relative to the reference point). The board is planar, so PnP has two local minima
// (the two IPPE solutions, Collins & Bartoli 2014): seen straight from above they reproject
// almost equally well and differ by a tilt of the board of a few degrees, which moves the
// camera horizontally by Z * tilt — the thesis' VBPEA XY noise. Both solutions are computed
// (cv::solvePnPGeneric, SOLVEPNP_IPPE) and one is chosen:
//   1. by the gravity direction when an attitude prior (IMU roll/pitch) is given: the solution
//      whose Z_G axis, seen in C, is closest to the prior's;
//   2. else by the previous pose when given: the solution closest in rotation;
//   3. else by the lower reprojection error (IPPE's own order).
// The chosen solution is refined (cv::solvePnPRefineLM) on the distorted pixels with the lens
// model, then inverted to the camera pose in G (Eq. 3.2: R_G_C = R_C_G^T, p_G_C = -R_C_G^T t)
// and carried to the body through the mount (T_G_B = T_G_C * T_B_C^-1).
// Rejected (ok = false, reason set): fewer than min_corners corners, non-finite results, RMS
// reprojection error above the limit (after the leave-one-marker-out retry, see
// VbpeaConfig::drop_outlier_marker), camera not above the board plane.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/camera_model.h"
#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"
#include "estimator/board.h"
#include "estimator/detector.h"

namespace quadland::estimator {

struct VbpeaConfig {
  double max_reprojection_error = 1.5;  // [px] RMS over the corners used
  int min_markers = 1;                  // [-] positioned markers needed
  bool refine = true;                   // Levenberg–Marquardt refinement of the chosen solution
  // With a gravity prior, a solution whose gravity direction is further than this from the
  // prior is not trusted for the choice (falls back to the next rule). [rad]
  double gravity_gate = 0.35;
  // IMU-aided refinement: with an attitude prior, the pose is also refined with the prior's
  // gravity direction as a measurement of this standard deviation (Gauss–Newton on reprojection
  // residuals / sigma_px plus (R_C_G e_z - up_C) / gravity_sigma, sigma_px estimated from the
  // vision-only fit). The PnP tilt is better than the IMU's when the board is large in the
  // image, worse when it is small; this weighs the two. [rad]
  double gravity_sigma = 0.005;
  // When the fit over all markers fails the reprojection limit, retry leaving out one marker at a
  // time and keep the best fit that passes (a marker with a wrong corner, e.g. one cut by the
  // image border, must not cost the whole frame). The dropped id is in VbpeaResult::dropped_ids.
  bool drop_outlier_marker = true;
};

const config::Schema<VbpeaConfig>& VbpeaConfigSchema();
// Reads the vbpea section; rejects unknown keys.
VbpeaConfig ParseVbpeaConfig(config::Map& m);

using quadland::CameraMount;  // common/geometry.h

// Prior knowledge for the ambiguity choice; all optional.
struct VbpeaPrior {
  std::optional<Euler> attitude;       // body roll and pitch [rad] (yaw unused), e.g. from the IMU
  std::optional<Pose> T_G_C_previous;  // the previous camera pose in G
};

enum class AmbiguityChoice { kSingle, kGravity, kPreviousPose, kReprojection };
const char* ToString(AmbiguityChoice c);

struct VbpeaResult {
  bool ok = false;
  std::string reason;             // why not ok ("" when ok)
  Pose T_G_C = Pose::Identity();  // camera pose in G
  Pose T_G_B = Pose::Identity();  // body pose in G
  double rms_px = 0.0;            // [px] RMS reprojection error of the final pose
  int markers_used = 0;
  int corners_used = 0;
  AmbiguityChoice choice = AmbiguityChoice::kSingle;
  double rms_other_px = -1.0;    // [px] the rejected IPPE solution's RMS (-1: none)
  double rotation_gap = 0.0;     // [rad] angle between the two IPPE solutions
  std::vector<int> ids;          // markers used
  std::vector<int> dropped_ids;  // detected positioned markers left out as outliers
  // IMU-aided pose (only with an attitude prior): the refinement with the gravity prior.
  bool aided_ok = false;
  Pose T_G_C_aided = Pose::Identity();
  Pose T_G_B_aided = Pose::Identity();
};

// Runs VBPEA on a detector result. Pure; no state kept between calls.
VbpeaResult EstimatePose(const Detections& detections, const Board& board,
                         const CameraModel& camera, const CameraMount& mount,
                         const VbpeaConfig& config, const VbpeaPrior& prior = {});

// Collects the 2-D/3-D correspondences of the positioned markers (Table 3.3).
void BoardCorrespondences(const Detections& detections, const Board& board,
                          std::vector<cv::Point3d>* object_G, std::vector<cv::Point2d>* image_px,
                          std::vector<int>* ids);

// OpenCV's camera matrix and distortion vector of a camera model.
cv::Mat CameraMatrix(const CameraModel& camera);
cv::Mat DistortionVector(const CameraModel& camera);

}  // namespace quadland::estimator
