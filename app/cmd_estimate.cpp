// quadland estimate --board FILE --camera FILE [--imu roll,pitch] IMAGE...   (SPEC §7, issue 4)
//
// One JSON line per image on stdout, in argument order:
//   {"image": PATH, "ok": true, "detected": true|false, "ids": [...], "unknown_ids": [...],
//    "vbpea": {"ok", "camera_position_G": [x,y,z] [m], "roll", "pitch", "yaw" [rad] (body
//              attitude, Z-Y-X, through the SPEC downward mount), "reprojection_error_px",
//              "markers_used", "corners_used", "ambiguity"},
//    "reference_pixel": [u, v] [px],
//    "vbhea": {"thesis": {"camera_position_G": [...]},
//              "imu_aided": {"camera_position_G": [...]}  (only with --imu)}}
// An image that cannot be used (unreadable, corrupt, empty, wrong size) gives
//   {"image": PATH, "ok": false, "error": "..."}
// and the run goes on with the next image. An image without board markers is not an error:
// "ok": true, "detected": false (and "reason").
// Exit status: 0 when every image was read (detected or not); 2 when an image could not be used
// (after all lines are written) or the board / camera / --imu is bad; 1 on an internal failure.
// Images are processed independently (no tracking between them).
#include <cmath>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/commands.h"
#include "estimator/estimator.h"

namespace quadland::app {
namespace {

nlohmann::json Vec(const Vec3& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

// Finite numbers only: JSON has no NaN.
double Num(double v) { return std::isfinite(v) ? v : 0.0; }

}  // namespace

int RunEstimate(const EstimateOptions& o) {
  const estimator::Board board = estimator::LoadBoard(o.board);
  const CameraModel camera = LoadCameraModel(o.camera);
  std::optional<Euler> attitude;
  if (!o.imu.empty()) {
    const std::vector<double> rp = ParseNumberList(o.imu, 2, "--imu");
    if (std::abs(rp[0]) > M_PI / 2 || std::abs(rp[1]) > M_PI / 2) {
      throw UsageError("--imu: roll and pitch must be within [-pi/2, pi/2] rad");
    }
    attitude = Euler{rp[0], rp[1], 0.0};
  }
  estimator::EstimatorConfig cfg;
  cfg.track_previous_pose = false;  // images are independent
  cfg.prior_bias.enabled = false;   // --imu is taken as given for every image
  estimator::FrameEstimator est(board, camera, estimator::CameraMount{}, cfg);

  bool bad_image = false;
  for (const std::string& path : o.images) {
    nlohmann::json j;
    j["image"] = path;
    std::string error;
    cv::Mat img;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
      error = "not a readable file";
    } else if (std::filesystem::file_size(path, ec) == 0) {
      error = "empty file";
    } else {
      try {
        img = cv::imread(path, cv::IMREAD_GRAYSCALE);
      } catch (const cv::Exception& e) {
        img.release();
      }
      if (img.empty()) {
        error = "cannot decode the image (corrupt or not an image format OpenCV reads)";
      } else if (img.cols != camera.width || img.rows != camera.height) {
        error = "image is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                ", the camera model " + o.camera + " is " + std::to_string(camera.width) + "x" +
                std::to_string(camera.height);
      }
    }
    if (!error.empty()) {
      j["ok"] = false;
      j["error"] = error;
      bad_image = true;
      std::cout << j.dump() << "\n" << std::flush;
      continue;
    }
    const estimator::FrameEstimate e = est.Process(img, attitude);
    j["ok"] = true;
    j["detected"] = e.vbpea.ok;
    nlohmann::json ids = nlohmann::json::array();
    for (const auto& m : e.detections.markers) ids.push_back(m.id);
    j["ids"] = ids;
    j["unknown_ids"] = e.detections.unknown_ids;
    if (!e.vbpea.ok) {
      j["reason"] = e.detections.markers.empty() ? "no board marker detected" : e.vbpea.reason;
    } else {
      const Euler eb = EulerFromRotation(e.vbpea.T_G_B.linear());
      j["vbpea"] = {{"ok", true},
                    {"camera_position_G", Vec(e.vbpea.T_G_C.translation())},
                    {"roll", Num(eb.roll)},
                    {"pitch", Num(eb.pitch)},
                    {"yaw", Num(eb.yaw)},
                    {"reprojection_error_px", Num(e.vbpea.rms_px)},
                    {"markers_used", e.vbpea.markers_used},
                    {"corners_used", e.vbpea.corners_used},
                    {"ambiguity", estimator::ToString(e.vbpea.choice)}};
      nlohmann::json vh = nlohmann::json::object();
      if (e.reference) {
        j["reference_pixel"] = {Num(e.reference->pixel.x()), Num(e.reference->pixel.y())};
      }
      if (e.vbhea_thesis.ok) vh["thesis"] = {{"camera_position_G", Vec(e.vbhea_thesis.p_G_C)}};
      if (e.vbhea_imu.ok) vh["imu_aided"] = {{"camera_position_G", Vec(e.vbhea_imu.p_G_C)}};
      j["vbhea"] = vh;
    }
    std::cout << j.dump() << "\n" << std::flush;
  }
  return bad_image ? 2 : 0;
}

}  // namespace quadland::app
