// MAVLink 2 framing and the few messages quadland-onboard speaks, written from the MAVLink
// specification (mavlink.io "Serialization" and "Packet Serialization"; message definitions
// from message_definitions/v1.0/common.xml and minimal.xml).
//
// Frame (all multi-byte numbers little-endian):
//   0      STX = 0xFD
//   1      LEN            payload length on the wire (after truncation), 0..255
//   2      INCOMPAT_FLAGS 0x01 = signed (13-byte signature after the checksum); any other bit
//                         set means the frame cannot be understood and must be dropped
//   3      COMPAT_FLAGS   ignored when unknown
//   4      SEQ            per-sender sequence number, wraps at 255
//   5      SYSID, 6 COMPID
//   7..9   MSGID          24 bits
//   10..   PAYLOAD        LEN bytes; fields sorted by type size (8,4,2,1 bytes; arrays by their
//                         element size; stable within a size), extension fields last in XML
//                         order; trailing zero bytes truncated by the sender (the first byte is
//                         always kept), zero-filled again by the receiver
//   then   CHECKSUM       CRC-16/MCRF4XX (the X.25 CRC of the MAVLink C library: poly 0x1021
//                         reflected, init 0xFFFF, no final xor) over bytes 1..(9+LEN) and then
//                         the message's CRC_EXTRA byte; low byte first
//   then   SIGNATURE      13 bytes when INCOMPAT_FLAGS & 0x01
//
// CRC_EXTRA of a message (the spec's "extra CRC"): the same CRC over "NAME " and, for each
// non-extension field in wire order, "type name " (plus one byte of the array length for an
// array), folded to a byte as (crc & 0xFF) ^ (crc >> 8). CrcExtraFromFields() computes it so that
// the tests check the constants below against the field lists.
//
// Not supported, by design: MAVLink 1 frames (STX 0xFE) are skipped as noise, and signed frames
// are rejected (quadland-onboard holds no signing key, and accepting a signed frame unchecked
// would defeat the point of signing).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace quadland::onboard::mavlink {

constexpr std::uint8_t kStx = 0xFD;
constexpr std::size_t kHeaderLength = 10;  // STX .. MSGID
constexpr std::size_t kChecksumLength = 2;
constexpr std::size_t kSignatureLength = 13;
constexpr std::size_t kMaxPayloadLength = 255;
constexpr std::size_t kMaxFrameLength =
    kHeaderLength + kMaxPayloadLength + kChecksumLength + kSignatureLength;
constexpr std::uint8_t kIncompatSigned = 0x01;

// CRC-16/MCRF4XX of `n` bytes, continuing from `crc` (0xFFFF starts a new checksum).
std::uint16_t Crc16(const std::uint8_t* data, std::size_t n, std::uint16_t crc = 0xFFFF);

// ---- Message descriptions ---------------------------------------------------------------

struct FieldInfo {
  const char* type;  // MAVLink base type: "uint8_t", "float", ...
  const char* name;
  std::uint8_t array_length;  // 0 for a scalar
  bool extension;             // declared after <extensions/>: not part of CRC_EXTRA
};

struct MessageInfo {
  std::uint32_t id;
  const char* name;
  std::uint8_t crc_extra;
  std::uint8_t length;            // full payload length, extensions included [bytes]
  std::vector<FieldInfo> fields;  // in wire order
};

// The messages this implementation knows (HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED, VFR_HUD,
// COMMAND_LONG, COMMAND_ACK, SET_ATTITUDE_TARGET, HIGHRES_IMU, LANDING_TARGET,
// EXTENDED_SYS_STATE); nullptr for any other id.
const MessageInfo* FindMessage(std::uint32_t id);
const std::vector<MessageInfo>& KnownMessages();

// CRC_EXTRA recomputed from a description (see the header comment).
std::uint8_t CrcExtraFromFields(const MessageInfo& info);
// Size of a MAVLink base type [bytes]; 0 when unknown.
std::size_t TypeSize(const std::string& type);

// ---- Messages ---------------------------------------------------------------------------
// Units and frames are MAVLink's: angles [rad] and rates [rad/s] in the aeronautical frames
// (local NED, body FRD); quadland's G/B frames are NWU/FLU (see onboard/frames.h).

