#include "common/camera_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <string>

#include "common/config.h"
#include "common/rng.h"
#include "common/schema.h"

namespace quadland::estimator {
namespace {

const std::string kBad = std::string(QL_SOURCE_DIR) + "/tests/estimator/bad_input/";
const std::string kDefault = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

TEST(CameraModel, DefaultCalibration) {
  const CameraModel cam = LoadCameraModel(kDefault);
  EXPECT_EQ(cam.width, 640);
  EXPECT_EQ(cam.height, 480);
  EXPECT_DOUBLE_EQ(cam.fx, 772.5);
  EXPECT_DOUBLE_EQ(cam.fy, 772.5);
  EXPECT_DOUBLE_EQ(cam.cx, 319.5);
  EXPECT_DOUBLE_EQ(cam.cy, 239.5);
  EXPECT_LT(cam.dist[0], 0.0);  // barrel
  EXPECT_EQ(cam.name, "quickcam_messenger");
  // ~45 degrees horizontal angle of view (SPEC §3.2).
  EXPECT_NEAR(2.0 * std::atan(cam.width / 2.0 / cam.fx) * 180.0 / M_PI, 45.0, 0.5);
}

TEST(CameraModel, ProjectAgreesWithOpenCvAndUndistortInvertsIt) {
  CameraModel cam = LoadCameraModel(kDefault);
  cv::Mat K(3, 3, CV_64F), D(1, 5, CV_64F);
  const Eigen::Matrix3d k = cam.K();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = k(r, c);
  for (int i = 0; i < 5; ++i) D.at<double>(0, i) = cam.dist[i];
  Rng rng(7, Stream::kEstimator);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < 200; ++i) {
    pts.emplace_back(rng.Uniform(-0.4, 0.4), rng.Uniform(-0.3, 0.3), rng.Uniform(0.5, 2.0));
  }
  std::vector<cv::Point2d> ocv;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, ocv);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d px = cam.Project(Vec3(pts[i].x, pts[i].y, pts[i].z));
    EXPECT_NEAR(px.x(), ocv[i].x, 1e-9);
    EXPECT_NEAR(px.y(), ocv[i].y, 1e-9);
    const Eigen::Vector2d xu = cam.Undistort(px);
    EXPECT_NEAR(xu.x(), pts[i].x / pts[i].z, 1e-12);
    EXPECT_NEAR(xu.y(), pts[i].y / pts[i].z, 1e-12);
  }
}

struct BadCase {
  const char* file;
  int line;
  const char* key;
  const char* words;
};

class BadCamera : public testing::TestWithParam<BadCase> {};

TEST_P(BadCamera, ConfigErrorWithFileAndLine) {
  const BadCase& c = GetParam();
  const std::string path = kBad + c.file;
  try {
    LoadCameraModel(path);
    FAIL() << c.file << " accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), c.line) << e.what();
    EXPECT_EQ(e.key(), c.key) << e.what();
    EXPECT_NE(e.rule().find(c.words), std::string::npos) << e.what();
  }
}

// Random valid calibrations: the principal point inside the image and a mild distortion that
// stays invertible (the table's rules), every other number anywhere in its range.
CameraModel RandomCalibration(Rng& rng) {
  CameraModel c;
  c.width = 16 + static_cast<int>(rng.Uniform() * 4000);
  c.height = 16 + static_cast<int>(rng.Uniform() * 3000);
  c.fx = rng.Uniform(50.0, 5000.0);
  c.fy = rng.Uniform(50.0, 5000.0);
  c.cx = rng.Uniform(-0.49, c.width - 0.51);
  c.cy = rng.Uniform(-0.49, c.height - 0.51);
  // s r < 0.71 at every pixel, r the normalised radius.
  const double s = 0.5 * std::min({1.0, c.fx / c.width, c.fy / c.height});
  c.dist = {rng.Uniform(-0.1, 0.1) * s * s, rng.Uniform(-0.05, 0.05) * std::pow(s, 4),
            rng.Uniform(-1e-3, 1e-3) * s, rng.Uniform(-1e-3, 1e-3) * s,
            rng.Uniform(-0.01, 0.01) * std::pow(s, 6)};
  c.name = rng.Uniform() < 0.5 ? "" : "cam" + std::to_string(static_cast<int>(rng.Uniform() * 99));
  return c;
}

TEST(CameraModel, CalibrationDumpParsesBack) {
  const auto& schema = CameraCalibrationSchema();
  Rng rng(7, Stream::kScene);
  std::vector<CameraModel> samples = {LoadCameraModel(kDefault)};
  for (int i = 0; i < 200; ++i) samples.push_back(RandomCalibration(rng));
  for (const CameraModel& c : samples) {
    const std::string text = config::EmitYaml(schema.Dump(c));
    ASSERT_EQ(schema.Check(c).key, "") << schema.Check(c).rule << "\n" << text;
    config::Map m(config::ParseYaml(text, "cal.yaml"), "cal.yaml", "");
    CameraModel back;
    ASSERT_NO_THROW(back = ParseCameraModel(m)) << text;
    EXPECT_TRUE(schema.Equal(back, c)) << text;
    EXPECT_EQ(config::EmitYaml(schema.Dump(back)), text);
  }
}

TEST(CameraModel, TableRulesHoldForValuesSetInCode) {
  CameraModel c = LoadCameraModel(kDefault);
  c.cx = c.width + 10.0;
  try {
    CameraCalibrationSchema().Validate(c);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'camera_matrix': principal point"), std::string::npos)
        << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Files, BadCamera,
    testing::Values(
        BadCase{"camera_missing_matrix.yaml", 1, "camera_matrix", "required key is missing"},
        BadCase{"camera_wrong_dims.yaml", 4, "camera_matrix.rows", "must be a 3x3 matrix"},
        BadCase{"camera_wrong_count.yaml", 6, "camera_matrix.data", "must have 9 numbers"},
        BadCase{"camera_focal_zero.yaml", 4, "camera_matrix", "must be > 0"},
        BadCase{"camera_focal_negative.yaml", 4, "camera_matrix", "must be > 0"},
        BadCase{"camera_dist_dims.yaml", 9, "distortion_coefficients.rows", "1x5"},
        BadCase{"camera_model_name.yaml", 7, "distortion_model", "plumb_bob"},
        BadCase{"camera_folding.yaml", 9, "distortion_coefficients", "not invertible"},
        BadCase{"camera_syntax.yaml", 3, "", "YAML syntax error"}));

}  // namespace
}  // namespace quadland::estimator
