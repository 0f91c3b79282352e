// Camera frames for the onboard loop through cv::VideoCapture, each with a timestamp.
//
// Sources (the --camera option of quadland-onboard):
//   v4l2:DEVICE[:WIDTHxHEIGHT[@FPS]]  a V4L2 device (e.g. v4l2:/dev/video0:640x480@15); the
//                                     requested size and rate are set and then read back: a
//                                     device that gives another size is an error (the camera
//                                     calibration holds for one size only).
//   file:PATH                         a video file (camera.mp4 of `quadland land --video`).
//   images:PATTERN                    an image sequence, PATTERN with one printf integer
//                                     conversion (frames/%04d.png), numbered from the first
//                                     file that exists (0 or 1).
// Timestamps t [s]: for a device, the steady clock when the frame was grabbed (the same clock
// as SteadySeconds(), so stale-estimate checks compare like with like); for a file or an
// image sequence, frame_index / fps with fps the container's rate (or the `fps` given, which
// overrides it; an image sequence needs one), so a replay is deterministic.
// Errors: a source that will not open, an unreadable first frame, or a device that refuses
// the requested size throws CameraError with the source and the reason. The end of a video or
// sequence is not an error: Read() returns false and ended() becomes true.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <stdexcept>
#include <string>

namespace quadland::onboard {

class CameraError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CameraSpec {
  enum class Kind { kDevice, kFile, kImages };
  Kind kind = Kind::kFile;
  std::string path;  // device path, video file or image pattern
  int width = 0;     // [px] requested (device); 0 = the device's default
  int height = 0;    // [px]
  double fps = 0.0;  // [1/s] requested (device) or timestamp rate (file/images); 0 = native
  std::string text;  // as given
};

// Parses a source (see above); throws std::invalid_argument naming what is wrong.
CameraSpec ParseCameraSpec(const std::string& text);

struct CameraFrame {
  cv::Mat image;           // BGR or grey, as the source gives it
  double t = 0.0;          // [s] see the header comment
  std::int64_t index = 0;  // 0-based frame number
};

// Seconds on the monotonic clock (std::chrono::steady_clock).
double SteadySeconds();

class CameraInput {
 public:
  // Opens the source and reads its first frame; throws CameraError. spec.fps > 0 replaces the
  // timestamp rate of a file or image sequence.
  explicit CameraInput(const CameraSpec& spec);

  // Next frame; false at the end of the stream (or when the device stops delivering), and
  // from then on. Never returns an empty image with true.
  bool Read(CameraFrame* frame);

  bool ended() const { return ended_; }
  std::int64_t frames_read() const { return next_index_; }
  int width() const { return width_; }
  int height() const { return height_; }
  double fps() const { return fps_; }  // [1/s] rate used for timestamps (file/images)
  const CameraSpec& spec() const { return spec_; }
  std::string Describe() const;

 private:
  CameraSpec spec_;
  cv::VideoCapture cap_;
  cv::Mat first_;  // the frame read while opening (checked, then handed out first)
  bool have_first_ = false;
  double first_t_ = 0.0;  // [s] grab time of first_ (device)
  bool ended_ = false;
  std::int64_t next_index_ = 0;
  int width_ = 0, height_ = 0;
  double fps_ = 0.0;
};

}  // namespace quadland::onboard
