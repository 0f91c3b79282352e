// quadland step-response SCENE [--axis roll|pitch|yaw] [--step RAD] [--out CSV] [--noise]
//                              [--duration S] [--seed N]
// The autopilot's attitude step response on the scene's Bullet vehicle (sim/step_response.h):
// writes the CSV and prints rise time (10-90 %), settling time (±2 %), overshoot and, with
// --noise, the peak |error| after settling; then one JSON line with the same figures.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "sim/scene.h"
#include "sim/step_response.h"

namespace quadland::app {
namespace {

constexpr double kStepTime = 0.5;  // [s] the step is applied here, after 0.5 s of steady hover

nlohmann::json OrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

std::string Ms(double seconds) {
  if (!std::isfinite(seconds)) return "not reached";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f ms", 1000.0 * seconds);
  return buf;
}

}  // namespace

int RunStepResponse(const StepResponseOptions& o) {
  sim::StepResponseConfig cfg;
  if (o.axis == "roll") {
    cfg.axis = sim::StepAxis::kRoll;
  } else if (o.axis == "pitch") {
    cfg.axis = sim::StepAxis::kPitch;
  } else if (o.axis == "yaw") {
    cfg.axis = sim::StepAxis::kYaw;
  } else {
    throw UsageError("--axis: must be roll, pitch or yaw, got '" + o.axis + "'");
  }
  const double step_max = cfg.axis == sim::StepAxis::kYaw ? 5.0 : 1.0;  // [rad/s] or [rad]
  if (!std::isfinite(o.step) || o.step == 0.0 || std::abs(o.step) > step_max) {
    throw UsageError("--step: must be non-zero with |step| <= " + std::to_string(step_max) +
                     (cfg.axis == sim::StepAxis::kYaw ? " rad/s" : " rad"));
  }
  if (!std::isfinite(o.duration) || o.duration <= kStepTime + 0.5 || o.duration > 600.0) {
    throw UsageError("--duration: must be in (1, 600] s (the step comes at 0.5 s)");
  }
  cfg.step = o.step;
  cfg.t_step = kStepTime;
  cfg.duration = o.duration;
  cfg.noise = o.noise;
  cfg.seed = o.seed;

  const sim::Scene scene = sim::LoadScene(o.scene);
  const std::string csv_path = o.out.empty() ? "step_response.csv" : o.out;

  const sim::StepRun run = sim::RunStep(scene, cfg);
  double settle_from = std::nan("");
  sim::StepFigures reference;
  if (o.noise) {
    // The peak error is measured after the noise-free response has settled (sim/step_response.h).
    sim::StepResponseConfig quiet = cfg;
    quiet.noise = false;
    reference = sim::AnalyseStep(sim::RunStep(scene, quiet), std::nan(""));
    settle_from = reference.settling_time;
  }
  const sim::StepFigures f = sim::AnalyseStep(run, settle_from);
  if (!o.noise) reference = f;

  {
    std::ofstream out(csv_path, std::ios::binary);
    if (!out) throw UsageError("--out: cannot write '" + csv_path + "'");
    out << sim::StepRunCsv(run);
    if (!out.flush()) throw std::runtime_error("writing '" + csv_path + "' failed");
  }

  const char* unit = cfg.axis == sim::StepAxis::kYaw ? "rad/s" : "rad";
  std::printf("step response: axis %s (%s), step %g %s at t = %.1f s, %s, seed %llu\n",
              o.axis.c_str(), cfg.axis == sim::StepAxis::kYaw ? "yaw rate" : "angle", cfg.step,
              unit, cfg.t_step, o.noise ? "noise on" : "noise off",
              static_cast<unsigned long long>(cfg.seed));
  std::printf("  rise time (10-90 %%):     %s\n", Ms(reference.rise_time).c_str());
  std::printf("  settling time (+-2 %%):   %s\n", Ms(reference.settling_time).c_str());
  std::printf("  overshoot:               %.1f %%\n", reference.overshoot_pct);
  if (o.noise) {
    std::printf("  (rise/settling/overshoot above are of the noise-free run, same step)\n");
    std::printf("  peak |error| after settling (t >= %.3f s): %.4f %s (rms %.4f %s)\n",
                cfg.t_step + settle_from, f.peak_error_after, unit, f.rms_error_after, unit);
  }
  std::printf("  saturated steps:         %d\n", run.saturated_steps);
  std::printf("  csv:                     %s\n", csv_path.c_str());

  nlohmann::json j;
  j["command"] = "step-response";
  j["axis"] = o.axis;
  j["step"] = cfg.step;
  j["t_step_s"] = cfg.t_step;
  j["duration_s"] = cfg.duration;
  j["noise"] = o.noise;
  j["seed"] = cfg.seed;
  j["rise_time_s"] = OrNull(reference.rise_time);
  j["settling_time_s"] = OrNull(reference.settling_time);
  j["overshoot_pct"] = OrNull(reference.overshoot_pct);
  if (o.noise) {
    j["peak_error_after_settling"] = OrNull(f.peak_error_after);
    j["rms_error_after_settling"] = OrNull(f.rms_error_after);
    j["noisy_overshoot_pct"] = OrNull(f.overshoot_pct);
  }
  j["saturated_steps"] = run.saturated_steps;
  j["csv"] = csv_path;
  std::cout << j.dump() << std::endl;
  return 0;
}

}  // namespace quadland::app
