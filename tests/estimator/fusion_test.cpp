// Pose fusion (estimator/fusion.h), flight-library test: no simulator. The flight is an
// analytic trajectory; the IMU samples are its exact specific force and body rates plus the
// RotorS-default noise, a constant accelerometer bias and a slowly varying roll/pitch input
// error (0.005 rad); vision is the lighter measurement model documented here: the true body
// position and yaw plus Gaussian noise of the size the envelope study measured for IMU-aided
// VBHEA (sigma_xy = 1 mm + 4 mm/m * h, sigma_z = 1 mm + 4 mm/m * h, yaw 0.01 rad), at 15 fps,
// 60 ms latency, 20 % of the frames dropped. The rendered version of this flight (renderer +
// detector + VBPEA/VBHEA) is tests/sim/estimator_envelope_test.cpp (FusionOnRenderedFlight).
#include "estimator/fusion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "common/rng.h"

namespace quadland::estimator {
namespace {

constexpr double kG = 9.81;

struct Truth {
  Vec3 p, v, a;
  double yaw;
};

// A hover over the board with lateral and vertical motion [m, s].
Truth TruthAt(double t) {
  Truth s;
  s.p = Vec3(0.3 * std::sin(0.5 * t), 0.2 * std::sin(0.7 * t + 1.0), 1.0 + 0.2 * std::sin(0.3 * t));
  s.v = Vec3(0.15 * std::cos(0.5 * t), 0.14 * std::cos(0.7 * t + 1.0), 0.06 * std::cos(0.3 * t));
  s.a = Vec3(-0.075 * std::sin(0.5 * t), -0.098 * std::sin(0.7 * t + 1.0),
             -0.018 * std::sin(0.3 * t));
  s.yaw = 0.3 * std::sin(0.2 * t);
  return s;
}

// Attitude whose thrust axis produces the truth acceleration.
Mat3 AttitudeAt(double t) {
  const Truth s = TruthAt(t);
  const Vec3 n = (s.a + Vec3(0, 0, kG)).normalized();
  // Rz(yaw)^T n = Ry(pitch) Rx(roll) e_z = (cos(roll) sin(pitch), -sin(roll), cos(roll)
  // cos(pitch)).
  const Vec3 m = Eigen::AngleAxisd(-s.yaw, Vec3::UnitZ()) * n;
  const double roll = std::asin(-m.y());
  const double pitch = std::atan2(m.x(), m.z());
  return RotationFromEuler({roll, pitch, s.yaw});
}

struct FlightRun {
  double rms = 0.0;      // [m] position error RMS after the first 2 s
  double max_err = 0.0;  // [m]
  double sigma_before = 0.0, sigma_end_blackout = 0.0;  // [m]
  double err_end_blackout = 0.0;                        // [m]
  bool sigma_monotonic = true;
  int accepted = 0, rejected = 0, yaw_rejected = 0, resets = 0;
  Vec3 final_bias = Vec3::Zero();
  double final_gyro_bias_z = 0.0;  // [rad/s]
  double max_yaw_err = 0.0;        // [rad] after the first 5 s
};

FlightRun Fly(double duration, double drop_rate, double latency, double blackout_start,
              double blackout_len, std::uint64_t seed, bool outliers = false,
              bool stamp_at_arrival = false, double gyro_bias_z = 0.0) {
  FusionConfig cfg;
  PoseFusion f(cfg);
  Rng imu_rng(seed, Stream::kImu), cam_rng(seed, Stream::kCamera),
      drop_rng(seed, Stream::kFrameDrop), att_rng(seed, Stream::kAutopilot);
  const double dt = 0.005;  // 200 Hz IMU
  const double frame = 1.0 / 15.0;
  const Vec3 bias(0.05, -0.03, 0.02);  // [m/s^2] in B
  Vec3 tilt_err = Vec3::Zero();        // Gauss–Markov roll/pitch input error
  struct Pending {
    double t_deliver;
    VisionMeasurement z;
  };
  std::vector<Pending> pending;
  double next_frame = 0.0;
  FlightRun r;
  double sum2 = 0.0;
  int n = 0;
  double last_sigma = -1.0;
  const int steps = static_cast<int>(duration / dt);
  for (int k = 0; k < steps; ++k) {
    const double t = k * dt;
    // Camera frames captured at t, delivered after the latency.
    if (t + 1e-9 >= next_frame) {
      next_frame += frame;
      const bool blackout = t >= blackout_start && t < blackout_start + blackout_len;
      if (!blackout && !drop_rng.Bernoulli(drop_rate)) {
        const Truth s = TruthAt(t);
        const double h = s.p.z();
        VisionMeasurement z;
        z.t_capture = t;
        const double sxy = 0.001 + 0.004 * h, sz = 0.001 + 0.004 * h, syaw = 0.01;
        z.p_G_B = s.p + Vec3(cam_rng.Normal(0, sxy), cam_rng.Normal(0, sxy), cam_rng.Normal(0, sz));
        z.yaw = s.yaw + cam_rng.Normal(0, syaw);
        if (outliers && cam_rng.Bernoulli(0.05)) z.p_G_B += Vec3(0.3, -0.2, 0.1);
        z.covariance = Eigen::Vector4d(sxy * sxy, sxy * sxy, sz * sz, syaw * syaw).asDiagonal();
        if (stamp_at_arrival) z.t_capture = t + latency;
        pending.push_back({t + latency, z});
      }
    }
    for (auto it = pending.begin(); it != pending.end();) {
      if (it->t_deliver <= t + 1e-9) {
        const UpdateStatus st = f.UpdateVision(it->z);
        if (st == UpdateStatus::kAccepted) ++r.accepted;
        if (st == UpdateStatus::kRejected) ++r.rejected;
        if (st == UpdateStatus::kReset) ++r.resets;
        if (f.last_update().yaw == UpdateStatus::kRejected) ++r.yaw_rejected;
        it = pending.erase(it);
      } else {
        ++it;
      }
    }
    // IMU sample at t.
    const Truth s = TruthAt(t);
    const Mat3 R = AttitudeAt(t);
    const Mat3 R2 = AttitudeAt(t + 1e-4), R0 = AttitudeAt(t - 1e-4);
    const Mat3 Rdot = (R2 - R0) / 2e-4;
    const Mat3 W = R.transpose() * Rdot;  // [w]x in B
    ImuSample imu;
    imu.gyro_B = Vec3(W(2, 1), W(0, 2), W(1, 0));
    imu.accel_B = R.transpose() * (s.a + Vec3(0, 0, kG)) + bias;
    imu.gyro_B.z() += gyro_bias_z;
    for (int i = 0; i < 3; ++i) {
      imu.gyro_B(i) += imu_rng.Normal(0, cfg.gyro_noise_density / std::sqrt(dt));
      imu.accel_B(i) += imu_rng.Normal(0, cfg.accel_noise_density / std::sqrt(dt));
    }
    const double phi = std::exp(-dt / 1.0);
    for (int i = 0; i < 2; ++i) {
      tilt_err(i) = phi * tilt_err(i) + std::sqrt(1 - phi * phi) * att_rng.Normal(0, 0.005);
    }
    const Euler e = EulerFromRotation(R);
    imu.roll = e.roll + tilt_err(0);
    imu.pitch = e.pitch + tilt_err(1);
    f.Predict(t, dt, imu);

    const FusionState& st = f.state();
    if (!st.initialized) continue;
    const double err = (st.p_G_B - TruthAt(t + dt).p).norm();
    EXPECT_TRUE(std::isfinite(err));
    const double tn = t + dt;
    if (tn > 5.0) {
      r.max_yaw_err = std::max(r.max_yaw_err, std::abs(WrapAngle(st.yaw - TruthAt(tn).yaw)));
    }
    if (tn > 2.0) {
      sum2 += err * err;
      ++n;
      r.max_err = std::max(r.max_err, err);
    }
    if (blackout_len > 0) {
      if (std::abs(tn - blackout_start) < dt / 2) r.sigma_before = st.PositionSigma();
      // Inside the blackout (after the last pre-blackout frame has arrived) sigma must grow.
      if (tn > blackout_start + latency + dt && tn < blackout_start + blackout_len) {
        if (last_sigma > 0 && st.PositionSigma() < last_sigma) r.sigma_monotonic = false;
        last_sigma = st.PositionSigma();
        r.sigma_end_blackout = st.PositionSigma();
        r.err_end_blackout = err;
      }
    }
  }
  r.rms = std::sqrt(sum2 / std::max(1, n));
  r.final_bias = f.state().accel_bias_B;
  r.final_gyro_bias_z = f.state().gyro_bias_z;
  return r;
}

TEST(Fusion, DroppedFramesAndLatencyKeepCentimetreAccuracy) {
  const FlightRun r = Fly(40.0, 0.2, 0.060, 1e9, 0.0, 7);
  EXPECT_LE(r.rms, 0.015) << "fused position RMS [m]";
  EXPECT_LE(r.max_err, 0.05);
  EXPECT_GT(r.accepted, 350);  // ~ 40 s * 15 fps * 0.8
  EXPECT_EQ(r.rejected, 0);
  std::printf("fusion (light model): RMS %.4f m, max %.4f m, accepted %d\n", r.rms, r.max_err,
              r.accepted);
}

TEST(Fusion, BlackoutCoastsAndUncertaintyGrows) {
  const FlightRun r = Fly(30.0, 0.2, 0.060, 15.0, 2.0, 11);
  EXPECT_TRUE(r.sigma_monotonic);
  EXPECT_GT(r.sigma_end_blackout, 3.0 * r.sigma_before);
  // Coasting on the IMU: the error stays bounded and inside the reported uncertainty.
  EXPECT_LT(r.err_end_blackout, 0.3);
  EXPECT_LT(r.err_end_blackout, 3.0 * r.sigma_end_blackout);
  EXPECT_LE(r.rms, 0.03);  // including the blackout and the recovery
  std::printf("blackout: sigma %.4f -> %.4f m, error at end %.4f m, RMS %.4f m\n", r.sigma_before,
              r.sigma_end_blackout, r.err_end_blackout, r.rms);
}

TEST(Fusion, OutliersAreGatedOut) {
  const FlightRun r = Fly(30.0, 0.2, 0.060, 1e9, 0.0, 5, /*outliers=*/true);
  EXPECT_GT(r.rejected, 5);
  EXPECT_LE(r.rms, 0.015);
}

TEST(Fusion, LatencyCompensationMatters) {
  // The same flight with the measurement applied as if it were current (capture time = arrival
  // time) is worse than with the capture time: the history is doing its job.
  const FlightRun good = Fly(20.0, 0.0, 0.060, 1e9, 0.0, 3);
  const FlightRun naive = Fly(20.0, 0.0, 0.060, 1e9, 0.0, 3, false, /*stamp_at_arrival=*/true);
  EXPECT_LE(good.rms, 0.015);
  EXPECT_LT(good.rms, 0.8 * naive.rms);
  std::printf("latency 60 ms: RMS %.4f m with capture stamps, %.4f m applied on arrival\n",
              good.rms, naive.rms);
}

TEST(Fusion, Deterministic) {
  const FlightRun a = Fly(10.0, 0.2, 0.06, 1e9, 0.0, 9), b = Fly(10.0, 0.2, 0.06, 1e9, 0.0, 9);
  EXPECT_EQ(a.rms, b.rms);
  EXPECT_EQ(a.final_bias, b.final_bias);
}

TEST(Fusion, LearnsGyroZBiasAndKeepsYawOnVision) {
  // A constant 3.5 mrad/s gyro z bias (well inside the IMU's turn-on sigma of 8.7 mrad/s),
  // vision at 15 fps with 20 % dropped and 60 ms latency. The filter without a gyro bias state
  // let its yaw drift with the bias until ~0.04 rad, then rejected whole measurements and reset.
  const double b_gz = 3.5e-3;  // [rad/s]
  const FlightRun r = Fly(30.0, 0.2, 0.060, 1e9, 0.0, 13, false, false, b_gz);
  EXPECT_NEAR(r.final_gyro_bias_z, b_gz, 0.5e-3) << "learnt gyro z bias [rad/s]";
  EXPECT_LE(r.max_yaw_err, 0.01) << "yaw error after 5 s [rad]";
  EXPECT_EQ(r.rejected, 0);
  EXPECT_LE(r.yaw_rejected, 2);  // a p = 0.999 gate over ~360 frames: noise alone, < 1 expected
  EXPECT_EQ(r.resets, 0);
  EXPECT_LE(r.rms, 0.015);
  std::printf("gyro z bias %.2e rad/s: learnt %.2e, max yaw error %.4f rad, RMS %.4f m\n", b_gz,
              r.final_gyro_bias_z, r.max_yaw_err, r.rms);
}

// A vehicle at rest at (0, 0, 1) m, yaw 0, with a constant accelerometer and gyro z bias,
// measured by vision at 15 fps without latency; for the gating and reset tests.
class RestRig {
 public:
  static constexpr double kDt = 0.005, kFrame = 1.0 / 15.0;
  const Vec3 accel_bias{0.05, -0.03, 0.02};  // [m/s^2]
  const double gyro_bias_z = 3.5e-3;         // [rad/s]

