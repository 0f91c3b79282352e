// Landing state machine (controller/landing.h): every transition, the guards that block each,
// entry times, final states, the reference-point projection, determinism and a property test.
// Inputs are synthetic (no plant): the vehicle is wherever the test says it is.
#include "controller/landing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "common/rng.h"
#include "controller/params.h"

namespace quadland::controller {
namespace {

const Eigen::Vector2d kCentre(319.5, 239.5);

// Drives a LandingController with synthetic inputs at 50 Hz.
class Driver {
 public:
  explicit Driver(const LandingParams& lp = {}, const HoverParams& hp = {}) : ctl(hp, lp) {}

  // The board is seen in this step: a fresh pose at p (yaw) and its reference pixel.
  LandingOutputs Seen(const Vec3& p, double yaw = 0.0, const Eigen::Vector2d& px = kCentre) {
    in.pose.valid = true;
    in.pose.t = t;
    in.pose.p_G_B = p;
    in.pose.yaw = yaw;
    in.pose.has_velocity = true;
    in.pose.v_G_B = v_seen;
    in.t_detection = t;
    in.has_ref_pixel = true;
    in.ref_pixel = px;
    return StepNow();
  }
  // Nothing new arrives: the last pose and detection age.
  LandingOutputs Nothing() { return StepNow(); }
  // No estimate at all.
  LandingOutputs NoPose() {
    in.pose.valid = false;
    return StepNow();
  }
  LandingOutputs StepNow() {
    out = ctl.Step(t, dt, in);
    t += dt;
    return out;
  }
  // Repeats f until the state is s (true) or max_t seconds pass (false).
  bool Until(LandingState s, double max_t, const std::function<LandingOutputs()>& f) {
    const double t_end = t + max_t;
    while (t < t_end) {
      if (f().state == s) return true;
    }
    return false;
  }
  // Repeats f for duration seconds; false if the state changed.
  bool Stays(double duration, const std::function<LandingOutputs()>& f) {
    const LandingState s = ctl.state();
    const double t_end = t + duration;
    while (t < t_end) {
      if (f().state != s) return false;
    }
    return true;
  }

