// Hover controller (controller/hover.h): Eq. 3.6 frame, SPEC §2 signs, hover thrust, yaw
// wrapping, latency compensation, derivative between frames, limits, blind flight, parsing.
#include "controller/hover.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/rng.h"

namespace quadland::controller {
namespace {

PoseEstimate At(const Vec3& p, double yaw, double t, const Vec3& v = Vec3::Zero(),
                bool has_v = true) {
  PoseEstimate e;
  e.valid = true;
  e.t = t;
  e.p_G_B = p;
  e.yaw = yaw;
  e.has_velocity = has_v;
  e.v_G_B = v;
  return e;
}

HoverTarget TargetAt(const Vec3& p, double yaw = 0.0) {
  HoverTarget target;
  target.p_G_d = p;
  target.yaw_d = yaw;
  return target;
}

// Direction of the horizontal thrust component in G for a command at heading yaw.
Eigen::Vector2d HorizontalThrust(const Trpy& c, double yaw) {
  return (RotationFromEuler({c.roll, c.pitch, yaw}) * Vec3::UnitZ()).head<2>();
}

TEST(Hover, AtTheSetPointCommandsTheWeightAndLevel) {
  HoverController h;
  const Trpy c = h.Step(0.0, 0.02, TargetAt(Vec3(0, 0, 1)), At(Vec3(0, 0, 1), 0.3, 0.0));
  EXPECT_NEAR(c.thrust, 1.0 * 9.81, 1e-12);
  EXPECT_NEAR(c.roll, 0.0, 1e-12);
  EXPECT_NEAR(c.pitch, 0.0, 1e-12);
  EXPECT_NEAR(c.yaw_rate, -1.2 * 0.3 - 0.05 * 0.3 * 0.02, 1e-12);  // P + I of Eq. 3.8
}

TEST(Hover, SignConventionsOfSpecSection2) {
  HoverController h;
  // Target 0.2 m toward +X_G at yaw 0: positive pitch, no roll.
  Trpy c = h.Step(0.0, 0.02, TargetAt(Vec3(0.2, 0, 1)), At(Vec3(0, 0, 1), 0.0, 0.0));
  EXPECT_GT(c.pitch, 0.0);
  EXPECT_NEAR(c.roll, 0.0, 1e-12);
  h.Reset();
  // Target toward +Y_G at yaw 0: negative roll (positive roll tilts thrust toward -Y_G).
  c = h.Step(0.0, 0.02, TargetAt(Vec3(0, 0.2, 1)), At(Vec3(0, 0, 1), 0.0, 0.0));
  EXPECT_LT(c.roll, 0.0);
  EXPECT_NEAR(c.pitch, 0.0, 1e-12);
}

// Eq. 3.6: whatever the heading, the commanded tilt pushes the thrust toward the target.
TEST(Hover, ThrustTiltsTowardTheTargetForAnyHeading) {
  Rng rng(3, Stream::kScene);
  for (int i = 0; i < 500; ++i) {
    HoverController h;
    const double yaw = rng.Uniform(-M_PI, M_PI);
    const Vec3 p(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(0.5, 2));
    const Vec3 d(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), 0.0);
    const Trpy c = h.Step(0.0, 0.02, TargetAt(p + d, yaw), At(p, yaw, 0.0));
    const Eigen::Vector2d dir = HorizontalThrust(c, yaw);
    ASSERT_GT(dir.dot(d.head<2>()), 0.0) << "yaw " << yaw;
    // Equal x/y gains: the tilt direction is exactly the error direction (small angles).
    ASSERT_NEAR(dir.normalized().dot(d.head<2>().normalized()), 1.0, 2e-3);
  }
}

TEST(Hover, ThrustCompensatesTilt) {
  HoverController h;
  // Large error: roll and pitch saturate at max_tilt; thrust = m g / (cos r cos p).
  const Trpy c = h.Step(0.0, 0.02, TargetAt(Vec3(5, 5, 1)), At(Vec3(0, 0, 1), 0.0, 0.0));
  EXPECT_DOUBLE_EQ(c.pitch, 0.25);
  EXPECT_DOUBLE_EQ(c.roll, -0.25);
  EXPECT_NEAR(c.thrust, 9.81 / (std::cos(0.25) * std::cos(0.25)), 1e-9);
}

TEST(Hover, HeightErrorChangesThrust) {
  HoverController h;
  const Trpy up = h.Step(0.0, 0.02, TargetAt(Vec3(0, 0, 1.1)), At(Vec3(0, 0, 1), 0.0, 0.0));
  EXPECT_NEAR(up.thrust, 1.0 * (9.81 + 2.5 * 0.1 + 0.8 * 0.1 * 0.02), 1e-9);
  h.Reset();
  const Trpy sinking =
      h.Step(0.0, 0.02, TargetAt(Vec3(0, 0, 1)), At(Vec3(0, 0, 1), 0.0, 0.0, Vec3(0, 0, -0.5)));
  EXPECT_NEAR(sinking.thrust, 9.81 + 2.4 * 0.5, 1e-9);  // D on the measured velocity
}

TEST(Hover, VelocityFeedForwardRemovesTheBrakeOfARamp) {
  HoverController h;
  HoverTarget target = TargetAt(Vec3(0, 0, 1));
  target.v_G_d = Vec3(0, 0, -0.2);
  const Trpy c = h.Step(0.0, 0.02, target, At(Vec3(0, 0, 1), 0.0, 0.0, Vec3(0, 0, -0.2)));
  EXPECT_NEAR(c.thrust, 9.81, 1e-9);
}

TEST(Hover, YawErrorIsWrapped) {
  HoverController h;
  // From -3.0 rad to +3.0 rad the short way is -0.283 rad: turn clockwise.
  Trpy c = h.Step(0.0, 0.02, TargetAt(Vec3(0, 0, 1), 3.0), At(Vec3(0, 0, 1), -3.0, 0.0));
  EXPECT_LT(c.yaw_rate, 0.0);
  EXPECT_NEAR(c.yaw_rate, 1.2 * WrapAngle(6.0) + 0.05 * WrapAngle(6.0) * 0.02, 1e-9);
  // A huge error saturates at max_yaw_rate.
  h.Reset();
  c = h.Step(0.0, 0.02, TargetAt(Vec3(0, 0, 1), 3.0), At(Vec3(0, 0, 1), 0.0, 0.0));
  EXPECT_DOUBLE_EQ(c.yaw_rate, 1.0);
}

TEST(Hover, LatencyCompensationExtrapolatesWithVelocity) {
  // An estimate 0.1 s old with velocity v equals a current estimate at p + 0.1 v.
  HoverController a, b;
  const Vec3 v(0.3, -0.2, 0.1);
  const Trpy late =
      a.Step(1.0, 0.02, TargetAt(Vec3(0, 0, 1)), At(Vec3(0.1, 0.1, 0.9), 0.2, 0.9, v));
  const Trpy now =
      b.Step(1.0, 0.02, TargetAt(Vec3(0, 0, 1)), At(Vec3(0.1, 0.1, 0.9) + 0.1 * v, 0.2, 1.0, v));
  EXPECT_NEAR(late.pitch, now.pitch, 1e-12);
  EXPECT_NEAR(late.roll, now.roll, 1e-12);
  EXPECT_NEAR(late.thrust, now.thrust, 1e-12);
  // ... but never more than max_prediction ahead.
  HoverParams p;
  p.max_prediction = 0.05;
  HoverController c(p), d(p);
  const Trpy capped =
      c.Step(1.0, 0.02, TargetAt(Vec3(0, 0, 1)), At(Vec3(0.1, 0.1, 0.9), 0.2, 0.5, v));
  const Trpy ref =
      d.Step(1.0, 0.02, TargetAt(Vec3(0, 0, 1)), At(Vec3(0.1, 0.1, 0.9) + 0.05 * v, 0.2, 1.0, v));
  EXPECT_NEAR(capped.pitch, ref.pitch, 1e-12);
}

// Without an estimated velocity the controller differentiates successive estimates, and only
// when a new one arrives: running at 50 Hz on 15 Hz frames gives no spikes between frames.
TEST(Hover, DifferentiatesOnlyNewEstimates) {
  HoverParams params;
  params.velocity_tau = 0.0;  // raw finite differences, to compare exactly
  params.max_prediction = 0.0;
  HoverController h(params);
  const Vec3 v(0.15, 0, 0);
  double last_frame = -1;
  PoseEstimate est;
  double d_max = -1e9, d_min = 1e9, v_max = -1e9, v_min = 1e9;
  for (int k = 0; k < 200; ++k) {
    const double t = k * 0.02;
    const double frame_t = std::floor(t * 15.0) / 15.0;
    if (frame_t != last_frame) {
      est = At(v * frame_t, 0.0, frame_t, Vec3::Zero(), /*has_v=*/false);
      last_frame = frame_t;
    }
    h.Step(t, 0.02, TargetAt(Vec3(0, 0, 0)), est);
    if (t > 0.2) {
      d_max = std::max(d_max, h.pid_x().d_term());
      d_min = std::min(d_min, h.pid_x().d_term());
      v_max = std::max(v_max, h.last_velocity_G().x());
      v_min = std::min(v_min, h.last_velocity_G().x());
    }
  }
  // The finite-difference velocity is exact at every step, frames or not (no spikes); the
  // D term differs from -kd v only by the small dead-reckoned change within a frame.
  EXPECT_NEAR(v_max, 0.15, 1e-9);
  EXPECT_NEAR(v_min, 0.15, 1e-9);
  EXPECT_NEAR(d_max, -0.20 * 0.15, 0.02);
  EXPECT_NEAR(d_min, -0.20 * 0.15, 0.02);
}

TEST(Hover, OutputsFiniteAndWithinLimitsForRandomInput) {
  const HoverParams P;
  Rng rng(11, Stream::kScene);
  HoverController h;
  for (int i = 0; i < 20000; ++i) {
    const double s = rng.Bernoulli(0.1) ? 1e6 : 3.0;  // occasionally absurd values
    PoseEstimate e =
        At(Vec3(rng.Uniform(-s, s), rng.Uniform(-s, s), rng.Uniform(-s, s)), rng.Uniform(-50, 50),
           i * 0.02 - rng.Uniform(0, 2),
           Vec3(rng.Uniform(-s, s), rng.Uniform(-s, s), rng.Uniform(-s, s)), rng.Bernoulli(0.5));
    e.valid = !rng.Bernoulli(0.05);
    if (rng.Bernoulli(0.02)) e.p_G_B.x() = NAN;
    if (rng.Bernoulli(0.02)) e.yaw = INFINITY;
    const HoverTarget target = TargetAt(
        Vec3(rng.Uniform(-s, s), rng.Uniform(-s, s), rng.Uniform(-s, s)), rng.Uniform(-10, 10));
    const Trpy c = h.Step(i * 0.02, rng.Bernoulli(0.02) ? -1.0 : 0.02, target, e);
    ASSERT_TRUE(std::isfinite(c.thrust) && std::isfinite(c.roll) && std::isfinite(c.pitch) &&
                std::isfinite(c.yaw_rate));
    ASSERT_LE(std::abs(c.roll), P.max_tilt);
    ASSERT_LE(std::abs(c.pitch), P.max_tilt);
    ASSERT_LE(std::abs(c.yaw_rate), P.max_yaw_rate);
    ASSERT_GE(c.thrust, P.thrust_min);
    ASSERT_LE(c.thrust, P.thrust_max);
  }
}

TEST(Hover, BlindHoldsTheLearntTrimAndBrakesTheLastVelocity) {
  HoverController h;
  // Learn a trim: hold a position with a constant pitch need (the integrator builds up).
  for (int k = 0; k < 3000; ++k) {
    h.Step(k * 0.02, 0.02, TargetAt(Vec3(0.05, 0, 1)), At(Vec3(0, 0, 1), 0.0, k * 0.02));
  }
  const Eigen::Vector3d trim = h.trim();
  EXPECT_GT(trim.y(), 0.0);  // pitch trim toward +X
  // Last velocity 0.2 m/s toward +X: braking pitches back for blind_brake_time, then trim.
  h.Step(60.0, 0.02, TargetAt(Vec3(0.05, 0, 1)), At(Vec3(0, 0, 1), 0.0, 60.0, Vec3(0.2, 0, 0)));
  const Eigen::Vector3d trim2 = h.trim();
  Trpy c = h.Blind(60.1, 0.0);
  // (plus the small velocity change dead-reckoned from the last step's command: ~0.002 rad)
  EXPECT_NEAR(c.pitch, trim2.y() - 0.2 / 0.5 / 9.81, 0.003);
  EXPECT_LT(c.pitch, trim2.y() - 0.03);
  EXPECT_DOUBLE_EQ(c.yaw_rate, 0.0);
  c = h.Blind(60.7, 0.0);
  EXPECT_NEAR(c.pitch, trim2.y(), 1e-12);
  EXPECT_NEAR(c.roll, trim2.x(), 1e-12);
  EXPECT_NEAR(c.thrust,
              9.81 * (1 + 0.0) * 1.0 / (std::cos(c.roll) * std::cos(c.pitch)) +
                  trim2.z() / (std::cos(c.roll) * std::cos(c.pitch)),
              1e-9);
  // Vertical acceleration demand adds to the trim.
  const Trpy up = h.Blind(60.8, 1.0);
  EXPECT_NEAR(up.thrust - c.thrust, 1.0 / (std::cos(c.roll) * std::cos(c.pitch)), 1e-9);
}

// Blind flight on a propagated vertical velocity: a_z = trim + gain (v_z_d - v_z), capped.
TEST(Hover, BlindVerticalClosesAVelocityLoopOnTheTrim) {
  HoverController h;
  for (int k = 0; k < 500; ++k) {
    h.Step(k * 0.02, 0.02, TargetAt(Vec3(0, 0, 1)), At(Vec3(0, 0, 1), 0.0, k * 0.02));
  }
  const double trim_z = h.trim().z();
  const double gain = h.params().blind_velocity_gain;
  const auto a_z_of = [](const Trpy& c) {
    return c.thrust * std::cos(c.roll) * std::cos(c.pitch) / 1.0 - 9.81;
  };
  // At the demanded speed: the trim; climbing faster than demanded: less thrust, and vice versa.
  Trpy c = h.BlindVertical(10.0, 0.0, 0.0);
  EXPECT_NEAR(a_z_of(c), trim_z, 1e-9);
  c = h.BlindVertical(10.02, 0.2, 0.0);
  EXPECT_NEAR(a_z_of(c), trim_z - gain * 0.2, 1e-9);
  c = h.BlindVertical(10.04, -0.3, 0.0);
  EXPECT_NEAR(a_z_of(c), trim_z + gain * 0.3, 1e-9);
  // Feed-forward adds; the cap bounds it; the descent limit still holds.
  c = h.BlindVertical(10.06, 0.0, 0.0, 0.5);
  EXPECT_NEAR(a_z_of(c), trim_z + 0.5, 1e-9);
  c = h.BlindVertical(10.08, -0.5, 0.0, 0.0, trim_z - 0.2);
  EXPECT_NEAR(a_z_of(c), trim_z - 0.2, 1e-9);
  c = h.BlindVertical(10.1, 10.0, 0.0);
  EXPECT_NEAR(a_z_of(c), -h.params().max_descent_accel, 1e-9);
  // No velocity: the open-loop Blind().
  const Trpy open = h.Blind(10.12, 0.3);
  c = h.BlindVertical(10.14, std::nan(""), 0.0, 0.3);
  EXPECT_NEAR(c.thrust, open.thrust, 1e-9);
}

TEST(Hover, InvalidEstimateFliesBlind) {
  HoverController h;
  PoseEstimate e;
  e.valid = false;
  const Trpy c = h.Step(0.0, 0.02, TargetAt(Vec3(1, 1, 1)), e);
  EXPECT_NEAR(c.thrust, 9.81, 1e-12);
  EXPECT_DOUBLE_EQ(c.roll, 0.0);
  EXPECT_DOUBLE_EQ(c.pitch, 0.0);
}

TEST(Hover, ParsesAndRejects) {
  config::Map m(
      YAML::Load("mass: 1.3\nmax_tilt: 0.2\nxy: {kp: 0.2, anti_windup: back_calculation}\n"),
      "scene.yaml", "controller.hover");
  const HoverParams p = ParseHoverParams(m);
  EXPECT_DOUBLE_EQ(p.mass, 1.3);
  EXPECT_DOUBLE_EQ(p.max_tilt, 0.2);
  EXPECT_DOUBLE_EQ(p.xy.kp, 0.2);
  EXPECT_DOUBLE_EQ(p.xy.kd, HoverParams{}.xy.kd);  // defaults kept
  EXPECT_EQ(p.xy.anti_windup, AntiWindup::kBackCalculation);
  for (const char* bad : {"mass: 0", "max_tilt: 1.0", "typo: 1", "xy: {kp: -1}", "xy: {kq: 1}",
                          "thrust_min: 30", "z: {anti_windup: none}", "max_descent_accel: 10"}) {
    config::Map b(YAML::Load(bad), "scene.yaml", "controller.hover");
    EXPECT_THROW(ParseHoverParams(b), config::ConfigError) << bad;
  }
}

}  // namespace
}  // namespace quadland::controller
