// A recording of everything the flight computer was handed in a trial, for quadland-onboard to
// replay through the same bridge and stack (`quadland land --video` writes it to OUT/replay):
//
//   frames.mkv         every camera frame the bridge got, in order (8-bit grey, FFV1 lossless
//                      through OpenCV's FFmpeg backend)
//   events.csv         the bridge's inputs in the order it got them, one per line, times [s] on
//                      the trial's clock with 17 significant digits:
//                        mav,T,HEX              a MAVLink 2 frame from the autopilot, arriving at T
//                        frame,T,T_CAPTURE,T_EXPOSURE_END   the next frame of frames.mkv
//                        tick,T                 the bridge's control tick
//   flight.yaml        the flight configuration the trial's stack was built with (estimator,
//                      fusion, controller with the vehicle's camera mount and gear and the dock's
//                      pad, stack), every key at its value: the trial's draws included
//   calibration.yaml   the calibration the flight code was told (with the scene's calibration
//                      error), in the ROS/OpenCV format of LoadCameraModel
//   onboard_args.txt   one line: the quadland-onboard options that replay this (paths relative to
//                      the directory)
#pragma once

#include <fstream>
#include <opencv2/videoio.hpp>
#include <string>

#include "common/camera_model.h"
#include "sim/autopilot_link.h"
#include "sim/randomize.h"

namespace quadland::sim {

class ReplayRecorder : public BridgeInputObserver {
 public:
  // Creates DIR (and parents) and its files; throws std::runtime_error when it cannot.
  // fps: the camera's nominal rate [1/s] (the container's; events.csv has the real times).
  ReplayRecorder(const std::string& dir, const SampledScene& scene,
                 const flight::FlightConfig& flight, const CameraModel& believed_camera,
                 double hover_throttle, double fps);

  void OnMavlink(double t, const std::vector<std::uint8_t>& frame) override;
  void OnFrame(double t, const flight::FrameEvent& frame) override;
  void OnTick(double t) override;
  // Closes the files; throws std::runtime_error when anything failed to reach them.
  void Finish();

 private:
  void Check();
  cv::VideoWriter video_;
  std::ofstream events_;
  std::string dir_;
};

// flight.yaml's text: the flight configuration the stack was built with, every key written out
// (flight::FlightConfigSchema()), so the replay runs with the trial's drawn values.
std::string FlightYaml(const flight::FlightConfig& flight);

}  // namespace quadland::sim