  LandingController ctl;
  Vec3 v_seen = Vec3::Zero();  // [m/s] velocity of the poses Seen() gives
  LandingInputs in;
  LandingOutputs out;
  double t = 0.0;
  double dt = 0.02;
};

const Vec3 kAbove(0.0, 0.0, 1.0);  // CM 1 m above the reference point: gear at 0.87 m

// Brings a driver to kAlign at kAbove.
void ToAlign(Driver& d) {
  ASSERT_EQ(d.Seen(kAbove).state, LandingState::kAlign);
  EXPECT_EQ(d.ctl.state_entry_time(), 0.0);
}

void ToDescend(Driver& d) {
  ToAlign(d);
  ASSERT_TRUE(d.Until(LandingState::kDescend, 10.0, [&] { return d.Seen(kAbove); }));
}

// ---------------------------------------------------------------------------------------------
// kAcquire

TEST(Landing, StartsInAcquireAndEntersAlignWhenTheBoardIsSeen) {
  Driver d;
  EXPECT_EQ(d.ctl.state(), LandingState::kAcquire);
  d.t = 3.0;
  const LandingOutputs o = d.Seen(kAbove);
  EXPECT_EQ(o.state, LandingState::kAlign);
  EXPECT_TRUE(o.state_changed);
  EXPECT_STREQ(o.reason, "board acquired");
  EXPECT_EQ(o.state_entry_t, 3.0);
  EXPECT_NEAR(o.target.p_G_d.z(), 1.0, 1e-12) << "Z_d starts at the current height";
}

TEST(Landing, AcquireGuardNeedsFreshDetectionAndUsablePose) {
  Driver d;
  // A valid pose but no detection ever.
  d.in.pose.valid = true;
  d.in.pose.p_G_B = kAbove;
  for (int i = 0; i < 50; ++i) {
    d.in.pose.t = d.t;
    ASSERT_EQ(d.StepNow().state, LandingState::kAcquire);
  }
  // A detection older than lost_timeout.
  d.in.t_detection = d.t - 0.6;
  d.in.pose.t = d.t;
  EXPECT_EQ(d.StepNow().state, LandingState::kAcquire);
  // A fresh detection, but the pose is older than max_pose_age.
  d.in.t_detection = d.t;
  d.in.pose.t = d.t - 0.45;
  EXPECT_EQ(d.StepNow().state, LandingState::kAcquire);
  // A fresh detection but a non-finite pose.
  d.in.pose.t = d.t;
  d.in.pose.p_G_B.x() = NAN;
  EXPECT_EQ(d.StepNow().state, LandingState::kAcquire);
}

TEST(Landing, BoardNeverSeenGoesToTheLastResortAtAcquireTimeout) {
  for (LastResort lr : {LastResort::kLand, LastResort::kHover}) {
    LandingParams p;
    p.tuning.acquire_timeout = 4.0;
    p.tuning.last_resort = lr;
    Driver d(p);
    ASSERT_TRUE(d.Stays(3.98, [&] { return d.NoPose(); }));
    const LandingState expected =
        lr == LastResort::kLand ? LandingState::kLandInPlace : LandingState::kAbortHover;
    ASSERT_TRUE(d.Until(expected, 0.1, [&] { return d.NoPose(); }));
    EXPECT_NEAR(d.out.state_entry_t, 4.0, 1e-9);
    EXPECT_STREQ(d.out.reason, "board never seen: acquire_timeout");
    EXPECT_EQ(d.out.final, lr == LastResort::kHover);
  }
}

TEST(Landing, AcquireClimbsBlindToWidenTheView) {
  // Defaults: acquire_climb 1.5 m, acquire_climb_accel 1 m/s^2, acquire_climb_speed 1 m/s: a
  // trapezoid of +a for 1 s, coast at 1 m/s for 0.5 s, -a for 1 s (0.5 + 0.5 + 0.5 m).
  Driver d;
  const double a = 1.0;
  double sum[3] = {0, 0, 0};
  int n[3] = {0, 0, 0};
  while (d.t < 2.5 - 1e-9) {
    const int phase = d.t < 1.0 - 1e-9 ? 0 : (d.t < 1.5 - 1e-9 ? 1 : 2);
    sum[phase] += d.NoPose().trpy.thrust;
    ++n[phase];
  }
  EXPECT_NEAR(sum[0] / n[0], 9.81 + a, 0.02) << "accelerate";
  EXPECT_NEAR(sum[1] / n[1], 9.81, 0.02) << "coast at climb_speed";
  EXPECT_NEAR(sum[2] / n[2], 9.81 - a, 0.02) << "brake";
  d.NoPose();
  EXPECT_NEAR(d.NoPose().trpy.thrust, 9.81, 1e-9) << "then hover thrust";
  EXPECT_EQ(d.out.state, LandingState::kAcquire);
}

TEST(Landing, AcquireTurnsToSearchOnceTheBoardIsNotSeenForLostTimeout) {
  Driver d;
  // The first lost_timeout (0.5 s): no turn (the first frames of a start in view arrive).
  while (d.t < 0.5 - 1e-9) EXPECT_EQ(d.NoPose().trpy.yaw_rate, 0.0) << d.t;
  // Then acquire_yaw_rate (0.5 rad/s), for as long as kAcquire lasts (acquire_timeout, 6 s).
  for (int i = 0; i < 250; ++i) ASSERT_DOUBLE_EQ(d.NoPose().trpy.yaw_rate, 0.5) << d.t;
  EXPECT_EQ(d.out.state, LandingState::kAcquire);
  // Seen: kAlign holds the heading it has (no demand to turn further).
  const LandingOutputs o = d.Seen(kAbove);
  EXPECT_EQ(o.state, LandingState::kAlign);
  EXPECT_NEAR(o.trpy.yaw_rate, 0.0, 1e-9) << "at the target heading: no turn";
  // The rate is capped by the hover controller's max_yaw_rate, and 0 turns it off.
  LandingParams p;
  p.tuning.acquire_yaw_rate = 2.0;
  HoverParams h;
  h.max_yaw_rate = 0.8;
  Driver d2(p, h);
  while (d2.t < 1.0) d2.NoPose();
  EXPECT_DOUBLE_EQ(d2.out.trpy.yaw_rate, 0.8);
  p.tuning.acquire_yaw_rate = 0.0;
  Driver d3(p);
  while (d3.t < 1.0) EXPECT_EQ(d3.NoPose().trpy.yaw_rate, 0.0);
}

TEST(Landing, AcquireClimbStopsWhenTheBoardIsSeen) {
  Driver d;
  while (d.t < 1.2 - 1e-9) d.NoPose();  // mid-climb, coasting up at acquire_climb_speed
  const LandingOutputs o = d.Seen(kAbove);
  EXPECT_EQ(o.state, LandingState::kAlign);
  EXPECT_NEAR(o.state_entry_t, 1.2, 0.03);
  EXPECT_STREQ(o.reason, "board acquired");
}

// ---------------------------------------------------------------------------------------------
// kAlign -> kDescend and the four conditions of thesis 3.4.3

TEST(Landing, AlignEntersDescendOnceConditionsHeldForAlignTime) {
  Driver d;
  ToAlign(d);
  double first_all = NAN;
  while (d.t < 10.0) {
    const LandingOutputs o = d.Seen(kAbove);
    if (std::isnan(first_all) && o.conditions.All()) first_all = d.t - d.dt;
    if (o.state == LandingState::kDescend) break;
  }
  ASSERT_EQ(d.out.state, LandingState::kDescend);
  ASSERT_FALSE(std::isnan(first_all));
  EXPECT_GT(first_all, 0.5) << "the variability filter starts high and must settle";
  EXPECT_NEAR(d.out.state_entry_t - first_all, 1.0, 0.021) << "align_time";
  EXPECT_STREQ(d.out.reason, "aligned: descent conditions held");
}

TEST(Landing, HoverModeNeverDescends) {
  LandingParams p;
  p.tuning.mode = Mode::kHover;
  p.tuning.hover_height = 1.2;
  Driver d(p);
  ToAlign(d);
  EXPECT_NEAR(d.out.target.p_G_d.z(), 1.2, 1e-12);
  EXPECT_TRUE(d.Stays(30.0, [&] { return d.Seen(Vec3(0, 0, 1.2)); }));
  EXPECT_TRUE(d.out.conditions.All());
}

// Each condition alone blocks the descent.
TEST(Landing, ConditionAVariabilityBlocksDescent) {
  Driver d;
  ToAlign(d);
  // The estimate jitters +-30 cm horizontally every step (the pixel stays central): the
  // commands vary by ~+-0.05 rad and (a) fails.
  int k = 0;
  EXPECT_TRUE(d.Stays(8.0, [&] { return d.Seen(kAbove + Vec3((k++ % 2) ? 0.3 : -0.3, 0, 0)); }));
  EXPECT_FALSE(d.out.conditions.stable);
  EXPECT_GT(d.out.conditions.variability, 0.03);
  EXPECT_TRUE(d.out.conditions.centered && d.out.conditions.image_slow &&
              d.out.conditions.height_ok && d.out.conditions.yaw_ok);
}

TEST(Landing, ConditionBCentralRegionBlocksDescent) {
  Driver d;
  ToAlign(d);
  // Central region = half of 640 x 480: |u - 319.5| <= 160, |v - 239.5| <= 120.
  const Eigen::Vector2d outside = kCentre + Eigen::Vector2d(161, 0);
  EXPECT_TRUE(d.Stays(8.0, [&] { return d.Seen(kAbove, 0.0, outside); }));
  EXPECT_FALSE(d.out.conditions.centered);
  EXPECT_TRUE(d.out.conditions.stable);
  const Eigen::Vector2d inside = kCentre + Eigen::Vector2d(159, 119);
  EXPECT_TRUE(d.Until(LandingState::kDescend, 5.0, [&] { return d.Seen(kAbove, 0.0, inside); }));
}

TEST(Landing, ConditionCImageVelocityBlocksDescent) {
  Driver d;
  ToAlign(d);
  // A triangle wave of the pixel, 2 px per 20 ms frame = 100 px/s > 80 px/s, staying central.
  const auto triangle = [](int k) { return std::abs((k % 80) - 40) - 20.0; };
  int k = 0;
  EXPECT_TRUE(d.Stays(
      8.0, [&] { return d.Seen(kAbove, 0.0, kCentre + Eigen::Vector2d(2.0 * triangle(k++), 0)); }));
  EXPECT_FALSE(d.out.conditions.image_slow);
  EXPECT_GT(d.out.conditions.image_speed, 80.0);
  EXPECT_TRUE(d.out.conditions.centered);
  // 1 px per frame = 50 px/s passes (Eq. 3.11 with the frame interval).
  EXPECT_TRUE(d.Until(LandingState::kDescend, 5.0, [&] {
    return d.Seen(kAbove, 0.0, kCentre + Eigen::Vector2d(triangle(k++), 0));
  }));
}

TEST(Landing, ConditionDHeightBlocksDescent) {
  LandingParams p;
  p.tuning.hover_height = 1.0;
  Driver d(p);
  // Z = 1.13 > Z_d + Z_thresh = 1.12.
  ASSERT_EQ(d.Seen(Vec3(0, 0, 1.13)).state, LandingState::kAlign);
  EXPECT_TRUE(d.Stays(8.0, [&] { return d.Seen(Vec3(0, 0, 1.13)); }));
  EXPECT_FALSE(d.out.conditions.height_ok);
  EXPECT_TRUE(d.out.conditions.stable && d.out.conditions.centered);
  EXPECT_TRUE(d.Until(LandingState::kDescend, 5.0, [&] { return d.Seen(Vec3(0, 0, 1.11)); }));
}

TEST(Landing, YawConditionBlocksDescent) {
  Driver d;
  ASSERT_EQ(d.Seen(kAbove, 0.15).state, LandingState::kAlign);
  EXPECT_TRUE(d.Stays(8.0, [&] { return d.Seen(kAbove, 0.15); }));
  EXPECT_FALSE(d.out.conditions.yaw_ok);
  EXPECT_TRUE(d.Until(LandingState::kDescend, 5.0, [&] { return d.Seen(kAbove, 0.05); }));
}

TEST(Landing, ConditionsMustHoldContinuouslyForAlignTime) {
  Driver d;
  ToAlign(d);
  // Let the filters settle, then break (b) for one frame every 0.8 s: never 1 s in a row.
  ASSERT_TRUE(d.Stays(1.5, [&] { return d.Seen(kAbove, 0.0, kCentre + Eigen::Vector2d(170, 0)); }));
  int k = 0;
  EXPECT_TRUE(d.Stays(6.0, [&] {
    const bool out_frame = (k++ % 40) == 0;
    return d.Seen(kAbove, 0.0, out_frame ? kCentre + Eigen::Vector2d(0.0, 121) : kCentre);
  }));
}

TEST(Landing, YawIsHeldUntilTheReferencePointIsCentral) {
  Driver d;
  const Eigen::Vector2d off = kCentre + Eigen::Vector2d(200, 0);
  ASSERT_EQ(d.Seen(kAbove, 1.0, off).state, LandingState::kAlign);
  d.Seen(kAbove, 1.0, off);
  EXPECT_NEAR(d.out.trpy.yaw_rate, 0.0, 1e-9);
  d.Seen(kAbove, 1.0, kCentre);
  EXPECT_LT(d.out.trpy.yaw_rate, -0.5);
}

// ---------------------------------------------------------------------------------------------
// kDescend

TEST(Landing, DescendLowersZdByZStepOnlyWhenConditionsHold) {
  Driver d;
  ToDescend(d);
  double z_d = d.out.target.p_G_d.z();
  // Conditions hold: Z_d drops by z_step at most once per step_period (0.2 s) -- at 0.87 m gear
  // height the speed limit h/2 s = 0.43 m/s does not bind.
  int steps = 0;
  for (int i = 0; i < 50; ++i) {  // 1 s
    d.Seen(Vec3(0, 0, d.out.target.p_G_d.z()));
    const double nz = d.out.target.p_G_d.z();
    if (nz < z_d - 1e-12) {
      EXPECT_NEAR(z_d - nz, 0.05, 1e-12);
      ++steps;
    }
    z_d = nz;
  }
  EXPECT_GE(steps, 4);
  EXPECT_LE(steps, 6);
  // A failed condition (pixel off-centre) freezes Z_d.
  const double frozen = d.out.target.p_G_d.z();
  EXPECT_TRUE(d.Stays(
      3.0, [&] { return d.Seen(Vec3(0, 0, frozen), 0.0, kCentre + Eigen::Vector2d(0, 130)); }));
  EXPECT_DOUBLE_EQ(d.out.target.p_G_d.z(), frozen);
  EXPECT_EQ(d.out.state, LandingState::kDescend);
  // (d): the vehicle lags more than z_thresh above Z_d -> frozen too.
  EXPECT_TRUE(d.Stays(3.0, [&] { return d.Seen(Vec3(0, 0, frozen + 0.13)); }));
  EXPECT_DOUBLE_EQ(d.out.target.p_G_d.z(), frozen);
}

TEST(Landing, DescentRateSlowsNearTheSurface) {
  Driver d;
  ToDescend(d);
  // Follow Z_d exactly and measure the time per z_step at a gear height of ~0.2 m.
  const double gear_below_cm = VehicleGeometry{}.gear_below_cm();
  double t_first = NAN, t_last = NAN;
  int steps = 0;
  double prev = d.out.target.p_G_d.z();
  while (d.t < 60 && d.out.state == LandingState::kDescend) {
    d.Seen(Vec3(0, 0, d.out.target.p_G_d.z()));
    const double z = d.out.target.p_G_d.z();
    if (z < prev - 1e-12 && z - gear_below_cm < 0.25 && z - gear_below_cm > 0.16) {
      if (std::isnan(t_first)) t_first = d.t;
      t_last = d.t;
      ++steps;
    }
    prev = z;
  }
  ASSERT_GE(steps, 2);
  const double period = (t_last - t_first) / (steps - 1);
  EXPECT_GT(period, 0.4) << "h/2 s limits the speed to ~0.1 m/s = one 5 cm step per ~0.5 s";
}

TEST(Landing, DescendEntersFinalDescentAtFinalHeight) {
  Driver d;
  ToDescend(d);
  const double gear = VehicleGeometry{}.gear_below_cm();  // 0.13 m
  EXPECT_TRUE(d.Stays(1.0, [&] { return d.Seen(Vec3(0, 0, gear + 0.16)); }));
  const LandingOutputs o = d.Seen(Vec3(0, 0, gear + 0.149));
  EXPECT_EQ(o.state, LandingState::kFinalDescent);
  EXPECT_STREQ(o.reason, "final_height reached");
  EXPECT_NEAR(o.target.p_G_d.z(), gear + 0.149, 0.01) << "Z_d restarts at the vehicle";
}

// ---------------------------------------------------------------------------------------------
// kFinalDescent and the rotor cut

void ToFinal(Driver& d) {
  ToDescend(d);
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  ASSERT_EQ(d.Seen(Vec3(0, 0, gear + 0.14)).state, LandingState::kFinalDescent);
}

TEST(Landing, FinalDescentRampsAndCutsRotorsAtCutHeight) {
  Driver d;
  ToFinal(d);
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  const double z0 = d.out.target.p_G_d.z();
  for (int i = 0; i < 50; ++i) d.Seen(Vec3(0, 0, gear + 0.14));
  EXPECT_NEAR(z0 - d.out.target.p_G_d.z(), 0.1 * 1.0, 0.01) << "final_descent_speed";
  // Guard: gear at 5.1 cm keeps the rotors on; at 5 cm they are cut.
  EXPECT_TRUE(d.out.motors_on);
  EXPECT_EQ(d.Seen(Vec3(0, 0, gear + 0.051)).state, LandingState::kFinalDescent);
  const LandingOutputs o = d.Seen(Vec3(0, 0, gear + 0.0499));
  EXPECT_EQ(o.state, LandingState::kMotorsOff);
  EXPECT_STREQ(o.reason, "rotors cut at cut_height");
  EXPECT_FALSE(o.motors_on);
  EXPECT_EQ(o.trpy.thrust, 0.0);
  EXPECT_TRUE(o.final);
}

TEST(Landing, CutWaitsForTheHorizontalGuardAtMostFinalCutWait) {
  Driver d;
  ToFinal(d);
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  // Below cut_height but 2 cm off centre (> final_max_xy_error): the rotors stay on, Z_d holds.
  const LandingOutputs o1 = d.Seen(Vec3(0.02, 0, gear + 0.045));
  EXPECT_EQ(o1.state, LandingState::kFinalDescent);
  const double z_hold = o1.target.p_G_d.z();
  EXPECT_TRUE(d.Stays(1.0, [&] { return d.Seen(Vec3(0.02, 0, gear + 0.045)); }));
  EXPECT_DOUBLE_EQ(d.out.target.p_G_d.z(), z_hold);
  // Back on centre (and still): the cut follows.
  EXPECT_TRUE(
      d.Until(LandingState::kMotorsOff, 0.5, [&] { return d.Seen(Vec3(0.002, 0, gear + 0.045)); }));
  // Persistently 2 cm off centre (within cut_max_xy_error, 3 cm, and no pad configured): the
  // relaxed rule cuts after final_cut_wait (3 s) below cut_height.
  Driver d2;
  ToFinal(d2);
  d2.Seen(Vec3(0.02, 0, gear + 0.045));
  const double t0 = d2.t - d2.dt;
  ASSERT_TRUE(d2.Until(LandingState::kMotorsOff, 3.5,
                       [&] { return d2.Seen(Vec3(0.02, 0, gear + 0.045)); }));
  EXPECT_NEAR(d2.out.state_entry_t - t0, 3.0, 0.03);
  EXPECT_STREQ(d2.out.reason, "rotors cut: predicted touchdown within cut_max_xy_error");
}

// A pad like the simulator's dock: the reference point 16 cm from the south (-X) edge; feet at
// (+-12, +-12) cm with 1 cm radius, 1 cm margin: on the pad for X_td >= -2 cm at yaw 0.
LandingParams WithPad() {
  LandingParams p;
  p.pad = Pad(Eigen::Vector2d(-0.16, -0.20), Eigen::Vector2d(0.34, 0.30));
  p.vehicle.gear_spread = 0.12;
  p.vehicle.foot_radius = 0.01;
  return p;
}

TEST(Landing, RelaxedCutNeedsThePredictedTouchdownNearTheTarget) {
  const double gear = VehicleGeometry{}.gear_below_cm();
  // 4 cm off (> cut_max_xy_error): no cut at final_cut_wait; kRealign after
  // final_cut_wait + final_relaxed_wait (4 s).
  Driver d;
  ToFinal(d);
  d.Seen(Vec3(0.04, 0, gear + 0.045));
  const double t0 = d.t - d.dt;
  ASSERT_TRUE(
      d.Until(LandingState::kRealign, 4.5, [&] { return d.Seen(Vec3(0.04, 0, gear + 0.045)); }));
  EXPECT_NEAR(d.out.state_entry_t - t0, 4.0, 0.03);
  EXPECT_STREQ(d.out.reason, "cut not safe in time: re-aligning");
  EXPECT_TRUE(d.out.motors_on);
  // 2 cm off but moving away at 0.2 m/s: lands ~3.9 cm off (fall of 9.6 ms from 4.5 cm): no cut.
  Driver d2;
  ToFinal(d2);
  d2.v_seen = Vec3(0.2, 0, 0);
  EXPECT_TRUE(d2.Stays(3.9, [&] { return d2.Seen(Vec3(0.02, 0, gear + 0.045)); }));
  EXPECT_EQ(d2.out.state, LandingState::kFinalDescent);
}

TEST(Landing, CutNeedsTheFootprintOnThePad) {
  const double gear = VehicleGeometry{}.gear_below_cm();
  // 2.5 cm south: within cut_max_xy_error, but the south feet would be 5 mm over the edge
  // (with the margin): no cut, kRealign instead.
  Driver d(WithPad());
  ToFinal(d);
  EXPECT_TRUE(d.Stays(3.95, [&] { return d.Seen(Vec3(-0.025, 0, gear + 0.045)); }));
  ASSERT_TRUE(
      d.Until(LandingState::kRealign, 0.1, [&] { return d.Seen(Vec3(-0.025, 0, gear + 0.045)); }));
  // 2.5 cm north: the feet are well inside, the relaxed rule cuts at final_cut_wait.
  Driver d2(WithPad());
  ToFinal(d2);
  d2.Seen(Vec3(0.025, 0, gear + 0.045));
  const double t0 = d2.t - d2.dt;
  ASSERT_TRUE(d2.Until(LandingState::kMotorsOff, 3.5,
                       [&] { return d2.Seen(Vec3(0.025, 0, gear + 0.045)); }));
  EXPECT_NEAR(d2.out.state_entry_t - t0, 3.0, 0.03);
  // Centred but at a heading of 45 deg the feet reach 17 cm + 2 cm along X: over the south
  // edge; even the strict guard does not cut.
  LandingParams p = WithPad();
  p.tuning.target_yaw = M_PI / 4;
  Driver d3(p);
  ASSERT_EQ(d3.Seen(kAbove, M_PI / 4).state, LandingState::kAlign);
  ASSERT_TRUE(d3.Until(LandingState::kDescend, 10.0, [&] { return d3.Seen(kAbove, M_PI / 4); }));
  ASSERT_EQ(d3.Seen(Vec3(0, 0, gear + 0.14), M_PI / 4).state, LandingState::kFinalDescent);
  EXPECT_TRUE(d3.Stays(3.5, [&] { return d3.Seen(Vec3(0, 0, gear + 0.045), M_PI / 4); }));
}

TEST(Landing, RealignBacksUpAStepAndRetriesOnceCentred) {
  const double gear = VehicleGeometry{}.gear_below_cm();
  Driver d;
  ToFinal(d);
  const Vec3 off(0.04, 0, gear + 0.045);
  ASSERT_TRUE(d.Until(LandingState::kRealign, 4.5, [&] { return d.Seen(off); }));
  const double t_realign = d.out.state_entry_t;
  EXPECT_EQ(d.out.final_retries_used, 1);
  EXPECT_NEAR(d.out.target.p_G_d.z(), off.z() + 0.05, 1e-9) << "Z_d := Z + z_step";
  EXPECT_EQ(d.out.target.v_G_d.z(), 0.0);
  // Guard: centred but still below cut_height, or above it but off centre: it stays.
  EXPECT_TRUE(d.Stays(0.5, [&] { return d.Seen(Vec3(0, 0, gear + 0.045)); }));
  EXPECT_TRUE(d.Stays(0.5, [&] { return d.Seen(Vec3(0.02, 0, gear + 0.09)); }));
  // Above cut_height and centred: the final descent again, from where the vehicle is.
  const LandingOutputs o = d.Seen(Vec3(0.002, 0, gear + 0.09));
  EXPECT_EQ(o.state, LandingState::kFinalDescent);
  EXPECT_STREQ(o.reason, "re-aligned: retrying the final descent");
  EXPECT_GT(o.state_entry_t - t_realign, 0.99);
  EXPECT_LT(o.state_entry_t - t_realign, 1.1);
  EXPECT_NEAR(o.target.p_G_d.z(), gear + 0.09, 0.01);
  // The new attempt has its own wait: centred below cut_height, it cuts.
  EXPECT_TRUE(
      d.Until(LandingState::kMotorsOff, 1.0, [&] { return d.Seen(Vec3(0, 0, gear + 0.045)); }));
  EXPECT_STREQ(d.out.reason, "rotors cut at cut_height");
}

TEST(Landing, RealignTimeoutRetriesTheFinalDescent) {
  const double gear = VehicleGeometry{}.gear_below_cm();
  Driver d;
  ToFinal(d);
  const Vec3 off(0.04, 0, gear + 0.045);
  ASSERT_TRUE(d.Until(LandingState::kRealign, 4.5, [&] { return d.Seen(off); }));
  const double t_realign = d.out.state_entry_t;
  EXPECT_TRUE(d.Stays(2.95, [&] { return d.Seen(off); }));
  ASSERT_TRUE(d.Until(LandingState::kFinalDescent, 0.1, [&] { return d.Seen(off); }));
  EXPECT_NEAR(d.out.state_entry_t - t_realign, 3.0, 0.021);
  EXPECT_STREQ(d.out.reason, "realign_timeout: retrying the final descent");
  // And the next attempt, still off, re-aligns again (retry 2 of max_final_retries 3).
  ASSERT_TRUE(d.Until(LandingState::kRealign, 4.5, [&] { return d.Seen(off); }));
  EXPECT_EQ(d.out.final_retries_used, 2);
}

TEST(Landing, FinalRetriesExhaustedGoToTheLastResortAtTheTarget) {
  const double gear = VehicleGeometry{}.gear_below_cm();
  for (LastResort lr : {LastResort::kLand, LastResort::kHover}) {
    LandingParams p = WithPad();
    p.tuning.max_final_retries = 1;
    p.tuning.last_resort = lr;
    Driver d(p);
    ToFinal(d);
    const Vec3 off(-0.04, 0.01, gear + 0.045);  // south feet over the pad's edge
    ASSERT_TRUE(d.Until(LandingState::kRealign, 4.5, [&] { return d.Seen(off); }));
    ASSERT_TRUE(d.Until(LandingState::kFinalDescent, 3.1, [&] { return d.Seen(off); }));
    const double t_final = d.out.state_entry_t;
    const LandingState expected =
        lr == LastResort::kLand ? LandingState::kLandInPlace : LandingState::kAbortHover;
    ASSERT_TRUE(d.Until(expected, 4.5, [&] { return d.Seen(off); }));
    EXPECT_NEAR(d.out.state_entry_t - t_final, 4.0, 0.03);
    EXPECT_STREQ(d.out.reason, "final descent retries exhausted");
    EXPECT_EQ(d.out.final_retries_used, 1);
    EXPECT_NEAR(d.out.target.p_G_d.x(), 0.0, 1e-12) << "holds the target, not the drifted point";
    EXPECT_NEAR(d.out.target.p_G_d.y(), 0.0, 1e-12);
    if (lr == LastResort::kLand) {
      // Below cut_height with the feet off the pad: Z_d holds, no cut; on the pad: the cut.
      const double z_hold = d.out.target.p_G_d.z();
      EXPECT_TRUE(d.Stays(2.0, [&] { return d.Seen(off); }));
      EXPECT_DOUBLE_EQ(d.out.target.p_G_d.z(), z_hold);
      const LandingOutputs o = d.Seen(Vec3(0.005, 0, gear + 0.045));
      EXPECT_EQ(o.state, LandingState::kMotorsOff);
      EXPECT_STREQ(o.reason, "rotors cut at cut_height (land in place)");
    } else {
      EXPECT_TRUE(d.out.final);
    }
  }
}

TEST(Landing, LossInRealignHoldsAndResumesRealignWithoutACut) {
  const double gear = VehicleGeometry{}.gear_below_cm();
  Driver d;
  ToFinal(d);
  const Vec3 off(0.04, 0, gear + 0.045);
  ASSERT_TRUE(d.Until(LandingState::kRealign, 4.5, [&] { return d.Seen(off); }));
  // Lost 4.5 cm up (below blind_cut_height): kHoldLost, not a blind cut off centre.
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
  EXPECT_TRUE(d.out.motors_on);
  const LandingOutputs o = d.Seen(off);
  EXPECT_EQ(o.state, LandingState::kRealign);
  EXPECT_STREQ(o.reason, "board reacquired: resuming");
}

TEST(Landing, BlindCutNeedsTheFootprintOnThePad) {
  const double gear = VehicleGeometry{}.gear_below_cm();
  // Board lost 9 cm up (<= blind_cut_height) 4 cm south of the point: the feet would land over
  // the edge, so hold instead of cutting.
  Driver d(WithPad());
  ToFinal(d);
  d.Seen(Vec3(-0.04, 0, gear + 0.09));
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
  EXPECT_TRUE(d.out.motors_on);
  // 4 cm north: the blind cut as before.
  Driver d2(WithPad());
  ToFinal(d2);
  d2.Seen(Vec3(0.04, 0, gear + 0.09));
  ASSERT_TRUE(d2.Until(LandingState::kMotorsOff, 1.0, [&] { return d2.NoPose(); }));
  EXPECT_STREQ(d2.out.reason, "board lost below blind_cut_height: rotors cut");
}

TEST(Landing, CutRuleUsesGearHeightFromTheCameraMount) {
  // Camera 10 cm below the CM and gear 8 cm below the camera: cut when Z_CM <= 0.18 + 0.05.
  LandingParams p;
  p.vehicle.camera.p_B_C = Vec3(0, 0, -0.10);
  Driver d(p);
  ToFinal(d);
  EXPECT_EQ(d.Seen(Vec3(0, 0, 0.2305)).state, LandingState::kFinalDescent);
  EXPECT_EQ(d.Seen(Vec3(0, 0, 0.2295)).state, LandingState::kMotorsOff);
}

TEST(Landing, FinalDescentPausesWhileOffCentre) {
  Driver d;
  ToFinal(d);
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  const double z0 = d.out.target.p_G_d.z();
  // 2 cm horizontal error > final_max_xy_error (1 cm): Z_d holds.
  EXPECT_TRUE(d.Stays(1.0, [&] { return d.Seen(Vec3(0.02, 0, gear + 0.14)); }));
  EXPECT_DOUBLE_EQ(d.out.target.p_G_d.z(), z0);
  EXPECT_EQ(d.out.target.v_G_d.z(), 0.0) << "no descent fed forward while the ramp pauses";
  // 5 mm: the ramp continues.
  d.Seen(Vec3(0.005, 0, gear + 0.14));
  EXPECT_LT(d.out.target.p_G_d.z(), z0);
  EXPECT_NEAR(d.out.target.v_G_d.z(), -0.1, 1e-9) << "the ramp's own rate, unfiltered";
  d.Seen(Vec3(0.02, 0, gear + 0.14));
  EXPECT_EQ(d.out.target.v_G_d.z(), 0.0) << "the feed-forward stops with the ramp";
  // Centred but moving sideways at 6 cm/s > final_max_xy_speed (3 cm/s): Z_d holds again.
  const double z1 = d.out.target.p_G_d.z();
  EXPECT_TRUE(d.Stays(1.0, [&] {
    d.in.pose.v_G_B = Vec3(0, 0.06, 0);
    d.in.pose.t = d.t;
    d.in.t_detection = d.t;
    return d.StepNow();
  }));
  EXPECT_DOUBLE_EQ(d.out.target.p_G_d.z(), z1);
}

// ---------------------------------------------------------------------------------------------
// Board lost: kHoldLost, kClimbSearch, retries, last resort, blind cut

TEST(Landing, LossInAlignHoldsAndResumesAlign) {
  Driver d;
  ToAlign(d);
  for (int i = 0; i < 10; ++i) d.Seen(kAbove);
  const double last_seen = d.t - d.dt;
  // Nothing new: the pose (not propagated) ages past max_pose_age (0.4 s) before the
  // detection passes lost_timeout (0.5 s).
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.Nothing(); }));
  EXPECT_NEAR(d.out.state_entry_t - last_seen, 0.42, 0.021);
  EXPECT_STREQ(d.out.reason, "board lost");
  const LandingOutputs o = d.Seen(kAbove);
  EXPECT_EQ(o.state, LandingState::kAlign);
  EXPECT_STREQ(o.reason, "board reacquired: resuming");
  EXPECT_EQ(o.retries_used, 0);
}