// HEARTBEAT (#0, minimal.xml).
struct Heartbeat {
  static constexpr std::uint32_t kId = 0;
  std::uint32_t custom_mode = 0;
  std::uint8_t type = 0;           // MAV_TYPE
  std::uint8_t autopilot = 0;      // MAV_AUTOPILOT
  std::uint8_t base_mode = 0;      // MAV_MODE_FLAG bits
  std::uint8_t system_status = 0;  // MAV_STATE
  std::uint8_t mavlink_version = 3;
};

// ATTITUDE (#30): the autopilot's attitude, body FRD relative to local NED.
struct Attitude {
  static constexpr std::uint32_t kId = 30;
  std::uint32_t time_boot_ms = 0;                     // [ms]
  float roll = 0, pitch = 0, yaw = 0;                 // [rad] Z-Y-X Euler angles
  float rollspeed = 0, pitchspeed = 0, yawspeed = 0;  // [rad/s] body rates
};

// COMMAND_LONG (#76).
struct CommandLong {
  static constexpr std::uint32_t kId = 76;
  std::array<float, 7> param = {0, 0, 0, 0, 0, 0, 0};  // param1..param7
  std::uint16_t command = 0;                           // MAV_CMD
  std::uint8_t target_system = 0;
  std::uint8_t target_component = 0;
  std::uint8_t confirmation = 0;  // 0 for the first transmission, +1 per retry
};

// COMMAND_ACK (#77); the extension fields are decoded but not used.
struct CommandAck {
  static constexpr std::uint32_t kId = 77;
  std::uint16_t command = 0;          // MAV_CMD
  std::uint8_t result = 0;            // MAV_RESULT (0 = accepted)
  std::uint8_t progress = 0;          // extension
  std::int32_t result_param2 = 0;     // extension
  std::uint8_t target_system = 0;     // extension
  std::uint8_t target_component = 0;  // extension
};

// SET_ATTITUDE_TARGET (#82).
struct SetAttitudeTarget {
  static constexpr std::uint32_t kId = 82;
  std::uint32_t time_boot_ms = 0;         // [ms]
  std::array<float, 4> q = {1, 0, 0, 0};  // w, x, y, z: rotation local NED -> body FRD
  float body_roll_rate = 0;               // [rad/s]
  float body_pitch_rate = 0;              // [rad/s]
  float body_yaw_rate = 0;                // [rad/s]
  float thrust = 0;                       // normalised, 0..1
  std::uint8_t target_system = 0;
  std::uint8_t target_component = 0;
  std::uint8_t type_mask = 0;                    // ATTITUDE_TARGET_TYPEMASK bits: ignore ...
  std::array<float, 3> thrust_body = {0, 0, 0};  // extension; unused by quadland
};

// HIGHRES_IMU (#105).
struct HighresImu {
  static constexpr std::uint32_t kId = 105;
  std::uint64_t time_usec = 0;                // [us]
  float xacc = 0, yacc = 0, zacc = 0;         // [m/s^2] body FRD
  float xgyro = 0, ygyro = 0, zgyro = 0;      // [rad/s] body FRD
  float xmag = 0, ymag = 0, zmag = 0;         // [gauss]
  float abs_pressure = 0, diff_pressure = 0;  // [hPa]
  float pressure_alt = 0;                     // [m]
  float temperature = 0;                      // [degC]
  std::uint16_t fields_updated = 0;           // HIGHRES_IMU_UPDATED_FLAGS
  std::uint8_t id = 0;                        // extension
};

// VFR_HUD (#74): the autopilot's altitude and climb rate (its baro-aided vertical estimate; PX4
// and ArduPilot both stream it). Only alt and climb are used.
struct VfrHud {
  static constexpr std::uint32_t kId = 74;
  float airspeed = 0, groundspeed = 0;  // [m/s]
  float alt = 0;                        // [m] altitude (MSL), positive up
  float climb = 0;                      // [m/s] climb rate, positive up
  std::int16_t heading = 0;             // [deg] 0..360
  std::uint16_t throttle = 0;           // [%]
};

