// Must-show a (issue 6): what quadland's encoder and the quadland-onboard program send is
// decoded by an independent MAVLink implementation, the npm package node-mavlink (its own
// splitter, X.25 CRC with CRC_EXTRA, and message classes generated from the MAVLink XML), and
// node-mavlink's frames decode with quadland's parser. Needs Node.js; the package is installed
// into tests/onboard/node/node_modules from the committed package-lock.json when missing.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "onboard/mavlink.h"
#include "tests/onboard/onboard_test_util.h"

namespace quadland::onboard {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::RunCommand;

std::string NodeDir() { return testing::SourcePath("tests/onboard/node"); }

std::string TmpDir() {
  const std::string d = std::string(QL_BINARY_DIR) + "/onboard_test_tmp";
  fs::create_directories(d);
  return d;
}

class NodeMavlink : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto r = RunCommand(NodeDir() + "/ensure-node-mavlink");
    ready_ = r.status == 0;
    message_ = r.output;
  }
  void SetUp() override { ASSERT_TRUE(ready_) << "node-mavlink is not available: " << message_; }
  // Decodes a byte file with node-mavlink: the packets and the splitter's summary.
  static std::vector<json> Decode(const std::string& file, json* summary) {
    const auto r = RunCommand("node " + NodeDir() + "/mavlink-check.js decode " + file);
    EXPECT_EQ(r.status, 0) << r.output;
    std::vector<json> packets;
    std::istringstream in(r.output);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      json j = json::parse(line, nullptr, false);
      if (j.is_discarded()) {
        ADD_FAILURE() << "not JSON: " << line;
        continue;
      }
      if (j.contains("summary")) {
        *summary = j["summary"];
      } else {
        packets.push_back(j);
      }
    }
    return packets;
  }
  static inline bool ready_ = false;
  static inline std::string message_;
};

void WriteBytes(const std::string& path, const std::vector<std::vector<std::uint8_t>>& frames) {
  std::ofstream f(path, std::ios::binary);
  for (const auto& b : frames) f.write(reinterpret_cast<const char*>(b.data()), b.size());
}

