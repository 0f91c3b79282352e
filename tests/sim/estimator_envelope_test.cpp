// The estimator on images from the real renderer (OSMesa): issue 4 must-show a (small sample of
// the envelope study), b (ambiguity) and d (fusion on a rendered flight). The full tables come
// from bench/sim_estimator_study_bench.cpp (same code, tests/sim/estimator_study.h).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "estimator/fusion.h"
#include "sim/imu.h"
#include "tests/sim/estimator_study.h"

namespace quadland {
namespace {

using namespace study;

const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

class EstimatorOnRenders : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    board_ = new Board(estimator::LoadBoard(AssetBoard("default.board")));
    cam_ = new CameraModel(LoadCameraModel(kCamera));
    renderer_ = new sim::Renderer(*cam_, *board_, DockFor(*board_));
  }
  static void TearDownTestSuite() {
    delete renderer_;
    delete cam_;
    delete board_;
  }
  static Board* board_;
  static CameraModel* cam_;
  static sim::Renderer* renderer_;
};
Board* EstimatorOnRenders::board_ = nullptr;
CameraModel* EstimatorOnRenders::cam_ = nullptr;
sim::Renderer* EstimatorOnRenders::renderer_ = nullptr;

// a: 40 random envelope poses per band; the best estimator (gravity-aided VBPEA) against the
// issue's targets (p95 from a small sample, so the XY bounds carry a 1.5x allowance; the full
// 600-pose table in the note meets the targets themselves).
void EnvelopeSmallSample(const Board& board, const CameraModel& cam, sim::Renderer& renderer) {
  Rng pose_rng(21, Stream::kScene), noise_rng(21, Stream::kCamera), imu_rng(21, Stream::kImu);
  const double bands[3][2] = {{0.15, 0.5}, {0.5, 1.5}, {1.5, 3.5}};
  const double det_min[3] = {0.85, 0.99, 0.99};     // issue 4 targets 90 / 99 / 99 %
  const double z_p95[3] = {1.0, 1.0, 2.0};          // [% of height]
  const double xy_p95[3] = {0.0075, 0.0225, 0.06};  // [m]
  for (int b = 0; b < 3; ++b) {
    BandStats s;
    s.h_lo = bands[b][0];
    s.h_hi = bands[b][1];
    for (int i = 0; i < 40; ++i) {
      const Sample p = RandomPose(pose_rng, cam, bands[b][0], bands[b][1]);
      const cv::Mat img = Capture(renderer, p.T_G_C, 2.0, noise_rng);
      s.Add(Evaluate(img, p, board, cam, imu_rng));
    }
    PrintBand(s);
    EXPECT_GE(s.rate_imu(), det_min[b]) << "band " << b;
    EXPECT_LE(Quantile(s.z_pct_aided, 0.95), z_p95[b]) << "band " << b;
    EXPECT_LE(Quantile(s.xy_aided, 0.95), xy_p95[b]) << "band " << b;
    // IMU-aided VBHEA beats the thesis' roll = pitch = 0 form over a 15 deg tilt envelope.
    EXPECT_LT(Quantile(s.xy_imu, 0.5), Quantile(s.xy_thesis, 0.5)) << "band " << b;
  }
}

TEST_F(EstimatorOnRenders, EnvelopeSmallSample) { EnvelopeSmallSample(*board_, *cam_, *renderer_); }

// The AprilTag 36h11 board (the default board's layout, 8 x 8-cell tags) against the same
// targets: rendered, detected and estimated in its dictionary.
TEST_F(EstimatorOnRenders, AprilTagBoardEnvelopeSmallSample) {
  const Board tags = estimator::LoadBoard(AssetBoard("apriltag_36h11.board"));
  ASSERT_EQ(tags.dictionary.name, "DICT_APRILTAG_36h11");
  sim::Renderer renderer(*cam_, tags, DockFor(tags));
  EnvelopeSmallSample(tags, *cam_, renderer);
}

