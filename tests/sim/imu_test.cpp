// The IMU model (sim/imu.h): timing, white-noise density, bias random walk, Gauss-Markov
// stationary spread, turn-on bias, seeding; and the IMU fed from the Bullet vehicle in hover.
#include "sim/imu.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/dynamics.h"
#include "sim/scene.h"

namespace quadland::sim {
namespace {

config::Map FromText(const std::string& text) {
  return config::Map(YAML::Load(text), "vehicle.yaml", "imu");
}

// Only the named terms on.
ImuParams Only(double gyro_white, double gyro_rw, double gyro_on) {
  ImuParams p = ImuParams{}.WithoutNoise();
  p.gyro_noise_density = gyro_white;
  p.gyro_bias_random_walk = gyro_rw;
  p.gyro_turn_on_bias_sigma = gyro_on;
  return p;
}

// n samples of a still IMU (truth zero rate, 1 g up) called at the sample rate.
std::vector<ImuSample> StillSamples(const ImuParams& p, std::uint64_t seed, int n) {
  Imu imu(p, seed);
  std::vector<ImuSample> out;
  const double dt = 1.0 / p.rate_hz;
  for (int k = 0; k < n; ++k) {
    auto s = imu.Step(k * dt, dt, Vec3::Zero(), Vec3(0, 0, 9.81));
    EXPECT_TRUE(s.has_value());
    out.push_back(*s);
  }
  return out;
}

TEST(ImuParams, DefaultsAreTheRotorSFigures) {
  config::Map m = FromText("{}");
  const ImuParams p = ParseImuParams(m);
  EXPECT_EQ(p.rate_hz, 200.0);
  EXPECT_EQ(p.gyro_noise_density, 3.39e-4);
  EXPECT_EQ(p.accel_noise_density, 4.0e-3);
  config::Map m2 = FromText("rate: 400\naccel_turn_on_bias_sigma: 0\n");
  const ImuParams q = ParseImuParams(m2);
  EXPECT_EQ(q.rate_hz, 400.0);
  EXPECT_EQ(q.accel_turn_on_bias_sigma, 0.0);
}

TEST(ImuParams, RejectsBadInput) {
  for (const char* text :
       {"rate: 0", "rate: .inf", "gyro_noise_density: -1", "gyro_bias_correlation_time: 0",
        "accel_noise_density: x", "gyro_noise: 1", "rate: [200]"}) {
    config::Map m = FromText(text);
    try {
      ParseImuParams(m);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("vehicle.yaml:"), std::string::npos) << e.what();
    }
  }
}

TEST(Imu, NoiseFreeSamplesTruthAtItsRate) {
  Imu imu(ImuParams{}.WithoutNoise(), 1);
  int samples = 0;
  for (int k = 0; k < 1000; ++k) {  // 1 s at 1 kHz -> 200 samples, every 5th call
    const Vec3 w(0.1 * k, -0.2, 0.3);
    const Vec3 f(1.0, 2.0, 9.81 + 0.001 * k);
    auto s = imu.Step(k * 0.001, 0.001, w, f);
    if (k % 5 == 0) {
      ASSERT_TRUE(s.has_value()) << k;
      EXPECT_NEAR(s->t, k * 0.001, 1e-12);
      EXPECT_EQ(s->gyro_B, w);
      EXPECT_EQ(s->accel_B, f);
      ++samples;
    } else {
      EXPECT_FALSE(s.has_value()) << k;
    }
  }
  EXPECT_EQ(samples, 200);
  EXPECT_EQ(imu.samples(), 200);
  EXPECT_THROW(Imu(ImuParams{}, 1).Step(0.0, 0.0, Vec3::Zero(), Vec3::Zero()),
               std::invalid_argument);
}

// Values set in code meet the ranges the file's keys have (one table, sim/imu.cpp).
TEST(Imu, ConstructorChecksTheTableRanges) {
  ImuParams p;
  p.rate_hz = std::nan("");
  try {
    Imu imu(p, 1);
    FAIL() << "a NaN rate was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'rate'"), std::string::npos) << e.what();
  }
  p = ImuParams{};
  p.gyro_noise_density = -1e-3;
  EXPECT_THROW(Imu(p, 1), std::invalid_argument);
}