TEST(Landing, WithAPropagatedPoseLossIsDeclaredAtLostTimeout) {
  Driver d;
  ToAlign(d);
  d.Seen(kAbove);
  const double last_seen = d.t - d.dt;
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] {
    d.in.pose.t = d.t;  // e.g. IMU-propagated by the fusion
    return d.StepNow();
  }));
  EXPECT_NEAR(d.out.state_entry_t - last_seen, 0.52, 0.021);
  // While the propagated pose is usable, the hold is a position hold (not blind).
  EXPECT_NEAR(d.out.target.p_G_d.z(), 1.0, 1e-9);
}

TEST(Landing, LossInDescendResumesDescendWithZdKept) {
  Driver d;
  ToDescend(d);
  for (int i = 0; i < 30; ++i) d.Seen(Vec3(0, 0, d.out.target.p_G_d.z()));
  const double z_d = d.out.target.p_G_d.z();
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
  EXPECT_GE(d.out.target.p_G_d.z(), z_d) << "hold does not finish a step under way";
  EXPECT_TRUE(d.Stays(1.0, [&] { return d.NoPose(); }));
  const LandingOutputs o = d.Seen(Vec3(0, 0, z_d));
  EXPECT_EQ(o.state, LandingState::kDescend);
  EXPECT_NEAR(o.target.p_G_d.z(), z_d, 0.051);
}