// b: straight above the board (tilt 0-3 deg) at 0.5-3 m, 200 frames: with the gravity prior the
// VBPEA solution the estimator outputs (FrameEstimate::BestBodyPose: the IPPE solution chosen
// by gravity, refined with the prior) has tilt and yaw error <= 2 deg in every frame.
TEST_F(EstimatorOnRenders, AmbiguityNeverFlips) {
  Rng rng(33, Stream::kScene), noise_rng(33, Stream::kCamera), imu_rng(33, Stream::kImu);
  const double two_deg = 2.0 * M_PI / 180.0;
  int frames = 0, flips = 0, aided_flips = 0, gravity_chosen = 0, reproj_wrong = 0;
  double worst_tilt = 0, worst_yaw = 0, worst_tilt_out = 0, worst_yaw_out = 0;
  for (int i = 0; i < 200; ++i) {
    const double h = rng.Uniform(0.5, 3.0);
    const double tilt = rng.Uniform(0.0, 3.0 * M_PI / 180.0), az = rng.Uniform(-M_PI, M_PI);
    const double yaw = rng.Uniform(-M_PI, M_PI);
    const Mat3 R_G_B =
        Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix() *
        Eigen::AngleAxisd(tilt, Vec3(std::cos(az), std::sin(az), 0)).toRotationMatrix();
    // Over the board's middle (the big markers in view at every height).
    const Vec3 p(0.06 + rng.Uniform(-0.03, 0.03), 0.05 + rng.Uniform(-0.03, 0.03), h);
    Sample s{h, EulerFromRotation(R_G_B), CameraPose(p, R_G_B)};
    const cv::Mat img = Capture(*renderer_, s.T_G_C, 2.0, noise_rng);
    estimator::EstimatorConfig cfg;
    cfg.track_previous_pose = false;
    estimator::FrameEstimator est(*board_, *cam_, estimator::CameraMount{}, cfg);
    const Euler prior{s.att.roll + imu_rng.Normal(0, 0.005), s.att.pitch + imu_rng.Normal(0, 0.005),
                      0};
    const auto e = est.Process(img, prior);
    if (!e.ok()) continue;
    ++frames;
    gravity_chosen += e.vbpea.choice == estimator::AmbiguityChoice::kGravity;
    const Mat3 R = e.vbpea.T_G_B.linear();
    const double te = std::acos(std::clamp(R.col(2).dot(R_G_B.col(2)), -1.0, 1.0));
    const double ye = std::abs(WrapAngle(EulerFromRotation(R).yaw - s.att.yaw));
    worst_tilt = std::max(worst_tilt, te);
    worst_yaw = std::max(worst_yaw, ye);
    ASSERT_TRUE(e.vbpea.aided_ok) << "frame " << i;
    const Mat3 R_aided = e.BestBodyPose().linear();
    const double te_aided = std::acos(std::clamp(R_aided.col(2).dot(R_G_B.col(2)), -1.0, 1.0));
    const double ye_aided = std::abs(WrapAngle(EulerFromRotation(R_aided).yaw - s.att.yaw));
    if (te_aided > two_deg || ye_aided > two_deg) ++aided_flips;
    worst_tilt_out = std::max(worst_tilt_out, te_aided);
    worst_yaw_out = std::max(worst_yaw_out, ye_aided);
    EXPECT_LE(te_aided, two_deg) << "frame " << i << " h " << h;
    EXPECT_LE(ye_aided, two_deg) << "frame " << i << " h " << h;
    if (te > two_deg || ye > two_deg) {
      ++flips;
      const Mat3 Ra = e.vbpea.T_G_B_aided.linear();
      if (std::getenv("QL_STUDY_VERBOSE"))
        std::printf(
            "  flip? h %.2f tilt %.2f deg: error tilt %.2f yaw %.2f deg (aided %.2f deg), "
            "rms %.2f / other %.2f px, gap %.2f deg, markers %d\n",
            h, tilt * 180 / M_PI, te * 180 / M_PI, ye * 180 / M_PI,
            std::acos(std::clamp(Ra.col(2).dot(R_G_B.col(2)), -1.0, 1.0)) * 180 / M_PI,
            e.vbpea.rms_px, e.vbpea.rms_other_px, e.vbpea.rotation_gap * 180 / M_PI,
            e.vbpea.markers_used);
    }
    // For the record: how often the reprojection error alone would have chosen wrongly.
    estimator::FrameEstimator plain(*board_, *cam_, estimator::CameraMount{}, cfg);
    const auto q = plain.Process(img, std::nullopt);
    if (q.ok() && RotationDistance(q.vbpea.T_G_B.linear(), R_G_B) > two_deg) ++reproj_wrong;
  }
  std::printf(
      "ambiguity: %d frames, %d flips, worst tilt %.2f deg, yaw %.2f deg; gravity chose "
      "%d; reprojection-only wrong in %d\n",
      frames, flips, worst_tilt * 180 / M_PI, worst_yaw * 180 / M_PI, gravity_chosen, reproj_wrong);
  std::printf(
      "estimator output (gravity-aided pose): %d of %d frames beyond 2 deg; worst tilt %.2f "
      "deg, yaw %.2f deg\n",
      aided_flips, frames, worst_tilt_out * 180 / M_PI, worst_yaw_out * 180 / M_PI);
  EXPECT_EQ(frames, 200);
  EXPECT_EQ(gravity_chosen, frames);
  // The estimator's output with an attitude prior is the gravity-aided pose: it must never flip.
  EXPECT_EQ(aided_flips, 0);
  // The vision-only pose of the gravity-chosen IPPE branch (VbpeaResult::T_G_B) is recorded
  // above ("flips"); at 2-3 m both IPPE minima lie a few degrees from the truth (tilt noise with
  // 2-4 markers; yaw stays < 0.3 deg), so only the output pose is asserted (issue 4 note).
}