TEST(Imu, WhiteNoiseHasTheConfiguredDensity) {
  const ImuParams p = Only(3.39e-4, 0.0, 0.0);
  const int n = 200 * 600;  // 10 min
  const auto s = StillSamples(p, 3, n);
  // Per-sample sigma = density * sqrt(rate); and the Allan deviation at 1 s (white noise:
  // sigma_A(tau) = density / sqrt(tau)) recovers the density itself.
  double s2 = 0.0;
  for (const auto& x : s) s2 += x.gyro_B.squaredNorm();
  const double sigma = std::sqrt(s2 / (3.0 * n));
  EXPECT_NEAR(sigma, 3.39e-4 * std::sqrt(200.0), 0.02 * 3.39e-4 * std::sqrt(200.0));
  std::vector<double> means;  // 1 s cluster means of gyro x
  for (int c = 0; c < 600; ++c) {
    double m = 0.0;
    for (int i = 0; i < 200; ++i) m += s[c * 200 + i].gyro_B.x();
    means.push_back(m / 200.0);
  }
  double a2 = 0.0;
  for (std::size_t i = 1; i < means.size(); ++i) a2 += std::pow(means[i] - means[i - 1], 2);
  const double allan = std::sqrt(a2 / (2.0 * (means.size() - 1)));
  EXPECT_NEAR(allan, 3.39e-4, 0.12 * 3.39e-4);  // 600 clusters: ~6 % statistical spread
  // The accelerometer's white noise likewise.
  ImuParams pa = ImuParams{}.WithoutNoise();
  pa.accel_noise_density = 4.0e-3;
  const auto sa = StillSamples(pa, 3, 20000);
  double a_s2 = 0.0;
  for (const auto& x : sa) a_s2 += (x.accel_B - Vec3(0, 0, 9.81)).squaredNorm();
  EXPECT_NEAR(std::sqrt(a_s2 / (3.0 * 20000)), 4.0e-3 * std::sqrt(200.0), 0.03 * 0.0566);
}

TEST(Imu, BiasRandomWalkHasTheConfiguredDensity) {
  // Bias increments over 1 s have sigma = random walk density * sqrt(1 s) (tau = 1000 s >> 1 s).
  const ImuParams p = Only(0.0, 3.88e-5, 0.0);
  Imu imu(p, 4);
  std::vector<double> inc;
  Vec3 last = imu.gyro_bias();
  for (int k = 1; k <= 200 * 1000; ++k) {  // 1000 s
    imu.Step((k - 1) * 0.005, 0.005, Vec3::Zero(), Vec3::Zero());
    if (k % 200 == 0) {
      const Vec3 b = imu.gyro_bias();
      for (int i = 0; i < 3; ++i) inc.push_back(b[i] - last[i]);
      last = b;
    }
  }
  double s2 = 0.0;
  for (double d : inc) s2 += d * d;
  EXPECT_NEAR(std::sqrt(s2 / inc.size()), 3.88e-5, 0.05 * 3.88e-5);
}

TEST(Imu, GaussMarkovBiasReachesItsStationarySpread) {
  // With tau = 1 s the bias is stationary with sigma = sigma_b sqrt(tau / 2).
  ImuParams p = Only(0.0, 0.01, 0.0);
  p.gyro_bias_correlation_time = 1.0;
  Imu imu(p, 5);
  double s2 = 0.0;
  int n = 0;
  for (int k = 0; k < 200 * 2000; ++k) {  // 2000 s = 2000 correlation times
    imu.Step(k * 0.005, 0.005, Vec3::Zero(), Vec3::Zero());
    if (k > 2000) {
      s2 += imu.gyro_bias().squaredNorm();
      n += 3;
    }
  }
  EXPECT_NEAR(std::sqrt(s2 / n), 0.01 * std::sqrt(0.5), 0.04 * 0.01 * std::sqrt(0.5));
}