TEST(Landing, HoldTimeoutClimbsToSearchThenRetriesInAlign) {
  Driver d;
  ToDescend(d);
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
  const double t_hold = d.out.state_entry_t;
  // Guard: before hold_timeout (2 s) it stays.
  EXPECT_TRUE(d.Stays(1.95, [&] { return d.NoPose(); }));
  ASSERT_TRUE(d.Until(LandingState::kClimbSearch, 0.1, [&] { return d.NoPose(); }));
  EXPECT_NEAR(d.out.state_entry_t - t_hold, 2.0, 0.021);
  EXPECT_STREQ(d.out.reason, "hold_timeout: climbing to search");
  EXPECT_EQ(d.out.retries_used, 1);
  // Blind climb: thrust above hover first.
  EXPECT_GT(d.NoPose().trpy.thrust, 9.81);
  const LandingOutputs o = d.Seen(Vec3(0, 0, 1.4));
  EXPECT_EQ(o.state, LandingState::kAlign);
  EXPECT_STREQ(o.reason, "board reacquired: retry");
  EXPECT_NEAR(o.target.p_G_d.z(), 1.4, 1e-9) << "a new attempt from the current height";
}

TEST(Landing, SearchTimeoutGoesToLastResort) {
  LandingParams p;
  p.tuning.search_timeout = 3.0;
  Driver d(p);
  ToAlign(d);
  ASSERT_TRUE(d.Until(LandingState::kClimbSearch, 3.0, [&] { return d.NoPose(); }));
  EXPECT_TRUE(d.Stays(2.95, [&] { return d.NoPose(); }));
  ASSERT_TRUE(d.Until(LandingState::kLandInPlace, 0.1, [&] { return d.NoPose(); }));
  EXPECT_STREQ(d.out.reason, "board not found: search_timeout");
}

