// cv::VideoCapture sources with per-frame timestamps (see camera_input.h).
#include "onboard/camera_input.h"

#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <regex>

namespace quadland::onboard {
namespace {

bool Exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

// printf-style pattern with one integer conversion ("%d", "%04d").
bool IsPattern(const std::string& p) {
  static const std::regex re("^[^%]*%0?[0-9]*d[^%]*$");
  return std::regex_match(p, re);
}

std::string Format(const std::string& pattern, int i) {
  char buf[4096];
  std::snprintf(buf, sizeof(buf), pattern.c_str(), i);
  return buf;
}

}  // namespace

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

CameraSpec ParseCameraSpec(const std::string& text) {
  CameraSpec spec;
  spec.text = text;
  auto bad = [&](const std::string& why) {
    return std::invalid_argument("camera '" + text + "': " + why);
  };
  const auto colon = text.find(':');
  if (colon == std::string::npos) {
    throw bad("expected v4l2:DEVICE[:WxH[@FPS]], file:PATH or images:PATTERN");
  }
  const std::string kind = text.substr(0, colon);
  const std::string rest = text.substr(colon + 1);
  if (rest.empty()) throw bad("empty path");
  if (kind == "file") {
    spec.kind = CameraSpec::Kind::kFile;
    spec.path = rest;
  } else if (kind == "images") {
    spec.kind = CameraSpec::Kind::kImages;
    spec.path = rest;
    if (!IsPattern(rest)) {
      throw bad(
          "an image sequence needs a pattern with one integer conversion, e.g. "
          "frames/%04d.png");
    }
  } else if (kind == "v4l2") {
    spec.kind = CameraSpec::Kind::kDevice;
    const auto c2 = rest.find(':');
    spec.path = rest.substr(0, c2);
    if (c2 != std::string::npos) {
      static const std::regex mode("^([0-9]{1,5})x([0-9]{1,5})(@([0-9]{1,3}(\\.[0-9]+)?))?$");
      std::smatch m;
      const std::string ms = rest.substr(c2 + 1);
      if (!std::regex_match(ms, m, mode)) throw bad("mode '" + ms + "' is not WIDTHxHEIGHT[@FPS]");
      spec.width = std::stoi(m[1]);
      spec.height = std::stoi(m[2]);
      if (m[4].matched) spec.fps = std::stod(m[4]);
      if (spec.width < 16 || spec.width > 8192 || spec.height < 16 || spec.height > 8192) {
        throw bad("size " + ms + " is outside 16..8192 px");
      }
      if (m[4].matched && (spec.fps <= 0.0 || spec.fps > 1000.0)) {
        throw bad("rate must be in (0, 1000] frames/s");
      }
    }
  } else {
    throw bad("unknown source kind '" + kind + "' (v4l2, file or images)");
  }
  return spec;
}

CameraInput::CameraInput(const CameraSpec& spec) : spec_(spec) {
  const std::string who = "camera '" + spec.text + "'";
  switch (spec.kind) {
    case CameraSpec::Kind::kDevice: {
      if (!Exists(spec.path)) throw CameraError(who + ": no such device " + spec.path);
      if (!cap_.open(spec.path, cv::CAP_V4L2)) {
        throw CameraError(who + ": cannot open " + spec.path +
                          " as a V4L2 capture device (busy, no permission, or not a camera)");
      }
      if (spec.width > 0) {
        cap_.set(cv::CAP_PROP_FRAME_WIDTH, spec.width);
        cap_.set(cv::CAP_PROP_FRAME_HEIGHT, spec.height);
      }
      if (spec.fps > 0) cap_.set(cv::CAP_PROP_FPS, spec.fps);
      break;
    }
    case CameraSpec::Kind::kFile:
      if (!Exists(spec.path)) throw CameraError(who + ": no such file " + spec.path);
      if (!cap_.open(spec.path, cv::CAP_ANY)) {
        throw CameraError(who + ": cannot open " + spec.path +
                          " as a video (unknown format or codec)");
      }
      break;
    case CameraSpec::Kind::kImages: {
      int first = -1;
      for (int i : {0, 1}) {
        if (Exists(Format(spec.path, i))) {
          first = i;
          break;
        }
      }
      if (first < 0) {
        throw CameraError(who + ": neither " + Format(spec.path, 0) + " nor " +
                          Format(spec.path, 1) + " exists");
      }
      if (spec.fps <= 0) {
        throw CameraError(who + ": an image sequence has no frame rate of its own; give one");
      }
      if (!cap_.open(spec.path, cv::CAP_IMAGES)) {
        throw CameraError(who + ": cannot open the image sequence " + spec.path);
      }
      break;
    }
  }
  // Read the first frame now, so that a source that opens but delivers nothing is an error
  // here and not a silent end later.
  if (!cap_.read(first_) || first_.empty()) {
    throw CameraError(who + ": opened, but the first frame cannot be read");
  }
  first_t_ = SteadySeconds();
  have_first_ = true;
  width_ = first_.cols;
  height_ = first_.rows;
  if (spec.kind == CameraSpec::Kind::kDevice && spec.width > 0 &&
      (width_ != spec.width || height_ != spec.height)) {
    throw CameraError(who + ": the device gives " + std::to_string(width_) + "x" +
                      std::to_string(height_) + " instead of the requested " +
                      std::to_string(spec.width) + "x" + std::to_string(spec.height));
  }
  if (spec.kind != CameraSpec::Kind::kDevice) {
    fps_ = spec.fps > 0 ? spec.fps : cap_.get(cv::CAP_PROP_FPS);
    if (!(fps_ > 0.0 && fps_ <= 1000.0)) {
      throw CameraError(who + ": the video gives no usable frame rate; give one");
    }
  } else {
    fps_ = cap_.get(cv::CAP_PROP_FPS);
  }
}

bool CameraInput::Read(CameraFrame* frame) {
  if (ended_) return false;
  cv::Mat img;
  double t_grab;
  if (have_first_) {
    t_grab = first_t_;
    img = first_;
    first_ = cv::Mat();
    have_first_ = false;
  } else if (!cap_.read(img) || img.empty()) {
    ended_ = true;
    return false;
  } else {
    t_grab = SteadySeconds();
  }
  frame->image = img;
  frame->index = next_index_++;
  frame->t =
      spec_.kind == CameraSpec::Kind::kDevice ? t_grab : static_cast<double>(frame->index) / fps_;
  return true;
}

std::string CameraInput::Describe() const {
  char buf[128];
  std::snprintf(buf, sizeof(buf), " (%dx%d, %.3g frames/s)", width_, height_, fps_);
  return spec_.text + buf;
}

}  // namespace quadland::onboard
