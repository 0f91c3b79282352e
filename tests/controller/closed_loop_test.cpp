// Closed-loop behaviour of hover and landing on the harness plant (harness.h): hover converges
// and holds, the landing sequence completes on target, and every failsafe path ends in its
// configured outcome (issue 5, must-show d, at the controller level).
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "controller/params.h"
#include "tests/controller/harness.h"

namespace quadland::controller {
namespace {

using harness::CameraConfig;
using harness::Describe;
using harness::PlantConfig;
using harness::RunConfig;
using harness::RunFlight;
using harness::RunResult;
using harness::Visited;

// First time the run entered state s, NaN if never.
double EntryTime(const RunResult& r, LandingState s) {
  for (const auto& x : r.transitions) {
    if (x.state == s) return x.t;
  }
  return NAN;
}

// Height above which a board-hiding window starts (a mid-descent instant).
CameraConfig HiddenBetween(double t0, double t1) {
  CameraConfig cam;
  cam.board_shown = [t0, t1](double t) { return t < t0 || t >= t1; };
  return cam;
}

TEST(ClosedLoop, HoverConvergesAndHoldsWithinThreeCentimetres) {
  ControllerParams params;
  params.landing.mode = Mode::kHover;
  params.landing.hover_height = 1.0;
  RunConfig run;
  run.p0 = Vec3(0.35, -0.3, 1.4);
  run.yaw0 = -2.0;
  run.t_max = 80.0;
  const RunResult r = RunFlight(params, PlantConfig{}, CameraConfig{}, run, /*hold_from=*/20.0);
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.final_state, LandingState::kAlign);
  EXPECT_FALSE(r.contact);
  EXPECT_LT(r.max_hold_error, 0.03) << "horizontal hold over 60 s";
  EXPECT_LT(r.max_hold_error_z, 0.03) << "vertical hold over 60 s";
  EXPECT_TRUE(r.all_finite);
  EXPECT_TRUE(r.within_limits);
}

TEST(ClosedLoop, IntegralActionCancelsPitchDriftAndWind) {
  ControllerParams params;
  params.landing.mode = Mode::kHover;
  params.landing.hover_height = 1.2;
  PlantConfig plant;
  plant.pitch_drift = 0.04;
  plant.roll_drift = -0.02;
  plant.wind_force = Vec3(0.2, -0.15, 0.0);  // ~2 % of the weight
  plant.thrust_gain = 0.92;                  // 8 % thrust model error
  RunConfig run;
  run.p0 = Vec3(0.0, 0.0, 1.2);
  run.t_max = 60.0;
  const RunResult r = RunFlight(params, plant, CameraConfig{}, run, /*hold_from=*/25.0);
  SCOPED_TRACE(Describe(r));
  EXPECT_LT(r.max_hold_error, 0.03);
  EXPECT_LT(r.max_hold_error_z, 0.03);
}

// The SPEC §4 autopilot's drift is a ramp (0.0005 rad/s up to 0.03 rad): the integrator
// follows it with a lag error of rate / ki ~ 7 mm.
TEST(ClosedLoop, HoverFollowsARampingPitchDrift) {
  ControllerParams params;
  params.landing.mode = Mode::kHover;
  params.landing.hover_height = 1.0;
  PlantConfig plant;
  plant.pitch_drift = -0.01;
  plant.pitch_drift_rate = 0.0005;
  RunConfig run;
  run.p0 = Vec3(0.0, 0.0, 1.0);
  run.t_max = 90.0;
  const RunResult r = RunFlight(params, plant, CameraConfig{}, run, /*hold_from=*/15.0);
  SCOPED_TRACE(Describe(r));
  EXPECT_LT(r.max_hold_error, 0.03);
}

TEST(ClosedLoop, NominalLandingLandsOnTarget) {
  ControllerParams params;
  RunConfig run;
  run.p0 = Vec3(0.3, -0.25, 1.5);
  run.yaw0 = 1.0;
  const RunResult r = RunFlight(params, PlantConfig{}, CameraConfig{}, run);
  SCOPED_TRACE(Describe(r));
  ASSERT_EQ(r.final_state, LandingState::kMotorsOff);
  EXPECT_EQ(r.transitions.back().reason, "rotors cut at cut_height");
  // The sequence of Fig. 3.11, in order.
  std::vector<LandingState> seq;
  for (const auto& x : r.transitions) seq.push_back(x.state);
  EXPECT_EQ(seq, (std::vector<LandingState>{LandingState::kAcquire, LandingState::kAlign,
                                            LandingState::kDescend, LandingState::kFinalDescent,
                                            LandingState::kMotorsOff}));
  EXPECT_TRUE(r.contact);
  EXPECT_LT(r.xy_error, 0.02);
  EXPECT_LT(r.t_contact, 30.0);
  EXPECT_GT(r.vz_contact, -1.3) << "5 cm drop plus the final descent speed";
  EXPECT_LT(r.vh_contact, 0.1);
  EXPECT_LT(r.max_tilt, 0.3);
  EXPECT_TRUE(r.all_finite);
  EXPECT_TRUE(r.within_limits);
}

TEST(ClosedLoop, LandsWithEstimatorVelocityAndProjectedPixel) {
  ControllerParams params;
  CameraConfig cam;
  cam.provide_velocity = true;
  cam.provide_pixel = false;  // condition (b)/(c) from the pose + pinhole projection
  RunConfig run;
  run.p0 = Vec3(-0.2, 0.4, 2.0);
  run.yaw0 = 3.0;
  const RunResult r = RunFlight(params, PlantConfig{}, cam, run);
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.final_state, LandingState::kMotorsOff);
  EXPECT_LT(r.xy_error, 0.02);
}

