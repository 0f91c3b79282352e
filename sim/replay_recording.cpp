// Replay recording (see replay_recording.h).
#include "sim/replay_recording.h"

#include <cmath>
#include <filesystem>
#include <iomanip>
#include <stdexcept>

namespace quadland::sim {
namespace {

void WriteCalibration(const std::string& path, const estimator::CameraModel& c) {
  std::ofstream o(path);
  if (!o) throw std::runtime_error("cannot write " + path);
  o << std::setprecision(17);
  o << "# The calibration the flight code was given in this run (with the scene's calibration\n"
       "# error), written by quadland land --video for a quadland-onboard replay.\n";
  o << "image_width: " << c.width << "\nimage_height: " << c.height << "\n";
  o << "camera_name: " << (c.name.empty() ? std::string("quadland_sim") : c.name) << "\n";
  o << "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [" << c.fx << ", 0, " << c.cx << ", 0, "
    << c.fy << ", " << c.cy << ", 0, 0, 1]\n";
  o << "distortion_model: plumb_bob\n";
  o << "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [";
  for (int i = 0; i < 5; ++i) o << (i ? ", " : "") << c.dist[i];
  o << "]\n";
  if (!o) throw std::runtime_error("cannot write " + path);
}

}  // namespace

ReplayRecorder::ReplayRecorder(const std::string& dir,
                               const estimator::CameraModel& believed_camera, const Vec3& p_B_C,
                               const std::string& board_path, double fps)
    : dir_(dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) throw std::runtime_error("cannot create " + dir);
  const std::string video = (fs::path(dir) / "frames.mkv").string();
  // FFV1 on grey frames: lossless (tested bit-exact with OpenCV 4.6's FFmpeg backend).
  video_.open(video, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'), fps,
              cv::Size(believed_camera.width, believed_camera.height), /*isColor=*/false);
  if (!video_.isOpened()) {
    throw std::runtime_error("cannot write the lossless video " + video +
                             " (OpenCV without the FFmpeg FFV1 encoder?)");
  }
  const std::string csv = (fs::path(dir) / "frames.csv").string();
  csv_.open(csv);
  if (!csv_) throw std::runtime_error("cannot write " + csv);
  csv_ << std::setprecision(17);
  csv_ << "frame,t_capture,t_deliver,prior_roll,prior_pitch,ok,markers,vbpea_x,vbpea_y,vbpea_z,"
          "vbpea_roll,vbpea_pitch,vbpea_yaw,best_x,best_y,best_z,vbhea_x,vbhea_y,vbhea_z,"
          "fused_valid,fused_x,fused_y,fused_z,fused_yaw\n";
  WriteCalibration((fs::path(dir) / "calibration.yaml").string(), believed_camera);
  std::ofstream args(fs::path(dir) / "onboard_args.txt");
  args << std::setprecision(17) << "--camera file:frames.mkv --attitude-log frames.csv"
       << " --calibration calibration.yaml --board " << fs::absolute(board_path).string()
       << " --camera-offset " << p_B_C.x() << ' ' << p_B_C.y() << ' ' << p_B_C.z() << "\n";
  if (!args) throw std::runtime_error("cannot write " + dir + "/onboard_args.txt");
}

void ReplayRecorder::Write(const cv::Mat& image, double t_capture, double t_deliver,
                           const Euler& prior, const estimator::FrameEstimate& e,
                           const estimator::FusionState& fused) {
  if (image.type() != CV_8UC1) throw std::runtime_error("replay recording: frame is not grey");
  video_.write(image);
  const Vec3 nan3 = Vec3::Constant(NAN);
  const bool ok = e.ok();
  const Vec3 pv = ok ? Vec3(e.vbpea.T_G_B.translation()) : nan3;
  const Euler ev = ok ? EulerFromRotation(e.vbpea.T_G_B.linear()) : Euler{NAN, NAN, NAN};
  const Vec3 pb = ok ? e.BestBodyPosition() : nan3;
  const Vec3 ph = e.vbhea_imu.ok ? e.vbhea_imu.p_G_B : nan3;
  auto& o = csv_;
  o << frames_ << ',' << t_capture << ',' << t_deliver << ',' << prior.roll << ',' << prior.pitch
    << ',' << (ok ? 1 : 0) << ',' << e.detections.markers.size() << ',' << pv.x() << ',' << pv.y()
    << ',' << pv.z() << ',' << ev.roll << ',' << ev.pitch << ',' << ev.yaw << ',' << pb.x() << ','
    << pb.y() << ',' << pb.z() << ',' << ph.x() << ',' << ph.y() << ',' << ph.z() << ','
    << (fused.initialized ? 1 : 0) << ',' << fused.p_G_B.x() << ',' << fused.p_G_B.y() << ','
    << fused.p_G_B.z() << ',' << fused.yaw << '\n';
  if (!o) throw std::runtime_error("cannot write " + dir_ + "/frames.csv");
  ++frames_;
}

}  // namespace quadland::sim
