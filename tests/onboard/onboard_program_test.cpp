// Must-show f at the program level: quadland-onboard with a camera that will not open, bad
// options, a video that ends, a board that disappears (stale estimate), and garbage MAVLink
// datagrams arriving while it flies.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <regex>
#include <thread>

#include "common/rng.h"
#include "onboard/mavlink.h"
#include "tests/onboard/onboard_test_util.h"

namespace quadland::onboard {
namespace {

namespace fs = std::filesystem;
using testing::RunCommand;

std::string Tmp(const std::string& name) {
  const std::string d = std::string(QL_BINARY_DIR) + "/onboard_test_tmp";
  fs::create_directories(d);
  return d + "/" + name;
}

std::string Onboard() { return std::string(QL_BINARY_DIR) + "/quadland-onboard"; }
std::string Assets() {
  return " --board " + testing::BoardFile() + " --calibration " + testing::CalibrationFile();
}

std::vector<mavlink::Frame> ParseAll(const std::vector<std::vector<std::uint8_t>>& datagrams,
                                     std::uint64_t* bad) {
  mavlink::Parser p;
  std::vector<mavlink::Frame> out;
  for (const auto& d : datagrams) {
    for (auto& f : p.PushDatagram(d.data(), d.size())) out.push_back(std::move(f));
  }
  *bad = p.stats().bad_checksum + p.stats().unknown_message + p.stats().bytes_skipped;
  return out;
}

TEST(OnboardProgram, BadInputIsAClearErrorWithStatus2) {
  auto r = RunCommand(Onboard() + " --camera v4l2:/dev/video-none" + Assets());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("no such device /dev/video-none"), std::string::npos) << r.output;
  r = RunCommand(Onboard() + " --camera file:/no/video.avi" + Assets());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("no such file"), std::string::npos) << r.output;
  r = RunCommand(Onboard() + " --camera file:x.avi --link udp:host" + Assets());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("udp:HOST:PORT"), std::string::npos) << r.output;
  r = RunCommand(Onboard() + " --camera file:x.avi --board /no/board" + " --calibration " +
                 testing::CalibrationFile());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("/no/board"), std::string::npos) << r.output;
  r = RunCommand(Onboard() + " --camera file:x.avi --rate 0" + Assets());
  EXPECT_EQ(r.status, 2);
  r = RunCommand(Onboard() + " --camera file:x.avi --link serial:/dev/no-tty:57600" + Assets());
  EXPECT_NE(r.status, 0);
}

// Board frames, then frames without the board: commands stop at once (the estimate is invalid)
// and never resume on the old estimate; heartbeats go on; the video ends with status 0.
TEST(OnboardProgram, NoCommandOnStaleDataAndAVideoThatEnds) {
  const std::string video = Tmp("board_then_nothing.avi");
  {
    ASSERT_TRUE(testing::WriteBoardVideo(video, 6, 15.0));
    // Re-write with 20 blank frames appended (OpenCV cannot append: write all again).
    cv::VideoCapture in(video);
    std::vector<cv::Mat> frames;
    cv::Mat f;
    while (in.read(f)) frames.push_back(f.clone());
    ASSERT_EQ(frames.size(), 6u);
    cv::VideoWriter w(video, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                      15.0, frames[0].size(), true);
    for (const auto& m : frames) w.write(m);
    for (int i = 0; i < 20; ++i)
      w.write(cv::Mat(frames[0].size(), CV_8UC3, cv::Scalar(90, 90, 90)));
  }
  testing::UdpReceiver rx;
  const auto r = RunCommand(Onboard() + " --camera file:" + video + Assets() +
                            " --link udp:127.0.0.1:" + std::to_string(rx.port()) +
                            " --rate 50 --log " + Tmp("stale_log.csv"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("ended after 26 frames"), std::string::npos) << r.output;
  std::uint64_t bad = 0;
  const auto frames = ParseAll(rx.Drain(200), &bad);
  EXPECT_EQ(bad, 0u);
  // Ticks between the last board frame (5) and the next frame (6, no board) still use frame
  // 5's estimate, which is fresh; from frame 6 on the estimate is invalid.
  const double first_blank_ms = 6.0 / 15.0 * 1000.0;
  int commands = 0, heartbeats = 0;
  for (const auto& f : frames) {
    if (auto m = mavlink::DecodeSetAttitudeTarget(f)) {
      ++commands;
      EXPECT_LT(m->time_boot_ms, first_blank_ms) << "command on an invalid estimate";
      EXPECT_GT(m->thrust, 0.0f);
    }
    if (mavlink::DecodeHeartbeat(f)) ++heartbeats;
    EXPECT_FALSE(mavlink::DecodeCommandLong(f));
  }
  EXPECT_GE(commands, 6);
  EXPECT_GE(heartbeats, 2);  // 1.7 s of video at 1 Hz
}

// Garbage and valid autopilot datagrams hit the program's port while it runs.
TEST(OnboardProgram, SurvivesFuzzedMavlinkWhileFlying) {
  const std::string video = Tmp("fuzz_hover.avi");
  ASSERT_TRUE(testing::WriteBoardVideo(video, 15, 15.0));
  testing::UdpReceiver rx;
  // A free local port for the program, so that the test can send to it.
  int local_port;
  {
    testing::UdpReceiver probe;
    local_port = probe.port();
  }
  std::atomic<bool> done{false};
  std::uint64_t sent_garbage = 0;
  std::thread fuzzer([&] {
    Rng rng(66, Stream::kEstimator);
    mavlink::Encoder ap(1, 1);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    to.sin_port = htons(static_cast<std::uint16_t>(local_port));
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    for (int i = 0; !done && i < 20000; ++i) {
      std::vector<std::uint8_t> d;
      if (i % 4 == 0) {
        mavlink::Attitude a{static_cast<std::uint32_t>(i), 0.01f, -0.02f, 1.0f, 0, 0, 0};
        d = ap.Encode(a);
        if (i % 8 == 0) d[5 + rng.Next() % (d.size() - 5)] ^= 0x10;  // corrupted copy
      } else {
        d.resize(1 + rng.Next() % 300);
        for (auto& b : d) b = static_cast<std::uint8_t>(rng.Next());
        if (!d.empty()) d[0] = mavlink::kStx;
      }
      ::sendto(fd, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof(to));
      ++sent_garbage;
      std::this_thread::sleep_for(std::chrono::microseconds(1000));
    }
    ::close(fd);
  });
  const auto r = RunCommand(Onboard() + " --camera file:" + video + Assets() +
                            " --link udp:127.0.0.1:" + std::to_string(rx.port()) + ":" +
                            std::to_string(local_port) + " --rate 50");
  done = true;
  fuzzer.join();
  ASSERT_EQ(r.status, 0) << r.output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.output, m, std::regex("parser: (\\d+) frames, (\\d+) bad")))
      << r.output;
  EXPECT_GT(std::stoull(m[2]), 0u) << "no garbage reached the program: " << r.output;
  std::uint64_t bad = 0;
  const auto frames = ParseAll(rx.Drain(200), &bad);
  EXPECT_EQ(bad, 0u);
  int commands = 0;
  for (const auto& f : frames) commands += mavlink::DecodeSetAttitudeTarget(f) ? 1 : 0;
  EXPECT_GE(commands, 15) << r.output;
}

}  // namespace
}  // namespace quadland::onboard