// The tuning does not hinge on the control rate: 100, 50 and 25 Hz with 100 ms latency.
TEST(ClosedLoop, LandsAtSeveralControlRates) {
  for (double control_dt : {0.01, 0.02, 0.04}) {
    ControllerParams params;
    CameraConfig cam;
    cam.latency = 0.10;
    RunConfig run;
    run.p0 = Vec3(0.25, 0.2, 2.2);
    run.yaw0 = -1.5;
    run.control_dt = control_dt;
    const RunResult r = RunFlight(params, PlantConfig{}, cam, run);
    SCOPED_TRACE("control_dt " + std::to_string(control_dt) + "\n" + Describe(r));
    EXPECT_EQ(r.final_state, LandingState::kMotorsOff);
    EXPECT_LT(r.xy_error, 0.02);
    EXPECT_LT(r.t_contact, 30.0);
  }
}

TEST(ClosedLoop, RandomisedLandingsAllSucceed) {
  // A small Monte Carlo over start position, yaw, drift, latency, wind and thrust error.
  ControllerParams params;
  std::vector<double> errors, times;
  for (int i = 0; i < 24; ++i) {
    Rng rng(TrialSeed(42, i), Stream::kScene);
    RunConfig run;
    run.seed = TrialSeed(42, i);
    run.p0 = Vec3(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), rng.Uniform(1.0, 2.5));
    run.yaw0 = rng.Uniform(-M_PI, M_PI);
    PlantConfig plant;
    plant.pitch_drift = rng.Uniform(-0.03, 0.03);
    plant.roll_drift = rng.Uniform(-0.01, 0.01);
    plant.wind_force = Vec3(rng.Uniform(-0.1, 0.1), rng.Uniform(-0.1, 0.1), 0.0);
    plant.thrust_gain = rng.Uniform(0.95, 1.05);
    CameraConfig cam;
    cam.latency = rng.Uniform(0.05, 0.10);
    const RunResult r = RunFlight(params, plant, cam, run);
    SCOPED_TRACE("trial " + std::to_string(i) + "\n" + Describe(r));
    ASSERT_EQ(r.final_state, LandingState::kMotorsOff);
    ASSERT_TRUE(r.contact);
    EXPECT_LT(r.xy_error, 0.03);
    EXPECT_TRUE(r.within_limits);
    errors.push_back(r.xy_error);
    times.push_back(r.t_contact);
  }
  std::sort(errors.begin(), errors.end());
  std::sort(times.begin(), times.end());
  const double p50 = errors[errors.size() / 2], pmax = errors.back();
  const double t50 = times[times.size() / 2];
  std::printf("harness landings: error p50 %.4f m max %.4f m, time p50 %.1f s max %.1f s\n", p50,
              pmax, t50, times.back());
  EXPECT_LT(p50, 0.01);
  EXPECT_LT(t50, 25.0);
}

