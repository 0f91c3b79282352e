// PID (controller/pid.h): model terms, no derivative kick, anti-windup, limits, wrapping,
// robustness to bad input.
#include "controller/pid.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/geometry.h"
#include "common/rng.h"

namespace quadland::controller {
namespace {

PidGains Gains(double kp, double ki, double kd) {
  PidGains g = MakeGains(kp, ki, kd, std::numeric_limits<double>::infinity());
  return g;
}

TEST(Pid, TermsFollowTheModel) {
  Pid pid(Gains(2.0, 0.5, 0.3));
  const double dt = 0.1;
  // Measurement 1 -> 1.2 while the set point stays 3.
  double u = pid.Step(3.0, 1.0, dt);
  EXPECT_DOUBLE_EQ(pid.p_term(), 2.0 * 2.0);
  EXPECT_DOUBLE_EQ(pid.integral(), 0.5 * 2.0 * dt);
  EXPECT_DOUBLE_EQ(pid.d_term(), 0.0);  // first call: no history, no kick
  EXPECT_DOUBLE_EQ(u, 4.0 + 0.1);
  u = pid.Step(3.0, 1.2, dt);
  EXPECT_DOUBLE_EQ(pid.p_term(), 2.0 * 1.8);
  EXPECT_NEAR(pid.integral(), 0.1 + 0.5 * 1.8 * dt, 1e-12);
  EXPECT_NEAR(pid.d_term(), -0.3 * (0.2 / dt), 1e-12);  // derivative of the measurement
  EXPECT_NEAR(u, pid.p_term() + pid.integral() + pid.d_term(), 1e-12);
}

TEST(Pid, NoDerivativeKickOnSetPointStep) {
  Pid pid(Gains(1.0, 0.0, 5.0));
  const double dt = 0.01;
  for (int i = 0; i < 10; ++i) pid.Step(0.0, 0.0, dt);
  const double u = pid.Step(1.0, 0.0, dt);  // set point steps by 1, measurement constant
  EXPECT_DOUBLE_EQ(pid.d_term(), 0.0);
  EXPECT_DOUBLE_EQ(u, 1.0);  // P only; derivative on the error would add kd/dt = 500
}

TEST(Pid, DerivativeOpposesMeasurementMotion) {
  Pid pid(Gains(0.0, 0.0, 2.0));
  pid.Update(0.0, 0.5, 0.02);
  EXPECT_DOUBLE_EQ(pid.output(), -1.0);
  pid.Update(0.0, -0.25, 0.02);
  EXPECT_DOUBLE_EQ(pid.output(), 0.5);
}

TEST(Pid, DerivativeFilterIsFirstOrder) {
  PidGains g = Gains(0.0, 0.0, 1.0);
  g.derivative_tau = 0.1;
  Pid pid(g);
  const double dt = 0.01;
  pid.Update(0.0, 0.0, dt);
  pid.Update(0.0, 1.0, dt);  // rate steps to 1
  EXPECT_NEAR(pid.d_term(), -(1.0 - std::exp(-dt / 0.1)), 1e-12);
  for (int i = 0; i < 200; ++i) pid.Update(0.0, 1.0, dt);
  EXPECT_NEAR(pid.d_term(), -1.0, 1e-6);
}

TEST(Pid, OutputLimitsHoldForAnyInput) {
  PidGains g = MakeGains(3.0, 2.0, 0.5, 1.0);
  g.out_min = -0.25;
  g.out_max = 0.4;
  for (AntiWindup aw : {AntiWindup::kClamp, AntiWindup::kBackCalculation}) {
    g.anti_windup = aw;
    Pid pid(g);
    Rng rng(7, Stream::kScene);
    for (int i = 0; i < 5000; ++i) {
      const double u = pid.Step(rng.Uniform(-10, 10), rng.Uniform(-10, 10), rng.Uniform(1e-4, 0.2));
      ASSERT_TRUE(std::isfinite(u));
      ASSERT_GE(u, -0.25);
      ASSERT_LE(u, 0.4);
      ASSERT_LE(std::abs(pid.integral()), 1.0);
    }
  }
}

TEST(Pid, LimitsNeedNotContainZero) {
  PidGains g = Gains(1.0, 0.0, 0.0);
  g.out_min = 2.0;
  g.out_max = 3.0;
  Pid pid(g);
  EXPECT_DOUBLE_EQ(pid.output(), 2.0);
  EXPECT_DOUBLE_EQ(pid.Update(NAN, 0.0, 0.1), 2.0);
}

// Saturated for a long time with a persistent error, then the error reverses: with clamping
// the integrator stays where it was when saturation began, so the output leaves saturation at
// once; a naive integrator would have wound up to ki * e * T and stay saturated for ~T.
TEST(Pid, ClampingAntiWindupStopsIntegrationInSaturation) {
  PidGains g = Gains(1.0, 1.0, 0.0);
  g.out_min = -1.0;
  g.out_max = 1.0;
  Pid pid(g);
  const double dt = 0.01;
  for (int i = 0; i < 1000; ++i) pid.Update(5.0, 0.0, dt);  // 10 s at e = 5
  EXPECT_TRUE(pid.saturated());
  EXPECT_DOUBLE_EQ(pid.output(), 1.0);
  EXPECT_LT(pid.integral(), 1e-9) << "P alone saturates, so I never grows";  // naive: 50
  const double u = pid.Update(-0.5, 0.0, dt);
  EXPECT_LT(u, 0.0) << "leaves saturation on the first reversed sample";
}

TEST(Pid, IntegralLimitBoundsTheIntegralTerm) {
  Pid pid(MakeGains(0.0, 10.0, 0.0, 0.3));
  for (int i = 0; i < 100; ++i) pid.Update(1.0, 0.0, 0.1);
  EXPECT_DOUBLE_EQ(pid.integral(), 0.3);
  for (int i = 0; i < 100; ++i) pid.Update(-1.0, 0.0, 0.1);
  EXPECT_DOUBLE_EQ(pid.integral(), -0.3);
  pid.set_integral(5.0);
  EXPECT_DOUBLE_EQ(pid.integral(), 0.3);
}

TEST(Pid, BackCalculationDrainsTheIntegratorWhileSaturated) {
  PidGains g = Gains(0.0, 1.0, 0.0);
  g.out_min = -1.0;
  g.out_max = 1.0;
  g.anti_windup = AntiWindup::kBackCalculation;
  g.back_calc_gain = 4.0;
  Pid pid(g);
  const double dt = 0.001;
  for (int i = 0; i < 20000; ++i) pid.Update(2.0, 0.0, dt);
  // Equilibrium: ki e + kb (u_sat - I) = 0  =>  I = 1 + ki e / kb = 1.5 (naive: 40).
  EXPECT_NEAR(pid.integral(), 1.5, 1e-3);
  EXPECT_DOUBLE_EQ(pid.output(), 1.0);
}

TEST(Pid, AngleVariantWrapsErrorAndRate) {
  Pid pid(Gains(1.0, 0.0, 1.0));
  const double dt = 0.1;
  double u = pid.StepAngle(3.1, -3.1, dt);  // the short way is -0.083 rad, not +6.2
  EXPECT_NEAR(u, WrapAngle(3.1 + 3.1), 1e-12);
  EXPECT_LT(u, 0.0);
  // Measurement crosses +-pi: the rate is the small real motion, not 2 pi / dt.
  pid.StepAngle(0.0, 3.13, dt);
  pid.StepAngle(0.0, -3.13, dt);
  EXPECT_NEAR(pid.d_term(), -1.0 * WrapAngle(-3.13 - 3.13) / dt, 1e-9);
  EXPECT_LT(std::abs(pid.d_term()), 0.3);
}

TEST(Pid, BadInputLeavesStateUntouched) {
  Pid pid(Gains(1.0, 1.0, 1.0));
  pid.Step(1.0, 0.0, 0.1);
  const double u = pid.output(), i = pid.integral();
  for (double dt : {0.0, -0.1, double(NAN), double(INFINITY)})
    EXPECT_DOUBLE_EQ(pid.Step(1.0, 0.5, dt), u);
  EXPECT_DOUBLE_EQ(pid.Step(NAN, 0.5, 0.1), u);
  EXPECT_DOUBLE_EQ(pid.Step(1.0, INFINITY, 0.1), u);
  EXPECT_DOUBLE_EQ(pid.Update(1.0, NAN, 0.1), u);
  EXPECT_DOUBLE_EQ(pid.integral(), i);
}

TEST(Pid, ResetClearsAndResetDerivativeKeepsIntegral) {
  Pid pid(Gains(1.0, 1.0, 1.0));
  pid.Step(1.0, 0.0, 0.1);
  pid.Step(1.0, 0.2, 0.1);
  const double i = pid.integral();
  pid.ResetDerivative();
  EXPECT_DOUBLE_EQ(pid.integral(), i);
  pid.Step(1.0, 5.0, 0.1);  // a jump after the reset is not differentiated
  EXPECT_DOUBLE_EQ(pid.d_term(), 0.0);
  pid.Reset();
  EXPECT_DOUBLE_EQ(pid.integral(), 0.0);
  EXPECT_DOUBLE_EQ(pid.output(), 0.0);
}

TEST(Pid, RejectsInvalidGains) {
  EXPECT_THROW(Pid(Gains(-1, 0, 0)), std::invalid_argument);
  EXPECT_THROW(Pid(Gains(NAN, 0, 0)), std::invalid_argument);
  PidGains g = Gains(1, 0, 0);
  g.out_min = 1;
  g.out_max = 0;
  EXPECT_THROW(Pid{g}, std::invalid_argument);
  g = MakeGains(1, 0, 0, -1);
  EXPECT_THROW(Pid{g}, std::invalid_argument);
}

}  // namespace
}  // namespace quadland::controller
