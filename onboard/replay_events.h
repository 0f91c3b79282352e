// The event log of a recorded flight (events.csv of `quadland land --video`, written by
// sim/replay_recording.h), read by `quadland-onboard --events FILE` to replay it through the
// bridge and the flight stack.
//
// One event per line, no header, times [s] on the recording's clock, non-decreasing:
//   mav,T,HEX                          a MAVLink 2 frame (hex bytes) arriving at T
//   frame,T,T_CAPTURE,T_EXPOSURE_END   the next frame of the video, arriving at T
//                                      (T_CAPTURE <= T_EXPOSURE_END <= T)
//   tick,T                             a control tick of the bridge
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace quadland::onboard {

struct ReplayEvent {
  enum class Kind { kMavlink, kFrame, kTick };
  Kind kind = Kind::kTick;
  double t = 0.0;                   // [s] arrival
  double t_capture = 0.0;           // [s] frames only
  double t_exposure_end = 0.0;      // [s] frames only
  std::vector<std::uint8_t> bytes;  // MAVLink frames only
};

// Throws std::invalid_argument "PATH:LINE: what is wrong" (unreadable file, unknown kind, wrong
// field count, non-numeric or non-finite time, times out of order, bad hex, no events).
std::vector<ReplayEvent> LoadReplayEvents(const std::string& path);

}  // namespace quadland::onboard
