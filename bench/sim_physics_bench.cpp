// Must-show g (issue 2): the cost of one 1 kHz physics step, with and without the autopilot, and
// the simulated-to-wall time ratio of open-loop flight without the camera. Baseline measured in
// the same run: one RK4 step of thesis Eq. 2.20 in plain Eigen (what the physics costs without
// Bullet). Report medians of repetitions, e.g.
//   build/sim_physics_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cmath>

#include "sim/autopilot.h"
#include "sim/dynamics.h"
#include "sim/imu.h"
#include "sim/vehicle.h"
#include "sim/wind.h"

namespace {

using namespace quadland;
using namespace quadland::sim;

const VehicleParams& Vehicle() {
  static const VehicleParams v =
      LoadVehicle(std::string(QL_SOURCE_DIR) + "/assets/vehicles/ux4001.yaml");
  return v;
}

// Baseline: RK4 of Eq. 2.20 (state: p_G, Euler Z-Y-X, V_B, w_B).
using X12 = Eigen::Matrix<double, 12, 1>;
X12 F(const VehicleParams& v, const X12& x, const Inputs& U) {
  const double cf = std::cos(x[3]), sf = std::sin(x[3]), ct = std::cos(x[4]), st = std::sin(x[4]);
  const double cp = std::cos(x[5]), sp = std::sin(x[5]), tt = std::tan(x[4]);
  const double u = x[6], vv = x[7], w = x[8], p = x[9], q = x[10], r = x[11];
  Eigen::Matrix3d R;
  R << cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf, sp * ct, cp * cf + sp * st * sf,
      -cp * sf + sp * st * cf, -st, ct * sf, ct * cf;
  const Eigen::Vector3d& I = v.inertia;
  const double g = 9.81, c = v.linear_drag / v.mass;
  X12 d;
  d.segment<3>(0) = R * x.segment<3>(6);
  d[3] = p + sf * tt * q + cf * tt * r;
  d[4] = cf * q - sf * r;
  d[5] = (sf * q + cf * r) / ct;
  d[6] = vv * r - w * q + g * st - c * u;
  d[7] = w * p - u * r - g * ct * sf - c * vv;
  d[8] = u * q - vv * p - g * ct * cf + U[0] / v.mass - c * w;
  d[9] = q * r * (I[1] - I[2]) / I[0] + U[1] / I[0];
  d[10] = r * p * (I[2] - I[0]) / I[1] + U[2] / I[1];
  d[11] = q * p * (I[0] - I[1]) / I[2] + U[3] / I[2];
  return d;
}

void BM_Rk4Eq220Step(benchmark::State& state) {
  const VehicleParams& v = Vehicle();
  X12 x = X12::Zero();
  x[2] = 1.0;
  const Inputs U{9.81, 1e-4, -1e-4, 1e-4};
  const double h = 1e-3;
  for (auto _ : state) {
    const X12 k1 = F(v, x, U), k2 = F(v, x + h / 2 * k1, U), k3 = F(v, x + h / 2 * k2, U),
              k4 = F(v, x + h * k3, U);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    benchmark::DoNotOptimize(x);
  }
}
BENCHMARK(BM_Rk4Eq220Step);

// Bullet step with U imposed (the `dynamics` command's step), no contact bodies.
void BM_BulletStepInputs(benchmark::State& state) {
  WorldParams world;
  world.contact = false;
  VehicleSim sim(Vehicle(), world);
  const Inputs U{9.81, 1e-4, -1e-4, 1e-4};
  for (auto _ : state) {
    sim.StepInputs(1e-3, U, Vec3::Zero());
    benchmark::DoNotOptimize(sim.state());
  }
}
BENCHMARK(BM_BulletStepInputs);

// Bullet step with motor lag and mixer, dock and ground present (the closed loop's step).
void BM_BulletStepMotorsContactWorld(benchmark::State& state) {
  VehicleSim sim(Vehicle(), WorldParams{});
  InitialState init;
  init.p_G_B = Vec3(0, 0, 1);
  const MixResult m = Mix(Vehicle().rotors, {9.81, 0, 0, 0});
  init.omega = m.omega;
  sim.SetState(init);
  for (auto _ : state) {
    sim.Step(1e-3, m.omega, Vec3::Zero());
    benchmark::DoNotOptimize(sim.state());
  }
}
BENCHMARK(BM_BulletStepMotorsContactWorld);

// One 1 kHz step including the noisy autopilot (500 Hz loop: ticks every other step), the IMU
// (200 Hz) and Dryden wind: everything of a flight but the camera and the flight software.
struct OpenLoop {
  VehicleSim sim{Vehicle(), WorldParams{}};
  Autopilot ap{Vehicle().autopilot, Vehicle().rotors, Vehicle().inertia, 1};
  Imu imu{Vehicle().imu, 1};
  Wind wind{[] {
              WindParams p;
              p.mean_G = Vec3(1.0, 0.5, 0.0);
              p.w20 = 2.0;
              return p;
            }(),
            1};
  double t = 0.0;
  OpenLoop() {
    InitialState init;
    init.p_G_B = Vec3(0, 0, 1);
    init.omega = Mix(Vehicle().rotors, {9.81, 0, 0, 0}).omega;
    sim.SetState(init);
  }
  void Step() {
    const double dt = 1e-3;
    const VehicleState& s = sim.state();
    const Vec3 w_G = wind.Step(dt, s.p_G_B.z() + 0.3);
    const TrpyCommand cmd{Vehicle().mass * 9.81, 0.02 * std::sin(t), 0.0, 0.0};
    const AutopilotOutput& out = ap.Step(t, dt, cmd, s.R_G_B, s.w_B);
    sim.Step(dt, out.omega, WindForce(Vehicle().linear_drag, w_G));
    benchmark::DoNotOptimize(imu.Step(t, dt, sim.state().w_B, sim.state().f_B));
    t += dt;
  }
};

void BM_StepWithAutopilotImuWind(benchmark::State& state) {
  OpenLoop loop;
  for (auto _ : state) loop.Step();
}
BENCHMARK(BM_StepWithAutopilotImuWind);

// Simulated-to-wall time ratio: 10 s of open-loop flight (10 000 steps) per iteration; the
// counter sim_s_per_wall_s is simulated seconds per wall-clock second.
void BM_OpenLoopFlight10s(benchmark::State& state) {
  for (auto _ : state) {
    OpenLoop loop;
    for (int k = 0; k < 10000; ++k) loop.Step();
    benchmark::DoNotOptimize(loop.sim.state());
  }
  state.counters["sim_s_per_wall_s"] =
      benchmark::Counter(10.0 * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_OpenLoopFlight10s)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