// Failsafe 1: the board is hidden for 3 s mid-descent. Defaults: hold 2 s, then climb and
// search; the board reappears, the vehicle re-aligns (retry 1) and lands on target.
TEST(ClosedLoop, BoardHiddenThreeSecondsMidDescentRetriesAndLands) {
  ControllerParams params;
  RunConfig run;
  run.p0 = Vec3(0.1, 0.1, 1.8);
  // Find when the nominal run is mid-descent, then hide the board from then for 3 s.
  const RunResult nominal = RunFlight(params, PlantConfig{}, CameraConfig{}, run);
  const double t_descend = EntryTime(nominal, LandingState::kDescend);
  ASSERT_TRUE(std::isfinite(t_descend));
  const double t_hide = t_descend + 2.0;
  const RunResult r = RunFlight(params, PlantConfig{}, HiddenBetween(t_hide, t_hide + 3.0), run);
  SCOPED_TRACE(Describe(r));
  EXPECT_TRUE(Visited(r, LandingState::kHoldLost));
  EXPECT_TRUE(Visited(r, LandingState::kClimbSearch));
  EXPECT_EQ(r.retries_used, 1);
  EXPECT_EQ(r.final_state, LandingState::kMotorsOff);
  EXPECT_EQ(r.transitions.back().reason, "rotors cut at cut_height");
  EXPECT_LT(r.xy_error, 0.02);
}

// The same loss with a hold_timeout longer than the gap: hold, resume the descent, no retry.
TEST(ClosedLoop, BoardHiddenShorterThanHoldTimeoutResumesDescent) {
  ControllerParams params;
  params.landing.hold_timeout = 4.0;
  RunConfig run;
  run.p0 = Vec3(0.1, 0.1, 1.8);
  const RunResult nominal = RunFlight(params, PlantConfig{}, CameraConfig{}, run);
  const double t_hide = EntryTime(nominal, LandingState::kDescend) + 2.0;
  const RunResult r = RunFlight(params, PlantConfig{}, HiddenBetween(t_hide, t_hide + 3.0), run);
  SCOPED_TRACE(Describe(r));
  EXPECT_TRUE(Visited(r, LandingState::kHoldLost));
  EXPECT_FALSE(Visited(r, LandingState::kClimbSearch));
  EXPECT_EQ(r.retries_used, 0);
  EXPECT_EQ(r.final_state, LandingState::kMotorsOff);
  EXPECT_LT(r.xy_error, 0.02);
}

// Failsafe 2: the board is never seen. last_resort land: blind descent in place, rotors cut
// on touchdown at a gentle speed.
TEST(ClosedLoop, BoardNeverSeenLandsInPlace) {
  ControllerParams params;
  params.landing.acquire_timeout = 5.0;
  CameraConfig cam;
  cam.board_shown = [](double) { return false; };
  RunConfig run;
  run.p0 = Vec3(0.2, 0.0, 1.5);
  run.t_max = 60.0;
  const RunResult r = RunFlight(params, PlantConfig{}, cam, run);
  SCOPED_TRACE(Describe(r));
  ASSERT_GE(r.transitions.size(), 3u);
  EXPECT_EQ(r.transitions[1].state, LandingState::kLandInPlace);
  EXPECT_EQ(r.transitions[1].reason, "board never seen: acquire_timeout");
  EXPECT_NEAR(r.transitions[1].t, 5.0, 0.03);
  EXPECT_EQ(r.final_state, LandingState::kMotorsOff);
  EXPECT_EQ(r.transitions.back().reason, "touchdown detected");
  EXPECT_TRUE(r.contact);
  EXPECT_GT(r.vz_contact, -0.6) << "blind descent at land_speed";
}

// Failsafe 2, last_resort hover: the vehicle hovers (aborted) and never descends.
TEST(ClosedLoop, BoardNeverSeenWithHoverLastResortAbortsAndHovers) {
  ControllerParams params;
  params.landing.acquire_timeout = 5.0;
  params.landing.last_resort = LastResort::kHover;
  CameraConfig cam;
  cam.board_shown = [](double) { return false; };
  RunConfig run;
  run.p0 = Vec3(0.2, 0.0, 1.5);
  run.t_max = 30.0;
  const RunResult r = RunFlight(params, PlantConfig{}, cam, run);
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.final_state, LandingState::kAbortHover);
  EXPECT_FALSE(r.contact);
  EXPECT_TRUE(std::isnan(r.motors_cut_t));
}

