// quadland render SCENE --pose x,y,z,roll,pitch,yaw [--motion vx,vy,vz,yaw_rate] [--frames N]
//   --out IMG (SPEC §7, issue 3).
//
// Renders the camera image for a body pose in G (the camera at the vehicle asset's mount) through
// the scene's camera simulation (noise, vignetting, distortion, shadow as the scene says). The
// pose is the one at the start of the exposure window; --motion moves the body from there during
// the window (velocity in G, yaw rate about Z_G: motion blur, rolling shutter; default still).
// --frames N exposes frames 0..N-1 of that view and writes the last (auto-exposure settling).
// Writes IMG and IMG.json: the camera pose in G and the ground-truth
// pixel of every board marker corner (cv::projectPoints with the distortion the image has), each
// flagged in or out of the frame. The scene's `errors:` shape the world (the board's print, bow
// and placement, the camera's mount; sim/error_budget.h); the sidecar's corners are the true ones.
#include <Eigen/Core>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/commands.h"
#include "common/camera_model.h"
#include "common/geometry.h"
#include "estimator/board.h"
#include "sim/camera_sim.h"
#include "sim/error_budget.h"
#include "sim/scene.h"
#include "sim/vehicle.h"

namespace quadland::app {
namespace {

nlohmann::json PixelJson(const cv::Point2d& p, bool in_front, const CameraModel& cam) {
  nlohmann::json j;
  // In the frame: in front of the camera and inside the pixel area [-0.5, W - 0.5) x [-0.5,
  // H - 0.5) (OpenCV pixel centres).
  const bool in =
      in_front && p.x >= -0.5 && p.y >= -0.5 && p.x < cam.width - 0.5 && p.y < cam.height - 0.5;
  if (in_front) {
    j["u"] = p.x;
    j["v"] = p.y;
  } else {
    j["u"] = nullptr;  // behind the camera: no image position
    j["v"] = nullptr;
  }
  j["in_frame"] = in;
  return j;
}

}  // namespace

int RunRender(const RenderOptions& o) {
  const sim::Scene scene = sim::LoadScene(o.scene);
  const std::vector<double> q = ParseNumberList(o.pose, 6, "--pose");
  const Pose T_G_B = MakePose(RotationFromEuler({q[3], q[4], q[5]}), Vec3(q[0], q[1], q[2]));
  // The world as the scene's errors make it (sim/error_budget.h): the board as printed and
  // laid, the camera as mounted.
  const CameraMount mount = sim::TrueCameraMount(scene.errors, scene.vehicle.camera_mount());
  const Pose T_G_C = sim::CameraPoseInG(T_G_B, mount);
  const std::vector<double> w =
      o.motion.empty() ? std::vector<double>(4, 0.0) : ParseNumberList(o.motion, 4, "--motion");
  const CameraModel cam = LoadCameraModel(scene.camera_path);
  const estimator::Board board =
      sim::TrueBoard(estimator::LoadBoard(scene.board_path), scene.errors, o.seed);
  const sim::SheetBow bow = sim::TrueSheetBow(board, scene.errors);
  const sim::CameraSimParams params = scene.camera_sim.value_or(sim::CameraSimParams{});

  sim::CameraSim camera(params, cam, board, scene.dock, o.seed);
  camera.renderer().set_sheet_bow(bow);
  camera.renderer().set_shadow_caster(
      {sim::VehicleSilhouette(scene.vehicle), mount.T_B_C().inverse()});
  const double window = params.exposure + params.readout_time;  // [s]
  const Pose T_G_B_end =
      MakePose(Eigen::AngleAxisd(w[3] * window, Vec3::UnitZ()).toRotationMatrix() * T_G_B.linear(),
               T_G_B.translation() + window * Vec3(w[0], w[1], w[2]));
  const Pose T_G_C_end = sim::CameraPoseInG(T_G_B_end, mount);
  cv::Mat image;
  for (int k = 0; k < o.frames; ++k) camera.Expose(k, T_G_C, T_G_C_end, &image);
  try {
    if (!cv::imwrite(o.out, image)) throw std::runtime_error("cannot write");
  } catch (const std::exception& e) {
    throw UsageError("--out '" + o.out + "': cannot write the image (" + e.what() +
                     "); use a .png path in an existing directory");
  }

  // Ground truth by projectPoints, with the distortion that the image has.
  const Pose T_C_G = T_G_C.inverse();
  cv::Mat R, rvec, tvec, K, D = cv::Mat::zeros(1, 5, CV_64F);
  cv::eigen2cv(Mat3(T_C_G.linear()), R);
  cv::Rodrigues(R, rvec);
  cv::eigen2cv(Vec3(T_C_G.translation()), tvec);
  cv::eigen2cv(cam.K(), K);
  const bool distorted = camera.renderer().distortion();
  if (distorted)
    for (int i = 0; i < 5; ++i) D.at<double>(0, i) = cam.dist[i];

  nlohmann::json j;
  const Euler e = EulerFromRotation(T_G_B.linear());
  j["body"] = {{"p_G_B", {q[0], q[1], q[2]}}, {"roll", e.roll}, {"pitch", e.pitch}, {"yaw", e.yaw}};
  const Quat q_G_C(T_G_C.linear());
  nlohmann::json R_G_C = nlohmann::json::array();
  for (int r = 0; r < 3; ++r)
    R_G_C.push_back({T_G_C.linear()(r, 0), T_G_C.linear()(r, 1), T_G_C.linear()(r, 2)});
  j["camera"] = {
      {"p_G_C", {T_G_C.translation().x(), T_G_C.translation().y(), T_G_C.translation().z()}},
      {"R_G_C", R_G_C},
      {"q_G_C_wxyz", {q_G_C.w(), q_G_C.x(), q_G_C.y(), q_G_C.z()}},
      {"p_B_C", {scene.vehicle.p_B_C.x(), scene.vehicle.p_B_C.y(), scene.vehicle.p_B_C.z()}},
      {"calibration", scene.camera_path},
      {"width", cam.width},
      {"height", cam.height},
      {"distortion_applied", distorted}};
  j["image"] = o.out;
  j["seed"] = o.seed;
  j["board"] = scene.board_path;
  j["corner_order"] = "TL, TR, BR, BL of the printed marker (top = +X_G, left = +Y_G)";
  j["pixel_convention"] = "OpenCV: (0,0) is the centre of the top-left pixel";
  auto project = [&](const std::vector<Vec3>& pts_G) {
    std::vector<cv::Point3d> obj;
    std::vector<bool> front;
    for (const Vec3& flat_G : pts_G) {
      const Vec3 p = flat_G + Vec3(0.0, 0.0, bow.Height(flat_G.x(), flat_G.y()));
      obj.emplace_back(p.x(), p.y(), p.z());
      front.push_back((T_C_G * p).z() > 1e-9);
    }
    std::vector<cv::Point2d> img;
    cv::projectPoints(obj, rvec, tvec, K, D, img);
    nlohmann::json arr = nlohmann::json::array();
    for (std::size_t i = 0; i < img.size(); ++i) arr.push_back(PixelJson(img[i], front[i], cam));
    return arr;
  };
  j["markers"] = nlohmann::json::array();
  for (const auto& m : board.markers) {
    if (!m.p_G) continue;
    const auto c = m.CornersG();
    j["markers"].push_back(
        {{"id", m.id}, {"size", m.size}, {"corners", project({c[0], c[1], c[2], c[3]})}});
  }
  j["reference_point"] = project({Vec3::Zero()})[0];

  const std::string sidecar = o.out + ".json";
  std::ofstream out(sidecar);
  out << j.dump(2) << "\n";
  if (!out) throw UsageError("cannot write '" + sidecar + "'");
  return 0;
}

}  // namespace quadland::app
