// Must-show b (issue 2): the Eq. 2.11 mixer round trip U -> Omega -> U, and saturation reports.
#include "sim/mixer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "common/rng.h"
#include "sim/vehicle.h"

namespace quadland::sim {
namespace {

RotorParams DefaultRotors() {
  return LoadVehicle(std::string(QL_SOURCE_DIR) + "/assets/vehicles/ux4001.yaml").rotors;
}

double RelErr(const Inputs& a, const Inputs& b) {
  // Relative to the size of the inputs (per component would divide by ~0 for a zero torque).
  double num = 0, den = 0;
  for (int i = 0; i < 4; ++i) {
    num = std::max(num, std::abs(a[i] - b[i]));
    den = std::max(den, std::abs(b[i]));
  }
  return num / den;
}

TEST(Mixer, RoundTripUnsaturated) {
  const RotorParams p = DefaultRotors();
  Rng rng(42, Stream::kScene);
  double worst = 0, worst_omega = 0;
  for (int k = 0; k < 10000; ++k) {
    // Feasible U: produced by rotor speeds inside the limits.
    RotorSpeeds w;
    for (double& x : w) x = rng.Uniform(50.0, 890.0);
    const Inputs U = Unmix(p, w);
    const MixResult m = Mix(p, U);
    ASSERT_FALSE(m.saturated) << "k=" << k;
    worst = std::max(worst, RelErr(Unmix(p, m.omega), U));
    for (int i = 0; i < 4; ++i)
      worst_omega = std::max(worst_omega, std::abs(m.omega[i] - w[i]) / w[i]);
  }
  std::printf(
      "mixer round trip over 10000 random feasible U: max relative error %.3g (Omega %.3g)\n",
      worst, worst_omega);
  EXPECT_LE(worst, 1e-9);
  EXPECT_LE(worst_omega, 1e-9);
}

TEST(Mixer, HoverIsFourEqualSpeeds) {
  const RotorParams p = DefaultRotors();
  const MixResult m = Mix(p, {9.81, 0, 0, 0});
  EXPECT_FALSE(m.saturated);
  for (double w : m.omega) EXPECT_NEAR(w, std::sqrt(9.81 / (4 * p.b)), 1e-9);
}

TEST(Mixer, SignsFollowTheRotorLayout) {
  const RotorParams p = DefaultRotors();
  // Positive roll torque about X_B: left rotor (4) faster than right (2).
  MixResult m = Mix(p, {9.81, 0.05, 0, 0});
  EXPECT_GT(m.omega[3], m.omega[1]);
  // Positive pitch torque about Y_B (nose down in FLU): rear (3) faster than front (1).
  m = Mix(p, {9.81, 0, 0.05, 0});
  EXPECT_GT(m.omega[2], m.omega[0]);
  // Positive yaw torque: rotors 2 and 4 faster.
  m = Mix(p, {9.81, 0, 0, 0.01});
  EXPECT_GT(m.omega[1], m.omega[0]);
}

TEST(Mixer, SaturationIsReported) {
  const RotorParams p = DefaultRotors();
  const double max_thrust = 4 * p.b * p.omega_max * p.omega_max;
  MixResult m = Mix(p, {1.01 * max_thrust, 0, 0, 0});
  EXPECT_TRUE(m.saturated);
  for (double w : m.omega) EXPECT_LE(w, p.omega_max);
  m = Mix(p, {-1.0, 0, 0, 0});  // negative thrust: rotors at omega_min
  EXPECT_TRUE(m.saturated);
  m = Mix(p, {9.81, 5.0, 0, 0});  // roll torque beyond what the arm can give at this thrust
  EXPECT_TRUE(m.saturated);
  m = Mix(p, {std::numeric_limits<double>::quiet_NaN(), 0, 0, 0});
  EXPECT_TRUE(m.saturated);
  for (double w : m.omega) EXPECT_TRUE(std::isfinite(w));
  m = Mix(p, {0.99 * max_thrust, 0, 0, 0});
  EXPECT_FALSE(m.saturated);
}

}  // namespace
}  // namespace quadland::sim
