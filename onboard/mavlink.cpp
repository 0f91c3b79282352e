// MAVLink 2 framing; see mavlink.h for the frame layout and the sources of each constant.
#include "onboard/mavlink.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace quadland::onboard::mavlink {

// CRC-16/MCRF4XX, byte-wise, as the MAVLink specification gives it (crc_accumulate): the
// reflected CCITT polynomial folded into shifts.
std::uint16_t Crc16(const std::uint8_t* data, std::size_t n, std::uint16_t crc) {
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t tmp = data[i] ^ static_cast<std::uint8_t>(crc & 0xFF);
    tmp ^= static_cast<std::uint8_t>(tmp << 4);
    crc = static_cast<std::uint16_t>((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4));
  }
  return crc;
}

namespace {

// Field lists in wire order, from common.xml / minimal.xml (sorted by type size, extensions
// last in declaration order). The crc_extra and length constants are the published ones;
// tests/onboard/mavlink_test.cpp recomputes both from these lists.
const std::vector<MessageInfo>& Table() {
  static const std::vector<MessageInfo> table = {
      {Heartbeat::kId,
       "HEARTBEAT",
       50,
       9,
       {{"uint32_t", "custom_mode", 0, false},
        {"uint8_t", "type", 0, false},
        {"uint8_t", "autopilot", 0, false},
        {"uint8_t", "base_mode", 0, false},
        {"uint8_t", "system_status", 0, false},
        {"uint8_t", "mavlink_version", 0, false}}},
      {Attitude::kId,
       "ATTITUDE",
       39,
       28,
       {{"uint32_t", "time_boot_ms", 0, false},
        {"float", "roll", 0, false},
        {"float", "pitch", 0, false},
        {"float", "yaw", 0, false},
        {"float", "rollspeed", 0, false},
        {"float", "pitchspeed", 0, false},
        {"float", "yawspeed", 0, false}}},
      {CommandLong::kId,
       "COMMAND_LONG",
       152,
       33,
       {{"float", "param1", 0, false},
        {"float", "param2", 0, false},
        {"float", "param3", 0, false},
        {"float", "param4", 0, false},
        {"float", "param5", 0, false},
        {"float", "param6", 0, false},
        {"float", "param7", 0, false},
        {"uint16_t", "command", 0, false},
        {"uint8_t", "target_system", 0, false},
        {"uint8_t", "target_component", 0, false},
        {"uint8_t", "confirmation", 0, false}}},
      {CommandAck::kId,
       "COMMAND_ACK",
       143,
       10,
       {{"uint16_t", "command", 0, false},
        {"uint8_t", "result", 0, false},
        {"uint8_t", "progress", 0, true},
        {"int32_t", "result_param2", 0, true},
        {"uint8_t", "target_system", 0, true},
        {"uint8_t", "target_component", 0, true}}},
      {SetAttitudeTarget::kId,
       "SET_ATTITUDE_TARGET",
       49,
       51,
       {{"uint32_t", "time_boot_ms", 0, false},
        {"float", "q", 4, false},
        {"float", "body_roll_rate", 0, false},
        {"float", "body_pitch_rate", 0, false},
        {"float", "body_yaw_rate", 0, false},
        {"float", "thrust", 0, false},
        {"uint8_t", "target_system", 0, false},
        {"uint8_t", "target_component", 0, false},
        {"uint8_t", "type_mask", 0, false},
        {"float", "thrust_body", 3, true}}},
      {HighresImu::kId,
       "HIGHRES_IMU",
       93,
       63,
       {{"uint64_t", "time_usec", 0, false},
        {"float", "xacc", 0, false},
        {"float", "yacc", 0, false},
        {"float", "zacc", 0, false},
        {"float", "xgyro", 0, false},
        {"float", "ygyro", 0, false},
        {"float", "zgyro", 0, false},
        {"float", "xmag", 0, false},
        {"float", "ymag", 0, false},
        {"float", "zmag", 0, false},
        {"float", "abs_pressure", 0, false},
        {"float", "diff_pressure", 0, false},
        {"float", "pressure_alt", 0, false},
        {"float", "temperature", 0, false},
        {"uint16_t", "fields_updated", 0, false},
        {"uint8_t", "id", 0, true}}},
      {VfrHud::kId,
       "VFR_HUD",
       20,
       20,
       {{"float", "airspeed", 0, false},
        {"float", "groundspeed", 0, false},
        {"float", "alt", 0, false},
        {"float", "climb", 0, false},
        {"int16_t", "heading", 0, false},
        {"uint16_t", "throttle", 0, false}}},
      {LocalPositionNed::kId,
       "LOCAL_POSITION_NED",
       185,
       28,
       {{"uint32_t", "time_boot_ms", 0, false},
        {"float", "x", 0, false},
        {"float", "y", 0, false},
        {"float", "z", 0, false},
        {"float", "vx", 0, false},
        {"float", "vy", 0, false},
        {"float", "vz", 0, false}}},
      {LandingTarget::kId,
       "LANDING_TARGET",
       200,
       60,
       {{"uint64_t", "time_usec", 0, false},
        {"float", "angle_x", 0, false},
        {"float", "angle_y", 0, false},
        {"float", "distance", 0, false},
        {"float", "size_x", 0, false},
        {"float", "size_y", 0, false},
        {"uint8_t", "target_num", 0, false},
        {"uint8_t", "frame", 0, false},
        {"float", "x", 0, true},
        {"float", "y", 0, true},
        {"float", "z", 0, true},
        {"float", "q", 4, true},
        {"uint8_t", "type", 0, true},
        {"uint8_t", "position_valid", 0, true}}},
      {ExtendedSysState::kId,
       "EXTENDED_SYS_STATE",
       130,
       2,
       {{"uint8_t", "vtol_state", 0, false}, {"uint8_t", "landed_state", 0, false}}},
  };
  return table;
}

// Little-endian writer into a full-length payload.
class Writer {
 public:
  explicit Writer(std::size_t length) : bytes_(length, 0) {}
  void U8(std::uint8_t v) { Put(v, 1); }
  void U16(std::uint16_t v) { Put(v, 2); }
  void U32(std::uint32_t v) { Put(v, 4); }
  void I32(std::int32_t v) { Put(static_cast<std::uint32_t>(v), 4); }
  void U64(std::uint64_t v) { Put(v, 8); }
  void F32(float v) {
    std::uint32_t u;
    std::memcpy(&u, &v, 4);
    Put(u, 4);
  }
  std::vector<std::uint8_t> Take() {
    if (at_ != bytes_.size()) throw std::logic_error("mavlink: payload layout mismatch");
    return std::move(bytes_);
  }

