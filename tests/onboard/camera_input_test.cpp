// Camera sources: specifications, a camera that will not open, a video that ends, an image
// sequence with timestamps.
#include "onboard/camera_input.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "tests/onboard/onboard_test_util.h"

namespace quadland::onboard {
namespace {

namespace fs = std::filesystem;

std::string Tmp(const std::string& name) {
  const std::string d = std::string(QL_BINARY_DIR) + "/onboard_test_tmp";
  fs::create_directories(d);
  return d + "/" + name;
}

TEST(CameraSpecTest, ParsesAndRejects) {
  CameraSpec s = ParseCameraSpec("v4l2:/dev/video0:640x480@15");
  EXPECT_EQ(s.kind, CameraSpec::Kind::kDevice);
  EXPECT_EQ(s.path, "/dev/video0");
  EXPECT_EQ(s.width, 640);
  EXPECT_EQ(s.height, 480);
  EXPECT_EQ(s.fps, 15.0);
  s = ParseCameraSpec("v4l2:/dev/video2");
  EXPECT_EQ(s.width, 0);
  s = ParseCameraSpec("file:out/camera.mp4");
  EXPECT_EQ(s.kind, CameraSpec::Kind::kFile);
  s = ParseCameraSpec("images:frames/%04d.png");
  EXPECT_EQ(s.kind, CameraSpec::Kind::kImages);
  for (const char* bad :
       {"", "camera.mp4", "file:", "v4l2:/dev/video0:640", "v4l2:/dev/v:8x8",
        "v4l2:/dev/v:640x480@0", "images:frames.png", "images:%d%d.png", "rtsp:x"}) {
    EXPECT_THROW(ParseCameraSpec(bad), std::invalid_argument) << bad;
  }
}

TEST(CameraInputTest, ACameraThatWillNotOpenIsAClearError) {
  auto expect_error = [](const std::string& spec, const std::string& words) {
    try {
      CameraInput c(ParseCameraSpec(spec));
      ADD_FAILURE() << spec << " opened";
    } catch (const CameraError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(spec), std::string::npos) << e.what();
    }
  };
  expect_error("v4l2:/dev/video-none", "no such device");
  expect_error("v4l2:/dev/null", "cannot open");  // exists, but not a capture device
  expect_error("file:/no/such/video.avi", "no such file");
  const std::string junk = Tmp("junk.avi");
  std::ofstream(junk) << "this is not a video";
  expect_error("file:" + junk, junk);
  expect_error("images:" + Tmp("none_%03d.png"), "exists");
}

TEST(CameraInputTest, AVideoEndsCleanlyWithTimestamps) {
  const std::string video = Tmp("short.avi");
  ASSERT_TRUE(testing::WriteBoardVideo(video, 3, 15.0));
  CameraInput cam(ParseCameraSpec("file:" + video));
  EXPECT_EQ(cam.width(), 640);
  EXPECT_EQ(cam.height(), 480);
  EXPECT_NEAR(cam.fps(), 15.0, 1e-9);
  CameraFrame f;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(cam.Read(&f)) << i;
    EXPECT_FALSE(f.image.empty());
    EXPECT_EQ(f.index, i);
    EXPECT_NEAR(f.t, i / 15.0, 1e-12);
  }
  EXPECT_FALSE(cam.Read(&f));
  EXPECT_TRUE(cam.ended());
  EXPECT_FALSE(cam.Read(&f));  // and stays ended
  EXPECT_EQ(cam.frames_read(), 3);
}

TEST(CameraInputTest, ImageSequenceNeedsARateAndGivesItsTimestamps) {
  const std::string pattern = Tmp("seq_%03d.png");
  for (int i = 1; i <= 4; ++i) {
    char name[512];
    std::snprintf(name, sizeof(name), pattern.c_str(), i);
    cv::imwrite(name, cv::Mat(480, 640, CV_8UC1, cv::Scalar(10 * i)));
  }
  EXPECT_THROW(CameraInput(ParseCameraSpec("images:" + pattern)), CameraError);  // no rate
  CameraSpec spec = ParseCameraSpec("images:" + pattern);
  spec.fps = 10.0;
  CameraInput cam(spec);
  CameraFrame f;
  int n = 0;
  while (cam.Read(&f)) {
    EXPECT_NEAR(f.t, n * 0.1, 1e-12);
    EXPECT_EQ(f.image.at<cv::Vec3b>(0, 0)[0], 10 * (n + 1));  // numbered from 1, in order
    ++n;
  }
  EXPECT_EQ(n, 4);
}

}  // namespace
}  // namespace quadland::onboard
