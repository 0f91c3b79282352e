// The image path of `quadland estimate`: decode arbitrary bytes (cv::imdecode, greyscale as
// the command does) and run the frame estimator on the image, with and without an attitude
// prior. The camera is the default calibration, scaled to the image's size so that small
// inputs reach the detector; at 640x480 it is the calibration itself.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <utility>
#include <vector>

#include "estimator/estimator.h"

namespace {

using namespace quadland;

estimator::FrameEstimator& EstimatorFor(int w, int h) {
  static const estimator::Board board =
      estimator::LoadBoard(std::string(QL_SOURCE_DIR) + "/assets/boards/default.board");
  static const CameraModel base =
      LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
  static std::map<std::pair<int, int>, std::unique_ptr<estimator::FrameEstimator>> cache;
  auto& slot = cache[{w, h}];
  if (!slot) {
    if (cache.size() > 64) {
      cache.clear();
      return EstimatorFor(w, h);
    }
    CameraModel cam = base;
    const double sx = static_cast<double>(w) / base.width;
    const double sy = static_cast<double>(h) / base.height;
    cam.width = w;
    cam.height = h;
    cam.fx *= sx;
    cam.fy *= sy;
    cam.cx = (base.cx + 0.5) * sx - 0.5;
    cam.cy = (base.cy + 0.5) * sy - 0.5;
    estimator::EstimatorConfig cfg;
    cfg.track_previous_pose = false;  // as `quadland estimate`
    cfg.prior_bias.enabled = false;
    slot = std::make_unique<estimator::FrameEstimator>(board, cam, estimator::CameraMount{}, cfg);
  }
  return *slot;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // Headers may claim any size; keep a decoded image within what a camera frame can be.
  setenv("OPENCV_IO_MAX_IMAGE_PIXELS", "4194304", 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  cv::Mat img;
  try {
    const cv::Mat buf(1, static_cast<int>(size), CV_8U, const_cast<std::uint8_t*>(data));
    img = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception&) {
    return 0;  // the command reports "cannot decode"
  }
  if (img.empty() || img.cols < 16 || img.rows < 16 || img.cols > 1024 || img.rows > 1024) {
    return 0;
  }
  estimator::FrameEstimator& est = EstimatorFor(img.cols, img.rows);
  (void)est.Process(img, std::nullopt);
  (void)est.Process(img, Euler{0.05, -0.03, 0.0});
  return 0;
}