  // Runs for `duration` [s] with exact measurements (plus 1 mm / 0.005 rad noise).
  void Run(double duration) {
    const int steps = static_cast<int>(std::lround(duration / kDt));
    for (int i = 0; i < steps; ++i) {
      if (t_ + 1e-9 >= next_frame_) {
        next_frame_ += kFrame;
        VisionMeasurement z = Measurement(Vec3(0, 0, 1), 0.0);
        z.p_G_B += Vec3(rng_.Normal(0, 0.001), rng_.Normal(0, 0.001), rng_.Normal(0, 0.001));
        z.yaw += rng_.Normal(0, 0.005);
        EXPECT_NE(f.UpdateVision(z), UpdateStatus::kRejected) << "t " << t_;
      }
      Step();
    }
  }
  void Step() {
    ImuSample imu;
    imu.accel_B = Vec3(0, 0, kG) + accel_bias;
    imu.gyro_B = Vec3(0, 0, gyro_bias_z);
    f.Predict(t_, kDt, imu);
    t_ += kDt;
  }
  VisionMeasurement Measurement(const Vec3& p, double yaw) const {
    VisionMeasurement z;
    z.t_capture = t_;
    z.p_G_B = p;
    z.yaw = yaw;
    z.covariance = Eigen::Vector4d(1e-6, 1e-6, 1e-6, 2.5e-5).asDiagonal();
    return z;
  }
  double t() const { return t_; }