TEST(Imu, TurnOnBiasIsPerSeedAndConstant) {
  const ImuParams p = Only(0.0, 0.0, 8.7e-3);
  double s2 = 0.0;
  const int seeds = 1000;
  for (int seed = 0; seed < seeds; ++seed) {
    Imu imu(p, seed);
    const Vec3 b0 = imu.gyro_bias();
    s2 += b0.squaredNorm();
    for (int k = 0; k < 10; ++k) {
      auto s = imu.Step(k * 0.005, 0.005, Vec3::Zero(), Vec3::Zero());
      EXPECT_EQ(s->gyro_B, b0);
    }
  }
  EXPECT_NEAR(std::sqrt(s2 / (3.0 * seeds)), 8.7e-3, 0.06 * 8.7e-3);
}

TEST(Imu, SameSeedSameSamplesOtherSeedOthers) {
  const ImuParams p;
  const auto a = StillSamples(p, 9, 500);
  const auto b = StillSamples(p, 9, 500);
  const auto c = StillSamples(p, 10, 500);
  for (int i = 0; i < 500; ++i) {
    EXPECT_EQ(a[i].gyro_B, b[i].gyro_B);
    EXPECT_EQ(a[i].accel_B, b[i].accel_B);
    EXPECT_NE(a[i].gyro_B, c[i].gyro_B);
  }
  // A 1 kHz caller gets the same samples as a 200 Hz caller (the model runs on its own clock).
  Imu fast(p, 9);
  int j = 0;
  for (int k = 0; k < 2500; ++k) {
    auto s = fast.Step(k * 0.001, 0.001, Vec3::Zero(), Vec3(0, 0, 9.81));
    if (s) {
      EXPECT_EQ(s->gyro_B, a[j].gyro_B);
      EXPECT_EQ(s->accel_B, a[j].accel_B);
      ++j;
    }
  }
  EXPECT_EQ(j, 500);
}

// The IMU on the Bullet vehicle hovering with U1 = m g: gyro ~ 0, accelerometer ~ (0, 0, g), and
// with noise on the mean error is the turn-on bias.
TEST(ImuOnBullet, HoveringVehicleReadsOneG) {
  const Scene scene = LoadScene(std::string(QL_SOURCE_DIR) + "/scenes/hover.yaml");
  WorldParams world = scene.World();
  world.contact = false;
  VehicleSim sim(scene.vehicle, world);
  InitialState init = scene.Initial();
  const double hover = scene.vehicle.mass * world.gravity;
  init.omega = Mix(scene.vehicle.rotors, {hover, 0, 0, 0}).omega;
  sim.SetState(init);
  Imu perfect(scene.vehicle.imu.WithoutNoise(), 1);
  Imu noisy(scene.vehicle.imu, 1);
  const double dt = scene.dt();
  Vec3 err_sum = Vec3::Zero();
  int n = 0;
  for (int k = 0; k < 2000; ++k) {
    const double t = k * dt;
    sim.Step(dt, init.omega, Vec3::Zero());
    const VehicleState& s = sim.state();
    auto p = perfect.Step(t, dt, s.w_B, s.f_B);
    auto q = noisy.Step(t, dt, s.w_B, s.f_B);
    ASSERT_EQ(p.has_value(), q.has_value());
    if (p && k > 10) {
      EXPECT_NEAR(p->gyro_B.norm(), 0.0, 1e-6);
      EXPECT_NEAR(p->accel_B.x(), 0.0, 1e-3);
      EXPECT_NEAR(p->accel_B.y(), 0.0, 1e-3);
      EXPECT_NEAR(p->accel_B.z(), world.gravity, 1e-2);
      err_sum += q->accel_B - p->accel_B;
      ++n;
    }
  }
  // 2 s of 200 Hz accel noise (0.057 m/s^2 per sample) average to ~0.003 m/s^2; the bias walk
  // over 2 s is smaller still.
  const Vec3 mean_err = err_sum / n;
  EXPECT_LT((mean_err - noisy.accel_bias()).norm(), 0.02);
  EXPECT_GT(noisy.accel_bias().norm(), 0.0);
}

}  // namespace
}  // namespace quadland::sim
