// The autopilot's precision landing (sim/precland.h): its PX4 states on a kinematic world
// (no physics: the truth is set by the test), and the real closed loop - Bullet, OSMesa camera,
// the flight stack and its bridge sending LANDING_TARGET - landing on the dock.
#include "sim/precland.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "sim/randomize.h"
#include "sim/trial.h"

namespace quadland::sim {
namespace {

namespace mav = onboard::mavlink;

constexpr double kMass = 1.0, kG = 9.81, kDatum = 100.0;

// A target at (x, y) NED on the ground (z = 0), seen at t.
mav::LandingTarget Target(double t, double x, double y) {
  mav::LandingTarget m;
  m.time_usec = static_cast<std::uint64_t>(std::llround(t * 1e6));
  m.frame = mav::kMavFrameLocalNed;
  m.x = static_cast<float>(x);
  m.y = static_cast<float>(y);
  m.position_valid = 1;
  return m;
}

// The barometer of a vehicle at height h (no noise).
BarometerSample Baro(double t, double h) {
  BarometerSample s;
  s.t = t;
  s.alt = kDatum + h;
  return s;
}

// The autopilot's navigation without errors.
GnssParams ExactNav() {
  GnssParams g;
  g.vel_sigma = 0.0;
  return g;
}

// Steps at 50 Hz from t0 to t1 with the vehicle held at p_G (a kinematic world); target_at:
// (x, y) NED of a target seen every 1/15 s, or none.
void Hold(PrecLandAutopilot* ap, double t0, double t1, const Vec3& p_G,
          const std::optional<Eigen::Vector2d>& target_at) {
  double next_frame = t0;
  for (double t = t0; t < t1 - 1e-9; t += 0.02) {
    if (target_at && t >= next_frame) {
      ap->OnLandingTarget(Target(t, target_at->x(), target_at->y()));
      next_frame += 1.0 / 15.0;
    }
    ap->OnAltitude(Baro(t, p_G.z()));
    ap->Step(t, {p_G, Vec3::Zero()}, Euler{});
  }
}

TEST(PrecLand, NoTargetSearchesAtPldSrchAltThenFallsBackToALand) {
  PrecLandAutopilot ap(PrecLandParams{}, kMass, kG, kDatum, 0.0, ExactNav(), 1);
  const Vec3 p(0.3, 0.2, 1.5);
  Hold(&ap, 0.0, 2.0, p, std::nullopt);
  EXPECT_EQ(ap.state(), PrecLandState::kStart);
  EXPECT_NEAR(ap.command().thrust, kMass * kG, 0.05);  // holds where it is
  Hold(&ap, 2.0, 2.2, p, std::nullopt);
  EXPECT_EQ(ap.state(), PrecLandState::kSearch);  // 2 s at the start point
  Hold(&ap, 2.2, 3.0, p, std::nullopt);
  EXPECT_GT(ap.command().thrust, kMass * kG + 1.0);  // climbing toward 10 m
  Hold(&ap, 3.0, 12.0, p, std::nullopt);
  EXPECT_EQ(ap.state(), PrecLandState::kSearch);
  Hold(&ap, 12.0, 12.5, p, std::nullopt);
  EXPECT_EQ(ap.state(), PrecLandState::kFallback);  // PLD_SRCH_TOUT 10 s
  Hold(&ap, 12.5, 14.0, p, std::nullopt);
  EXPECT_LT(ap.command().thrust, kMass * kG);  // descending at MPC_LAND_SPEED
  EXPECT_TRUE(ap.armed());
  ap.OnLanded(true);
  Hold(&ap, 14.0, 14.2, p, std::nullopt);
  EXPECT_EQ(ap.state(), PrecLandState::kDone);
  EXPECT_FALSE(ap.armed());
}

TEST(PrecLand, ApproachesTheTargetThenDescendsAboveIt) {
  PrecLandAutopilot ap(PrecLandParams{}, kMass, kG, kDatum, 0.0, ExactNav(), 1);
  // The target 1 m north of the vehicle: approach, tilting north (+pitch in G).
  Hold(&ap, 0.0, 1.0, Vec3(0.0, 0.0, 1.5), Eigen::Vector2d(1.0, 0.0));
  EXPECT_EQ(ap.state(), PrecLandState::kHorizontalApproach);
  EXPECT_GT(ap.command().pitch, 0.01);
  EXPECT_NEAR(ap.command().roll, 0.0, 1e-6);
  // Above it (within PLD_HACC_RAD): after 2 s there, descend.
  Hold(&ap, 1.0, 2.5, Vec3(0.95, 0.05, 1.5), Eigen::Vector2d(1.0, 0.0));
  EXPECT_EQ(ap.state(), PrecLandState::kHorizontalApproach);
  Hold(&ap, 2.5, 3.6, Vec3(0.95, 0.05, 1.5), Eigen::Vector2d(1.0, 0.0));
  EXPECT_EQ(ap.state(), PrecLandState::kDescendAboveTarget);
  EXPECT_LT(ap.command().thrust, kMass * kG);
  // Target lost (PLD_BTOUT 5 s) high above it: back to start, one search used.
  Hold(&ap, 3.6, 9.0, Vec3(0.95, 0.05, 1.0), std::nullopt);
  EXPECT_EQ(ap.state(), PrecLandState::kStart);
}

TEST(PrecLand, HoldsTheStartHeadingOrTurnsToTheDocks) {
  PrecLandParams p;
  PrecLandAutopilot held(p, kMass, kG, kDatum, 0.5, ExactNav(), 1);
  held.OnAltitude(Baro(0.0, 1.0));
  held.Step(0.0, {Vec3(0.0, 0.0, 1.0), Vec3::Zero()}, Euler{0.0, 0.0, -1.0});
  EXPECT_NEAR(held.command().yaw_rate, 0.0, 1e-9);
  p.land_heading_dock = true;
  PrecLandAutopilot dock(p, kMass, kG, kDatum, 0.5, ExactNav(), 1);
  dock.OnAltitude(Baro(0.0, 1.0));
  dock.Step(0.0, {Vec3(0.0, 0.0, 1.0), Vec3::Zero()}, Euler{0.0, 0.0, -1.0});
  EXPECT_NEAR(dock.command().yaw_rate, 0.785, 1e-9);  // toward +0.5, at MPC_YAWRAUTO_MAX
}

TEST(PrecLand, LocalPositionIsTheNoisyEstimateInNed) {
  PrecLandParams p;
  PrecLandAutopilot ap(p, kMass, kG, kDatum, 0.0, GnssParams{}, 5);
  ap.OnAltitude(Baro(0.0, 1.2));
  ap.Step(0.0, {Vec3(0.5, 0.25, 1.2), Vec3(0.1, 0.2, 0.0)}, Euler{});
  const mav::LocalPositionNed m = ap.LocalPosition();
  EXPECT_NEAR(m.z, -1.2, 1e-6);          // the barometer's, on the dock's datum
  EXPECT_NEAR(m.x, 0.5, 1.5);            // G x = north, plus the EKF error
  EXPECT_NEAR(m.y, -0.25, 1.5);          // G y = west
  EXPECT_GT(std::abs(m.x - 0.5), 1e-4);  // the error is there
  EXPECT_NEAR(m.vx, 0.1, 0.3);
  EXPECT_NEAR(m.vy, -0.2, 0.3);
  // Only local NED position targets count (PX4's receiver).
  mav::LandingTarget body = Target(0.0, 0.0, 0.0);
  body.frame = mav::kMavFrameBodyFrd;
  ap.OnLandingTarget(body);
  ap.Step(0.06, {Vec3(0.5, 0.25, 1.2), Vec3::Zero()}, Euler{});
  EXPECT_EQ(ap.state(), PrecLandState::kStart);
}

// The closed loop: trials of sweep_nominal_precland (seeds of its 500-trial sweep, --seed 1,
// indices 20 and 25) land on the dock, on target; the bytes path (trial.flight_link: mavlink:
// LANDING_TARGET and LOCAL_POSITION_NED encoded and parsed) gives the same trial.
TEST(PrecLandTrial, LandsOnTheDock) {
  const std::string scene = std::string(QL_SOURCE_DIR) + "/scenes/sweep_nominal_precland.yaml";
  for (std::uint64_t seed : {1144779553039691471ull, 17967275710044825819ull}) {
    SampledScene s = LoadSampledScene(scene, seed);
    ASSERT_EQ(s.scene.trial.landing_control, LandingControl::kAutopilotPrecland);
    const TrialRun run = RunTrial(s, seed, {});
    EXPECT_EQ(run.result.outcome, Outcome::kLandedOnTarget)
        << "seed " << seed << ": " << run.end_reason << ", " << run.final_state;
    EXPECT_EQ(run.final_state, "precland_done");
    ASSERT_TRUE(run.result.touchdown_error_m) << seed;
    EXPECT_LT(*run.result.touchdown_error_m, 0.05) << seed;
    EXPECT_LT(run.result.v_vertical_contact_mps.value_or(9.0), 1.0) << seed;  // a 0.7 m/s land
    if (seed == 1144779553039691471ull) {
      s.scene.trial.flight_link = FlightLink::kMavlink;
      const TrialRun bytes = RunTrial(s, seed, {});
      EXPECT_EQ(bytes.result.touchdown_error_m, run.result.touchdown_error_m);
      EXPECT_EQ(bytes.result.time_to_land_s, run.result.time_to_land_s);
    }
  }
}

}  // namespace
}  // namespace quadland::sim
