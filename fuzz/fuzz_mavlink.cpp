// MAVLink 2 stream parser (onboard/mavlink.h): never throws, bounded buffer, every frame it
// returns is a known message of its full length and decodes.
#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "onboard/mavlink.h"

namespace ml = quadland::onboard::mavlink;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // First byte: chunking (low 7 bits: chunk length, 0 = all at once; top bit: datagrams).
  const std::size_t chunk = data[0] & 0x7f;
  const bool datagrams = (data[0] & 0x80) != 0;
  ++data;
  --size;
  ml::Parser p;
  std::size_t pos = 0;
  do {
    const std::size_t n = chunk == 0 ? size - pos : std::min(chunk, size - pos);
    const auto frames = datagrams ? p.PushDatagram(data + pos, n) : p.Push(data + pos, n);
    for (const ml::Frame& f : frames) {
      const ml::MessageInfo* info = ml::FindMessage(f.message_id);
      if (info == nullptr || f.payload.size() != info->length) __builtin_trap();
      const bool decoded = ml::DecodeHeartbeat(f) || ml::DecodeAttitude(f) ||
                           ml::DecodeCommandLong(f) || ml::DecodeCommandAck(f) ||
                           ml::DecodeSetAttitudeTarget(f) || ml::DecodeHighresImu(f);
      if (!decoded) __builtin_trap();
    }
    if (p.buffered() > ml::kMaxFrameLength) __builtin_trap();
    if (datagrams && p.buffered() != 0) __builtin_trap();
    pos += n;
  } while (pos < size);
  return 0;
}