  PoseFusion f;

 private:
  double t_ = 0.0, next_frame_ = 0.0;
  Rng rng_{21, Stream::kCamera};
};

TEST(Fusion, YawOutlierDoesNotDiscardThePositionUpdate) {
  RestRig rig;
  rig.Run(10.0);
  const FusionState before = rig.f.state();
  // Position 5 mm off (a normal innovation), yaw 0.5 rad off (an outlier).
  const VisionMeasurement z = rig.Measurement(Vec3(0.005, 0, 1), 0.5);
  EXPECT_EQ(rig.f.UpdateVision(z), UpdateStatus::kAccepted);
  EXPECT_EQ(rig.f.last_update().position, UpdateStatus::kAccepted);
  EXPECT_EQ(rig.f.last_update().yaw, UpdateStatus::kRejected);
  const FusionState& after = rig.f.state();
  EXPECT_GT(after.p_G_B.x() - before.p_G_B.x(), 0.001) << "position update applied";
  EXPECT_LT(after.PositionSigma(), before.PositionSigma());
  EXPECT_NEAR(after.yaw, before.yaw, 1e-3) << "yaw outlier not applied";
  EXPECT_EQ(rig.f.consecutive_yaw_rejections(), 1);
  EXPECT_EQ(rig.f.consecutive_position_rejections(), 0);
}

TEST(Fusion, PositionOutlierDoesNotDiscardTheYawUpdate) {
  RestRig rig;
  rig.Run(10.0);
  const FusionState before = rig.f.state();
  // Position 0.5 m off (an outlier), yaw 0.01 rad off (a normal innovation: 2 sigma).
  const VisionMeasurement z = rig.Measurement(Vec3(0.5, 0, 1), before.yaw + 0.01);
  EXPECT_EQ(rig.f.UpdateVision(z), UpdateStatus::kRejected);
  EXPECT_EQ(rig.f.last_update().position, UpdateStatus::kRejected);
  EXPECT_EQ(rig.f.last_update().yaw, UpdateStatus::kAccepted);
  const FusionState& after = rig.f.state();
  EXPECT_GT(after.yaw - before.yaw, 1e-4) << "yaw update applied";
  EXPECT_LT(after.YawSigma(), before.YawSigma());
  EXPECT_LT((after.p_G_B - before.p_G_B).norm(), 1e-3) << "position outlier not applied";
}

TEST(Fusion, PositionResetKeepsLearntVelocityAndBiases) {
  RestRig rig;
  rig.Run(20.0);
  const FusionState learnt = rig.f.state();
  // The filter has learnt the biases (the position and yaw cross-check them).
  EXPECT_LT((learnt.accel_bias_B.head<2>() - rig.accel_bias.head<2>()).norm(), 0.02);
  EXPECT_NEAR(learnt.gyro_bias_z, rig.gyro_bias_z, 0.5e-3);
  // The board's reported position jumps by 0.3 m for good: after reset_after_rejections
  // frames the position restarts on vision alone; the biases and the yaw are kept.
  const int n = FusionConfig{}.reset_after_rejections;
  UpdateStatus last = UpdateStatus::kAccepted;
  FusionState before_reset;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 13; ++k) rig.Step();
    before_reset = rig.f.state();
    last = rig.f.UpdateVision(rig.Measurement(Vec3(0.3, 0, 1), 0.0));
    if (i < n - 1) {
      EXPECT_EQ(last, UpdateStatus::kRejected) << i;
    }
  }
  EXPECT_EQ(last, UpdateStatus::kReset);
  EXPECT_EQ(rig.f.last_update().position, UpdateStatus::kReset);
  EXPECT_EQ(rig.f.last_update().yaw, UpdateStatus::kAccepted);
  const FusionState& after = rig.f.state();
  EXPECT_NEAR(after.p_G_B.x(), 0.3, 1e-3);
  EXPECT_LT((after.accel_bias_B - before_reset.accel_bias_B).norm(), 1e-4);
  // (The frame's yaw part is applied as usual, which moves b_gz a little.)
  EXPECT_NEAR(after.gyro_bias_z, before_reset.gyro_bias_z, 2e-5);
  EXPECT_LT((after.v_G - before_reset.v_G).norm(), 1e-6) << "velocity kept";
  EXPECT_NEAR(after.yaw, before_reset.yaw, 0.01);
  // ... and the velocity's uncertainty grew by what the jump could imply.
  const double var_v_after = after.covariance.block<3, 3>(3, 3).trace();
  const double var_v_before = before_reset.covariance.block<3, 3>(3, 3).trace();
  EXPECT_GT(var_v_after, var_v_before);
  // The track continues at the new position without further rejections.
  for (int i = 0; i < 15; ++i) {
    for (int k = 0; k < 13; ++k) rig.Step();
    EXPECT_EQ(rig.f.UpdateVision(rig.Measurement(Vec3(0.3, 0, 1), 0.0)), UpdateStatus::kAccepted);
  }
}