// d: a rendered flight. Truth: the analytic hover of tests/estimator/fusion_test.cpp; IMU: the
// simulator's sim::Imu (RotorS defaults, turn-on biases) from the truth's rate and specific
// force; roll/pitch input: truth + 0.005 rad; camera: every 1/15 s a render, 20 % dropped,
// delivered 60 ms later, through FrameEstimator (tracking) -> fusion measurement.
struct Truth {
  Vec3 p, a;
  double yaw;
};
Truth TruthAt(double t) {
  Truth s;
  s.p = Vec3(0.3 * std::sin(0.5 * t), 0.2 * std::sin(0.7 * t + 1.0), 1.0 + 0.2 * std::sin(0.3 * t));
  s.a = Vec3(-0.075 * std::sin(0.5 * t), -0.098 * std::sin(0.7 * t + 1.0),
             -0.018 * std::sin(0.3 * t));
  s.yaw = 0.3 * std::sin(0.2 * t);
  return s;
}
Mat3 AttitudeAt(double t) {
  const Truth s = TruthAt(t);
  const Vec3 n = (s.a + Vec3(0, 0, 9.81)).normalized();
  const Vec3 m = Eigen::AngleAxisd(-s.yaw, Vec3::UnitZ()) * n;
  return RotationFromEuler({std::asin(-m.y()), std::atan2(m.x(), m.z()), s.yaw});
}

TEST_F(EstimatorOnRenders, FusionOnRenderedFlight) {
  const double duration = 16.0, dt = 0.005, frame = 1.0 / 15.0, latency = 0.06;
  const double blackout_start = 10.0, blackout_len = 2.0;
  sim::Imu imu(sim::ImuParams{}, 5);
  estimator::PoseFusion fusion;
  estimator::FrameEstimator est(*board_, *cam_, estimator::CameraMount{},
                                estimator::EstimatorConfig{});
  Rng drop(5, Stream::kFrameDrop), noise(5, Stream::kCamera), att(5, Stream::kAutopilot);
  struct Pending {
    double t_deliver;
    estimator::VisionMeasurement z;
  };
  std::vector<Pending> pending;
  double next_frame = 0, sum2 = 0, sigma_before = 0, sigma_end = 0, err_end = 0;
  int n = 0, frames = 0, good = 0;
  for (int k = 0; k * dt < duration; ++k) {
    const double t = k * dt;
    if (t + 1e-9 >= next_frame) {
      next_frame += frame;
      const bool blackout = t >= blackout_start && t < blackout_start + blackout_len;
      if (!blackout && !drop.Bernoulli(0.2)) {
        ++frames;
        const Mat3 R = AttitudeAt(t);
        const Euler e = EulerFromRotation(R);
        const cv::Mat img = Capture(*renderer_, CameraPose(TruthAt(t).p, R), 2.0, noise);
        const auto fe = est.Process(
            img, Euler{e.roll + att.Normal(0, 0.005), e.pitch + att.Normal(0, 0.005), 0});
        if (fe.ok() && fe.vbpea.aided_ok) {
          ++good;
          pending.push_back({t + latency, est.Measurement(fe, t)});
        }
      }
    }
    for (auto it = pending.begin(); it != pending.end();) {
      if (it->t_deliver <= t + 1e-9) {
        fusion.UpdateVision(it->z);
        it = pending.erase(it);
      } else {
        ++it;
      }
    }
    const Mat3 R = AttitudeAt(t);
    const Mat3 W = R.transpose() * (AttitudeAt(t + 1e-4) - AttitudeAt(t - 1e-4)) / 2e-4;
    const Vec3 w_B(W(2, 1), W(0, 2), W(1, 0));
    const Vec3 f_B = R.transpose() * (TruthAt(t).a + Vec3(0, 0, 9.81));
    const auto sample = imu.Step(t, dt, w_B, f_B);
    ASSERT_TRUE(sample.has_value());
    const Euler e = EulerFromRotation(R);
    estimator::ImuSample in;
    in.gyro_B = sample->gyro_B;
    in.accel_B = sample->accel_B;
    in.roll = e.roll + att.Normal(0, 0.005);
    in.pitch = e.pitch + att.Normal(0, 0.005);
    fusion.Predict(t, dt, in);
    const auto& st = fusion.state();
    if (!st.initialized) continue;
    const double err = (st.p_G_B - TruthAt(t + dt).p).norm();
    ASSERT_TRUE(std::isfinite(err));
    const double tn = t + dt;
    if (tn > 3.0 && (tn < blackout_start || tn > blackout_start + blackout_len + 1.0)) {
      sum2 += err * err;
      ++n;
    }
    if (std::abs(tn - blackout_start) < dt / 2) sigma_before = st.PositionSigma();
    if (tn < blackout_start + blackout_len) {
      sigma_end = st.PositionSigma();
      err_end = err;
    }
  }
  const double rms = std::sqrt(sum2 / n);
  std::printf(
      "rendered flight: %d frames rendered, %d good; fused RMS %.4f m; blackout sigma "
      "%.4f -> %.4f m, error at its end %.4f m\n",
      frames, good, rms, sigma_before, sigma_end, err_end);
  // Sanity: most frames give a pose (about 93 % with the default camera noise and blur).
  EXPECT_GE(good, frames * 90 / 100);
  EXPECT_LE(rms, 0.015);
  EXPECT_GT(sigma_end, 3 * sigma_before);
  EXPECT_LT(err_end, 3 * sigma_end);
}

}  // namespace
}  // namespace quadland
