// Replay recording (see replay_recording.h).
#include "sim/replay_recording.h"

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iomanip>
#include <stdexcept>

namespace quadland::sim {
namespace {

void WriteCalibration(const std::string& path, const CameraModel& c) {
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

std::string FlightYaml(const flight::FlightConfig& flight) {
  return "# The flight configuration of this trial (quadland-onboard --flight).\n" +
         config::EmitYaml(flight::FlightConfigSchema().Dump(flight));
}

ReplayRecorder::ReplayRecorder(const std::string& dir, const SampledScene& scene,
                               const flight::FlightConfig& flight,
                               const CameraModel& believed_camera, double hover_throttle,
                               double fps)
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
  events_.open(fs::path(dir) / "events.csv");
  events_ << std::setprecision(17);
  {
    std::ofstream f(fs::path(dir) / "flight.yaml");
    f << FlightYaml(flight);
    if (!f) throw std::runtime_error("cannot write " + dir + "/flight.yaml");
  }
  WriteCalibration((fs::path(dir) / "calibration.yaml").string(), believed_camera);
  std::ofstream args(fs::path(dir) / "onboard_args.txt");
  args << std::setprecision(17) << "--camera file:frames.mkv --events events.csv"
       << " --calibration calibration.yaml --flight flight.yaml --board "
       << fs::absolute(scene.scene.board_path).string() << " --hover-thrust " << hover_throttle;
  if (scene.scene.trial.landing_control == LandingControl::kAutopilotPrecland) {
    args << " --output landing-target";
  }
  args << "\n";
  if (!args) throw std::runtime_error("cannot write " + dir + "/onboard_args.txt");
  Check();
}

void ReplayRecorder::Check() {
  if (!events_) {
    throw std::runtime_error("cannot write " + dir_ + "/events.csv: " + std::strerror(errno));
  }
}

void ReplayRecorder::OnMavlink(double t, const std::vector<std::uint8_t>& frame) {
  events_ << "mav," << t << ',';
  char hex[3];
  for (std::uint8_t b : frame) {
    std::snprintf(hex, sizeof hex, "%02x", b);
    events_ << hex;
  }
  events_ << '\n';
  Check();
}

void ReplayRecorder::OnFrame(double t, const flight::FrameEvent& frame) {
  if (frame.image.type() != CV_8UC1)
    throw std::runtime_error("replay recording: frame is not grey");
  video_.write(frame.image);
  events_ << "frame," << t << ',' << frame.t_capture << ',' << frame.t_exposure_end << '\n';
  Check();
}

void ReplayRecorder::Finish() {
  video_.release();
  events_.close();
  Check();
}

void ReplayRecorder::OnTick(double t) {
  events_ << "tick," << t << '\n';
  Check();
}

}  // namespace quadland::sim