// LOCAL_POSITION_NED (#32): the autopilot's position and velocity estimate in its local NED frame
// (origin and datum its own). quadland-onboard needs it to send LANDING_TARGET in
// MAV_FRAME_LOCAL_NED, the frame PX4 reads.
struct LocalPositionNed {
  static constexpr std::uint32_t kId = 32;
  std::uint32_t time_boot_ms = 0;  // [ms]
  float x = 0, y = 0, z = 0;       // [m] NED
  float vx = 0, vy = 0, vz = 0;    // [m/s] NED
};

// LANDING_TARGET (#149): the landing target as the companion computer sees it. x, y, z, q,
// type and position_valid are MAVLink 2 extensions.
struct LandingTarget {
  static constexpr std::uint32_t kId = 149;
  std::uint64_t time_usec = 0;     // [us] when the target was seen
  float angle_x = 0, angle_y = 0;  // [rad] target offset from the image centre (x right, y down)
  float distance = 0;              // [m] from the vehicle to the target
  float size_x = 0, size_y = 0;    // [rad] the target's angular size
  std::uint8_t target_num = 0;     // target id
  std::uint8_t frame = 0;          // MAV_FRAME of x, y, z and q
  float x = 0, y = 0, z = 0;       // [m] target position in `frame` (extension)
  std::array<float, 4> q = {1, 0, 0, 0};  // w, x, y, z: target orientation in `frame` (extension)
  std::uint8_t type = 0;                  // LANDING_TARGET_TYPE (extension)
  std::uint8_t position_valid = 0;        // 1: x, y, z, q, type are valid (extension)
};

// EXTENDED_SYS_STATE (#245): the autopilot's land detector (PX4 and ArduPilot both send it).
struct ExtendedSysState {
  static constexpr std::uint32_t kId = 245;
  std::uint8_t vtol_state = 0;    // MAV_VTOL_STATE
  std::uint8_t landed_state = 0;  // MAV_LANDED_STATE
};

// Enum values used (common.xml / minimal.xml).
constexpr std::uint8_t kMavTypeOnboardController = 18;  // MAV_TYPE_ONBOARD_CONTROLLER
constexpr std::uint8_t kMavAutopilotInvalid = 8;        // MAV_AUTOPILOT_INVALID (not a FC)
constexpr std::uint8_t kMavStateActive = 4;             // MAV_STATE_ACTIVE
constexpr std::uint8_t kMavStateStandby = 3;            // MAV_STATE_STANDBY
constexpr std::uint16_t kMavCmdComponentArmDisarm = 400;
constexpr std::uint8_t kMavResultAccepted = 0;
// MAV_LANDED_STATE
constexpr std::uint8_t kMavLandedStateUndefined = 0;
constexpr std::uint8_t kMavLandedStateOnGround = 1;
constexpr std::uint8_t kMavLandedStateInAir = 2;
// MAV_FRAME
constexpr std::uint8_t kMavFrameLocalNed = 1;
constexpr std::uint8_t kMavFrameBodyFrd = 12;
// LANDING_TARGET_TYPE
constexpr std::uint8_t kLandingTargetTypeVisionFiducial = 2;
// ATTITUDE_TARGET_TYPEMASK
constexpr std::uint8_t kIgnoreBodyRollRate = 1;
constexpr std::uint8_t kIgnoreBodyPitchRate = 2;
constexpr std::uint8_t kIgnoreBodyYawRate = 4;
constexpr std::uint8_t kThrustBodySet = 32;
constexpr std::uint8_t kIgnoreThrottle = 64;
constexpr std::uint8_t kIgnoreAttitude = 128;

// Full-length payload bytes of a message (no truncation).
std::vector<std::uint8_t> Pack(const Heartbeat& m);
std::vector<std::uint8_t> Pack(const Attitude& m);
std::vector<std::uint8_t> Pack(const CommandLong& m);
std::vector<std::uint8_t> Pack(const CommandAck& m);
std::vector<std::uint8_t> Pack(const SetAttitudeTarget& m);
std::vector<std::uint8_t> Pack(const HighresImu& m);
std::vector<std::uint8_t> Pack(const ExtendedSysState& m);
std::vector<std::uint8_t> Pack(const VfrHud& m);
std::vector<std::uint8_t> Pack(const LocalPositionNed& m);
std::vector<std::uint8_t> Pack(const LandingTarget& m);

// ---- Frames -----------------------------------------------------------------------------