// A vehicle hovering level in the world over a board tilted by (0.08, -0.05) rad: relative to
// the board it is at rest, and its roll and pitch relative to the board are the board's tilt.
// One second of IMU only after a fix: with the world's vertical given (ImuSample::up_H) the
// prediction stays put; taken as the board's Z (a level board), gravity's component along the
// tilted board accelerates it by g * tilt less what the accelerometer-bias state learnt of it
// during the fixes.
double CoastOverTiltedBoard(bool give_world_vertical) {
  const Mat3 R_G_D = RotationFromEuler({0.08, -0.05, 0.0});
  const Mat3 R_G_B = RotationFromEuler({0.0, 0.0, 0.4});
  const Euler e_D_B = EulerFromRotation(R_G_D.transpose() * R_G_B);
  PoseFusion f{FusionConfig{}};
  const double dt = 0.005;
  double t = 0.0;
  const auto predict = [&] {
    ImuSample imu;
    imu.accel_B = R_G_B.transpose() * Vec3(0, 0, kG);
    imu.roll = e_D_B.roll;
    imu.pitch = e_D_B.pitch;
    if (give_world_vertical) {
      imu.up_H = RotationFromEuler({e_D_B.roll, e_D_B.pitch, 0.0}) * Vec3::UnitZ();
    }
    f.Predict(t, dt, imu);
    t += dt;
  };
  const Vec3 p_D_B(0.0, 0.0, 1.0);
  for (int k = 0; k < 40; ++k) {  // 2 s of fixes at 20 Hz to settle
    for (int i = 0; i < 10; ++i) predict();
    VisionMeasurement z;
    z.t_capture = t;
    z.p_G_B = p_D_B;
    z.yaw = e_D_B.yaw;
    z.covariance = Eigen::Vector4d(1e-6, 1e-6, 1e-6, 2.5e-5).asDiagonal();
    f.UpdateVision(z);
  }
  for (int i = 0; i < 200; ++i) predict();
  return (f.state().p_G_B - p_D_B).norm();
}