TEST(Landing, RetriesAreLimitedByMaxRetries) {
  LandingParams p;
  p.tuning.max_retries = 2;
  p.tuning.last_resort = LastResort::kHover;
  Driver d(p);
  ToAlign(d);
  for (int attempt = 1; attempt <= 2; ++attempt) {
    ASSERT_TRUE(d.Until(LandingState::kClimbSearch, 3.0, [&] { return d.NoPose(); }));
    EXPECT_EQ(d.out.retries_used, attempt);
    ASSERT_EQ(d.Seen(kAbove).state, LandingState::kAlign);
  }
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
  ASSERT_TRUE(d.Until(LandingState::kAbortHover, 3.0, [&] { return d.NoPose(); }));
  EXPECT_STREQ(d.out.reason, "board lost: retries exhausted");
  EXPECT_EQ(d.out.retries_used, 2);
  // kAbortHover is final: the board coming back changes nothing.
  EXPECT_TRUE(d.Stays(2.0, [&] { return d.Seen(kAbove); }));
  EXPECT_TRUE(d.out.final);
  EXPECT_TRUE(d.out.motors_on);
}

TEST(Landing, ZeroRetriesGoesStraightToLastResortAfterHold) {
  LandingParams p;
  p.tuning.max_retries = 0;
  Driver d(p);
  ToAlign(d);
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
  ASSERT_TRUE(d.Until(LandingState::kLandInPlace, 2.1, [&] { return d.NoPose(); }));
  EXPECT_STREQ(d.out.reason, "board lost: retries exhausted");
}

