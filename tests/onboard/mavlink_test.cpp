// MAVLink 2 encoder/decoder/parser: spec constants, round trips, malformed and fuzzed input.
#include "onboard/mavlink.h"

#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <string>

#include "common/rng.h"

namespace quadland::onboard::mavlink {
namespace {

using Bytes = std::vector<std::uint8_t>;

TEST(MavlinkCrc, StandardCheckValue) {
  // CRC-16/MCRF4XX catalogue check value: CRC of the ASCII string "123456789".
  const std::string s = "123456789";
  EXPECT_EQ(Crc16(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), 0x6F91);
}

TEST(MavlinkMessages, CrcExtraAndLengthFollowFromTheFieldLists) {
  // The published CRC_EXTRA values (common.xml / minimal.xml) must follow from our field lists
  // (names, types, order, array lengths): a wrong field order or type changes the CRC.
  const std::vector<std::pair<std::uint32_t, int>> published = {
      {0, 50},   {30, 39}, {32, 185}, {74, 20},   {76, 152},
      {77, 143}, {82, 49}, {105, 93}, {149, 200}, {245, 130}};
  for (const auto& [id, crc_extra] : published) {
    const MessageInfo* info = FindMessage(id);
    ASSERT_NE(info, nullptr) << id;
    EXPECT_EQ(info->crc_extra, crc_extra) << info->name;
    EXPECT_EQ(CrcExtraFromFields(*info), crc_extra) << info->name;
    std::size_t length = 0;
    std::size_t last_size = 8;
    bool in_extensions = false;
    for (const FieldInfo& f : info->fields) {
      const std::size_t size = TypeSize(f.type);
      ASSERT_GT(size, 0u) << f.type;
      length += size * std::max<std::size_t>(1, f.array_length);
      if (f.extension) {
        in_extensions = true;
      } else {
        EXPECT_FALSE(in_extensions) << info->name << ": core field after an extension";
        // Core fields are sorted by element size, largest first.
        EXPECT_LE(size, last_size) << info->name << "." << f.name;
        last_size = size;
      }
    }
    EXPECT_EQ(length, info->length) << info->name;
  }
  EXPECT_EQ(FindMessage(1), nullptr);
}

TEST(MavlinkMessages, PackedLayoutMatchesFieldOffsets) {
  SetAttitudeTarget m;
  m.time_boot_ms = 0x01020304;
  m.q = {0.5f, -0.5f, 0.25f, -0.25f};
  m.thrust = 0.625f;
  m.target_system = 7;
  m.target_component = 9;
  m.type_mask = kIgnoreBodyRollRate | kIgnoreBodyPitchRate;
  const Bytes p = Pack(m);
  ASSERT_EQ(p.size(), 51u);
  EXPECT_EQ(p[0], 0x04);  // little-endian time_boot_ms
  EXPECT_EQ(p[3], 0x01);
  float q0;
  std::memcpy(&q0, &p[4], 4);
  EXPECT_EQ(q0, 0.5f);
  float thrust;
  std::memcpy(&thrust, &p[32], 4);
  EXPECT_EQ(thrust, 0.625f);
  EXPECT_EQ(p[36], 7);
  EXPECT_EQ(p[37], 9);
  EXPECT_EQ(p[38], 3);
}

Frame ParseOne(const Bytes& bytes) {
  Parser parser;
  std::vector<Frame> frames = parser.Push(bytes);
  EXPECT_EQ(frames.size(), 1u);
  EXPECT_EQ(parser.buffered(), 0u);
  return frames.empty() ? Frame{} : frames[0];
}

TEST(MavlinkMessages, LandingTargetRoundTripsWithItsExtensions) {
  LandingTarget m;
  m.time_usec = 0x0102030405060708ull;
  m.angle_x = 0.125f;
  m.angle_y = -0.25f;
  m.distance = 1.5f;
  m.target_num = 3;
  m.frame = kMavFrameLocalNed;
  m.x = 1.25f;
  m.y = -2.5f;
  m.z = 0.75f;
  m.q = {0.5f, 0.5f, -0.5f, 0.5f};
  m.type = kLandingTargetTypeVisionFiducial;
  m.position_valid = 1;
  const Bytes p = Pack(m);
  ASSERT_EQ(p.size(), 60u);
  EXPECT_EQ(p[0], 0x08);  // time_usec first, little-endian
  EXPECT_EQ(p[28], 3);    // target_num after the five floats
  EXPECT_EQ(p[29], kMavFrameLocalNed);
  float x;
  std::memcpy(&x, &p[30], 4);  // the first extension field
  EXPECT_EQ(x, 1.25f);
  EXPECT_EQ(p[58], kLandingTargetTypeVisionFiducial);
  EXPECT_EQ(p[59], 1);
  Encoder enc(1, 191);
  const auto d = DecodeLandingTarget(ParseOne(enc.Encode(m)));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->time_usec, m.time_usec);
  EXPECT_EQ(d->angle_y, m.angle_y);
  EXPECT_EQ(d->distance, m.distance);
  EXPECT_EQ(d->frame, m.frame);
  EXPECT_EQ(d->z, m.z);
  EXPECT_EQ(d->q, m.q);
  EXPECT_EQ(d->type, m.type);
  EXPECT_EQ(d->position_valid, 1);
  LocalPositionNed l{4000, 1.0f, -2.0f, -3.0f, 0.5f, -0.25f, 0.125f};
  const auto dl = DecodeLocalPositionNed(ParseOne(enc.Encode(l)));
  ASSERT_TRUE(dl);
  EXPECT_EQ(dl->time_boot_ms, 4000u);
  EXPECT_EQ(dl->z, -3.0f);
  EXPECT_EQ(dl->vz, 0.125f);
}

TEST(MavlinkFrames, RoundTripEveryMessage) {
  Encoder enc(42, 191);
  Heartbeat hb;
  hb.type = kMavTypeOnboardController;
  hb.autopilot = kMavAutopilotInvalid;
  hb.system_status = kMavStateActive;
  hb.custom_mode = 0xDEADBEEF;
  Frame f = ParseOne(enc.Encode(hb));
  EXPECT_EQ(f.system_id, 42);
  EXPECT_EQ(f.component_id, 191);
  EXPECT_EQ(f.sequence, 0);
  auto hb2 = DecodeHeartbeat(f);
  ASSERT_TRUE(hb2);
  EXPECT_EQ(hb2->custom_mode, 0xDEADBEEFu);
  EXPECT_EQ(hb2->type, kMavTypeOnboardController);
  EXPECT_EQ(hb2->mavlink_version, 3);
  EXPECT_FALSE(DecodeAttitude(f));

  Attitude att{1234, 0.1f, -0.2f, 3.0f, 0.01f, 0.02f, -0.03f};
  f = ParseOne(enc.Encode(att));
  EXPECT_EQ(f.sequence, 1);
  auto att2 = DecodeAttitude(f);
  ASSERT_TRUE(att2);
  EXPECT_EQ(att2->time_boot_ms, 1234u);
  EXPECT_EQ(att2->pitch, -0.2f);
  EXPECT_EQ(att2->yawspeed, -0.03f);

  CommandLong cmd;
  cmd.command = kMavCmdComponentArmDisarm;
  cmd.param[0] = 0.0f;
  cmd.param[1] = 21196.0f;
  cmd.target_system = 1;
  cmd.target_component = 1;
  cmd.confirmation = 2;
  auto cmd2 = DecodeCommandLong(ParseOne(enc.Encode(cmd)));
  ASSERT_TRUE(cmd2);
  EXPECT_EQ(cmd2->command, 400);
  EXPECT_EQ(cmd2->param[1], 21196.0f);
  EXPECT_EQ(cmd2->confirmation, 2);

  CommandAck ack;
  ack.command = 400;
  ack.result = 4;
  ack.result_param2 = -5;
  auto ack2 = DecodeCommandAck(ParseOne(enc.Encode(ack)));
  ASSERT_TRUE(ack2);
  EXPECT_EQ(ack2->result, 4);
  EXPECT_EQ(ack2->result_param2, -5);

  SetAttitudeTarget sat;
  sat.time_boot_ms = 99;
  sat.q = {0.9f, 0.1f, -0.2f, 0.3f};
  sat.body_yaw_rate = -0.4f;
  sat.thrust = 0.55f;
  sat.type_mask = kIgnoreBodyRollRate | kIgnoreBodyPitchRate;
  auto sat2 = DecodeSetAttitudeTarget(ParseOne(enc.Encode(sat)));
  ASSERT_TRUE(sat2);
  EXPECT_EQ(sat2->q, sat.q);
  EXPECT_EQ(sat2->body_yaw_rate, -0.4f);
  EXPECT_EQ(sat2->thrust, 0.55f);
  EXPECT_EQ(sat2->type_mask, 3);

  HighresImu imu;
  imu.time_usec = 0x0102030405060708ull;
  imu.zacc = -9.81f;
  imu.xgyro = 0.5f;
  imu.fields_updated = 0x3F;
  imu.id = 2;
  auto imu2 = DecodeHighresImu(ParseOne(enc.Encode(imu)));
  ASSERT_TRUE(imu2);
  EXPECT_EQ(imu2->time_usec, imu.time_usec);
  EXPECT_EQ(imu2->zacc, -9.81f);
  EXPECT_EQ(imu2->fields_updated, 0x3F);
  EXPECT_EQ(imu2->id, 2);
}

TEST(MavlinkFrames, TruncatesTrailingZerosButKeepsOneByte) {
  Encoder enc(1, 1);
  Heartbeat zero;
  zero.mavlink_version = 0;
  Bytes b = enc.Encode(zero);
  EXPECT_EQ(b[1], 1);  // all-zero payload: first byte kept
  EXPECT_EQ(b.size(), kHeaderLength + 1 + kChecksumLength);
  SetAttitudeTarget sat;  // thrust_body (extension) zero, type_mask zero...
  sat.thrust = 0.5f;      // ... last non-zero byte is thrust's top byte
  b = enc.Encode(sat);
  EXPECT_EQ(b[1], 36);
  Frame f = ParseOne(b);
  EXPECT_EQ(f.wire_length, 36);
  ASSERT_EQ(f.payload.size(), 51u);  // zero-extended again
  EXPECT_EQ(DecodeSetAttitudeTarget(f)->thrust, 0.5f);
}

TEST(MavlinkFrames, EncoderRejectsUnknownMessages) {
  Encoder enc(1, 1);
  EXPECT_THROW(enc.Frame(1, Bytes(10, 0)), std::invalid_argument);
  EXPECT_THROW(enc.Frame(0, Bytes(8, 0)), std::invalid_argument);
}

// n ATTITUDE frames of equal length (40 bytes).
Bytes SomeFrames(Encoder& enc, int n) {
  Bytes all;
  for (int i = 0; i < n; ++i) {
    Attitude a;
    a.time_boot_ms = static_cast<std::uint32_t>(i + 1);
    a.roll = 0.01f * static_cast<float>(i);
    a.yawspeed = 1.0f + static_cast<float>(i);  // non-zero last field: full-length frames
    const Bytes f = enc.Encode(a);
    all.insert(all.end(), f.begin(), f.end());
  }
  return all;
}

TEST(MavlinkParser, AnyChunkingGivesTheSameFrames) {
  Encoder enc(3, 4);
  const Bytes stream = SomeFrames(enc, 5);
  for (std::size_t chunk = 1; chunk <= stream.size(); chunk += 7) {
    Parser parser;
    std::vector<Frame> frames;
    for (std::size_t i = 0; i < stream.size(); i += chunk) {
      const std::size_t n = std::min(chunk, stream.size() - i);
      for (Frame& f : parser.Push(stream.data() + i, n)) frames.push_back(std::move(f));
    }
    ASSERT_EQ(frames.size(), 5u) << "chunk " << chunk;
    for (int i = 0; i < 5; ++i) EXPECT_EQ(DecodeAttitude(frames[i])->time_boot_ms, i + 1u);
  }
}

TEST(MavlinkParser, ResyncsAfterGarbageAndRejectsBadChecksums) {
  Encoder enc(3, 4);
  const Bytes good = SomeFrames(enc, 3);
  const std::size_t frame_len = good.size() / 3;
  Bytes stream = {0x00, 0xFD, 0xFD, 0x12, 0xFE, 0x09, 0xFD};  // noise with bogus start bytes
  stream.insert(stream.end(), good.begin(), good.begin() + frame_len);  // frame 1
  Bytes corrupt(good.begin() + frame_len, good.begin() + 2 * frame_len);
  corrupt[12] ^= 0x40;  // a payload bit flipped in frame 2
  stream.insert(stream.end(), corrupt.begin(), corrupt.end());
  stream.insert(stream.end(), good.begin() + 2 * frame_len, good.end());  // frame 3
  Parser parser;
  std::vector<Frame> frames = parser.Push(stream);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(DecodeAttitude(frames[0])->time_boot_ms, 1u);
  EXPECT_EQ(DecodeAttitude(frames[1])->time_boot_ms, 3u);
  EXPECT_GE(parser.stats().bad_checksum, 1u);
  EXPECT_EQ(parser.buffered(), 0u);
}

TEST(MavlinkParser, CutFrameDoesNotSwallowTheNextOne) {
  Encoder enc(3, 4);
  const Bytes good = SomeFrames(enc, 2);
  const std::size_t frame_len = good.size() / 2;
  Bytes stream(good.begin(), good.begin() + frame_len - 5);  // frame 1 cut short
  stream.insert(stream.end(), good.begin() + frame_len, good.end());
  Parser parser;
  std::vector<Frame> frames = parser.Push(stream);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(DecodeAttitude(frames[0])->time_boot_ms, 2u);
}

TEST(MavlinkParser, DatagramLeftoversAreResolvedAtOnce) {
  // A start byte in noise claims a length that reaches past the end of the datagram; the real
  // frame behind it in the same datagram must come out now, not when more bytes arrive.
  Encoder enc(3, 4);
  const Bytes good = SomeFrames(enc, 1);
  Bytes dgram = {0xFD, 200, 0, 0, 0, 1, 1, 30, 0, 0};  // ATTITUDE header claiming 200 bytes...
  dgram[1] = 20;                                       // ...20 (<= 28) so it is not rejected early
  dgram.insert(dgram.end(), good.begin(), good.end());
  Parser parser;
  std::vector<Frame> frames = parser.PushDatagram(dgram.data(), dgram.size());
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(parser.buffered(), 0u);
}

Bytes WithFlags(Bytes frame, std::uint8_t incompat, std::uint32_t crc_extra) {
  frame[2] = incompat;
  const std::size_t len = frame[1];
  std::uint16_t crc = Crc16(frame.data() + 1, kHeaderLength - 1 + len);
  const std::uint8_t extra = static_cast<std::uint8_t>(crc_extra);
  crc = Crc16(&extra, 1, crc);
  frame[kHeaderLength + len] = static_cast<std::uint8_t>(crc & 0xFF);
  frame[kHeaderLength + len + 1] = static_cast<std::uint8_t>(crc >> 8);
  return frame;
}

TEST(MavlinkParser, RejectsSignedUnknownFlagsUnknownIdsAndOverlongPayloads) {
  Encoder enc(3, 4);
  const Bytes good = SomeFrames(enc, 1);
  {
    Bytes signed_frame = WithFlags(good, kIncompatSigned, 39);
    signed_frame.insert(signed_frame.end(), kSignatureLength, 0xAB);
    Parser p;
    EXPECT_TRUE(p.Push(signed_frame).empty());
    EXPECT_EQ(p.stats().signed_rejected, 1u);
    EXPECT_EQ(p.buffered(), 0u);
  }
  {
    Parser p;
    EXPECT_TRUE(p.Push(WithFlags(good, 0x02, 39)).empty());
    EXPECT_EQ(p.stats().bad_flags, 1u);
  }
  {
    Bytes unknown = good;
    unknown[7] = 31;  // ATTITUDE_QUATERNION: not known here, so its CRC cannot be checked
    Parser p;
    EXPECT_TRUE(p.Push(unknown).empty());
    EXPECT_GE(p.stats().unknown_message, 1u);
  }
  {
    // LEN 29 > ATTITUDE's 28, with a checksum that would otherwise be right.
    Bytes longer = good;
    longer.insert(longer.begin() + kHeaderLength + longer[1], 0x55);
    longer[1] = static_cast<std::uint8_t>(longer[1] + 1);
    longer = WithFlags(longer, 0, 39);
    Parser p;
    EXPECT_TRUE(p.Push(longer).empty());
    EXPECT_GE(p.stats().bad_length, 1u);
  }
  {
    // A zero-length payload (some senders truncate all-zero payloads to nothing) is valid.
    Bytes empty = {kStx, 0, 0, 0, 5, 1, 1, 0, 0, 0, 0, 0};
    empty = WithFlags(empty, 0, 50);
    Parser p;
    std::vector<Frame> frames = p.Push(empty);
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(DecodeHeartbeat(frames[0])->mavlink_version, 0);
  }
}

// Fuzz: random bytes, and valid streams with random corruption. The parser must never crash,
// never hold more than one maximal frame, and every frame it accepts must be one that was sent
// (a corrupted frame slipping through would need a CRC-16 collision; with thousands of
// corruptions none is expected, and an accepted frame is checked against the sent set).
TEST(MavlinkParser, FuzzedInputNeverCrashesNorYieldsCorruptFrames) {
  Rng rng(6, Stream::kEstimator);
  Parser parser;
  std::uint64_t accepted_noise = 0;
  for (int round = 0; round < 200; ++round) {
    Bytes noise(1 + rng.Next() % 4000);
    for (auto& b : noise) b = static_cast<std::uint8_t>(rng.Next());
    // Bias toward start bytes and known ids so the deeper checks get exercised.
    for (std::size_t i = 0; i + 10 < noise.size(); i += 1 + rng.Next() % 64) {
      noise[i] = kStx;
      noise[i + 7] =
          static_cast<std::uint8_t>(std::vector<int>{0, 30, 76, 77, 82, 105}[rng.Next() % 6]);
      noise[i + 8] = noise[i + 9] = 0;
      noise[i + 2] = 0;
    }
    accepted_noise += parser.Push(noise).size();
    ASSERT_LE(parser.buffered(), kMaxFrameLength);
  }
  // Random bytes pass a 16-bit checksum about once in 65536 candidates; anything accepted
  // must at least re-encode to a valid frame, which Push guarantees by construction.
  EXPECT_LE(accepted_noise, 20u);

  Encoder enc(9, 9);
  int sent = 0, received = 0, corrupted = 0;
  std::set<std::uint32_t> intact_ids;
  for (int round = 0; round < 300; ++round) {
    Bytes stream;
    std::vector<bool> intact;
    for (int k = 0; k < 8; ++k) {
      Attitude a;
      a.time_boot_ms = static_cast<std::uint32_t>(sent++);
      a.roll = static_cast<float>(rng.Uniform(-1, 1));
      a.yaw = static_cast<float>(rng.Uniform(-3, 3));
      Bytes f = enc.Encode(a);
      const int mode = static_cast<int>(rng.Next() % 5);
      bool ok = true;
      if (mode == 1) {  // flip a bit anywhere but the start byte
        f[1 + rng.Next() % (f.size() - 1)] ^= static_cast<std::uint8_t>(1u << (rng.Next() % 8));
        ok = false;
      } else if (mode == 2) {  // cut short
        f.resize(1 + rng.Next() % (f.size() - 1));
        ok = false;
      }
      corrupted += ok ? 0 : 1;
      intact.push_back(ok);
      if (ok) intact_ids.insert(a.time_boot_ms);
      stream.insert(stream.end(), f.begin(), f.end());
    }
    for (std::size_t i = 0; i < stream.size();) {
      const std::size_t n = std::min<std::size_t>(1 + rng.Next() % 50, stream.size() - i);
      for (const Frame& f : parser.Push(stream.data() + i, n)) {
        auto a = DecodeAttitude(f);
        ASSERT_TRUE(a);
        ASSERT_EQ(intact_ids.count(a->time_boot_ms), 1u) << "a corrupted frame was accepted";
        intact_ids.erase(a->time_boot_ms);  // and each only once
        ++received;
      }
      i += n;
      ASSERT_LE(parser.buffered(), kMaxFrameLength);
    }
  }
  const int intact_frames = sent - corrupted;
  // Every intact frame is received, also those right behind a corrupted or cut one (the
  // parser drops only the bad frame's start byte and rescans), and no corrupted one.
  EXPECT_EQ(received, intact_frames) << sent << " sent, " << corrupted << " corrupted";
}

}  // namespace
}  // namespace quadland::onboard::mavlink
