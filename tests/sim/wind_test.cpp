// Wind (issue 2): mean wind, Dryden turbulence statistics (MIL-F-8785C low-altitude forms),
// determinism by seed.
#include "sim/wind.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace quadland::sim {
namespace {

TEST(Wind, ScalesFollowMilF8785cLowAltitude) {
  Vec3 L, sigma;
  // h = 100 ft (30.48 m): L_u = 100 / (0.177 + 0.0823)^1.2 ft, sigma_u = sigma_w / (...)^0.4.
  Wind::Scales(10.0, 30.48, &L, &sigma);
  const double k = 0.177 + 0.000823 * 100.0;
  EXPECT_NEAR(L.x(), 100.0 / std::pow(k, 1.2) * 0.3048, 1e-9);
  EXPECT_NEAR(L.z(), 30.48, 1e-9);
  EXPECT_NEAR(sigma.z(), 1.0, 1e-12);  // 0.1 W20
  EXPECT_NEAR(sigma.x(), 1.0 / std::pow(k, 0.4), 1e-12);
  EXPECT_DOUBLE_EQ(sigma.x(), sigma.y());
  // Below 10 ft the 10 ft values hold.
  Vec3 L0, s0, L1, s1;
  Wind::Scales(10.0, 0.5, &L0, &s0);
  Wind::Scales(10.0, 3.048, &L1, &s1);
  EXPECT_NEAR((L0 - L1).norm(), 0.0, 1e-9);
  EXPECT_NEAR((s0 - s1).norm(), 0.0, 1e-12);
}

TEST(Wind, CalmIsExactlyTheMean) {
  WindParams p;
  p.mean_G = Vec3(1.0, -2.0, 0.5);
  Wind w(p, 7);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(w.Step(1e-3, 1.0), p.mean_G);
}

TEST(Wind, TurbulenceHasTheDrydenStatistics) {
  WindParams p;
  // 10 ft and a strong mean wind: short correlation times (T_u ~ 1.2 s), so that a 4000 s
  // record pins the statistics down to a few per cent.
  p.mean_G = Vec3(12.0, 16.0, 0.0);
  p.w20 = 10.0;
  Vec3 L, sigma;
  const double h = 3.048;
  Wind::Scales(p.w20, h, &L, &sigma);
  const double dt = 0.01;  // a coarser step for a long record: the filters are exact in dt
  const int n = 400000;    // 4000 s: ~200 correlation times of u
  Wind w(p, 3);
  std::vector<Vec3> s(n);
  // In the wind axes: u along the mean wind, v across it (left), w up.
  const Vec3 u_dir = p.mean_G.normalized(), v_dir = Vec3::UnitZ().cross(u_dir);
  for (int k = 0; k < n; ++k) {
    const Vec3 d = w.Step(dt, h) - p.mean_G;
    s[k] = Vec3(d.dot(u_dir), d.dot(v_dir), d.z());
  }
  Vec3 mean = Vec3::Zero(), var = Vec3::Zero();
  for (const Vec3& x : s) mean += x / n;
  for (const Vec3& x : s) var += (x - mean).cwiseProduct(x - mean) / n;
  std::printf("Dryden sigma (u, v, w): measured (%.3f, %.3f, %.3f), model (%.3f, %.3f, %.3f)\n",
              std::sqrt(var.x()), std::sqrt(var.y()), std::sqrt(var.z()), sigma.x(), sigma.y(),
              sigma.z());
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::sqrt(var[i]), sigma[i], 0.05 * sigma[i]) << i;
  // u autocorrelation at lag T_u = L_u / V is 1/e (first-order Dryden longitudinal form).
  const int lag = static_cast<int>(std::round(L.x() / 20.0 / dt));
  double c = 0;
  for (int k = 0; k + lag < n; ++k) c += (s[k].x() - mean.x()) * (s[k + lag].x() - mean.x());
  c /= (n - lag) * var.x();
  std::printf("u autocorrelation at T_u: %.3f (model %.3f)\n", c, std::exp(-1.0));
  EXPECT_NEAR(c, std::exp(-1.0), 0.04);
  // v autocorrelation of the lateral Dryden form, (1 - tau / (2 T)) e^{-tau/T}: 0.5/e at T_v.
  double cv = 0;
  for (int k = 0; k + lag < n; ++k) cv += (s[k].y() - mean.y()) * (s[k + lag].y() - mean.y());
  cv /= (n - lag) * var.y();
  std::printf("v autocorrelation at T_v: %.3f (model %.3f)\n", cv, 0.5 * std::exp(-1.0));
  EXPECT_NEAR(cv, 0.5 * std::exp(-1.0), 0.04);
}

TEST(Wind, SameSeedSameWindOtherSeedOther) {
  WindParams p;
  p.w20 = 5.0;
  Wind a(p, 11), b(p, 11), c(p, 12);
  bool differs = false;
  for (int k = 0; k < 1000; ++k) {
    const Vec3 x = a.Step(1e-3, 2.0), y = b.Step(1e-3, 2.0), z = c.Step(1e-3, 2.0);
    EXPECT_EQ(x, y);
    differs = differs || x != z;
  }
  EXPECT_TRUE(differs);
}

}  // namespace
}  // namespace quadland::sim
