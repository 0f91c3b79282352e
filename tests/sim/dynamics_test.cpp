// Must-show a (issue 2): the Bullet vehicle against an independent RK4 integration of thesis
// Eq. 2.20 (Euler angles and body velocities, as printed), and the hover check.
// Must-show d: contact with the dock, motors off.
#include "sim/dynamics.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <vector>

#include "sim/vehicle.h"

namespace quadland::sim {
namespace {

std::string AssetPath() { return std::string(QL_SOURCE_DIR) + "/assets/vehicles/ux4001.yaml"; }

// ---- Independent reference: Eq. 2.20 (a)-(d) plus the linear drag -c/m V in B -------------
// State x = (X, Y, Z, phi, theta, psi, u, v, w, p, q, r): position in G, Z-Y-X Euler angles,
// body velocity V^B and body rate w^B.
using State12 = Eigen::Matrix<double, 12, 1>;

struct RefModel {
  double m, g, c;
  Eigen::Vector3d I;
  bool gyroscopic = true;  // the w x (I w) terms of Eq. 2.20d (off only to show they matter)
};

State12 Derivative(const RefModel& M, const State12& x, const Inputs& U) {
  const double phi = x[3], th = x[4], psi = x[5];
  const double u = x[6], v = x[7], w = x[8], p = x[9], q = x[10], r = x[11];
  const double cf = std::cos(phi), sf = std::sin(phi), ct = std::cos(th), st = std::sin(th);
  const double cp = std::cos(psi), sp = std::sin(psi), tt = std::tan(th);
  Eigen::Matrix3d R;  // Eq. 2.20a, written out as printed
  R << cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf,  //
      sp * ct, cp * cf + sp * st * sf, -cp * sf + sp * st * cf,   //
      -st, ct * sf, ct * cf;
  Eigen::Matrix3d T;  // Eq. 2.20b
  T << 1, sf * tt, cf * tt, 0, cf, -sf, 0, sf / ct, cf / ct;
  const Eigen::Vector3d V(u, v, w), W(p, q, r);
  State12 d;
  d.segment<3>(0) = R * V;
  d.segment<3>(3) = T * W;
  // Eq. 2.20c
  d[6] = v * r - w * q + M.g * st - M.c / M.m * u;
  d[7] = w * p - u * r - M.g * ct * sf - M.c / M.m * v;
  d[8] = u * q - v * p - M.g * ct * cf + U[0] / M.m - M.c / M.m * w;
  // Eq. 2.20d
  const double k = M.gyroscopic ? 1.0 : 0.0;
  d[9] = k * q * r * (M.I[1] - M.I[2]) / M.I[0] + U[1] / M.I[0];
  d[10] = k * r * p * (M.I[2] - M.I[0]) / M.I[1] + U[2] / M.I[1];
  d[11] = k * q * p * (M.I[0] - M.I[1]) / M.I[2] + U[3] / M.I[2];
  return d;
}

State12 Rk4Step(const RefModel& M, const State12& x, const Inputs& U, double h) {
  const State12 k1 = Derivative(M, x, U);
  const State12 k2 = Derivative(M, x + h / 2 * k1, U);
  const State12 k3 = Derivative(M, x + h / 2 * k2, U);
  const State12 k4 = Derivative(M, x + h * k3, U);
  return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
}

Eigen::Matrix3d RefRotation(const State12& x) { return RotationFromEuler({x[3], x[4], x[5]}); }

// Piecewise-constant U exciting thrust, roll, pitch and yaw (and, through yaw rate times roll
// and pitch rates, the gyroscopic coupling). Times [s], U1 in units of m g, torques [N m].
struct Segment {
  double t0, u1_rel, u2, u3, u4;
};
const std::vector<Segment> kProfile = {
    {0.0, 1.00, 0.0, 0.0, 0.02},     {0.5, 1.10, 0.01, 0.0, 0.0},
    {0.8, 1.10, -0.01, 0.01, 0.0},   {1.1, 0.95, 0.0, -0.015, -0.01},
    {1.4, 1.00, 0.005, -0.005, 0.0}, {1.8, 1.05, -0.008, 0.01, 0.01},
    {2.2, 1.00, 0.0, 0.0, 0.0},
};

Inputs ProfileAt(double t, double m, double g) {
  const Segment* s = &kProfile[0];
  for (const Segment& k : kProfile) {
    if (t + 1e-9 >= k.t0) s = &k;
  }
  return {s->u1_rel * m * g, s->u2, s->u3, s->u4};
}

struct Comparison {
  double max_pos_err = 0, max_att_err = 0, max_tilt = 0, max_yaw_rate = 0, max_rate = 0;
};

Comparison CompareWithRk4(const VehicleParams& v, bool gyroscopic_in_reference) {
  WorldParams world;
  world.contact = false;
  VehicleSim sim(v, world);
  InitialState init;
  init.p_G_B = Vec3(0.1, -0.2, 1.0);
  init.R_G_B = RotationFromEuler({0.0, 0.0, 0.3});
  sim.SetState(init);

  RefModel M{v.mass, world.gravity, v.linear_drag, v.inertia, gyroscopic_in_reference};
  State12 x = State12::Zero();
  x.segment<3>(0) = init.p_G_B;
  x[5] = 0.3;
  const double dt = 1e-3;
  Comparison c;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * dt;
    const Inputs U = ProfileAt(t, v.mass, world.gravity);
    sim.StepInputs(dt, U, Vec3::Zero());
    x = Rk4Step(M, x, U, dt);
    const VehicleState& s = sim.state();
    c.max_pos_err = std::max(c.max_pos_err, (s.p_G_B - x.segment<3>(0)).norm());
    c.max_att_err = std::max(c.max_att_err, RotationDistance(s.R_G_B, RefRotation(x)));
    c.max_tilt = std::max(c.max_tilt, TiltAngle(RefRotation(x)));
    c.max_yaw_rate = std::max(c.max_yaw_rate, std::abs(x[11]));
    c.max_rate = std::max(c.max_rate, x.segment<3>(9).norm());
  }
  return c;
}

TEST(Dynamics, BulletAgreesWithRk4OfEq220) {
  const VehicleParams v = LoadVehicle(AssetPath());
  const Comparison c = CompareWithRk4(v, true);
  std::printf(
      "Bullet vs RK4 over 3 s at 1 kHz: max position error %.3f mm, max attitude error "
      "%.4f deg (max tilt %.1f deg, max |r| %.2f rad/s, max |w| %.2f rad/s)\n",
      c.max_pos_err * 1e3, c.max_att_err * 180 / M_PI, c.max_tilt * 180 / M_PI, c.max_yaw_rate,
      c.max_rate);
  // The profile really excites the attitude (not a trivially level flight).
  EXPECT_GT(c.max_tilt, 8.0 * M_PI / 180.0);
  EXPECT_GT(c.max_yaw_rate, 0.5);
  EXPECT_LE(c.max_pos_err, 5e-3);
  EXPECT_LE(c.max_att_err, 0.5 * M_PI / 180.0);
}

TEST(Dynamics, BulletAgreesWithRk4WithoutDrag) {
  VehicleParams v = LoadVehicle(AssetPath());
  v.linear_drag = 0.0;  // Eq. 2.20 exactly as printed
  const Comparison c = CompareWithRk4(v, true);
  std::printf("Bullet vs RK4 (no drag): %.3f mm, %.4f deg\n", c.max_pos_err * 1e3,
              c.max_att_err * 180 / M_PI);
  EXPECT_LE(c.max_pos_err, 5e-3);
  EXPECT_LE(c.max_att_err, 0.5 * M_PI / 180.0);
}

TEST(Dynamics, GyroscopicTermIsNotLost) {
  // Against a reference WITHOUT w x (I w) the Bullet body must be clearly off: the term is in.
  const VehicleParams v = LoadVehicle(AssetPath());
  const Comparison with = CompareWithRk4(v, true);
  const Comparison without = CompareWithRk4(v, false);
  std::printf("attitude error vs reference without gyroscopic term: %.3f deg (with: %.4f)\n",
              without.max_att_err * 180 / M_PI, with.max_att_err * 180 / M_PI);
  EXPECT_GT(without.max_att_err, 10.0 * with.max_att_err);
  EXPECT_GT(without.max_att_err, 1.0 * M_PI / 180.0);
}

TEST(Dynamics, HoverHoldsHeight) {
  const VehicleParams v = LoadVehicle(AssetPath());
  WorldParams world;
  world.contact = false;
  VehicleSim sim(v, world);
  InitialState init;
  init.p_G_B = Vec3(0, 0, 1.0);
  sim.SetState(init);
  double max_dev = 0, max_horiz = 0;
  for (int k = 0; k < 5000; ++k) {
    sim.StepInputs(1e-3, {v.mass * world.gravity, 0, 0, 0}, Vec3::Zero());
    max_dev = std::max(max_dev, std::abs(sim.state().p_G_B.z() - 1.0));
    max_horiz = std::max(max_horiz, sim.state().p_G_B.head<2>().norm());
  }
  std::printf("hover U1 = m g over 5 s: max |dz| %.3g mm, max horizontal %.3g mm\n", max_dev * 1e3,
              max_horiz * 1e3);
  EXPECT_LE(max_dev, 1e-3);
  EXPECT_LE(max_horiz, 1e-3);
  EXPECT_NEAR(sim.state().t, 5.0, 1e-9);
}

TEST(Dynamics, HoverThroughMotorsAndMixer) {
  // Rotor commands of Mix(m g, 0, 0, 0) through the motor lag: settles to the same hover.
  const VehicleParams v = LoadVehicle(AssetPath());
  WorldParams world;
  world.contact = false;
  VehicleSim sim(v, world);
  InitialState init;
  init.p_G_B = Vec3(0, 0, 1.0);
  const MixResult mix = Mix(v.rotors, {v.mass * world.gravity, 0, 0, 0});
  ASSERT_FALSE(mix.saturated);
  init.omega = mix.omega;
  sim.SetState(init);
  for (int k = 0; k < 2000; ++k) sim.Step(1e-3, mix.omega, Vec3::Zero());
  EXPECT_NEAR(sim.state().p_G_B.z(), 1.0, 1e-3);
  EXPECT_FALSE(sim.state().saturated);
  // Specific force of a hovering vehicle: (0, 0, +g) in B.
  EXPECT_NEAR(sim.state().f_B.z(), world.gravity, 1e-3);
  EXPECT_NEAR(sim.state().f_B.head<2>().norm(), 0.0, 1e-3);
}

TEST(Dynamics, MotorLagIsFirstOrder) {
  const VehicleParams v = LoadVehicle(AssetPath());
  WorldParams world;
  world.contact = false;
  VehicleSim sim(v, world);
  InitialState init;
  init.omega = {400, 400, 400, 400};
  sim.SetState(init);
  const int n = static_cast<int>(std::round(v.rotors.motor_time_constant / 1e-3));
  for (int k = 0; k < n; ++k) sim.Step(1e-3, {500, 500, 500, 500}, Vec3::Zero());
  // After one time constant, 1 - 1/e of the step.
  EXPECT_NEAR(sim.state().omega[0], 400 + 100 * (1 - std::exp(-1.0)), 1e-6);
  // Commands beyond the limits are clamped and reported.
  for (int k = 0; k < 1000; ++k) sim.Step(1e-3, {2000, 500, 500, -5}, Vec3::Zero());
  EXPECT_TRUE(sim.state().saturated);
  EXPECT_NEAR(sim.state().omega[0], v.rotors.omega_max, 1e-6);
  EXPECT_NEAR(sim.state().omega[3], v.rotors.omega_min, 1e-6);
}

// ---- Must-show d: contact ---------------------------------------------------------------------

struct DropResult {
  double settle_time = -1;  // [s] from which on |v| < 1 mm/s and |w| < 0.01 rad/s
  double tilt_at_settle = 0, final_tilt = 0;
  double min_gear_z = 1e9;  // [m] lowest point of any foot over the run (G)
  double creep = 0;         // [m] largest displacement over [settle_time + ..., +5 s]
  bool contact = false;
};

double LowestFootZ(const VehicleParams& v, const VehicleState& s) {
  double z = 1e9;
  const double zc = GearBottomZ(v) + v.gear.foot_radius;
  for (int i = 0; i < 4; ++i) {
    const Vec3 c_B((i & 1 ? 1 : -1) * v.gear.spread, (i & 2 ? 1 : -1) * v.gear.spread, zc);
    z = std::min(z, (s.p_G_B + s.R_G_B * c_B).z() - v.gear.foot_radius);
  }
  return z;
}

DropResult Drop(const InitialState& init, const VehicleParams& v) {
  VehicleSim sim(v, WorldParams{});
  sim.SetState(init);
  const double dt = 1e-3;
  std::vector<VehicleState> log;
  DropResult r;
  for (int k = 0; k < 7000; ++k) {
    sim.Step(dt, {0, 0, 0, 0}, Vec3::Zero());
    log.push_back(sim.state());
    r.min_gear_z = std::min(r.min_gear_z, LowestFootZ(v, sim.state()));
    r.contact = r.contact || sim.state().in_contact;
  }
  // Settled: from this sample on, the vehicle stays (nearly) still.
  int settled = -1;
  for (int k = static_cast<int>(log.size()) - 1; k >= 0; --k) {
    if (log[k].v_G.norm() > 1e-3 || log[k].w_B.norm() > 1e-2) break;
    settled = k;
  }
  if (settled < 0) return r;
  r.settle_time = log[settled].t;
  r.tilt_at_settle = TiltAngle(log[settled].R_G_B);
  r.final_tilt = TiltAngle(log.back().R_G_B);
  const int two_s = 1999;  // the 5 s window starts 2 s after the drop
  for (int k = std::max(settled, two_s); k < static_cast<int>(log.size()); ++k) {
    r.creep = std::max(r.creep, (log[k].p_G_B - log[std::max(settled, two_s)].p_G_B).norm());
  }
  return r;
}

TEST(Contact, DroppedOntoTheDockComesToRestUpright) {
  const VehicleParams v = LoadVehicle(AssetPath());
  InitialState init;
  // Lowest point of the gear 0.3 m above the dock's top (z = 0), near the board's centre.
  init.p_G_B = Vec3(0.09, 0.05, 0.3 - GearBottomZ(v));
  const DropResult r = Drop(init, v);
  std::printf(
      "drop 0.3 m level: settled at %.3f s, tilt %.3f deg, lowest foot %.3f mm, creep over "
      "the next 5 s %.4f mm\n",
      r.settle_time, r.final_tilt * 180 / M_PI, r.min_gear_z * 1e3, r.creep * 1e3);
  EXPECT_TRUE(r.contact);
  ASSERT_GE(r.settle_time, 0.0);
  EXPECT_LE(r.settle_time, 2.0);
  EXPECT_LT(r.final_tilt, 2.0 * M_PI / 180.0);
  EXPECT_GT(r.min_gear_z, -3e-3);  // no pass-through: transient penetration < 3 mm at impact
  EXPECT_LT(r.creep, 1e-3);
}

TEST(Contact, TiltedDriftingDropAlsoSettlesUpright) {
  const VehicleParams v = LoadVehicle(AssetPath());
  InitialState init;
  init.p_G_B = Vec3(0.05, 0.0, 0.3 - GearBottomZ(v));
  init.R_G_B = RotationFromEuler({0.08, -0.05, 1.0});
  init.v_G = Vec3(0.1, -0.05, 0.0);
  init.w_B = Vec3(0.2, 0.0, 0.3);
  const DropResult r = Drop(init, v);
  std::printf(
      "drop 0.3 m tilted/drifting: settled at %.3f s, tilt %.3f deg, lowest foot %.3f mm, "
      "creep %.4f mm\n",
      r.settle_time, r.final_tilt * 180 / M_PI, r.min_gear_z * 1e3, r.creep * 1e3);
  ASSERT_GE(r.settle_time, 0.0);
  EXPECT_LE(r.settle_time, 2.0);
  EXPECT_LT(r.final_tilt, 2.0 * M_PI / 180.0);
  EXPECT_GT(r.min_gear_z, -3e-3);
  EXPECT_LT(r.creep, 1e-3);
}

TEST(Contact, AtRestTheSpecificForceIsPlusG) {
  const VehicleParams v = LoadVehicle(AssetPath());
  VehicleSim sim(v, WorldParams{});
  InitialState init;
  init.p_G_B = Vec3(0.09, 0.05, 0.01 - GearBottomZ(v));
  sim.SetState(init);
  for (int k = 0; k < 2000; ++k) sim.Step(1e-3, {0, 0, 0, 0}, Vec3::Zero());
  EXPECT_TRUE(sim.state().in_contact);
  EXPECT_NEAR(sim.state().f_B.z(), 9.81, 0.05);
}

}  // namespace
}  // namespace quadland::sim