// Failsafe 3: the camera dies mid-descent for good. Hold, climb and search (max_retries 1),
// search times out, last resort land: blind descent, cut on touchdown.
TEST(ClosedLoop, CameraDeadMidDescentEndsInLandInPlace) {
  ControllerParams params;
  params.landing.max_retries = 1;
  params.landing.search_timeout = 5.0;
  RunConfig run;
  run.p0 = Vec3(0.1, -0.1, 1.8);
  const RunResult nominal = RunFlight(params, PlantConfig{}, CameraConfig{}, run);
  const double t_dead = EntryTime(nominal, LandingState::kDescend) + 2.0;
  CameraConfig cam;
  cam.board_shown = [t_dead](double t) { return t < t_dead; };
  const RunResult r = RunFlight(params, PlantConfig{}, cam, run);
  SCOPED_TRACE(Describe(r));
  std::vector<LandingState> tail;
  for (const auto& x : r.transitions) {
    if (x.t >= t_dead) tail.push_back(x.state);
  }
  EXPECT_EQ(tail,
            (std::vector<LandingState>{LandingState::kHoldLost, LandingState::kClimbSearch,
                                       LandingState::kLandInPlace, LandingState::kMotorsOff}));
  EXPECT_EQ(r.retries_used, 1);
  EXPECT_TRUE(r.contact);
  EXPECT_GT(r.vz_contact, -0.8);
  EXPECT_LT(r.max_tilt, 0.3);
}

// Failsafe 3 with no retries allowed and last_resort hover: hold, then abort to hover.
TEST(ClosedLoop, CameraDeadWithNoRetriesAndHoverLastResortAborts) {
  ControllerParams params;
  params.landing.max_retries = 0;
  params.landing.last_resort = LastResort::kHover;
  RunConfig run;
  run.p0 = Vec3(0.1, -0.1, 1.8);
  // Blind hover drifts (open loop: trim only); the runner ends an aborted flight (out.final),
  // so check the first seconds after the abort.
  run.t_max = 12.0;
  const RunResult nominal = RunFlight(params, PlantConfig{}, CameraConfig{}, run);
  const double t_dead = EntryTime(nominal, LandingState::kDescend) + 2.0;
  CameraConfig cam;
  cam.board_shown = [t_dead](double t) { return t < t_dead; };
  const RunResult r = RunFlight(params, PlantConfig{}, cam, run);
  SCOPED_TRACE(Describe(r));
  EXPECT_FALSE(Visited(r, LandingState::kClimbSearch));
  EXPECT_EQ(r.final_state, LandingState::kAbortHover);
  EXPECT_EQ(r.transitions.back().reason, "board lost: retries exhausted");
  EXPECT_FALSE(r.contact);
}

// Failsafe 3 in the last centimetres: the camera dies below blind_cut_height: rotors cut.
TEST(ClosedLoop, CameraDeadBelowBlindCutHeightCutsRotors) {
  ControllerParams params;
  // A slow final descent to a low cut, so the gear spends seconds between 10 and 3 cm.
  params.landing.cut_height = 0.03;
  params.landing.final_descent_speed = 0.04;
  params.landing.lost_timeout = 0.2;
  RunConfig run;
  run.p0 = Vec3(0.05, 0.05, 1.2);
  const RunResult nominal = RunFlight(params, PlantConfig{}, CameraConfig{}, run);
  const double t_final = EntryTime(nominal, LandingState::kFinalDescent);
  const double t_cut = nominal.motors_cut_t;
  ASSERT_TRUE(std::isfinite(t_final) && std::isfinite(t_cut));
  ASSERT_GT(t_cut - t_final, 1.5);
  const double t_dead = t_cut - 0.8;  // loss noticed ~0.6 s before the normal cut
  CameraConfig cam;
  cam.board_shown = [t_dead](double t) { return t < t_dead; };
  const RunResult r = RunFlight(params, PlantConfig{}, cam, run);
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.final_state, LandingState::kMotorsOff);
  EXPECT_EQ(r.transitions.back().reason, "board lost below blind_cut_height: rotors cut");
  EXPECT_FALSE(Visited(r, LandingState::kHoldLost));
  EXPECT_TRUE(r.contact);
}

}  // namespace
}  // namespace quadland::controller
