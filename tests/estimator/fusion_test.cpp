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
  int accepted = 0, rejected = 0;
  Vec3 final_bias = Vec3::Zero();
};

FlightRun Fly(double duration, double drop_rate, double latency, double blackout_start,
              double blackout_len, std::uint64_t seed, bool outliers = false,
              bool stamp_at_arrival = false) {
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

TEST(Fusion, RejectsInvalidAndTooOldMeasurements) {
  PoseFusion f;
  ImuSample hover;
  hover.accel_B = Vec3(0, 0, kG);
  for (int k = 0; k < 200; ++k) f.Predict(k * 0.005, 0.005, hover);
  VisionMeasurement z;
  z.t_capture = 0.9;
  z.p_G_B = Vec3(0, 0, 1);
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kInitialized);
  z.p_G_B.x() = std::nan("");
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kInvalid);
  z.p_G_B.x() = 0;
  z.t_capture = 0.1;  // older than the 0.5 s history
  EXPECT_EQ(f.UpdateVision(z), UpdateStatus::kTooOld);
  EXPECT_TRUE(f.state().covariance.allFinite());
}

TEST(Fusion, ConfigRejectsUnknownKeys) {
  YAML::Node n = YAML::Load("gate_chi2: 10\nhistroy: 0.5\n");
  config::Map m(n, "fusion.yaml", "fusion");
  EXPECT_THROW(ParseFusionConfig(m), config::ConfigError);
}

}  // namespace
}  // namespace quadland::estimator
