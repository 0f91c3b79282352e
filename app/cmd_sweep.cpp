// quadland sweep SCENE --trials N [--jobs J] [--seed S] [--shard K/M] --out DIR
// quadland sweep --merge DIR1 DIR2 ... --out DIR
//
// The Monte Carlo sweep of SPEC §7 over sim::RunLandingTrial (sim/trial.h), run by the engine
// of sim/sweep.h (seeds, workers, resume, shards, summary). Prints a one-line summary on stdout.
// Exit 0 when every recorded trial ran (whatever its outcome), 1 when the run failed or some
// trial carries an error (a trial exception or a dead worker; see trials.jsonl "error"),
// 2 for bad input.
#include <cmath>
#include <cstdio>
#include <iostream>

#include "app/commands.h"
#include "common/config.h"
#include "sim/scene.h"
#include "sim/sweep.h"
#include "sim/trial.h"

namespace quadland::app {
namespace {

constexpr int kMaxJobs = 1024;

std::string Cm(const nlohmann::json& v) {
  if (!v.is_number()) return "n/a";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f cm", 100.0 * v.get<double>());
  return buf;
}

std::string Sec(const nlohmann::json& v) {
  if (!v.is_number()) return "n/a";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", v.get<double>());
  return buf;
}

int Report(const sim::SweepReport& r, const std::string& out) {
  const nlohmann::json& s = r.summary;
  const nlohmann::json& ok = s["success"];
  std::string rate = "n/a";
  if (ok["rate"].is_number()) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.1f %% [%.1f, %.1f]", 100.0 * ok["rate"].get<double>(),
                  100.0 * ok["wilson95"][0].get<double>(), 100.0 * ok["wilson95"][1].get<double>());
    rate = buf;
  }
  std::cout << "sweep " << out << ": " << s["trials"].get<std::uint64_t>() << "/"
            << s["trials_planned"].get<std::uint64_t>() << " trials (shard "
            << s["shard"].get<std::string>() << (s["complete"].get<bool>() ? "" : ", incomplete")
            << "), success " << rate << ", touchdown error p50 "
            << Cm(s["touchdown_error_m"]["p50"]) << " p95 " << Cm(s["touchdown_error_m"]["p95"])
            << " p99 " << Cm(s["touchdown_error_m"]["p99"]) << ", time to land p50 "
            << Sec(s["time_to_land_s"]["p50"]) << "\n";
  std::cerr << "quadland sweep: " << r.ran << " trials run now, " << r.resumed
            << " already recorded, " << r.wall_s << " s wall\n";
  if (r.errors > 0) {
    std::cerr << "quadland sweep: " << r.errors << " trial(s) failed to run (see \"error\" in "
              << out << "/trials.jsonl)\n";
    return 1;
  }
  return 0;
}

int RunMerge(const SweepOptions& o) {
  if (!o.scene.empty() || o.trials != 0 || !o.shard.empty()) {
    throw UsageError(
        "sweep --merge takes only directories and --out (no SCENE, --trials or "
        "--shard)");
  }
  if (o.out.empty()) throw UsageError("sweep --merge: --out DIR is required");
  try {
    return Report(sim::MergeSweeps(o.merge, o.out), o.out);
  } catch (const sim::SweepInputError& e) {
    throw UsageError(e.what());
  }
}

}  // namespace

int RunSweep(const SweepOptions& o) {
  if (!o.merge.empty()) return RunMerge(o);
  if (o.scene.empty()) throw UsageError("sweep: SCENE is required (or --merge DIR...)");
  if (o.trials <= 0) {
    throw UsageError("--trials N is required and N must be at least 1 (got " +
                     std::to_string(o.trials) + ")");
  }
  if (o.jobs < 0 || o.jobs > kMaxJobs) {
    throw UsageError("--jobs " + std::to_string(o.jobs) + ": must be in 0.." +
                     std::to_string(kMaxJobs) + " (0: number of cores)");
  }
  if (o.out.empty()) throw UsageError("sweep: --out DIR is required");

  sim::SweepConfig cfg;
  try {
    cfg.manifest.shard = o.shard.empty() ? sim::Shard{} : sim::ParseShard(o.shard);
  } catch (const sim::SweepInputError& e) {
    throw UsageError(e.what());
  }
  // Validate the scene here, before any worker starts, so bad input is one clear error (exit 2)
  // rather than a failure per trial. Throws config::ConfigError.
  const sim::Scene scene = sim::LoadScene(o.scene);
  cfg.manifest.scene_path = o.scene;
  cfg.manifest.base_seed = o.seed;
  cfg.manifest.trials = static_cast<std::uint64_t>(o.trials);
  cfg.jobs = o.jobs;
  cfg.out_dir = o.out;
  const std::string scene_path = o.scene;
  try {
    cfg.manifest.scene_hash =
        sim::HashFileContent({o.scene, scene.vehicle_path, scene.camera_path, scene.board_path});
    return Report(sim::ExecuteSweep(cfg,
                                    [&scene_path](std::uint64_t /*index*/, std::uint64_t seed) {
                                      return sim::RunLandingTrial(scene_path, seed);
                                    }),
                  o.out);
  } catch (const sim::SweepInputError& e) {
    throw UsageError(e.what());
  }
}

}  // namespace quadland::app