TEST(Landing, LossBelowBlindCutHeightCutsTheRotors) {
  Driver d;
  ToFinal(d);
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  d.Seen(Vec3(0, 0, gear + 0.09));  // gear 9 cm <= blind_cut_height 10 cm
  ASSERT_TRUE(d.Until(LandingState::kMotorsOff, 1.0, [&] { return d.NoPose(); }));
  EXPECT_STREQ(d.out.reason, "board lost below blind_cut_height: rotors cut");
}

TEST(Landing, LossAboveBlindCutHeightHolds) {
  Driver d;
  ToFinal(d);
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  d.Seen(Vec3(0, 0, gear + 0.11));
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
}

TEST(Landing, LossInAlignNearTheSurfaceDoesNotCut) {
  // The blind cut applies to a descent only: a vehicle aligning low is not dropped.
  Driver d;
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  ASSERT_EQ(d.Seen(Vec3(0, 0, gear + 0.08)).state, LandingState::kAlign);
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return d.NoPose(); }));
}

// ---------------------------------------------------------------------------------------------
// kLandInPlace, touchdown, final states

TEST(Landing, BlindLandInPlaceCoastsDownUntilTouchdown) {
  LandingParams p;
  p.tuning.acquire_timeout = 1.0;
  Driver d(p);
  ASSERT_TRUE(d.Until(LandingState::kLandInPlace, 1.1, [&] { return d.NoPose(); }));
  // Blind descent: thrust below hover while accelerating down to land_speed (0.6 s), then
  // hover thrust: a constant-speed descent.
  EXPECT_LT(d.NoPose().trpy.thrust, 9.81 - 0.4);
  ASSERT_TRUE(d.Stays(1.0, [&] { return d.NoPose(); }));
  EXPECT_NEAR(d.NoPose().trpy.thrust, 9.81, 1e-9);
  // No timer cuts the rotors in the air: only the land detector ends it.
  ASSERT_TRUE(d.Stays(120.0, [&] { return d.NoPose(); }));
  EXPECT_TRUE(d.out.motors_on);
  d.in.touchdown_detected = true;
  EXPECT_EQ(d.NoPose().state, LandingState::kMotorsOff);
  EXPECT_STREQ(d.out.reason, "touchdown detected");
}

// Blind (dead reckoning expired) but the fusion still propagates a velocity: the blind states
// close a vertical-velocity loop on it, and kLandInPlace keeps the thrust below the learnt
// hover thrust until the vehicle descends at land_speed (a biased trim cannot hold it up).
TEST(Landing, BlindFlightUsesThePropagatedVerticalVelocity) {
  LandingParams p;
  p.tuning.max_retries = 0;
  p.tuning.hold_timeout = 4.0;  // the hold outlasts max_dead_reckoning (3 s): blind part on v_z
  Driver d(p);
  ToAlign(d);
  ASSERT_TRUE(d.Stays(2.0, [&] { return d.Seen(kAbove); }));
  const double hover_thrust = 9.81 * (1.0 + d.ctl.hover().trim().z() / 9.81);
  const double t_seen = d.in.t_detection;
  const auto coast = [&](double v_z) {
    d.in.pose.t = d.t;  // fresh propagated estimate
    d.in.pose.v_G_B = Vec3(0, 0, v_z);
    return d.StepNow();
  };
  ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1.0, [&] { return coast(0.0); }));
  while (d.t < t_seen + p.tuning.max_dead_reckoning + 0.6) coast(0.0);  // blind now, brake over
  // kHoldLost blind: climbing at 0.2 m/s => less than hover thrust; sinking => more.
  EXPECT_LT(coast(0.2).trpy.thrust, hover_thrust - 0.3);
  EXPECT_GT(coast(-0.2).trpy.thrust, hover_thrust + 0.3);
  ASSERT_TRUE(d.Until(LandingState::kLandInPlace, 1.0, [&] { return coast(0.0); }));
  // kLandInPlace blind: at rest or slower than land_speed down, the thrust is below hover by
  // blind_land_margin at least (the velocity loop alone would give ~hover thrust near
  // land_speed); the cap goes once the estimate says land_speed down, and the loop brakes a
  // faster descent.
  const double cap = hover_thrust - p.tuning.blind_land_margin;
  EXPECT_LE(coast(0.0).trpy.thrust, cap + 1e-9);
  EXPECT_LE(coast(-0.29).trpy.thrust, cap + 1e-9);
  EXPECT_GT(coast(-0.6).trpy.thrust, hover_thrust + 0.3);
  ASSERT_TRUE(d.Stays(30.0, [&] { return coast(-0.3); }));  // no timer: descends until contact
  d.in.touchdown_detected = true;
  EXPECT_EQ(coast(0.0).state, LandingState::kMotorsOff);
}

TEST(Landing, LandInPlaceWithAPoseDescendsAndCutsAtCutHeight) {
  LandingParams p;
  p.tuning.max_retries = 0;
  p.tuning.hold_timeout = 0.0;
  Driver d(p);
  ToAlign(d);
  // Lose the detections but keep a fresh (e.g. IMU-propagated) pose: hold 0 s, last resort.
  const auto propagated = [&](const Vec3& pos) {
    d.in.pose.t = d.t;
    d.in.pose.p_G_B = pos;
    return d.StepNow();
  };
  ASSERT_TRUE(d.Until(LandingState::kLandInPlace, 1.0, [&] { return propagated(kAbove); }));
  const double z0 = d.out.target.p_G_d.z();
  for (int i = 0; i < 50; ++i) propagated(kAbove);
  EXPECT_NEAR(z0 - d.out.target.p_G_d.z(), 0.3, 0.01) << "land_speed";
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  EXPECT_EQ(propagated(Vec3(0, 0, gear + 0.0499)).state, LandingState::kMotorsOff);
  EXPECT_STREQ(d.out.reason, "rotors cut at cut_height (land in place)");
}