TEST(Fusion, TiltedBoardRemovesGravityAlongTheWorldsVertical) {
  const double level = CoastOverTiltedBoard(false), world = CoastOverTiltedBoard(true);
  std::printf("1 s coast over a tilted board: %.1f mm (board's Z as vertical), %.1f mm\n",
              level * 1e3, world * 1e3);
  EXPECT_GT(level, 0.02);
  EXPECT_LT(world, 0.001);
}

// A vehicle hovering still in the world over a board heaving 0.25 m over 6 s (0.27 m/s^2 at the
// peaks): relative to the board it moves by the heave, which the IMU does not see. Vision at
// 15 fps, 60 ms late, the test's noise model. Returns the vertical error RMS after 3 s and counts
// the position updates rejected by the gate.
struct HeaveRun {
  double z_rms = 0.0;   // [m]
  double xy_rms = 0.0;  // [m]
  int rejected = 0;     // rejected or reset by the position gate
};

HeaveRun HoverOverHeavingBoard(double heave_accel_noise_density) {
  FusionConfig cfg;
  cfg.heave_accel_noise_density = heave_accel_noise_density;
  PoseFusion f(cfg);
  Rng cam_rng(3, Stream::kCamera);
  const double dt = 0.005, frame = 1.0 / 15.0, latency = 0.06;
  const double amplitude = 0.25, omega = 2.0 * M_PI / 6.0;
  const Vec3 p_G_B(0.05, -0.02, 1.0);
  const auto p_D_B = [&](double t) {
    return Vec3(p_G_B.x(), p_G_B.y(), p_G_B.z() - amplitude * std::sin(omega * t));
  };
  std::vector<VisionMeasurement> pending;
  double next_frame = 0.0, sum_z2 = 0.0, sum_xy2 = 0.0;
  int n = 0;
  HeaveRun r;
  for (int k = 0; k < 4000; ++k) {
    const double t = k * dt;
    if (t + 1e-9 >= next_frame) {
      next_frame += frame;
      const double s = 0.001 + 0.004 * p_D_B(t).z();
      VisionMeasurement z;
      z.t_capture = t;
      z.p_G_B = p_D_B(t) + Vec3(cam_rng.Normal(0, s), cam_rng.Normal(0, s), cam_rng.Normal(0, s));
      z.covariance = Eigen::Vector4d(s * s, s * s, s * s, 1e-4).asDiagonal();
      pending.push_back(z);
    }
    while (!pending.empty() && pending.front().t_capture + latency <= t + 1e-9) {
      const UpdateStatus st = f.UpdateVision(pending.front());
      if (st == UpdateStatus::kRejected || st == UpdateStatus::kReset) ++r.rejected;
      pending.erase(pending.begin());
    }
    ImuSample imu;
    imu.accel_B = Vec3(0, 0, kG);
    f.Predict(t, dt, imu);
    if (t + dt < 3.0 || !f.state().initialized) continue;
    const Vec3 err = f.state().p_G_B - p_D_B(t + dt);
    sum_z2 += err.z() * err.z();
    sum_xy2 += err.head<2>().squaredNorm();
    ++n;
  }
  r.z_rms = std::sqrt(sum_z2 / std::max(1, n));
  r.xy_rms = std::sqrt(sum_xy2 / std::max(1, n));
  return r;
}

