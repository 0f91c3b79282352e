// `quadland land SCENE [--seed N] [--out DIR] [--video]`: one closed-loop trial (SPEC §7).
// Writes DIR/summary.json (the trial's record, as in a sweep's trials.jsonl, plus run details),
// DIR/trace.csv and with --video DIR/camera.mp4 (annotated, for humans) and DIR/replay/ (what
// a quadland-onboard replay needs, sim/replay_recording.h); prints a one-line summary. Exit 0
// when the vehicle landed on target, 1 for any other outcome, 2 for bad input.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "app/commands.h"
#include "common/config.h"
#include "common/output_file.h"
#include "sim/randomize.h"
#include "sim/resolved_scene.h"
#include "sim/trial.h"

namespace quadland::app {
int RunLand(const LandOptions& o) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec || !fs::is_directory(o.out)) {
    throw UsageError("--out " + o.out + ": cannot create the directory (" + ec.message() + ")");
  }
  {
    const std::string probe = (fs::path(o.out) / ".write_test").string();
    std::ofstream t(probe);
    if (!t) throw UsageError("--out " + o.out + ": directory is not writable");
    t.close();
    fs::remove(probe, ec);
  }
  const std::uint64_t seed = sim::TrialSeedOf(o.scene, o.seed);
  const sim::SampledScene scene = sim::LoadSampledScene(o.scene, seed);
  sim::TrialOptions opt;
  opt.trace_csv = (fs::path(o.out) / "trace.csv").string();
  if (o.video) {
    opt.video_path = (fs::path(o.out) / "camera.mp4").string();
    opt.replay_dir = (fs::path(o.out) / "replay").string();
  }
  const sim::TrialRun run = sim::RunTrial(scene, seed, opt);
  const sim::TrialResult& r = run.result;

  nlohmann::json j = sim::ToJson(r);
  j["scene"] = o.scene;
  j["final_state"] = run.final_state;
  j["end_reason"] = run.end_reason;
  const sim::TrialTiming& tm = run.timing;
  j["timing_s"] = {{"physics", tm.physics},
                   {"autopilot", tm.autopilot},
                   {"render", tm.render},
                   {"estimator", tm.estimator},
                   {"fusion", tm.fusion},
                   {"controller", tm.controller},
                   {"setup", tm.setup},
                   {"total", tm.total},
                   {"simulated", tm.simulated},
                   {"realtime_factor", tm.total > 0 ? tm.simulated / tm.total : 0.0},
                   // The loop alone: what a sweep worker, which keeps its renderer, pays per trial.
                   {"loop_realtime_factor",
                    tm.total - tm.setup > 0 ? tm.simulated / (tm.total - tm.setup) : 0.0}};
  char line[512];
  if (r.touchdown_error_m) {
    std::snprintf(line, sizeof line,
                  "%s: touchdown error %.1f mm at (%.1f, %.1f) mm, yaw error %.1f deg, landed in "
                  "%.1f s, contact %.2f m/s down; %lld frames used; %.1fx real time",
                  sim::OutcomeName(r.outcome), 1000 * *r.touchdown_error_m,
                  1000 * (*r.touchdown_xy_D_m)[0], 1000 * (*r.touchdown_xy_D_m)[1],
                  *r.yaw_error_rad * 180 / M_PI, *r.time_to_land_s,
                  r.v_vertical_contact_mps.value_or(0.0), static_cast<long long>(r.frames_used),
                  tm.total > 0 ? tm.simulated / tm.total : 0.0);
  } else {
    std::snprintf(line, sizeof line, "%s (%s, final state %s) after %.1f s; %lld frames used",
                  sim::OutcomeName(r.outcome), run.end_reason.c_str(), run.final_state.c_str(),
                  tm.simulated, static_cast<long long>(r.frames_used));
  }
  if (run.hover_mode) {
    j["hover"] = {
        {"max_abs_error_m",
         {run.hover_max_abs_error.x(), run.hover_max_abs_error.y(), run.hover_max_abs_error.z()}},
        {"time_s", run.hover_time},
        {"ok", run.hover_ok}};
    std::snprintf(line, sizeof line,
                  "hover %s: max |error| x %.1f mm, y %.1f mm, z %.1f mm over %.1f s (tolerance "
                  "%.0f mm); %lld frames used",
                  run.hover_ok ? "held" : "NOT held", 1000 * run.hover_max_abs_error.x(),
                  1000 * run.hover_max_abs_error.y(), 1000 * run.hover_max_abs_error.z(),
                  run.hover_time, 1000 * scene.scene.trial.hover_tolerance,
                  static_cast<long long>(r.frames_used));
  }
  // Atomic: a crash or a full disk leaves the previous summary.json or none, never half of one.
  WriteFileAtomic((fs::path(o.out) / "summary.json").string(), j.dump(2) + "\n");
  std::cout << line << std::endl;
  if (run.hover_mode) return run.hover_ok ? 0 : 1;
  return r.outcome == sim::Outcome::kLandedOnTarget ? 0 : 1;
}

}  // namespace quadland::app
