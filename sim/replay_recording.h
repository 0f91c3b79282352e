// What a replay of a simulated flight on the onboard program needs (issue 6, build item 4 and
// must-show b), written next to the annotated camera.mp4 of `quadland land --video`:
//
//   DIR/frames.mkv        every frame handed to the estimator, in order, exactly as it was
//                         handed (8-bit grey, FFV1 lossless through OpenCV's FFmpeg backend;
//                         checked bit-exact in tests/app/onboard_replay_test.cpp). Frames the
//                         camera dropped are not in it (the estimator never saw them).
//   DIR/frames.csv        one row per frame of frames.mkv (same order), header line first:
//       frame            0-based index in frames.mkv
//       t_capture        [s] capture time (middle of the exposure), simulated clock
//       t_deliver        [s] when the frame reached the estimator (latency included)
//       prior_roll, prior_pitch  [rad] the attitude prior given to the estimator (the
//                        autopilot's estimate at capture; quadland convention, B in G)
//       ok, markers      VBPEA succeeded (1/0), board markers detected
//       vbpea_x/y/z      [m] VBPEA body position p_G_B
//       vbpea_roll/pitch/yaw  [rad] VBPEA body attitude (Z-Y-X Euler of R_G_B)
//       best_x/y/z       [m] FrameEstimate::BestBodyPosition()
//       vbhea_x/y/z      [m] IMU-aided VBHEA body position (NaN when not ok)
//       fused_valid, fused_x/y/z, fused_yaw  the simulator's fusion state after this frame
//   DIR/calibration.yaml  the camera calibration the flight code was given (the scene's, with
//                         its calibration error applied), in the ROS/OpenCV format that
//                         estimator::LoadCameraModel reads.
//   DIR/onboard_args.txt  one line: the quadland-onboard options that replay this recording
//                         (paths relative to DIR): --camera file:frames.mkv --attitude-log
//                         frames.csv --calibration calibration.yaml --board BOARD
//                         --camera-offset X Y Z.
// NaN is written for values that do not exist (e.g. VBPEA not ok).
#pragma once

#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>

#include "common/geometry.h"
#include "estimator/camera_model.h"
#include "estimator/estimator.h"
#include "estimator/fusion.h"

namespace quadland::sim {

class ReplayRecorder {
 public:
  // Creates DIR (and parents) and its files; throws std::runtime_error when it cannot.
  // fps: the camera's nominal rate [1/s] (the container's rate; the sidecar has the real times).
  ReplayRecorder(const std::string& dir, const estimator::CameraModel& believed_camera,
                 const Vec3& p_B_C, const std::string& board_path, double fps);

  // One frame as the estimator got it (grey, the camera's size) and what came of it.
  void Write(const cv::Mat& image, double t_capture, double t_deliver, const Euler& prior,
             const estimator::FrameEstimate& estimate, const estimator::FusionState& fused);

  std::int64_t frames() const { return frames_; }

 private:
  cv::VideoWriter video_;
  std::ofstream csv_;
  std::int64_t frames_ = 0;
  std::string dir_;
};

}  // namespace quadland::sim