 private:
  void Put(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes_.at(at_++) = static_cast<std::uint8_t>(v >> (8 * i));
  }
  std::vector<std::uint8_t> bytes_;
  std::size_t at_ = 0;
};

// Little-endian reader over a zero-extended payload (Frame::payload has the full length).
class Reader {
 public:
  explicit Reader(const std::vector<std::uint8_t>& b) : bytes_(b) {}
  std::uint8_t U8() { return static_cast<std::uint8_t>(Get(1)); }
  std::uint16_t U16() { return static_cast<std::uint16_t>(Get(2)); }
  std::uint32_t U32() { return static_cast<std::uint32_t>(Get(4)); }
  std::int32_t I32() { return static_cast<std::int32_t>(static_cast<std::uint32_t>(Get(4))); }
  std::uint64_t U64() { return Get(8); }
  float F32() {
    const std::uint32_t u = U32();
    float v;
    std::memcpy(&v, &u, 4);
    return v;
  }

 private:
  std::uint64_t Get(int n) {
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) {
      const std::uint8_t b = at_ < bytes_.size() ? bytes_[at_] : 0;
      v |= static_cast<std::uint64_t>(b) << (8 * i);
      ++at_;
    }
    return v;
  }
  const std::vector<std::uint8_t>& bytes_;
  std::size_t at_ = 0;
};

std::size_t LengthOf(std::uint32_t id) { return FindMessage(id)->length; }

}  // namespace

const std::vector<MessageInfo>& KnownMessages() { return Table(); }

const MessageInfo* FindMessage(std::uint32_t id) {
  for (const MessageInfo& m : Table()) {
    if (m.id == id) return &m;
  }
  return nullptr;
}

std::size_t TypeSize(const std::string& type) {
  if (type == "uint8_t" || type == "int8_t" || type == "char") return 1;
  if (type == "uint16_t" || type == "int16_t") return 2;
  if (type == "uint32_t" || type == "int32_t" || type == "float") return 4;
  if (type == "uint64_t" || type == "int64_t" || type == "double") return 8;
  return 0;
}

std::uint8_t CrcExtraFromFields(const MessageInfo& info) {
  auto add = [](std::uint16_t crc, const std::string& s) {
    return Crc16(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), crc);
  };
  std::uint16_t crc = add(0xFFFF, std::string(info.name) + " ");
  for (const FieldInfo& f : info.fields) {
    if (f.extension) continue;
    crc = add(crc, std::string(f.type) + " ");
    crc = add(crc, std::string(f.name) + " ");
    if (f.array_length > 0) crc = Crc16(&f.array_length, 1, crc);
  }
  return static_cast<std::uint8_t>((crc & 0xFF) ^ (crc >> 8));
}

