// Helpers for the onboard tests: a short synthetic camera video of the board, a loopback UDP
// receiver, and running a command.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "common/camera_model.h"
#include "estimator/board.h"
#include "onboard/mavlink.h"
#include "tests/estimator/synthetic_view.h"

namespace quadland::onboard::testing {

inline std::string SourcePath(const std::string& rel) {
  return std::string(QL_SOURCE_DIR) + "/" + rel;
}
inline std::string BoardFile() { return SourcePath("assets/boards/default.board"); }
inline std::string CalibrationFile() {
  return SourcePath("assets/cameras/quickcam_messenger.yaml");
}

// Camera poses of a slow hover ~0.8 m above the board, frame i of n.
inline Pose HoverCameraPose(int i) {
  const double s = 0.002 * i;
  return estimator::testing::CameraPoseFromEuler(Vec3(0.01 + s, -0.02 + s, 0.8 - s),
                                                 Euler{0.01, -0.015, 0.1 + 0.01 * i});
}

// Renders n frames of the board (grey, converted to BGR) and writes them as an MJPG AVI
// (OpenCV's own AVI writer, no codec library needed). Returns false when writing fails.
inline bool WriteBoardVideo(const std::string& path, int n, double fps) {
  const estimator::Board board = estimator::LoadBoard(BoardFile());
  const CameraModel cam = LoadCameraModel(CalibrationFile());
  cv::VideoWriter w(path, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                    cv::Size(cam.width, cam.height), true);
  if (!w.isOpened()) return false;
  estimator::testing::SyntheticViewOptions o;
  o.supersample = 2;
  o.distort = true;
  for (int i = 0; i < n; ++i) {
    cv::Mat grey = estimator::testing::RenderSyntheticView(board, cam, HoverCameraPose(i), o);
    cv::Mat bgr;
    cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
    w.write(bgr);
  }
  return true;
}

// A made-up recording in the form `quadland land --video` writes (sim/replay_recording.h): the
// board video of WriteBoardVideo (n frames) and an event log with the autopilot at rest, level
// (ATTITUDE + HIGHRES_IMU at 200 Hz, from system 1, until imu_until [s]), each frame arriving
// 30 ms after its capture, and control ticks at 50 Hz.
// With local_position, the autopilot also streams LOCAL_POSITION_NED at 50 Hz: at rest at
// (2, 1, -0.8) m in its local NED frame.
inline bool WriteSyntheticRecording(const std::string& video, const std::string& events, int n,
                                    double fps, double imu_until = INFINITY,
                                    bool local_position = false) {
  if (!WriteBoardVideo(video, n, fps)) return false;
  const double end = n / fps + 0.05;
  // (time, order within a time, line)
  std::vector<std::tuple<double, int, std::string>> lines;
  mavlink::Encoder ap(1, 1);
  auto hex = [](const std::vector<std::uint8_t>& b) {
    std::string s;
    char h[3];
    for (auto x : b) {
      std::snprintf(h, sizeof h, "%02x", x);
      s += h;
    }
    return s;
  };
  auto str = [](double t) {
    std::ostringstream o;
    o << std::setprecision(17) << t;
    return o.str();
  };
  for (int k = 0; k * 0.005 < std::min(end, imu_until); ++k) {
    const double t = k * 0.005;
    mavlink::Attitude a;
    a.time_boot_ms = static_cast<std::uint32_t>(k * 5);
    lines.emplace_back(t, 0, "mav," + str(t) + "," + hex(ap.Encode(a)));
    mavlink::HighresImu m;
    m.time_usec = static_cast<std::uint64_t>(k) * 5000;
    m.zacc = -9.81f;
    m.fields_updated = 0x3F;
    lines.emplace_back(t, 1, "mav," + str(t) + "," + hex(ap.Encode(m)));
  }
  for (int k = 0; local_position && k * 0.02 < end; ++k) {
    mavlink::LocalPositionNed l{static_cast<std::uint32_t>(k * 20), 2.0f, 1.0f, -0.8f, 0, 0, 0};
    lines.emplace_back(k * 0.02, 1, "mav," + str(k * 0.02) + "," + hex(ap.Encode(l)));
  }
  for (int i = 0; i < n; ++i) {
    const double tc = i / fps, ta = tc + 0.03;
    lines.emplace_back(ta, 2, "frame," + str(ta) + "," + str(tc) + "," + str(tc));
  }
  for (int k = 0; k * 0.02 < end; ++k) lines.emplace_back(k * 0.02, 3, "tick," + str(k * 0.02));
  std::stable_sort(lines.begin(), lines.end(), [](const auto& a, const auto& b) {
    return std::tie(std::get<0>(a), std::get<1>(a)) < std::tie(std::get<0>(b), std::get<1>(b));
  });
  std::ofstream out(events);
  for (const auto& l : lines) out << std::get<2>(l) << "\n";
  return static_cast<bool>(out);
}

// A UDP socket on 127.0.0.1, any free port.
class UdpReceiver {
 public:
  UdpReceiver() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a));
    socklen_t len = sizeof(a);
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    int big = 8 << 20;
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &big, sizeof(big));
  }
  ~UdpReceiver() { ::close(fd_); }
  int port() const { return port_; }
  int fd() const { return fd_; }
  // All datagrams that arrive within timeout_ms of each other.
  std::vector<std::vector<std::uint8_t>> Drain(int timeout_ms) {
    std::vector<std::vector<std::uint8_t>> out;
    for (;;) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, timeout_ms) <= 0) break;
      std::uint8_t buf[65536];
      const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
      if (n <= 0) break;
      out.emplace_back(buf, buf + n);
    }
    return out;
  }

 private:
  int fd_ = -1;
  int port_ = 0;
};

struct CommandResult {
  int status = -1;
  std::string output;  // stdout and stderr
};

inline CommandResult RunCommand(const std::string& cmd) {
  CommandResult r;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), p) != nullptr) r.output += buf.data();
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

}  // namespace quadland::onboard::testing