TEST(Fusion, HeaveProcessNoiseKeepsFollowingVision) {
  const HeaveRun off = HoverOverHeavingBoard(0.0), on = HoverOverHeavingBoard(0.1);
  std::printf(
      "heaving board: z RMS %.1f mm, xy %.1f mm, %d updates rejected (no heave noise); "
      "%.1f mm, %.1f mm, %d (0.1 m/s^2/sqrt(Hz))\n",
      off.z_rms * 1e3, off.xy_rms * 1e3, off.rejected, on.z_rms * 1e3, on.xy_rms * 1e3,
      on.rejected);
  EXPECT_GT(off.rejected, 10);  // the lagging vertical estimate fails the position gate
  EXPECT_EQ(on.rejected, 0);
  EXPECT_LT(on.z_rms, 0.01);
  EXPECT_LT(on.z_rms, 0.25 * off.z_rms);
  EXPECT_LT(on.xy_rms, off.xy_rms);
}

TEST(Fusion, RejectsInvalidAndTooOldMeasurements) {
  PoseFusion f;
  ImuSample hover;
  hover.accel_B = Vec3(0, 0, kG);
  for (int k = 0; k < 200; ++k) f.Predict(k * 0.005, 0.005, hover);
  VisionMeasurement z;
  z.p_G_B = Vec3(0, 0, 1);
  z.t_capture = 0.8;
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kPending);
  z.t_capture = 0.85;
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kPending);
  z.t_capture = 0.9;
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kInitialized);
  z.p_G_B.x() = std::nan("");
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kInvalid);
  z.p_G_B.x() = 0;
  z.t_capture = 0.1;  // older than the 0.5 s history
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kTooOld);
  EXPECT_TRUE(f.state().covariance.allFinite());
}

