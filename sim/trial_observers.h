// What a single run (`quadland land`) writes besides its result: the trace (one row per control
// step), the annotated camera video, and the replay recording. Each observer only reads the
// world and the flight stack's records.
#pragma once

#include <fstream>
#include <memory>
#include <opencv2/videoio.hpp>
#include <string>

#include "flight/flight_stack.h"
#include "sim/autopilot.h"
#include "sim/dynamics.h"

namespace quadland::sim {

// trace.csv: truth, the stack's record and the simulated autopilot's internals per control step.
// Columns: the stack's (flight/step_log.h), then the truth and the autopilot's internals, then,
// with deck_columns (a moving dock), the deck's pose in G: deck_x, deck_y, deck_z [m],
// deck_roll, deck_pitch, deck_yaw [rad], the velocity in G of the deck's point under the CM in
// D's axes deck_vx, deck_vy, deck_vz [m/s], and the flight stack's estimate of it
// (estimator/board_motion.h): board_motion_valid, board_vx, board_vy, board_vz [m/s].
class TraceWriter {
 public:
  TraceWriter(const std::string& path, bool deck_columns);  // "" = off
  bool enabled() const { return out_.is_open(); }
  void Write(const VehicleState& truth, const AutopilotOutput& autopilot,
             const flight::StepRecord& step, const DeckState& deck);
  // Closes the file; throws std::runtime_error when anything failed to reach it (a full disk).
  void Finish();

 private:
  [[noreturn]] void Fail() const;
  std::string path_;
  std::ofstream out_;
  bool deck_columns_ = false;
};

// camera.mp4: every delivered frame with the detected markers, the controller state and the
// true height drawn on.
class VideoWriter {
 public:
  VideoWriter(const std::string& path, double fps, int width, int height);  // "" = off
  bool enabled() const { return video_.isOpened(); }
  void Write(const flight::FrameEvent& frame, const estimator::FrameEstimate& estimate,
             const char* state, double z);

 private:
  cv::VideoWriter video_;
};

}  // namespace quadland::sim
