// quadland-onboard as a program: a camera that will not open and other bad input, a video with
// no autopilot (no command), a recorded flight whose autopilot falls silent (commands stop), and
// garbage MAVLink datagrams arriving while it flies.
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
  r = RunCommand(Onboard() + " --camera file:x.avi --hover-thrust 1.5" + Assets());
  EXPECT_EQ(r.status, 2);
  {
    std::ofstream(Tmp("bad_flight.yaml")) << "stack:\n  control_rate: 0\n";
    r = RunCommand(Onboard() + " --camera file:x.avi --flight " + Tmp("bad_flight.yaml") +
                   Assets());
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.output.find("bad_flight.yaml:2: key 'stack.control_rate'"), std::string::npos)
        << r.output;
  }
  {
    std::ofstream(Tmp("bad_events.csv")) << "tick,0\nmav,0.1,fd0\n";
    r = RunCommand(Onboard() + " --camera file:x.avi --events " + Tmp("bad_events.csv") + Assets());
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.output.find("bad_events.csv:2: the frame must be"), std::string::npos) << r.output;
  }
  r = RunCommand(Onboard() + " --camera file:x.avi --link serial:/dev/no-tty:57600" + Assets());
  EXPECT_NE(r.status, 0);
}

TEST(OnboardProgram, UnknownOutputModeIsAClearErrorWithStatus2) {
  auto r = RunCommand(Onboard() + " --camera file:x.avi --output setpoints" + Assets());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("unknown --output mode 'setpoints': use attitude"), std::string::npos)
      << r.output;
  r = RunCommand(Onboard() + " --camera file:x.avi --output landing-target --target-frame enu" +
                 Assets());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("unknown --target-frame 'enu'"), std::string::npos) << r.output;
}

// A video alone has no autopilot: heartbeats, no setpoint (the stack's policy).
TEST(OnboardProgram, NoCommandWithoutTheAutopilot) {
  const std::string video = Tmp("board_only.avi");
  ASSERT_TRUE(testing::WriteBoardVideo(video, 20, 15.0));
  testing::UdpReceiver rx;
  const auto r = RunCommand(Onboard() + " --camera file:" + video + Assets() +
                            " --link udp:127.0.0.1:" + std::to_string(rx.port()));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("ended after 20 frames"), std::string::npos) << r.output;
  std::uint64_t bad = 0;
  const auto frames = ParseAll(rx.Drain(200), &bad);
  EXPECT_EQ(bad, 0u);
  int heartbeats = 0;
  for (const auto& f : frames) {
    EXPECT_FALSE(mavlink::DecodeSetAttitudeTarget(f)) << "a setpoint without the autopilot";
    EXPECT_FALSE(mavlink::DecodeCommandLong(f));
    heartbeats += mavlink::DecodeHeartbeat(f) ? 1 : 0;
  }
  EXPECT_GE(heartbeats, 1);
}

// A recorded flight whose autopilot stops talking at 0.6 s: setpoints until max_imu_gap later,
// none after (nothing is sent on a stale state), heartbeats go on.
TEST(OnboardProgram, SetpointsStopWhenTheAutopilotFallsSilent) {
  const std::string video = Tmp("silent.avi"), events = Tmp("silent.csv");
  ASSERT_TRUE(testing::WriteSyntheticRecording(video, events, 24, 15.0, /*imu_until=*/0.6));
  testing::UdpReceiver rx;
  const auto r = RunCommand(Onboard() + " --camera file:" + video + " --events " + events +
                            Assets() + " --link udp:127.0.0.1:" + std::to_string(rx.port()));
  ASSERT_EQ(r.status, 0) << r.output;
  std::uint64_t bad = 0;
  const auto frames = ParseAll(rx.Drain(200), &bad);
  EXPECT_EQ(bad, 0u);
  int setpoints = 0, heartbeats = 0;
  for (const auto& f : frames) {
    if (auto m = mavlink::DecodeSetAttitudeTarget(f)) {
      ++setpoints;
      EXPECT_LE(m->time_boot_ms, 600u + 250u) << "a setpoint on a stale state";
      EXPECT_GT(m->thrust, 0.0f);
    }
    heartbeats += mavlink::DecodeHeartbeat(f) ? 1 : 0;
  }
  EXPECT_GE(setpoints, 35);  // 0.85 s at 50 Hz
  EXPECT_GE(heartbeats, 2);  // 1.65 s at 1 Hz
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
      } else if (i % 4 == 1) {
        mavlink::HighresImu m;
        m.zacc = -9.81f;
        m.fields_updated = 0x3F;
        d = ap.Encode(m);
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
                            std::to_string(local_port));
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
  int heartbeats = 0;
  for (const auto& f : frames) heartbeats += mavlink::DecodeHeartbeat(f) ? 1 : 0;
  EXPECT_GE(heartbeats, 1) << r.output;
}

}  // namespace
}  // namespace quadland::onboard
