// The per-frame sidecar of a recorded flight (sim/replay_recording.h, frames.csv of
// `quadland land --video`), read by `quadland-onboard --attitude-log FILE` for a replay.
//
// A CSV file with a header line naming its columns; the columns used (others are ignored):
//   t_capture                [s] the frame's capture time (required)
//   prior_roll, prior_pitch  [rad] the autopilot's attitude at capture, quadland convention
//                            (B in G, SPEC §2) (required)
//   t_deliver                [s] when the frame reached the estimator (optional; default
//                            t_capture), >= t_capture
//   frame                    0-based frame index (optional; when present it must count 0, 1, ...)
// Row i belongs to frame i of the camera source. Times must not decrease. On the vehicle the
// same attitude comes from the autopilot's MAVLink ATTITUDE messages; the replay sends each row
// through that path (an ATTITUDE message at t_capture).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace quadland::onboard {

struct AttitudeLogRow {
  double t_capture = 0.0;  // [s]
  double t_deliver = 0.0;  // [s]
  double roll = 0.0;       // [rad]
  double pitch = 0.0;      // [rad]
};

// Throws std::invalid_argument "PATH:LINE: what is wrong" (unreadable file, missing column,
// non-numeric or non-finite value, wrong column count, times out of order, |angle| > pi/2,
// no rows).
std::vector<AttitudeLogRow> LoadAttitudeLog(const std::string& path);

}  // namespace quadland::onboard
