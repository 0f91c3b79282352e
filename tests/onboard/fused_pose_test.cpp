// Issue 6 (onboard fusion) / issue 4 build item 4: on the vehicle the controller gets the pose
// of estimator::PoseFusion, fed as the simulator's trial runner feeds it (sim/trial.cpp):
// Predict with the IMU samples (here MAVLink HIGHRES_IMU with ATTITUDE's roll/pitch),
// UpdateVision with FrameEstimator::Measurement(estimate, t_capture). A reference PoseFusion
// fed the same numbers directly must agree with what the controller saw, and a pose that only
// coasts on the IMU after the camera lost the board is never commanded on (issue 6 f).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "estimator/estimator.h"
#include "estimator/fusion.h"
#include "onboard/flight_loop.h"
#include "onboard/frames.h"
#include "onboard/pipeline.h"
#include "tests/onboard/onboard_test_util.h"

namespace quadland::onboard {
namespace {

class RecordingCommand : public CommandSource {
 public:
  std::vector<OnboardEstimate> seen;
  ControlOutput Step(double, double, const OnboardEstimate& est) override {
    seen.push_back(est);
    ControlOutput c;
    c.trpy = controller::Trpy{9.81, 0.0, 0.0, 0.0};
    return c;
  }
};

estimator::FrameEstimator MakeEstimator() {
  return estimator::FrameEstimator(estimator::LoadBoard(testing::BoardFile()),
                                   estimator::LoadCameraModel(testing::CalibrationFile()),
                                   estimator::CameraMount{}, estimator::EstimatorConfig{});
}

cv::Mat Frame(int i) {
  static const estimator::Board board = estimator::LoadBoard(testing::BoardFile());
  static const estimator::CameraModel cam = estimator::LoadCameraModel(testing::CalibrationFile());
  estimator::testing::SyntheticViewOptions o;
  o.supersample = 2;
  o.distort = true;
  o.noise_sigma = 1.0;
  o.seed = static_cast<std::uint64_t>(i + 1);
  return estimator::testing::RenderSyntheticView(board, cam, testing::HoverCameraPose(i), o);
}

int CountTargets(const std::vector<std::vector<std::uint8_t>>& out) {
  mavlink::Parser p;
  int n = 0;
  for (const auto& b : out) {
    for (const auto& f : p.Push(b)) n += f.message_id == mavlink::SetAttitudeTarget::kId;
  }
  return n;
}

constexpr double kG = 9.81;

TEST(FusedPose, TheControllerGetsTheTrialRunnersFusion) {
  estimator::FrameEstimator est = MakeEstimator();
  estimator::FrameEstimator ref_est = MakeEstimator();
  const FusedPoseParams fp;
  FusedPoseSource source(&est, fp);
  RecordingCommand cmd;
  mavlink::Encoder enc(1, 191);
  FlightLoopParams lp;
  FlightLoop loop(lp, &source, &cmd, &enc, 0.0);
  estimator::PoseFusion ref(fp.imu);  // fed like sim/trial.cpp, without MAVLink
  estimator::AttitudeFilter ref_filter(ref_est.config().attitude_filter);

  mavlink::Encoder ap(1, 1);
  mavlink::Parser parser;
  auto deliver = [&](double t, const std::vector<std::uint8_t>& bytes) {
    for (const auto& f : parser.Push(bytes)) loop.OnMavlink(t, f);
  };
  // Autopilot attitude of the hover poses (testing::HoverCameraPose: roll 0.01, pitch -0.015,
  // yaw rate 0.15 rad/s, constant velocity) and an IMU that agrees with them, with a small
  // oscillating forward acceleration.
  const double roll = 0.01, pitch = -0.015;
  const Euler ned = SwapNedNwu(Euler{roll, pitch, 0.0});
  std::optional<double> ref_last_imu;
  const int n_frames = 14;
  const double frame_period = 1.0 / 15.0, imu_period = 0.01;
  int frame = 0, fused_differs = 0, commands = 0;
  double t_last_frame = 0.0;
  // Frames 0..n_frames-1 show the board; after that the camera sees nothing (grey frames)
  // while ATTITUDE and HIGHRES_IMU keep coming.
  const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(90));
  for (int k = 1; k <= 250; ++k) {
    const double t = k * imu_period;
    // ATTITUDE at 50 Hz, HIGHRES_IMU at 100 Hz.
    if (k % 2 == 0) {
      mavlink::Attitude a;
      a.time_boot_ms = static_cast<std::uint32_t>(t * 1000);
      a.roll = static_cast<float>(ned.roll);
      a.pitch = static_cast<float>(ned.pitch);
      deliver(t, ap.Encode(a));
    }
    mavlink::HighresImu imu;
    imu.time_usec = static_cast<std::uint64_t>(t * 1e6);
    static const Vec3 f_hover =
        RotationFromEuler(Euler{roll, pitch, 0.0}).transpose() * Vec3(0, 0, kG);
    const Vec3 f_flu = f_hover + Vec3(0.02 * std::sin(3 * t), 0.0, 0.0);  // [m/s^2]
    const Vec3 f_frd = FrdToFlu(f_flu);
    imu.xacc = static_cast<float>(f_frd.x());
    imu.yacc = static_cast<float>(f_frd.y());
    imu.zacc = static_cast<float>(f_frd.z());
    imu.zgyro = -0.15f;  // FRD: +0.15 rad/s about FLU z
    imu.fields_updated = 0x3F;
    deliver(t, ap.Encode(imu));
    // The reference: the same sample as the trial runner hands it to PoseFusion::Predict.
    if (const auto prior = loop.AttitudePrior(t)) {
      estimator::ImuSample in;
      in.accel_B = FrdToFlu(Vec3(imu.xacc, imu.yacc, imu.zacc));
      in.gyro_B = FrdToFlu(Vec3(imu.xgyro, imu.ygyro, imu.zgyro));
      // Through the gyro filter, less the estimator's prior-bias estimate, as sim/trial.cpp.
      ref_filter.Step(ref_last_imu ? t - *ref_last_imu : 0.0,
                      FrdToFlu(Vec3(imu.xgyro, imu.ygyro, imu.zgyro)), *prior);
      const Euler att = ref_est.CorrectedAttitude(ref_filter.attitude());
      in.roll = att.roll;
      in.pitch = att.pitch;
      if (ref_last_imu) ref.Predict(t, t - *ref_last_imu, in);
      ref_last_imu = t;
    }
    if (t + 1e-9 < (frame + 1) * frame_period) continue;
    // A camera frame captured now.
    const cv::Mat image = frame < n_frames ? Frame(frame) : blank;
    ++frame;
    loop.OnFrame(t, image);
    std::optional<Euler> ref_prior = loop.AttitudePrior(t);
    if (ref_prior && ref_filter.initialized()) ref_prior = ref_filter.attitude();
    const auto e = ref_est.Process(image, ref_prior);
    if (e.ok()) ref.UpdateVision(ref_est.Measurement(e, t));
    const std::size_t seen_before = cmd.seen.size();
    const int targets = CountTargets(loop.Tick(t));
    if (frame <= n_frames) {
      t_last_frame = t;
      ASSERT_TRUE(e.ok()) << "frame " << frame - 1;
      ASSERT_EQ(targets, 1) << "frame " << frame - 1;
      ASSERT_EQ(cmd.seen.size(), seen_before + 1);
      const OnboardEstimate& got = cmd.seen.back();
      const estimator::FusionState& want = ref.state();
      EXPECT_TRUE(got.fused);
      EXPECT_TRUE(got.pose.valid);
      EXPECT_TRUE(got.pose.has_velocity);
      EXPECT_LT((got.pose.p_G_B - want.p_G_B).norm(), 1e-9) << "frame " << frame - 1;
      EXPECT_LT((got.pose.v_G_B - want.v_G).norm(), 1e-9) << "frame " << frame - 1;
      EXPECT_NEAR(got.pose.yaw, want.yaw, 1e-9);
      // The autopilot's attitude less the estimator's prior-bias estimate at the last IMU
      // sample (a few mrad here).
      EXPECT_NEAR(got.pose.roll, want.roll, 1e-6);
      EXPECT_NEAR(got.pose.pitch, want.pitch, 1e-6);
      EXPECT_LT(std::abs(got.pose.roll - roll) + std::abs(got.pose.pitch - pitch), 0.01);
      EXPECT_DOUBLE_EQ(got.t_vision, t);
      // It is the fused pose, not the frame's own.
      if ((got.pose.p_G_B - e.BestBodyPosition()).norm() > 1e-6) ++fused_differs;
      commands += targets;
    } else {
      // The board is gone: the fused pose still coasts on the IMU (valid, pose.t now), but
      // its last camera measurement ages; past stale_after nothing is commanded.
      EXPECT_TRUE(loop.estimate().pose.valid);
      EXPECT_DOUBLE_EQ(loop.estimate().pose.t, t);
      if (t - t_last_frame > lp.stale_after) {
        EXPECT_EQ(targets, 0) << "command on a pose " << t - t_last_frame
                              << " s after its last camera measurement";
      }
    }
  }
  EXPECT_EQ(commands, n_frames);
  EXPECT_GE(fused_differs, n_frames / 2);
  EXPECT_EQ(source.mode(), FusedPoseSource::Mode::kImu);
  // The fusion's velocity comes from the accelerometer and the camera: not zero.
  EXPECT_GT(ref.state().v_G.norm(), 1e-3);
  // Between frames the ticks give the IMU-predicted pose, newer than the last frame.
  EXPECT_GT(loop.stats().inertial_samples, 300u);
  EXPECT_GT(loop.stats().stale_ticks, 0u);
}

TEST(FusedPose, WithoutInertialInputThePoseIsTheFramesOwn) {
  estimator::FrameEstimator est = MakeEstimator();
  FusedPoseSource source(&est, FusedPoseParams{});
  const OnboardEstimate e = source.Update(0.5, Frame(0), std::nullopt);
  ASSERT_TRUE(e.pose.valid);
  EXPECT_FALSE(e.fused);
  EXPECT_LT((e.pose.p_G_B - source.last().BestBodyPosition()).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(e.t_vision, 0.5);
}

TEST(FusedPose, AttitudeOnlyStreamsPredictAndHighresImuTakesOver) {
  estimator::FrameEstimator est = MakeEstimator();
  FusedPoseSource source(&est, FusedPoseParams{});
  InertialSample att;
  att.has_attitude = true;
  att.roll = 0.01;
  att.pitch = -0.015;
  EXPECT_TRUE(source.OnInertial(0.00, att));
  EXPECT_TRUE(source.OnInertial(0.05, att));
  EXPECT_EQ(source.mode(), FusedPoseSource::Mode::kAttitudeOnly);
  const OnboardEstimate e = source.Update(0.06, Frame(0), Euler{0.01, -0.015, 0.0});
  EXPECT_TRUE(e.fused);
  EXPECT_TRUE(e.pose.valid);
  EXPECT_EQ(source.last_status(), estimator::UpdateStatus::kInitialized);
  // Attitude-only prediction is constant-velocity: level flight, no drift from the
  // (unknown) acceleration.
  auto coasted = source.OnInertial(0.10, att);
  ASSERT_TRUE(coasted);
  EXPECT_LT((coasted->pose.p_G_B - e.pose.p_G_B).norm(), 1e-6);
  // HIGHRES_IMU arrives: it becomes the prediction input (the fusion restarts), and ATTITUDE
  // alone no longer predicts while it flows.
  InertialSample imu = att;
  imu.has_imu = true;
  imu.accel_B = Vec3(0, 0, kG);
  const int resets = source.resets();
  EXPECT_TRUE(source.OnInertial(0.11, imu));
  EXPECT_EQ(source.mode(), FusedPoseSource::Mode::kImu);
  EXPECT_EQ(source.resets(), resets + 1);
  EXPECT_FALSE(source.OnInertial(0.12, att));
  // A gap in the inertial input: the next frame is the frame's own pose again.
  const OnboardEstimate late = source.Update(1.0, Frame(1), std::nullopt);
  EXPECT_FALSE(late.fused);
  EXPECT_TRUE(late.pose.valid);
}

}  // namespace
}  // namespace quadland::onboard