// ---- Pack -------------------------------------------------------------------------------

std::vector<std::uint8_t> Pack(const Heartbeat& m) {
  Writer w(LengthOf(Heartbeat::kId));
  w.U32(m.custom_mode);
  w.U8(m.type);
  w.U8(m.autopilot);
  w.U8(m.base_mode);
  w.U8(m.system_status);
  w.U8(m.mavlink_version);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const Attitude& m) {
  Writer w(LengthOf(Attitude::kId));
  w.U32(m.time_boot_ms);
  for (float v : {m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed}) w.F32(v);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const CommandLong& m) {
  Writer w(LengthOf(CommandLong::kId));
  for (float p : m.param) w.F32(p);
  w.U16(m.command);
  w.U8(m.target_system);
  w.U8(m.target_component);
  w.U8(m.confirmation);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const CommandAck& m) {
  Writer w(LengthOf(CommandAck::kId));
  w.U16(m.command);
  w.U8(m.result);
  w.U8(m.progress);
  w.I32(m.result_param2);
  w.U8(m.target_system);
  w.U8(m.target_component);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const SetAttitudeTarget& m) {
  Writer w(LengthOf(SetAttitudeTarget::kId));
  w.U32(m.time_boot_ms);
  for (float v : m.q) w.F32(v);
  w.F32(m.body_roll_rate);
  w.F32(m.body_pitch_rate);
  w.F32(m.body_yaw_rate);
  w.F32(m.thrust);
  w.U8(m.target_system);
  w.U8(m.target_component);
  w.U8(m.type_mask);
  for (float v : m.thrust_body) w.F32(v);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const HighresImu& m) {
  Writer w(LengthOf(HighresImu::kId));
  w.U64(m.time_usec);
  for (float v : {m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro, m.xmag, m.ymag, m.zmag,
                  m.abs_pressure, m.diff_pressure, m.pressure_alt, m.temperature}) {
    w.F32(v);
  }
  w.U16(m.fields_updated);
  w.U8(m.id);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const ExtendedSysState& m) {
  Writer w(LengthOf(ExtendedSysState::kId));
  w.U8(m.vtol_state);
  w.U8(m.landed_state);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const VfrHud& m) {
  Writer w(LengthOf(VfrHud::kId));
  for (float v : {m.airspeed, m.groundspeed, m.alt, m.climb}) w.F32(v);
  w.U16(static_cast<std::uint16_t>(m.heading));
  w.U16(m.throttle);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const LocalPositionNed& m) {
  Writer w(LengthOf(LocalPositionNed::kId));
  w.U32(m.time_boot_ms);
  for (float v : {m.x, m.y, m.z, m.vx, m.vy, m.vz}) w.F32(v);
  return w.Take();
}

std::vector<std::uint8_t> Pack(const LandingTarget& m) {
  Writer w(LengthOf(LandingTarget::kId));
  w.U64(m.time_usec);
  for (float v : {m.angle_x, m.angle_y, m.distance, m.size_x, m.size_y}) w.F32(v);
  w.U8(m.target_num);
  w.U8(m.frame);
  for (float v : {m.x, m.y, m.z}) w.F32(v);
  for (float v : m.q) w.F32(v);
  w.U8(m.type);
  w.U8(m.position_valid);
  return w.Take();
}

// ---- Decode -----------------------------------------------------------------------------

std::optional<Heartbeat> DecodeHeartbeat(const Frame& f) {
  if (f.message_id != Heartbeat::kId) return std::nullopt;
  Reader r(f.payload);
  Heartbeat m;
  m.custom_mode = r.U32();
  m.type = r.U8();
  m.autopilot = r.U8();
  m.base_mode = r.U8();
  m.system_status = r.U8();
  m.mavlink_version = r.U8();
  return m;
}

std::optional<Attitude> DecodeAttitude(const Frame& f) {
  if (f.message_id != Attitude::kId) return std::nullopt;
  Reader r(f.payload);
  Attitude m;
  m.time_boot_ms = r.U32();
  m.roll = r.F32();
  m.pitch = r.F32();
  m.yaw = r.F32();
  m.rollspeed = r.F32();
  m.pitchspeed = r.F32();
  m.yawspeed = r.F32();
  return m;
}