// The start: a vehicle hovering at rest at (0, 0, 1) m, IMU at 200 Hz, fixes at 15 fps; the
// first fix is a single-marker outlier read `outlier_z` high with its inflated sigma (5 x the
// multi-marker 5.8 mm at 1.2 m). Returns the largest vertical speed over the 0.5 s after it.
double StartVelocityAfterOutlier(int init_fixes, double outlier_z, int* pending) {
  FusionConfig cfg;
  cfg.init_fixes = init_fixes;
  PoseFusion f(cfg);
  ImuSample hover;
  hover.accel_B = Vec3(0, 0, kG);
  const double dt = 0.005;
  *pending = 0;
  int frame = 0;
  double v_max = 0.0;
  for (int k = 0; k < 400; ++k) {
    const double t = k * dt;
    f.Predict(t, dt, hover);
    if (f.state().initialized) v_max = std::max(v_max, std::abs(f.state().v_G.z()));
    if (t < 1.0 || std::fmod(t - 1.0 + 1e-9, 1.0 / 15.0) > dt) continue;
    VisionMeasurement z;
    z.t_capture = t;
    z.p_G_B = Vec3(0, 0, 1);
    const double s = frame == 0 ? 5 * 0.0058 : 0.0058;
    if (frame == 0) z.p_G_B.z() += outlier_z;
    z.covariance = Eigen::Vector4d(s * s, s * s, s * s, 1e-4).asDiagonal();
    if (f.UpdateVision(z) == UpdateStatus::kPending) ++*pending;
    ++frame;
    if (t >= 1.5) break;
  }
  return v_max;
}