TEST_F(NodeMavlink, DecodesEveryMessageOurEncoderMakes) {
  mavlink::Encoder enc(42, 191);
  std::vector<std::vector<std::uint8_t>> frames;
  mavlink::Heartbeat hb;
  hb.type = mavlink::kMavTypeOnboardController;
  hb.autopilot = mavlink::kMavAutopilotInvalid;
  hb.system_status = mavlink::kMavStateActive;
  hb.custom_mode = 77;
  frames.push_back(enc.Encode(hb));
  mavlink::SetAttitudeTarget sat;
  sat.time_boot_ms = 123456;
  sat.q = {0.99f, 0.01f, -0.05f, 0.1f};
  sat.body_yaw_rate = -0.25f;
  sat.thrust = 0.47f;
  sat.target_system = 1;
  sat.target_component = 1;
  sat.type_mask = mavlink::kIgnoreBodyRollRate | mavlink::kIgnoreBodyPitchRate;
  frames.push_back(enc.Encode(sat));
  mavlink::CommandLong cmd;
  cmd.command = mavlink::kMavCmdComponentArmDisarm;
  cmd.param[0] = 0.0f;
  cmd.param[1] = 21196.0f;
  cmd.target_system = 1;
  cmd.target_component = 1;
  cmd.confirmation = 3;
  frames.push_back(enc.Encode(cmd));
  mavlink::Attitude att{1000, 0.1f, -0.2f, 0.3f, 0.4f, -0.5f, 0.6f};
  frames.push_back(enc.Encode(att));
  mavlink::HighresImu imu;
  imu.time_usec = 1234567890123ull;
  imu.xacc = 0.1f;
  imu.zacc = -9.8f;
  imu.zgyro = 0.02f;
  imu.fields_updated = 0x3F;
  imu.id = 3;
  frames.push_back(enc.Encode(imu));
  mavlink::CommandAck ack;
  ack.command = 400;
  ack.result = 2;
  frames.push_back(enc.Encode(ack));
  const std::string file = TmpDir() + "/encoder.bin";
  WriteBytes(file, frames);

  json summary;
  const std::vector<json> p = Decode(file, &summary);
  ASSERT_EQ(p.size(), frames.size());
  EXPECT_EQ(summary["valid"], 6);
  EXPECT_EQ(summary["invalid"], 0);
  EXPECT_EQ(summary["unknown"], 0);
  const std::vector<int> ids = {0, 82, 76, 30, 105, 77};
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_EQ(p[i]["msgid"], ids[i]);
    EXPECT_EQ(p[i]["seq"], static_cast<int>(i));
    EXPECT_EQ(p[i]["sysid"], 42);
    EXPECT_EQ(p[i]["compid"], 191);
    EXPECT_EQ(p[i]["incompat"], 0);
    // node-mavlink's CRC of our bytes (with its own CRC_EXTRA) equals the CRC we sent, and
    // the frame's declared length is what we put on the wire (after truncation).
    EXPECT_EQ(p[i]["crc"], p[i]["crcRecomputed"]);
    const auto& b = frames[i];
    EXPECT_EQ(p[i]["crc"], b[b.size() - 2] | (b[b.size() - 1] << 8));
    EXPECT_EQ(p[i]["payloadLength"], b[1]);
  }
  const json& h = p[0]["fields"];
  EXPECT_EQ(h["type"], 18);
  EXPECT_EQ(h["autopilot"], 8);
  EXPECT_EQ(h["system_status"], 4);
  EXPECT_EQ(h["custom_mode"], 77);
  EXPECT_EQ(h["mavlink_version"], 3);
  const json& s = p[1]["fields"];
  EXPECT_EQ(s["time_boot_ms"], 123456);
  ASSERT_EQ(s["q"].size(), 4u);
  for (int k = 0; k < 4; ++k) EXPECT_FLOAT_EQ(s["q"][k].get<float>(), sat.q[k]);
  EXPECT_FLOAT_EQ(s["body_yaw_rate"].get<float>(), -0.25f);
  EXPECT_FLOAT_EQ(s["thrust"].get<float>(), 0.47f);
  EXPECT_EQ(s["type_mask"], 3);
  EXPECT_EQ(s["target_system"], 1);
  const json& c = p[2]["fields"];
  EXPECT_EQ(c["command"], 400);
  EXPECT_FLOAT_EQ(c["param1"].get<float>(), 0.0f);
  EXPECT_FLOAT_EQ(c["param2"].get<float>(), 21196.0f);
  EXPECT_EQ(c["confirmation"], 3);
  const json& a = p[3]["fields"];
  EXPECT_FLOAT_EQ(a["pitch"].get<float>(), -0.2f);
  EXPECT_FLOAT_EQ(a["yawspeed"].get<float>(), 0.6f);
  const json& m = p[4]["fields"];
  EXPECT_EQ(m["time_usec"], "1234567890123");
  EXPECT_FLOAT_EQ(m["zacc"].get<float>(), -9.8f);
  EXPECT_EQ(m["fields_updated"], 0x3F);
  EXPECT_EQ(m["id"], 3);
  EXPECT_EQ(p[5]["fields"]["result"], 2);
}