std::optional<CommandLong> DecodeCommandLong(const Frame& f) {
  if (f.message_id != CommandLong::kId) return std::nullopt;
  Reader r(f.payload);
  CommandLong m;
  for (float& p : m.param) p = r.F32();
  m.command = r.U16();
  m.target_system = r.U8();
  m.target_component = r.U8();
  m.confirmation = r.U8();
  return m;
}

std::optional<CommandAck> DecodeCommandAck(const Frame& f) {
  if (f.message_id != CommandAck::kId) return std::nullopt;
  Reader r(f.payload);
  CommandAck m;
  m.command = r.U16();
  m.result = r.U8();
  m.progress = r.U8();
  m.result_param2 = r.I32();
  m.target_system = r.U8();
  m.target_component = r.U8();
  return m;
}

std::optional<SetAttitudeTarget> DecodeSetAttitudeTarget(const Frame& f) {
  if (f.message_id != SetAttitudeTarget::kId) return std::nullopt;
  Reader r(f.payload);
  SetAttitudeTarget m;
  m.time_boot_ms = r.U32();
  for (float& v : m.q) v = r.F32();
  m.body_roll_rate = r.F32();
  m.body_pitch_rate = r.F32();
  m.body_yaw_rate = r.F32();
  m.thrust = r.F32();
  m.target_system = r.U8();
  m.target_component = r.U8();
  m.type_mask = r.U8();
  for (float& v : m.thrust_body) v = r.F32();
  return m;
}

std::optional<HighresImu> DecodeHighresImu(const Frame& f) {
  if (f.message_id != HighresImu::kId) return std::nullopt;
  Reader r(f.payload);
  HighresImu m;
  m.time_usec = r.U64();
  for (float* v : {&m.xacc, &m.yacc, &m.zacc, &m.xgyro, &m.ygyro, &m.zgyro, &m.xmag, &m.ymag,
                   &m.zmag, &m.abs_pressure, &m.diff_pressure, &m.pressure_alt, &m.temperature}) {
    *v = r.F32();
  }
  m.fields_updated = r.U16();
  m.id = r.U8();
  return m;
}

std::optional<ExtendedSysState> DecodeExtendedSysState(const Frame& f) {
  if (f.message_id != ExtendedSysState::kId) return std::nullopt;
  Reader r(f.payload);
  ExtendedSysState m;
  m.vtol_state = r.U8();
  m.landed_state = r.U8();
  return m;
}

std::optional<VfrHud> DecodeVfrHud(const Frame& f) {
  if (f.message_id != VfrHud::kId) return std::nullopt;
  Reader r(f.payload);
  VfrHud m;
  m.airspeed = r.F32();
  m.groundspeed = r.F32();
  m.alt = r.F32();
  m.climb = r.F32();
  m.heading = static_cast<std::int16_t>(r.U16());
  m.throttle = r.U16();
  return m;
}

std::optional<LocalPositionNed> DecodeLocalPositionNed(const Frame& f) {
  if (f.message_id != LocalPositionNed::kId) return std::nullopt;
  Reader r(f.payload);
  LocalPositionNed m;
  m.time_boot_ms = r.U32();
  for (float* v : {&m.x, &m.y, &m.z, &m.vx, &m.vy, &m.vz}) *v = r.F32();
  return m;
}

std::optional<LandingTarget> DecodeLandingTarget(const Frame& f) {
  if (f.message_id != LandingTarget::kId) return std::nullopt;
  Reader r(f.payload);
  LandingTarget m;
  m.time_usec = r.U64();
  for (float* v : {&m.angle_x, &m.angle_y, &m.distance, &m.size_x, &m.size_y}) *v = r.F32();
  m.target_num = r.U8();
  m.frame = r.U8();
  for (float* v : {&m.x, &m.y, &m.z}) *v = r.F32();
  for (float& v : m.q) v = r.F32();
  m.type = r.U8();
  m.position_valid = r.U8();
  return m;
}

// ---- Encoder ----------------------------------------------------------------------------