TEST(Fusion, StartsOnlyOnConsistentFixes) {
  int pending = 0;
  // One fix: the outlier becomes a vertical speed of the order of a metre per second.
  const double v_one = StartVelocityAfterOutlier(1, 0.12, &pending);
  EXPECT_EQ(pending, 0);
  EXPECT_GT(v_one, 0.5) << "the single-fix start this rule replaces";
  // Three consistent fixes: the outlier's run breaks at the third fix (off the line of the first
  // two); the start waits for three good fixes.
  const double v_three = StartVelocityAfterOutlier(3, 0.12, &pending);
  EXPECT_EQ(pending, 4);
  EXPECT_LT(v_three, 0.05);
  // Without the outlier the start takes three fixes and the velocity stays right.
  EXPECT_LT(StartVelocityAfterOutlier(3, 0.0, &pending), 0.05);
  EXPECT_EQ(pending, 2);
}

TEST(Fusion, StartsOnAMovingVehicle) {
  // Climbing at 0.6 m/s (faster than init_max_speed allows between two fixes, as far as it
  // goes, and no concern for the line of three): the start takes three fixes and learns the rate.
  PoseFusion f;
  ImuSample climb;
  climb.accel_B = Vec3(0, 0, kG);
  const double dt = 0.005;
  int pending = 0;
  for (int k = 0; k < 200; ++k) {
    const double t = k * dt;
    f.Predict(t, dt, climb);
    if (k % 13 != 0 || k == 0) continue;
    VisionMeasurement z;
    z.t_capture = t;
    z.p_G_B = Vec3(0.1, 0, 1.0 + 0.6 * t);
    z.covariance = Eigen::Vector4d(3e-5, 3e-5, 3e-5, 1e-4).asDiagonal();
    if (f.UpdateVision(z) == UpdateStatus::kPending) ++pending;
  }
  EXPECT_EQ(pending, 2);
  ASSERT_TRUE(f.state().initialized);
  EXPECT_NEAR(f.state().v_G.z(), 0.6, 0.05);
}

TEST(Fusion, ConfigRejectsUnknownKeys) {
  YAML::Node n = YAML::Load("gate_chi2: 10\nhistroy: 0.5\n");
  config::Map m(n, "fusion.yaml", "fusion");
  EXPECT_THROW(ParseFusionConfig(m), config::ConfigError);
}

TEST(Fusion, ConfigReadsGyroBiasAndGates) {
  YAML::Node n = YAML::Load(
      "gyro_bias_random_walk: 2e-4\ninitial_gyro_bias_sigma: 0.02\n"
      "gate_chi2_position: 12\ngate_chi2_yaw: 9\n");
  config::Map m(n, "fusion.yaml", "fusion");
  const FusionConfig c = ParseFusionConfig(m);
  EXPECT_EQ(c.gyro_bias_random_walk, 2e-4);
  EXPECT_EQ(c.initial_gyro_bias_sigma, 0.02);
  EXPECT_EQ(c.gate_chi2_position, 12);
  EXPECT_EQ(c.gate_chi2_yaw, 9);
  for (const char* bad :
       {"gyro_bias_random_walk: -1\n", "initial_gyro_bias_sigma: 0\n", "gate_chi2: 18\n"}) {
    YAML::Node b = YAML::Load(bad);
    config::Map mb(b, "fusion.yaml", "fusion");
    EXPECT_THROW(ParseFusionConfig(mb), config::ConfigError) << bad;
  }
}

}  // namespace
}  // namespace quadland::estimator
