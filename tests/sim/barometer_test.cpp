// The autopilot's altitude and climb model (sim/barometer.h): each key sets what it says.
#include "sim/barometer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadland::sim {
namespace {

struct Moments {
  double mean = 0, sd = 0;
};

Moments Of(const std::vector<double>& v) {
  Moments m;
  for (double x : v) m.mean += x;
  m.mean /= v.size();
  for (double x : v) m.sd += (x - m.mean) * (x - m.mean);
  m.sd = std::sqrt(m.sd / (v.size() - 1));
  return m;
}

TEST(Barometer, NoiseDriftAndClimbErrorMatchTheirKeys) {
  BarometerParams p;
  p.alt_noise = 0.08;
  p.alt_bias_sigma = 0.7;
  p.alt_bias_random_walk = 0.03;
  p.climb_noise = 0.06;
  p.climb_correlation_time = 0.4;
  // Over many seeds: the turn-on bias; within one run: white noise, drift and the climb error.
  std::vector<double> bias0, noise, drift, climb, climb_lag;
  const double dt = 0.001, T = 60.0, z = 2.0, vz = 0.3;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    Barometer b(p, seed);
    std::vector<BarometerSample> s;
    for (double t = 0; t < (seed <= 20 ? T : 0.02); t += dt) {
      if (auto x = b.Step(t, z, vz)) s.push_back(*x);
    }
    bias0.push_back(s.front().bias);
    if (seed > 20) continue;
    for (const auto& x : s) noise.push_back(x.alt - z - p.datum - x.bias);
    const std::size_t lag =
        static_cast<std::size_t>(std::round(p.climb_correlation_time * p.rate_hz));
    for (std::size_t i = 0; i + 50 < s.size(); i += 50) drift.push_back(s[i + 50].bias - s[i].bias);
    for (std::size_t i = 0; i + lag < s.size(); ++i) {
      climb.push_back(s[i].climb - vz);
      climb_lag.push_back((s[i].climb - vz) * (s[i + lag].climb - vz));
    }
  }
  EXPECT_NEAR(Of(bias0).sd, p.alt_bias_sigma, 0.12 * p.alt_bias_sigma);
  EXPECT_NEAR(Of(noise).sd, p.alt_noise, 0.03 * p.alt_noise);
  EXPECT_NEAR(Of(noise).mean, 0.0, 0.01 * p.alt_noise);
  // 50 samples = 1 s: the drift's increments have sd rw sqrt(1 s).
  EXPECT_NEAR(Of(drift).sd, p.alt_bias_random_walk, 0.08 * p.alt_bias_random_walk);
  const Moments c = Of(climb);
  EXPECT_NEAR(c.sd, p.climb_noise, 0.1 * p.climb_noise);
  // Gauss-Markov: the correlation at one correlation time is 1/e.
  EXPECT_NEAR(Of(climb_lag).mean / (c.sd * c.sd), std::exp(-1.0), 0.08);
}

TEST(Barometer, SamplesAtItsRateAndRepeatsPerSeed) {
  BarometerParams p;
  Barometer a(p, 7), b(p, 7), other(p, 8);
  int n = 0;
  for (int k = 0; k < 1000; ++k) {
    const double t = k * 0.001;
    const auto x = a.Step(t, 1.0, 0.0), y = b.Step(t, 1.0, 0.0), z = other.Step(t, 1.0, 0.0);
    ASSERT_EQ(x.has_value(), y.has_value());
    if (!x) continue;
    ++n;
    EXPECT_EQ(x->alt, y->alt);
    EXPECT_NE(x->alt, z->alt);
  }
  EXPECT_EQ(n, 50);
}

// Values set in code meet the ranges the file's keys have (one table, sim/barometer.cpp).
TEST(Barometer, ConstructorChecksTheTableRanges) {
  BarometerParams p;
  p.rate_hz = 0.0;
  try {
    Barometer b(p, 1);
    FAIL() << "a zero rate was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'rate'"), std::string::npos) << e.what();
  }
  p = BarometerParams{};
  p.climb_correlation_time = 0.0;
  EXPECT_THROW(Barometer(p, 1), std::invalid_argument);
}

}  // namespace
}  // namespace quadland::sim