std::vector<std::uint8_t> Encoder::Frame(std::uint32_t message_id,
                                         const std::vector<std::uint8_t>& payload) {
  const MessageInfo* info = FindMessage(message_id);
  if (info == nullptr || payload.size() != info->length) {
    throw std::invalid_argument("mavlink: cannot frame message id " + std::to_string(message_id) +
                                " with a payload of " + std::to_string(payload.size()) + " bytes");
  }
  // Empty-byte truncation: trailing zeros go, the first byte always stays.
  std::size_t len = payload.size();
  while (len > 1 && payload[len - 1] == 0) --len;

  std::vector<std::uint8_t> out;
  out.reserve(kHeaderLength + len + kChecksumLength);
  out.push_back(kStx);
  out.push_back(static_cast<std::uint8_t>(len));
  out.push_back(0);  // incompat flags: unsigned
  out.push_back(0);  // compat flags
  out.push_back(sequence_++);
  out.push_back(system_id_);
  out.push_back(component_id_);
  out.push_back(static_cast<std::uint8_t>(message_id & 0xFF));
  out.push_back(static_cast<std::uint8_t>((message_id >> 8) & 0xFF));
  out.push_back(static_cast<std::uint8_t>((message_id >> 16) & 0xFF));
  out.insert(out.end(), payload.begin(), payload.begin() + static_cast<std::ptrdiff_t>(len));
  std::uint16_t crc = Crc16(out.data() + 1, out.size() - 1);
  crc = Crc16(&info->crc_extra, 1, crc);
  out.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  out.push_back(static_cast<std::uint8_t>(crc >> 8));
  return out;
}

// ---- Parser -----------------------------------------------------------------------------

std::vector<Frame> Parser::Push(const std::uint8_t* data, std::size_t n) {
  std::vector<mavlink::Frame> frames;
  if (data != nullptr && n > 0) buffer_.insert(buffer_.end(), data, data + n);

  std::size_t pos = 0;  // first byte not yet consumed
  while (pos < buffer_.size()) {
    // Skip to the next start byte.
    const auto stx =
        std::find(buffer_.begin() + static_cast<std::ptrdiff_t>(pos), buffer_.end(), kStx);
    const std::size_t start = static_cast<std::size_t>(stx - buffer_.begin());
    stats_.bytes_skipped += start - pos;
    pos = start;
    if (pos >= buffer_.size()) break;

    const std::size_t avail = buffer_.size() - pos;
    if (avail < kHeaderLength) break;  // wait for the header
    const std::uint8_t* h = buffer_.data() + pos;
    const std::size_t len = h[1];
    const std::uint8_t incompat = h[2];
    const std::uint32_t id = static_cast<std::uint32_t>(h[7]) |
                             (static_cast<std::uint32_t>(h[8]) << 8) |
                             (static_cast<std::uint32_t>(h[9]) << 16);
    const MessageInfo* info = FindMessage(id);
    // Checks that need only the header: a failure drops this start byte and rescans.
    bool reject = false;
    if ((incompat & ~kIncompatSigned) != 0) {
      ++stats_.bad_flags;
      reject = true;
    } else if (info == nullptr) {
      ++stats_.unknown_message;
      reject = true;
    } else if (len > info->length) {
      ++stats_.bad_length;
      reject = true;
    }
    const bool is_signed = (incompat & kIncompatSigned) != 0;
    const std::size_t total =
        kHeaderLength + len + kChecksumLength + (is_signed ? kSignatureLength : 0);
    if (!reject) {
      if (avail < total) break;  // wait for the rest of the frame
      std::uint16_t crc = Crc16(h + 1, kHeaderLength - 1 + len);
      crc = Crc16(&info->crc_extra, 1, crc);
      const std::uint16_t got =
          static_cast<std::uint16_t>(h[kHeaderLength + len] | (h[kHeaderLength + len + 1] << 8));
      if (crc != got) {
        ++stats_.bad_checksum;
        reject = true;
      } else if (is_signed) {
        // A valid signed frame: skip it whole (its bytes are a real frame, not noise).
        ++stats_.signed_rejected;
        pos += total;
        continue;
      } else {
        mavlink::Frame f;
        f.compat_flags = h[3];
        f.sequence = h[4];
        f.system_id = h[5];
        f.component_id = h[6];
        f.message_id = id;
        f.wire_length = static_cast<std::uint8_t>(len);
        f.checksum = got;
        f.payload.assign(info->length, 0);
        std::copy(h + kHeaderLength, h + kHeaderLength + len, f.payload.begin());
        frames.push_back(std::move(f));
        ++stats_.frames;
        pos += total;
        continue;
      }
    }
    // Rejected: this 0xFD was not the start of a good frame.
    ++stats_.bytes_skipped;
    ++pos;
  }
  buffer_.erase(buffer_.begin(),
                buffer_.begin() + static_cast<std::ptrdiff_t>(std::min(pos, buffer_.size())));
  return frames;
}

std::vector<Frame> Parser::PushDatagram(const std::uint8_t* data, std::size_t n) {
  std::vector<mavlink::Frame> frames = Push(data, n);
  while (!buffer_.empty()) {
    buffer_.erase(buffer_.begin());
    ++stats_.bytes_skipped;
    for (mavlink::Frame& f : Push(nullptr, 0)) frames.push_back(std::move(f));
  }
  return frames;
}

}  // namespace quadland::onboard::mavlink