TEST(Landing, DeadReckonedPoseIsTrustedOnlyForMaxDeadReckoning) {
  LandingParams p;
  p.tuning.max_retries = 0;
  p.tuning.hold_timeout = 0.0;
  Driver d(p);
  ToAlign(d);
  const double last_detection = d.in.t_detection;
  const double gear = d.ctl.params().vehicle.gear_below_cm();
  // A fresh (IMU-propagated) pose keeps coming but no detection: the land in place uses it up
  // to max_dead_reckoning (3 s) after the last detection ...
  const auto propagated = [&](double z) {
    d.in.pose.t = d.t;
    d.in.pose.p_G_B = Vec3(0, 0, z);
    return d.StepNow();
  };
  ASSERT_TRUE(d.Until(LandingState::kLandInPlace, 1.0, [&] { return propagated(1.0); }));
  const double z_d_before = d.out.target.p_G_d.z();
  while (d.t < last_detection + 2.9) propagated(1.0);
  EXPECT_LT(d.out.target.p_G_d.z(), z_d_before - 0.5) << "descending on the pose";
  while (d.t < last_detection + 3.1) propagated(1.0);
  const double z_d_blind = d.out.target.p_G_d.z();
  // ... after that it is ignored: Z_d no longer moves, a cut-height pose does not cut.
  EXPECT_EQ(propagated(gear + 0.02).state, LandingState::kLandInPlace);
  EXPECT_DOUBLE_EQ(d.out.target.p_G_d.z(), z_d_blind);
}

TEST(Landing, TouchdownDetectedCutsFromAnyAirborneState) {
  for (int which = 0; which < 4; ++which) {
    Driver d;
    if (which >= 1) ToAlign(d);
    if (which >= 2) {
      ASSERT_TRUE(d.Until(LandingState::kDescend, 10, [&] { return d.Seen(kAbove); }));
    }
    if (which >= 3) {
      ASSERT_TRUE(d.Until(LandingState::kHoldLost, 1, [&] { return d.NoPose(); }));
    }
    d.in.touchdown_detected = true;
    const LandingOutputs o = d.NoPose();
    EXPECT_EQ(o.state, LandingState::kMotorsOff) << which;
    EXPECT_STREQ(o.reason, "touchdown detected");
  }
}

TEST(Landing, MotorsOffIsFinal) {
  Driver d;
  ToFinal(d);
  d.Seen(Vec3(0, 0, d.ctl.params().vehicle.gear_below_cm() + 0.04));
  ASSERT_EQ(d.out.state, LandingState::kMotorsOff);
  EXPECT_TRUE(d.Stays(5.0, [&] { return d.Seen(kAbove); }));
  EXPECT_FALSE(d.out.motors_on);
  EXPECT_EQ(d.out.trpy.thrust, 0.0);
  EXPECT_EQ(d.out.trpy.roll, 0.0);
}

// ---------------------------------------------------------------------------------------------
// Projection of the reference point (condition (b) without an estimator pixel)

TEST(Landing, ProjectsTheReferencePointThroughPoseAndMount) {
  auto pixel_for = [](const Vec3& p, double yaw, double roll = 0, double pitch = 0) {
    Driver d;
    d.in.pose.valid = true;
    d.in.pose.t = 0;
    d.in.pose.p_G_B = p;
    d.in.pose.yaw = yaw;
    d.in.pose.roll = roll;
    d.in.pose.pitch = pitch;
    d.in.t_detection = 0;
    d.in.has_ref_pixel = false;
    const LandingOutputs o = d.StepNow();
    EXPECT_TRUE(o.conditions.has_pixel);
    return o.conditions.pixel;
  };
  // Straight above: the principal point.
  Eigen::Vector2d px = pixel_for(Vec3(0, 0, 1.05), 0.3);
  EXPECT_NEAR(px.x(), 319.5, 1e-9);
  EXPECT_NEAR(px.y(), 239.5, 1e-9);
  // 0.1 m north of it (camera 1 m high): the point is behind, i.e. toward the image bottom.
  px = pixel_for(Vec3(0.1, 0, 1.05), 0.0);
  EXPECT_NEAR(px.y(), 239.5 + 772.5 * 0.1, 1e-9);
  EXPECT_NEAR(px.x(), 319.5, 1e-9);
  // 0.1 m west (+Y): the point is to the vehicle's right, i.e. image right (x_C = -Y_B).
  px = pixel_for(Vec3(0, 0.1, 1.05), 0.0);
  EXPECT_NEAR(px.x(), 319.5 + 772.5 * 0.1, 1e-9);
  // Heading 90 deg (front = +Y_G, left = -X_G): 0.1 m north of the point puts it on the
  // vehicle's left, i.e. image left.
  px = pixel_for(Vec3(0.1, 0, 1.05), M_PI / 2);
  EXPECT_NEAR(px.x(), 319.5 - 772.5 * 0.1, 1e-9);
  EXPECT_NEAR(px.y(), 239.5, 1e-9);
  // Positive pitch (nose down, thrust toward +X_G) over the point: the optical axis swings
  // backward, so the point below appears forward, toward the image top, by ~f tan(0.1).
  px = pixel_for(Vec3(0, 0, 1.05), 0.0, 0.0, 0.1);
  EXPECT_LT(px.y(), 239.5 - 70.0);
  EXPECT_GT(px.y(), 239.5 - 85.0);
}

// ---------------------------------------------------------------------------------------------
// Contract: bad t/dt, determinism, random inputs

TEST(Landing, BadTimeOrStepRepeatsThePreviousOutput) {
  Driver d;
  ToAlign(d);
  const LandingOutputs before = d.Seen(kAbove);
  for (double dt : {0.0, -0.02, double(NAN)}) {
    const LandingOutputs o = d.ctl.Step(d.t, dt, d.in);
    EXPECT_EQ(o.state, before.state);
    EXPECT_EQ(o.trpy.thrust, before.trpy.thrust);
  }
  EXPECT_EQ(d.ctl.Step(NAN, 0.02, d.in).trpy.pitch, before.trpy.pitch);
}

TEST(Landing, SameInputsGiveIdenticalOutputs) {
  auto run = [] {
    Driver d;
    Rng rng(5, Stream::kScene);
    std::vector<double> log;
    for (int i = 0; i < 3000; ++i) {
      const Vec3 p(rng.Normal(0, 0.01), rng.Normal(0, 0.01), std::max(0.1, 1.0 - i * 0.0005));
      const LandingOutputs o = rng.Bernoulli(0.9) ? d.Seen(p, rng.Normal(0, 0.01)) : d.Nothing();
      log.insert(log.end(), {o.trpy.thrust, o.trpy.roll, o.trpy.pitch, o.trpy.yaw_rate,
                             double(o.state), o.target.p_G_d.z()});
    }
    return log;
  };
  EXPECT_EQ(run(), run());
}