// LANDING_TARGET (with its MAVLink 2 extensions) and LOCAL_POSITION_NED, as node-mavlink reads
// them: the fields PX4 and ArduPilot use (README: the wire fields).
TEST_F(NodeMavlink, DecodesLandingTargetWithTheFieldsTheAutopilotsRead) {
  mavlink::Encoder enc(1, 191);
  mavlink::LandingTarget m;
  m.time_usec = 12345678901ull;
  m.angle_x = 0.125f;
  m.angle_y = -0.0625f;
  m.distance = 1.25f;
  m.frame = mavlink::kMavFrameLocalNed;
  m.x = 2.5f;
  m.y = -1.5f;
  m.z = 0.25f;
  m.q = {0.5f, 0.5f, 0.5f, 0.5f};
  m.type = mavlink::kLandingTargetTypeVisionFiducial;
  m.position_valid = 1;
  mavlink::LocalPositionNed l{4321, 1.0f, 2.0f, -3.0f, 0.25f, -0.5f, 0.125f};
  const std::string file = TmpDir() + "/landing_target.bin";
  WriteBytes(file, {enc.Encode(m), enc.Encode(l)});
  json summary;
  const std::vector<json> p = Decode(file, &summary);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(summary["invalid"], 0);
  EXPECT_EQ(summary["unknown"], 0);
  EXPECT_EQ(p[0]["msgid"], 149);
  EXPECT_EQ(p[0]["name"], "LANDING_TARGET");
  EXPECT_EQ(p[0]["crc"], p[0]["crcRecomputed"]);  // CRC_EXTRA 200 agrees
  const json& f = p[0]["fields"];
  EXPECT_EQ(f["time_usec"], "12345678901");
  EXPECT_EQ(f["frame"], 1);  // MAV_FRAME_LOCAL_NED
  EXPECT_FLOAT_EQ(f["angle_x"].get<float>(), 0.125f);
  EXPECT_FLOAT_EQ(f["angle_y"].get<float>(), -0.0625f);
  EXPECT_FLOAT_EQ(f["distance"].get<float>(), 1.25f);
  EXPECT_FLOAT_EQ(f["x"].get<float>(), 2.5f);
  EXPECT_FLOAT_EQ(f["y"].get<float>(), -1.5f);
  EXPECT_FLOAT_EQ(f["z"].get<float>(), 0.25f);
  ASSERT_EQ(f["q"].size(), 4u);
  for (int k = 0; k < 4; ++k) EXPECT_FLOAT_EQ(f["q"][k].get<float>(), 0.5f);
  EXPECT_EQ(f["type"], 2);  // LANDING_TARGET_TYPE_VISION_FIDUCIAL
  EXPECT_EQ(f["position_valid"], 1);
  EXPECT_EQ(p[1]["msgid"], 32);
  EXPECT_EQ(p[1]["crc"], p[1]["crcRecomputed"]);
  EXPECT_EQ(p[1]["fields"]["time_boot_ms"], 4321);
  EXPECT_FLOAT_EQ(p[1]["fields"]["z"].get<float>(), -3.0f);
  EXPECT_FLOAT_EQ(p[1]["fields"]["vx"].get<float>(), 0.25f);
}

TEST_F(NodeMavlink, OurParserDecodesNodeMavlinkFrames) {
  const std::string file = TmpDir() + "/from_node.bin";
  const auto r = RunCommand("node " + NodeDir() + "/mavlink-check.js encode " + file);
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(file, std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
  mavlink::Parser parser;
  const auto frames = parser.Push(bytes);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(parser.stats().bad_checksum, 0u);
  const auto att = mavlink::DecodeAttitude(frames[0]);
  ASSERT_TRUE(att);
  EXPECT_EQ(frames[0].sequence, 7);
  EXPECT_EQ(att->time_boot_ms, 123456u);
  EXPECT_FLOAT_EQ(att->roll, 0.05f);
  EXPECT_FLOAT_EQ(att->pitch, -0.1f);
  EXPECT_FLOAT_EQ(att->yaw, 1.5f);
  const auto imu = mavlink::DecodeHighresImu(frames[1]);
  ASSERT_TRUE(imu);
  EXPECT_EQ(imu->time_usec, 987654321012ull);
  EXPECT_FLOAT_EQ(imu->zacc, -9.7f);
  EXPECT_FLOAT_EQ(imu->temperature, 31.5f);
  EXPECT_EQ(imu->id, 1);
  const auto ack = mavlink::DecodeCommandAck(frames[2]);
  ASSERT_TRUE(ack);
  EXPECT_EQ(frames[2].wire_length, 2);  // node-mavlink truncated the zero extension fields
  EXPECT_EQ(ack->command, 400);
  EXPECT_EQ(ack->result, 0);
}

// The program itself: quadland-onboard replays a made-up recording (a board video and the
// autopilot's messages) and sends over UDP to a loopback socket; node-mavlink decodes every
// datagram.
TEST_F(NodeMavlink, DecodesWhatQuadlandOnboardSends) {
  const std::string video = TmpDir() + "/hover.avi", events = TmpDir() + "/hover_events.csv";
  ASSERT_TRUE(testing::WriteSyntheticRecording(video, events, 12, 15.0));
  testing::UdpReceiver rx;
  const std::string log = TmpDir() + "/hover_log.csv";
  const std::string cmd =
      std::string(QL_BINARY_DIR) + "/quadland-onboard --camera file:" + video + " --board " +
      testing::BoardFile() + " --calibration " + testing::CalibrationFile() + " --events " +
      events + " --link udp:127.0.0.1:" + std::to_string(rx.port()) + " --sysid 5 --compid 191" +
      " --target-system 1 --target-component 1 --log " + log;
  const auto r = RunCommand(cmd);
  ASSERT_EQ(r.status, 0) << r.output;
  const auto datagrams = rx.Drain(200);
  ASSERT_GE(datagrams.size(), 12u) << r.output;
  const std::string file = TmpDir() + "/onboard_sent.bin";
  WriteBytes(file, datagrams);

  json summary;
  const std::vector<json> p = Decode(file, &summary);
  ASSERT_EQ(p.size(), datagrams.size());  // one frame per datagram, every one accepted
  EXPECT_EQ(summary["invalid"], 0);
  EXPECT_EQ(summary["unknown"], 0);
  std::map<int, int> count;
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_EQ(p[i]["crc"], p[i]["crcRecomputed"]);
    EXPECT_EQ(p[i]["sysid"], 5);
    EXPECT_EQ(p[i]["compid"], 191);
    EXPECT_EQ(p[i]["seq"], static_cast<int>(i % 256));  // nothing lost or reordered
    const int id = p[i]["msgid"];
    ++count[id];
    const json& f = p[i]["fields"];
    if (id == 0) {
      EXPECT_EQ(f["type"], 18);
      EXPECT_EQ(f["autopilot"], 8);
    } else if (id == 82) {
      EXPECT_EQ(f["target_system"], 1);
      EXPECT_EQ(f["target_component"], 1);
      EXPECT_EQ(f["type_mask"], 3);  // body roll and pitch rates ignored; yaw rate, thrust used
      const double thrust = f["thrust"];
      EXPECT_GT(thrust, 0.0);
      EXPECT_LE(thrust, 1.0);
      double n2 = 0;
      for (int k = 0; k < 4; ++k) n2 += std::pow(f["q"][k].get<double>(), 2);
      EXPECT_NEAR(n2, 1.0, 1e-5);
    } else {
      ADD_FAILURE() << "unexpected message " << id;
    }
  }
  EXPECT_GE(count[0], 1);    // heartbeat at 1 Hz: the first tick sends one
  EXPECT_GE(count[82], 40);  // a setpoint every 20 ms tick of the 0.85 s recording
}

