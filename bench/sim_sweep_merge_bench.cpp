// The merge and status of a large sharded sweep, on generated trial lines: N records (default
// 100000, QL_MERGE_TRIALS) in M shard directories (default 1600 = 50 nodes x 32 cores,
// QL_MERGE_SHARDS) written under QL_MERGE_DIR (default a temporary directory, kept for a
// rerun or for timing `quadland sweep --merge` on it). Records have the shape and size of the
// windy scene's (scenes/sweep_windy.yaml: 14 sampled parameters), with varied values.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "common/rng.h"
#include "sim/sweep.h"
#include "sim/trial_result.h"

namespace {

namespace fs = std::filesystem;
using quadland::sim::Outcome;
using quadland::sim::TrialResult;

std::uint64_t EnvU64(const char* name, std::uint64_t fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtoull(v, nullptr, 10) : fallback;
}

constexpr std::uint64_t kSeed = 20261213;

TrialResult Record(std::uint64_t index, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  TrialResult r;
  r.index = index;
  r.seed = quadland::TrialSeed(kSeed, index);
  const double p = u(rng);
  r.outcome = p < 0.9    ? Outcome::kLandedOnTarget
              : p < 0.96 ? Outcome::kLandedOffTarget
                         : Outcome::kCrash;
  const double x = 0.03 * (u(rng) - 0.5), y = 0.03 * (u(rng) - 0.5);
  r.touchdown_xy_D_m = std::array<double, 2>{x, y};
  r.touchdown_error_m = std::hypot(x, y);
  r.yaw_error_rad = 0.1 * (u(rng) - 0.5);
  r.time_to_land_s = 14.0 + 10.0 * u(rng);
  r.v_vertical_contact_mps = 0.8 + 0.4 * u(rng);
  r.v_horizontal_contact_mps = 0.1 * u(rng);
  r.max_tilt_rad = 0.3 * u(rng);
  r.frames_used = 150 + static_cast<std::int64_t>(200 * u(rng));
  for (const char* key :
       {"initial.position[0]", "initial.position[1]", "initial.position[2]", "initial.yaw",
        "wind.mean[0]", "wind.mean[1]", "wind.w20", "camera_sim.latency",
        "camera_sim.lighting.ambient", "camera_sim.lighting.sun", "camera_sim.gain",
        "trial.calib_focal_error", "trial.calib_cx_error", "trial.calib_cy_error"}) {
    r.sampled[key] = u(rng);
  }
  return r;
}

struct Data {
  std::string root;
  std::vector<std::string> shards;
  std::uint64_t trials = 0;
  std::uint64_t bytes = 0;
};

const Data& Generated() {
  static const Data data = [] {
    Data d;
    d.trials = EnvU64("QL_MERGE_TRIALS", 100000);
    const std::uint64_t m = EnvU64("QL_MERGE_SHARDS", 1600);
    const char* dir = std::getenv("QL_MERGE_DIR");
    d.root = dir && *dir ? dir : (fs::temp_directory_path() / "ql_merge_bench").string();
    std::mt19937_64 rng(1);
    for (std::uint64_t k = 0; k < m; ++k) {
      const std::string sd = d.root + "/shard-" + std::to_string(k);
      d.shards.push_back(sd);
      quadland::sim::SweepManifest man;
      man.scene_path = "scenes/sweep_windy.yaml";
      man.scene_hash = "fnv1a64:0123456789abcdef";
      man.base_seed = kSeed;
      man.trials = d.trials;
      man.shard = {k + 1, m};
      fs::create_directories(sd);
      std::ofstream(sd + "/sweep.json") << ToJson(man).dump(2) << "\n";
      std::ofstream lines(sd + "/trials.jsonl");
      for (std::uint64_t i = k; i < d.trials; i += m) {
        const std::string line = ToJson(Record(i, rng)).dump() + "\n";
        d.bytes += line.size();
        lines << line;
      }
    }
    std::ofstream(d.root + "/plan.json")
        << "{\"scene\": \"scenes/sweep_windy.yaml\", \"trials\": " << d.trials
        << ", \"shards\": " << m << ", \"seed\": " << kSeed << "}\n";
    return d;
  }();
  return data;
}

void BM_MergeComplete(benchmark::State& state) {
  const Data& d = Generated();
  const std::string out = d.root + "/merged";
  for (auto _ : state) {
    fs::remove_all(out);
    const auto report = quadland::sim::MergeSweeps(d.shards, out, /*require_complete=*/true);
    benchmark::DoNotOptimize(report.summary);
  }
  state.counters["trials"] = static_cast<double>(d.trials);
  state.counters["shards"] = static_cast<double>(d.shards.size());
  state.counters["MB"] = static_cast<double>(d.bytes) / 1e6;
}
BENCHMARK(BM_MergeComplete)->Unit(benchmark::kSecond)->Iterations(3);

void BM_Status(benchmark::State& state) {
  const Data& d = Generated();
  for (auto _ : state) benchmark::DoNotOptimize(quadland::sim::SweepStatus(d.root));
  state.counters["trials"] = static_cast<double>(d.trials);
}
BENCHMARK(BM_Status)->Unit(benchmark::kSecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