TEST(Landing, RandomInputsGiveFiniteCommandsWithinLimits) {
  const HoverParams H;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    Driver d;
    Rng rng(seed, Stream::kScene);
    for (int i = 0; i < 1500; ++i) {
      LandingInputs& in = d.in;
      in.pose.valid = rng.Bernoulli(0.9);
      in.pose.t = d.t - rng.Uniform(0, 0.6);
      in.pose.p_G_B = Vec3(rng.Uniform(-2, 2), rng.Uniform(-2, 2), rng.Uniform(-0.5, 4));
      if (rng.Bernoulli(0.01)) in.pose.p_G_B.z() = NAN;
      in.pose.has_velocity = rng.Bernoulli(0.5);
      in.pose.v_G_B = Vec3(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1));
      in.pose.roll = rng.Normal(0, 0.2);
      in.pose.pitch = rng.Normal(0, 0.2);
      in.pose.yaw = rng.Uniform(-10, 10);
      if (rng.Bernoulli(0.8)) in.t_detection = d.t - rng.Uniform(0, 1);
      in.has_ref_pixel = rng.Bernoulli(0.5);
      in.ref_pixel = Eigen::Vector2d(rng.Uniform(-100, 800), rng.Uniform(-100, 600));
      in.touchdown_detected = rng.Bernoulli(0.0005);
      const LandingOutputs o = d.StepNow();
      const Trpy& c = o.trpy;
      ASSERT_TRUE(std::isfinite(c.thrust) && std::isfinite(c.roll) && std::isfinite(c.pitch) &&
                  std::isfinite(c.yaw_rate));
      ASSERT_LE(std::abs(c.roll), H.max_tilt);
      ASSERT_LE(std::abs(c.pitch), H.max_tilt);
      ASSERT_LE(std::abs(c.yaw_rate), H.max_yaw_rate);
      if (o.motors_on) {
        ASSERT_GE(c.thrust, H.thrust_min);
        ASSERT_LE(c.thrust, H.thrust_max);
      } else {
        ASSERT_EQ(c.thrust, 0.0);
      }
      ASSERT_TRUE(o.target.p_G_d.allFinite());
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Configuration

TEST(LandingTuning, ParsesAndRejects) {
  config::Map m(YAML::Load("mode: hover\ntarget: [0.1, -0.2]\nz_step: 0.04\nlast_resort: hover\n"
                           "max_retries: 5\n"),
                "scene.yaml", "controller.landing");
  const LandingTuning p = ParseLandingTuning(m);
  EXPECT_EQ(p.mode, Mode::kHover);
  EXPECT_DOUBLE_EQ(p.target_x, 0.1);
  EXPECT_DOUBLE_EQ(p.target_y, -0.2);
  EXPECT_DOUBLE_EQ(p.z_step, 0.04);
  EXPECT_EQ(p.last_resort, LastResort::kHover);
  EXPECT_EQ(p.max_retries, 5);
  EXPECT_DOUBLE_EQ(p.z_thresh, LandingTuning{}.z_thresh);
  config::Map m2(YAML::Load("pad_margin: 0.02\nmax_final_retries: 2\n"
                            "cut_max_xy_error: 0.025\nacquire_yaw_rate: 0.3\n"),
                 "scene.yaml", "controller.landing");
  const LandingTuning q = ParseLandingTuning(m2);
  EXPECT_DOUBLE_EQ(q.pad_margin, 0.02);
  EXPECT_EQ(q.max_final_retries, 2);
  EXPECT_DOUBLE_EQ(q.cut_max_xy_error, 0.025);
  EXPECT_DOUBLE_EQ(q.acquire_yaw_rate, 0.3);
  for (const char* bad :
       {"cut_height: 0.2", "z_step: 0", "mode: crash", "max_retries: 1.5", "max_retries: -1",
        "target: [1]", "zstep: 0.1", "final_height: 0.01", "last_resort: pray",
        "center_region_fraction: 0", "cut_max_xy_error: 0", "max_final_retries: -1",
        "realign_timeout: 0", "acquire_yaw_rate: 3", "acquire_climb_speed: 0"}) {
    config::Map b(YAML::Load(bad), "scene.yaml", "controller.landing");
    EXPECT_THROW(ParseLandingTuning(b), config::ConfigError) << bad;
  }
}

TEST(LandingTuning, MovedKeysNameTheirNewPlace) {
  const std::pair<const char*, const char*> moved[] = {
      {"camera_position_B: [0, 0, -0.06]", "section `vehicle` of a flight file"},
      {"gear_below_camera: 0.5", "section `vehicle` of a flight file"},
      {"gear_spread: 0.1", "section `vehicle` of a flight file"},
      {"pad_min: [-0.2, -0.2]", "section `pad` of a flight file"},
      {"cx: 700", "the camera calibration"}};
  for (const auto& [text, where] : moved) {
    config::Map b(YAML::Load(text), "scene.yaml", "controller.landing");
    try {
      ParseLandingTuning(b);
      ADD_FAILURE() << text;
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("scene.yaml:1"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
    }
  }
}

TEST(VehicleAndPadGeometry, ParseAndReject) {
  config::Map m(YAML::Load("p_B_C: [0, 0, -0.06]\ngear_spread: 0.1\nfoot_radius: 0.005\n"),
                "flight.yaml", "vehicle");
  const VehicleGeometry v = VehicleGeometrySchema().Parse(m);
  EXPECT_NEAR(v.gear_below_cm(), 0.14, 1e-12);
  EXPECT_DOUBLE_EQ(v.gear_spread, 0.1);
  EXPECT_DOUBLE_EQ(v.foot_radius, 0.005);
  EXPECT_TRUE(v.camera.R_B_C.isApprox(DownwardCameraRotation(), 0.0));
  config::Map m2(YAML::Load("min: [-0.16, -0.2]\nmax: [0.34, 0.3]\n"), "flight.yaml", "pad");
  const PadGeometry q = PadGeometrySchema().Parse(m2);
  EXPECT_TRUE(q.present);
  EXPECT_DOUBLE_EQ(q.min_G.x(), -0.16);
  EXPECT_DOUBLE_EQ(q.max_G.y(), 0.3);
  config::Map m3(YAML::Load("{}"), "flight.yaml", "pad");
  EXPECT_FALSE(PadGeometrySchema().Parse(m3).present);
  for (const char* bad : {"gear_below_camera: 2", "p_B_C: [0, 0, 0.5]\ngear_below_camera: 0",
                          "gear_spread: 0", "foot_radius: 0.2", "p_B_C: [0.8, 0.8, -0.1]"}) {
    config::Map b(YAML::Load(bad), "flight.yaml", "vehicle");
    EXPECT_THROW(VehicleGeometrySchema().Parse(b), config::ConfigError) << bad;
  }
  for (const char* bad : {"min: [-0.2, -0.2]", "min: [-0.2, -0.2]\nmax: [-0.3, 0.3]"}) {
    config::Map b(YAML::Load(bad), "flight.yaml", "pad");
    EXPECT_THROW(PadGeometrySchema().Parse(b), config::ConfigError) << bad;
  }
  LandingTuning tuning;
  VehicleGeometry low;
  low.gear_below_camera = 0.5;  // 0.55 m below the CM, min_height 0.3 m
  EXPECT_NE(GearRule(tuning, low), "");
  EXPECT_EQ(GearRule(tuning, VehicleGeometry{}), "");
  EXPECT_NE(PadRule(tuning, Pad({0.1, -0.2}, {0.3, 0.3})), "");
  EXPECT_EQ(PadRule(tuning, Pad({-0.1, -0.2}, {0.3, 0.3})), "");
}

TEST(LandingParams, ControllerRejectsAnInvalidCamera) {
  LandingParams p;
  p.camera.cx = 700;
  EXPECT_THROW(LandingController(HoverParams{}, p), std::invalid_argument);
  p = LandingParams{};
  p.vehicle.gear_below_camera = 0.5;
  EXPECT_THROW(LandingController(HoverParams{}, p), std::invalid_argument);
}

TEST(ControllerParams, ParsesTheControllerSection) {
  const char* text =
      "controller:\n"
      "  hover:\n"
      "    mass: 1.2\n"
      "    z: {kp: 3.0}\n"
      "  landing:\n"
      "    z_thresh: 0.1\n";
  config::Map root(YAML::Load(text), "scene.yaml", "");
  config::Map m = root.SubMap("controller");
  const ControllerParams p = ParseControllerParams(m);
  EXPECT_DOUBLE_EQ(p.hover.mass, 1.2);
  EXPECT_DOUBLE_EQ(p.hover.z.kp, 3.0);
  EXPECT_DOUBLE_EQ(p.landing.z_thresh, 0.1);
  // Unknown keys name the file, line and dotted key.
  config::Map root2(YAML::Load("controller:\n  hover: {}\n  landnig: {}\n"), "scene.yaml", "");
  config::Map m2 = root2.SubMap("controller");
  try {
    ParseControllerParams(m2);
    FAIL() << "unknown key accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "controller.landnig");
    EXPECT_EQ(e.line(), 3);
  }
  config::Map root3(YAML::Load("controller:\n  landing:\n    z_thresh: -1\n"), "scene.yaml", "");
  config::Map m3 = root3.SubMap("controller");
  try {
    ParseControllerParams(m3);
    FAIL() << "bad value accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "controller.landing.z_thresh");
    EXPECT_EQ(e.line(), 3);
  }
}

}  // namespace
}  // namespace quadland::controller