// quadland-onboard --output landing-target on a recording whose autopilot streams its local
// position: one LANDING_TARGET per frame, in local NED, and no setpoint or disarm.
TEST_F(NodeMavlink, DecodesTheLandingTargetsQuadlandOnboardSends) {
  const std::string video = TmpDir() + "/target.avi", events = TmpDir() + "/target_events.csv";
  const int n = 12;
  ASSERT_TRUE(testing::WriteSyntheticRecording(video, events, n, 15.0, INFINITY, true));
  testing::UdpReceiver rx;
  const std::string cmd =
      std::string(QL_BINARY_DIR) + "/quadland-onboard --camera file:" + video + " --board " +
      testing::BoardFile() + " --calibration " + testing::CalibrationFile() + " --events " +
      events + " --link udp:127.0.0.1:" + std::to_string(rx.port()) + " --output landing-target";
  const auto r = RunCommand(cmd);
  ASSERT_EQ(r.status, 0) << r.output;
  const auto datagrams = rx.Drain(200);
  const std::string file = TmpDir() + "/onboard_targets.bin";
  WriteBytes(file, datagrams);
  json summary;
  const std::vector<json> p = Decode(file, &summary);
  ASSERT_EQ(p.size(), datagrams.size());
  EXPECT_EQ(summary["invalid"], 0);
  std::map<int, int> count;
  for (const json& m : p) {
    const int id = m["msgid"];
    ++count[id];
    if (id != 149) continue;
    const json& f = m["fields"];
    EXPECT_EQ(f["frame"], 1);
    EXPECT_EQ(f["type"], 2);
    EXPECT_EQ(f["position_valid"], 1);
    // The autopilot at (2, 1, -0.8) NED, heading north, level; the camera ~0.8 m above the
    // board (tests/onboard/onboard_test_util.h HoverCameraPose): the board's reference point
    // lies within a few cm of (2, 1, 0).
    EXPECT_NEAR(f["x"].get<double>(), 2.0, 0.08);
    EXPECT_NEAR(f["y"].get<double>(), 1.0, 0.08);
    EXPECT_NEAR(f["z"].get<double>(), 0.0, 0.12);
    EXPECT_GT(f["distance"].get<double>(), 0.7);
  }
  EXPECT_EQ(count[149], n);  // every frame has a pose
  EXPECT_EQ(count[82], 0);   // no SET_ATTITUDE_TARGET
  EXPECT_EQ(count[76], 0);   // no disarm
  EXPECT_GE(count[0], 1);
}

}  // namespace
}  // namespace quadland::onboard