// One received, checked frame.
struct Frame {
  std::uint8_t sequence = 0;
  std::uint8_t system_id = 0;
  std::uint8_t component_id = 0;
  std::uint32_t message_id = 0;
  std::uint8_t compat_flags = 0;
  std::uint8_t wire_length = 0;       // LEN as received
  std::uint16_t checksum = 0;         // as received (and verified)
  std::vector<std::uint8_t> payload;  // zero-extended to the message's full length
};

// Decoders: nullopt when the frame carries another message.
std::optional<Heartbeat> DecodeHeartbeat(const Frame& f);
std::optional<Attitude> DecodeAttitude(const Frame& f);
std::optional<CommandLong> DecodeCommandLong(const Frame& f);
std::optional<CommandAck> DecodeCommandAck(const Frame& f);
std::optional<SetAttitudeTarget> DecodeSetAttitudeTarget(const Frame& f);
std::optional<HighresImu> DecodeHighresImu(const Frame& f);
std::optional<ExtendedSysState> DecodeExtendedSysState(const Frame& f);
std::optional<VfrHud> DecodeVfrHud(const Frame& f);
std::optional<LocalPositionNed> DecodeLocalPositionNed(const Frame& f);
std::optional<LandingTarget> DecodeLandingTarget(const Frame& f);

// Builds unsigned MAVLink 2 frames for one sender (system id, component id), counting the
// sequence number. Not thread-safe.
class Encoder {
 public:
  Encoder(std::uint8_t system_id, std::uint8_t component_id)
      : system_id_(system_id), component_id_(component_id) {}

  // Frames a full-length payload of message `message_id`, truncating trailing zeros.
  // Precondition: the id is known (FindMessage) and payload.size() equals its length;
  // throws std::invalid_argument otherwise.
  std::vector<std::uint8_t> Frame(std::uint32_t message_id,
                                  const std::vector<std::uint8_t>& payload);

  template <typename M>
  std::vector<std::uint8_t> Encode(const M& m) {
    return Frame(M::kId, Pack(m));
  }

  std::uint8_t next_sequence() const { return sequence_; }

 private:
  std::uint8_t system_id_;
  std::uint8_t component_id_;
  std::uint8_t sequence_ = 0;
};

// Streaming MAVLink 2 parser for a byte stream (serial) or datagrams (UDP).
//
// Push() accepts any bytes, any chunking. It returns every complete frame that passes the
// checks, in order: start byte 0xFD, only known incompat flags, not signed, a known message
// id, LEN not above the message's full length, and the checksum. On a failed check it drops
// the start byte alone and searches again from the next byte, so a bogus 0xFD in noise cannot
// swallow a real frame after it; bytes before a start byte are skipped. A frame cut short
// waits for more bytes; when the next bytes belong to another frame, the cut frame fails its
// checksum and the parser resynchronises on the following frame. Memory is bounded (at most
// one maximal frame is buffered). Never throws on any input.
class Parser {
 public:
  struct Stats {
    std::uint64_t frames = 0;  // accepted
    std::uint64_t bad_checksum = 0;
    std::uint64_t unknown_message = 0;  // id without a CRC_EXTRA here
    std::uint64_t bad_length = 0;       // LEN above the message's full length
    std::uint64_t bad_flags = 0;        // unknown incompatibility flags
    std::uint64_t signed_rejected = 0;
    std::uint64_t bytes_skipped = 0;  // noise before a start byte, and dropped start bytes
  };

  std::vector<mavlink::Frame> Push(const std::uint8_t* data, std::size_t n);
  std::vector<mavlink::Frame> Push(const std::vector<std::uint8_t>& bytes) {
    return Push(bytes.data(), bytes.size());
  }
  // For a datagram transport (UDP), where a frame never spans two datagrams: like Push, and
  // then whatever is left (a cut frame, or a start byte in noise that claimed a length beyond
  // the datagram) is resolved now: its start byte is dropped and the rest rescanned, so the
  // buffer is empty afterwards.
  std::vector<mavlink::Frame> PushDatagram(const std::uint8_t* data, std::size_t n);
  const Stats& stats() const { return stats_; }
  std::size_t buffered() const { return buffer_.size(); }

 private:
  std::vector<std::uint8_t> buffer_;
  Stats stats_;
};

}  // namespace quadland::onboard::mavlink
