// The moving dock (sim/dock.h): the deck's kinematics, its field table, a vehicle dropped onto a
// drifting, heaving, rolling deck, which friction carries: it comes to rest relative to the deck
// and creeps < 1 mm over 5 s relative to it; and the referee's figures relative to the deck.
#include "sim/dock.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "sim/dynamics.h"
#include "sim/scene.h"
#include "sim/trial_monitor.h"
#include "sim/vehicle.h"
#include "tests/common/schema_roundtrip.h"

namespace quadland::sim {
namespace {

std::string AssetPath() { return std::string(QL_SOURCE_DIR) + "/assets/vehicles/ux4001.yaml"; }

DockMotion Ship() {
  DockMotion m;
  m.has_ship = true;
  m.ship.speed = 1.0;
  m.ship.heading = 0.6;
  m.ship.heave.amplitude = Vec3(0.25, 0.05, 0.0);
  m.ship.heave.period = Vec3(7.0, 3.1, 10.0);
  m.ship.heave.phase = Vec3(0.0, 1.0, 0.0);
  m.ship.roll.amplitude = Vec3(5.0 * M_PI / 180.0, 0.0, 0.0);
  m.ship.roll.period = Vec3(8.0, 10.0, 10.0);
  m.ship.pitch.amplitude = Vec3(3.0 * M_PI / 180.0, 0.0, 0.0);
  m.ship.pitch.period = Vec3(6.0, 10.0, 10.0);
  m.ship.pitch.phase = Vec3(0.5, 0.0, 0.0);
  return m;
}

std::vector<DockMotion> EveryKind() {
  std::vector<DockMotion> all(5);
  all[1].has_velocity = true;
  all[1].velocity = {1.5, 0.4, 0.0};
  all[2].has_circle = true;
  all[2].circle = {1.0, -1.0, 0.2};
  all[3].has_path = true;
  all[3].path = {{2.0, 2.0, -1.0}, {0.0, 1.5, 1.5}, {1.0, 0.5, 2.0}};
  all[4] = Ship();
  return all;
}

TEST(DockMotion, StartsAtGAndItsVelocitiesAreThePosesDerivatives) {
  for (const DockMotion& m : EveryKind()) {
    const DeckState s0 = DeckAt(m, 0.0);
    Pose start = Pose::Identity();
    if (m.has_ship) {
      start = MakePose(RotationFromEuler({0.0, m.ship.pitch.Value(0.0), 0.0}),
                       Vec3(0.0, 0.0, m.ship.heave.Value(0.0)));
    }
    EXPECT_LT((s0.T_G_D.matrix() - start.matrix()).norm(), 1e-12);
    for (double t : {0.3, 1.7, 2.9, 5.2, 9.1}) {
      const double h = 1e-5;
      const DeckState a = DeckAt(m, t - h), b = DeckAt(m, t + h), s = DeckAt(m, t);
      const Vec3 v = (b.T_G_D.translation() - a.T_G_D.translation()) / (2 * h);
      // [w]x = dR/dt R^T
      const Mat3 W = (b.T_G_D.linear() - a.T_G_D.linear()) / (2 * h) * s.T_G_D.linear().transpose();
      EXPECT_LT((v - s.v_G).norm(), 1e-6) << "t " << t << " kind " << int(m.kind());
      EXPECT_LT((Vec3(W(2, 1), W(0, 2), W(1, 0)) - s.w_G).norm(), 1e-6) << "t " << t;
    }
  }
  // The path ends at its last waypoint and stays there.
  const DeckState end = DeckAt(EveryKind()[3], 100.0);
  EXPECT_LT((end.T_G_D.translation() - Vec3(-1.0, 1.5, 0.0)).norm(), 1e-12);
  EXPECT_EQ(end.v_G, Vec3::Zero());
}

TEST(DockMotion, FieldTableRoundTripsAndRejectsTwoMotions) {
  config::ExpectRoundTrip(DockParamsSchema(), 200);
  DockParams d;
  d.motion.has_circle = d.motion.has_ship = true;
  EXPECT_THROW(DockParamsSchema().Validate(d), std::invalid_argument);
  d.motion.has_circle = false;
  d.motion.has_path = true;
  d.motion.path.speed = {1.0, 2.0};
  EXPECT_THROW(DockParamsSchema().Validate(d), std::invalid_argument);
}

struct DeckDrop {
  bool contact = false;
  double settled = -1.0;      // [s] at rest relative to the deck from then on (-1: never)
  double creep = 0.0;         // [m] largest displacement in D over 5 s from max(settled, 3 s)
  double yaw_creep = 0.0;     // [rad] largest yaw change relative to the deck over that window
  double max_tilt = 0.0;      // [rad] largest tilt relative to the deck after 2 s
  double travel = 0.0;        // [m] horizontal distance moved in G
  Vec3 p_D_B = Vec3::Zero();  // [m] where it rests in D at the end
  double v_rel = 0.0, w_rel = 0.0;  // [m/s], [rad/s] relative to the deck at the end
};

// Drops the vehicle (motors off) 0.2 m above the deck, moving with the deck's horizontal
// velocity, and follows it for 9 s.
DeckDrop DropOntoDeck(const DockMotion& motion, double dock_height) {
  const VehicleParams v = LoadVehicle(AssetPath());
  WorldParams world;
  world.dock.motion = motion;
  world.dock.height = dock_height;
  VehicleSim sim(v, world);
  InitialState init;
  init.p_G_B = Vec3(0.09, 0.05, 0.2 - GearBottomZ(v));
  init.v_G = DeckAt(motion, 0.0).PointVelocity(init.p_G_B);
  init.v_G.z() = 0.0;
  sim.SetState(init);
  const double dt = 1e-3;
  std::vector<Pose> T_D_B;
  std::vector<bool> still;  // relative to the deck: |v_rel| < 1 mm/s, |w_rel| < 0.01 rad/s
  DeckDrop r;
  for (int k = 0; k < 9000; ++k) {
    sim.Step(dt, {0, 0, 0, 0}, Vec3::Zero());
    const VehicleState& s = sim.state();
    const DeckState& deck = sim.deck();
    r.contact = r.contact || s.in_contact;
    T_D_B.push_back(deck.T_G_D.inverse() * MakePose(s.R_G_B, s.p_G_B));
    const Vec3 v_rel = s.v_G - deck.PointVelocity(s.p_G_B);
    const Vec3 w_rel = s.R_G_B * s.w_B - deck.w_G;
    still.push_back(v_rel.norm() < 1e-3 && w_rel.norm() < 1e-2);
    r.v_rel = v_rel.norm();
    r.w_rel = w_rel.norm();
    if (k > 2000) r.max_tilt = std::max(r.max_tilt, TiltAngle(T_D_B.back().linear()));
  }
  for (int k = int(still.size()) - 1; k >= 0 && still[k]; --k) r.settled = k * dt;
  r.travel = (sim.state().p_G_B - init.p_G_B).head<2>().norm();
  r.p_D_B = T_D_B.back().translation();
  if (r.settled < 0) return r;
  const int from = std::max(int(r.settled / dt), 3000);
  if (from + 5000 > int(T_D_B.size())) return r;
  for (int k = from; k <= from + 5000; ++k) {
    r.creep = std::max(r.creep, (T_D_B[k].translation() - T_D_B[from].translation()).norm());
    r.yaw_creep = std::max(r.yaw_creep, RotationDistance(T_D_B[k].linear(), T_D_B[from].linear()));
  }
  return r;
}

void ExpectRestsOnTheDeck(const DeckDrop& r, const char* what) {
  std::printf(
      "drop onto %s: at rest relative to the deck from %.3f s, tilt relative %.3f deg, creep "
      "over 5 s %.4f mm and %.4f mrad, travelled %.2f m in G, rests at (%.4f, %.4f) in D; at "
      "the end %.2g m/s, %.2g rad/s relative\n",
      what, r.settled, r.max_tilt * 180 / M_PI, r.creep * 1e3, r.yaw_creep * 1e3, r.travel,
      r.p_D_B.x(), r.p_D_B.y(), r.v_rel, r.w_rel);
  EXPECT_TRUE(r.contact);
  ASSERT_GE(r.settled, 0.0) << "never at rest relative to the deck";
  EXPECT_LE(r.settled, 3.0);
  EXPECT_LT(r.max_tilt, 2.0 * M_PI / 180.0);
  EXPECT_LT(r.creep, 1e-3);
  EXPECT_LT(r.yaw_creep, 1e-3);
  // It stayed where it was dropped, on the deck.
  EXPECT_LT((r.p_D_B.head<2>() - Eigen::Vector2d(0.09, 0.05)).norm(), 0.05);
}

// Must-show d (first half).
TEST(DockMotion, DroppedOntoAHeavingRollingDeckComesToRestRelativeToIt) {
  const DeckDrop r = DropOntoDeck(Ship(), 1.0);  // the ground below the lowest heave
  ExpectRestsOnTheDeck(r, "a ship deck (1 m/s drift, heave 0.25 m, roll 5 deg, pitch 3 deg)");
  EXPECT_GT(r.travel, 7.0);  // it rode the deck
}

TEST(DockMotion, DroppedOntoATurningRoverItTurnsWithIt) {
  const DeckDrop r = DropOntoDeck(EveryKind()[2], 0.3);
  ExpectRestsOnTheDeck(r, "a rover turning at 0.2 rad/s at 1 m/s");
  EXPECT_GT(r.travel, 6.0);
}

// The referee on a deck moving at 1 m/s along X_G, yawed 0.3 rad: a vehicle that touches down
// riding along at 0.4 m/s down has that contact speed, rests relative to the deck (not in G),
// and its touchdown point is taken in D.
TEST(DockMotion, TheRefereeJudgesRelativeToTheDeck) {
  Scene scene = LoadScene(std::string(QL_SOURCE_DIR) + "/scenes/landing.yaml");
  scene.dock.motion.has_velocity = true;
  scene.dock.motion.velocity = {1.0, 0.0, 0.0};
  TrialMonitor monitor(scene);
  DeckState deck;
  deck.v_G = Vec3(1.0, 0.0, 0.0);
  const Mat3 R_G_D = RotationFromEuler({0.0, 0.0, 0.3});
  const double dt = 1e-3;
  VehicleState s;
  s.R_G_B = R_G_D;
  controller::LandingOutputs landing;
  landing.state = controller::LandingState::kMotorsOff;
  landing.motors_on = false;
  monitor.OnControl(0.0, landing, false);
  int k = 0;
  for (; k < 5000 && !monitor.ended(); ++k) {
    const double t = k * dt;
    deck.T_G_D = MakePose(R_G_D, Vec3(t, 0.0, 0.0));
    const Vec3 v_before = k == 0 ? Vec3(1.0, 0.0, -0.4) : deck.v_G;
    s.t = t + dt;
    s.p_G_B = deck.T_G_D * Vec3(0.012, -0.005, 0.13);
    s.v_G = deck.v_G;
    s.in_contact = true;
    monitor.AfterStep(t, dt, s, v_before, deck);
  }
  ASSERT_TRUE(monitor.ended());
  EXPECT_LT(k, 1000);  // at rest relative to the deck although moving at 1 m/s in G
  TrialRun run;
  monitor.Finish(s, deck, &run);
  EXPECT_EQ(run.end_reason, "at rest after the cut");
  EXPECT_NEAR(*run.result.v_vertical_contact_mps, 0.4, 1e-12);
  EXPECT_NEAR(*run.result.v_horizontal_contact_mps, 0.0, 1e-12);
  EXPECT_NEAR(run.result.touchdown_xy_D_m->at(0), 0.012, 1e-9);
  EXPECT_NEAR(run.result.touchdown_xy_D_m->at(1), -0.005, 1e-9);
  EXPECT_NEAR(*run.result.yaw_error_rad, 0.0, 1e-12);  // level on the deck, square to it
  EXPECT_EQ(run.result.outcome, Outcome::kLandedOnTarget);
}

}  // namespace
}  // namespace quadland::sim
