#include "sim/step_response.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "sim/dynamics.h"

namespace quadland::sim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Time at which the segment from (t0, y0) to (t1, y1) reaches level (linear interpolation).
double Cross(double t0, double y0, double t1, double y1, double level) {
  if (y1 == y0) return t1;
  return t0 + (level - y0) / (y1 - y0) * (t1 - t0);
}

}  // namespace

double StepResponseValue(const StepSample& s, StepAxis axis) {
  switch (axis) {
    case StepAxis::kRoll:
      return s.actual.roll;
    case StepAxis::kPitch:
      return s.actual.pitch;
    case StepAxis::kYaw:
      return s.w_B.z();
  }
  return kNaN;
}

double StepCommandValue(const StepSample& s, StepAxis axis) {
  switch (axis) {
    case StepAxis::kRoll:
      return s.cmd.roll;
    case StepAxis::kPitch:
      return s.cmd.pitch;
    case StepAxis::kYaw:
      return s.cmd.yaw_rate;
  }
  return kNaN;
}

StepRun RunStep(const Scene& scene, const StepResponseConfig& config) {
  if (!std::isfinite(config.step) || config.step == 0.0) {
    throw std::invalid_argument("step response: the step must be finite and non-zero");
  }
  if (!(config.t_step >= 0.0) || !(config.duration > config.t_step) ||
      !std::isfinite(config.duration)) {
    throw std::invalid_argument("step response: need 0 <= t_step < duration (finite)");
  }
  const VehicleParams& v = scene.vehicle;
  // No contact and no wind: the step response is the autopilot and the rigid body alone
  // (thesis 4.4.5 flew it in free air).
  WorldParams world = scene.World();
  world.contact = false;
  VehicleSim sim(v, world);

  // Start in hover: level, at rest, rotors already at the hover speed, so the run has no
  // spin-up transient before the step.
  const double hover_thrust = v.mass * world.gravity;  // [N]
  InitialState init = scene.Initial();
  init.R_G_B = Mat3::Identity();
  init.v_G = Vec3::Zero();
  init.w_B = Vec3::Zero();
  init.omega = Mix(v.rotors, {hover_thrust, 0.0, 0.0, 0.0}).omega;
  sim.SetState(init);

  const AutopilotParams ap_params = config.noise ? v.autopilot : v.autopilot.WithoutNoise();
  Autopilot autopilot(ap_params, v.rotors, v.inertia, config.seed);

  StepRun run;
  run.config = config;
  run.dt = scene.dt();
  // Integer step count and t = k dt (no accumulated sum) keep every run's clock identical.
  const auto n = static_cast<std::int64_t>(std::llround(config.duration / run.dt));
  run.samples.reserve(static_cast<std::size_t>(n));
  for (std::int64_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * run.dt;
    TrpyCommand cmd;
    cmd.thrust = hover_thrust;
    if (t + 1e-12 >= config.t_step) {
      switch (config.axis) {
        case StepAxis::kRoll:
          cmd.roll = config.step;
          break;
        case StepAxis::kPitch:
          cmd.pitch = config.step;
          break;
        case StepAxis::kYaw:
          cmd.yaw_rate = config.step;
          break;
      }
    }
    const VehicleState& before = sim.state();
    const AutopilotOutput& out = autopilot.Step(t, run.dt, cmd, before.R_G_B, before.w_B);
    sim.Step(run.dt, out.omega, Vec3::Zero());
    const VehicleState& s = sim.state();
    StepSample row;
    row.t = static_cast<double>(k + 1) * run.dt;
    row.cmd = cmd;
    row.actual = EulerFromRotation(s.R_G_B);
    row.w_B = s.w_B;
    row.omega_cmd = out.omega;
    row.omega = s.omega;
    row.saturated = out.saturated;
    if (out.saturated) ++run.saturated_steps;
    run.samples.push_back(row);
  }
  return run;
}

StepFigures AnalyseStep(const StepRun& run, double settle_from) {
  const StepAxis axis = run.config.axis;
  const double r = run.config.step;
  const double t0 = run.config.t_step;
  // The response from the step on, as y / r (so negative steps read like positive ones).
  std::vector<double> t, y;
  for (const StepSample& s : run.samples) {
    if (s.t + 1e-12 < t0) continue;
    t.push_back(s.t - t0);
    y.push_back(StepResponseValue(s, axis) / r);
  }
  StepFigures f;
  f.rise_time = f.settling_time = f.peak_error_after = f.rms_error_after = kNaN;
  if (y.size() < 2) return f;

  double t10 = kNaN, t90 = kNaN;
  for (std::size_t i = 1; i < y.size(); ++i) {
    if (std::isnan(t10) && y[i] >= 0.1) t10 = Cross(t[i - 1], y[i - 1], t[i], y[i], 0.1);
    if (std::isnan(t90) && y[i] >= 0.9) {
      t90 = Cross(t[i - 1], y[i - 1], t[i], y[i], 0.9);
      break;
    }
  }
  f.rise_time = t90 - t10;

  double y_max = y[0];
  for (double v : y) y_max = std::max(y_max, v);
  f.overshoot_pct = 100.0 * (y_max - 1.0);

  // Last sample outside the ±2 % band; the response settles where it enters the band after it.
  std::size_t last_out = y.size();
  for (std::size_t i = y.size(); i-- > 0;) {
    if (std::abs(y[i] - 1.0) > 0.02) {
      last_out = i;
      break;
    }
  }
  if (last_out == y.size()) {
    f.settling_time = 0.0;
  } else if (last_out + 1 < y.size()) {
    const std::size_t i = last_out;
    const double level = y[i] > 1.0 ? 1.02 : 0.98;
    f.settling_time = Cross(t[i], y[i], t[i + 1], y[i + 1], level);
  }

  const double from = std::isnan(settle_from) ? f.settling_time : settle_from;
  if (!std::isnan(from)) {
    double peak = 0.0, sum2 = 0.0;
    int count = 0;
    for (std::size_t i = 0; i < y.size(); ++i) {
      if (t[i] + 1e-12 < from) continue;
      const double e = std::abs(r) * std::abs(y[i] - 1.0);
      peak = std::max(peak, e);
      sum2 += e * e;
      ++count;
    }
    if (count > 0) {
      f.peak_error_after = peak;
      f.rms_error_after = std::sqrt(sum2 / count);
    }
  }
  return f;
}

std::string StepRunCsv(const StepRun& run) {
  std::string out =
      "t,cmd_roll,cmd_pitch,cmd_yaw_rate,roll,pitch,yaw,p,q,r,omega_cmd1,omega_cmd2,omega_cmd3,"
      "omega_cmd4,omega1,omega2,omega3,omega4,saturated\n";
  char buf[64];
  auto put = [&](double v) {
    std::snprintf(buf, sizeof buf, "%.17g,", v);
    out += buf;
  };
  for (const StepSample& s : run.samples) {
    put(s.t);
    put(s.cmd.roll);
    put(s.cmd.pitch);
    put(s.cmd.yaw_rate);
    put(s.actual.roll);
    put(s.actual.pitch);
    put(s.actual.yaw);
    put(s.w_B.x());
    put(s.w_B.y());
    put(s.w_B.z());
    for (double w : s.omega_cmd) put(w);
    for (double w : s.omega) put(w);
    out += s.saturated ? "1\n" : "0\n";
  }
  return out;
}

}  // namespace quadland::sim
