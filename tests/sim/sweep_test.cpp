// Tests of the sweep machinery (sim/sweep.h) and the trial record (sim/trial_result.h).
//
// The trial function here is MachineryTestTrial: a deterministic, cheap stand-in that derives
// its numbers from the seed and sleeps a few milliseconds. It tests the engine (seeds, workers,
// resume, shards, merge, summary), not a landing; the real trial is sim::RunLandingTrial.
#include "sim/sweep.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "common/config.h"
#include "common/output_file.h"
#include "common/rng.h"
#include "sim/trial_result.h"
#include "tests/common/file_size_limit.h"

namespace quadland::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// ---------- helpers ----------

// A fresh empty directory under the test temp dir.
std::string TempDir(const std::string& name) {
  const fs::path p =
      fs::path(::testing::TempDir()) / ("ql_sweep_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

// A result made from the seed only (outcome mix, touchdown point, times, sampled parameters).
TrialResult MachineryTestTrial(std::uint64_t index, std::uint64_t seed, int sleep_ms = 2) {
  std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms));
  Rng rng(seed, Stream::kScene);
  TrialResult r;
  const double u = rng.Uniform();
  r.outcome = u < 0.8    ? Outcome::kLandedOnTarget
              : u < 0.9  ? Outcome::kLandedOffTarget
              : u < 0.95 ? Outcome::kTimeout
                         : Outcome::kCrash;
  if (r.outcome != Outcome::kTimeout) {
    const double x = rng.Normal(0.002, 0.01), y = rng.Normal(-0.001, 0.01);
    r.touchdown_xy_D_m = std::array<double, 2>{x, y};
    r.touchdown_error_m = std::hypot(x, y);
    r.yaw_error_rad = rng.Normal(0.0, 0.05);
    r.time_to_land_s = rng.Uniform(10.0, 30.0);
    r.v_vertical_contact_mps = rng.Uniform(0.1, 0.5);
    r.v_horizontal_contact_mps = rng.Uniform(0.0, 0.1);
  }
  r.max_tilt_rad = rng.Uniform(0.0, 0.3);
  r.frames_used = static_cast<std::int64_t>(100 + (seed % 200));
  r.sampled = json{{"start_height_m", rng.Uniform(1.0, 2.5)}, {"index_seen", index}};
  return r;
}

TrialFunction TestTrial(int sleep_ms = 2) {
  return
      [sleep_ms](std::uint64_t i, std::uint64_t s) { return MachineryTestTrial(i, s, sleep_ms); };
}

SweepConfig Config(const std::string& dir, std::uint64_t trials, int jobs, Shard shard = Shard{}) {
  SweepConfig c;
  c.manifest.scene_path = "scenes/test_machinery.yaml";
  c.manifest.scene_hash = "fnv1a64:0123456789abcdef";
  c.manifest.base_seed = 42;
  c.manifest.trials = trials;
  c.manifest.shard = shard;
  c.jobs = jobs;
  c.out_dir = dir;
  c.progress = false;
  return c;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> Lines(const std::string& path) {
  std::vector<std::string> out;
  std::istringstream in(ReadText(path));
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// index -> record line, checking that no index appears twice.
std::map<std::uint64_t, std::string> RecordsByIndex(const std::string& dir) {
  std::map<std::uint64_t, std::string> out;
  for (const std::string& line : Lines(dir + "/trials.jsonl")) {
    const TrialResult r = TrialResultFromJson(json::parse(line));
    EXPECT_TRUE(out.emplace(r.index, line).second) << "trial " << r.index << " recorded twice";
  }
  return out;
}

json SummaryFile(const std::string& dir) { return json::parse(ReadText(dir + "/summary.json")); }

// The summary of an uninterrupted, single-shard run with 2 workers.
json ReferenceSummary(std::uint64_t trials, const std::string& name) {
  const std::string dir = TempDir(name);
  return ExecuteSweep(Config(dir, trials, 2), TestTrial()).summary;
}

// ---------- statistics ----------

TEST(SweepStats, PercentileType7HandValues) {
  EXPECT_FALSE(Percentile({}, 0.5).has_value());
  EXPECT_DOUBLE_EQ(*Percentile({7.0}, 0.99), 7.0);
  // x = 1, 2, 3, 4 (given unsorted): h = 3p.
  const std::vector<double> x{4.0, 1.0, 3.0, 2.0};
  EXPECT_DOUBLE_EQ(*Percentile(x, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(*Percentile(x, 0.5), 2.5);    // h = 1.5
  EXPECT_DOUBLE_EQ(*Percentile(x, 0.95), 3.85);  // h = 2.85: 3 + 0.85
  EXPECT_DOUBLE_EQ(*Percentile(x, 1.0), 4.0);
  // x = 10..50: p99 h = 3.96 -> 40 + 0.96 * 10; p95 h = 3.8 -> 48.
  const std::vector<double> y{10, 20, 30, 40, 50};
  EXPECT_NEAR(*Percentile(y, 0.99), 49.6, 1e-12);
  EXPECT_NEAR(*Percentile(y, 0.95), 48.0, 1e-12);
  EXPECT_DOUBLE_EQ(*Percentile(y, 0.5), 30.0);
  EXPECT_THROW(Percentile(y, 1.5), std::invalid_argument);
}

TEST(SweepStats, WilsonHandValues) {
  // Hand-computed from the closed form with z = 1.959963984540054.
  Interval w = WilsonInterval(8, 10);
  EXPECT_NEAR(w.lo, 0.4901624715, 1e-9);
  EXPECT_NEAR(w.hi, 0.9433178485, 1e-9);
  w = WilsonInterval(0, 10);
  EXPECT_DOUBLE_EQ(w.lo, 0.0);
  EXPECT_NEAR(w.hi, 0.2775327999, 1e-9);
  w = WilsonInterval(10, 10);
  EXPECT_NEAR(w.lo, 0.7224672001, 1e-9);
  EXPECT_DOUBLE_EQ(w.hi, 1.0);
  w = WilsonInterval(995, 1000);
  EXPECT_NEAR(w.lo, 0.9883490446, 1e-9);
  EXPECT_NEAR(w.hi, 0.9978624645, 1e-9);
  EXPECT_THROW(WilsonInterval(0, 0), std::invalid_argument);
  EXPECT_THROW(WilsonInterval(3, 2), std::invalid_argument);
}

TEST(SweepStats, SummarizeHandRecords) {
  SweepManifest m;
  m.scene_path = "s.yaml";
  m.scene_hash = "h";
  m.base_seed = 1;
  m.trials = 5;
  std::vector<TrialResult> recs(5);
  const double xs[4][2] = {{0.03, 0.04}, {0.0, 0.01}, {-0.02, 0.0}, {0.0, -0.03}};  // 5,1,2,3 cm
  for (int i = 0; i < 4; ++i) {
    recs[i].index = 4 - i;  // unsorted on purpose
    recs[i].outcome = i == 0 ? Outcome::kLandedOffTarget : Outcome::kLandedOnTarget;
    recs[i].touchdown_xy_D_m = std::array<double, 2>{xs[i][0], xs[i][1]};
    recs[i].touchdown_error_m = std::hypot(xs[i][0], xs[i][1]);
    recs[i].time_to_land_s = 10.0 + i;
    recs[i].max_tilt_rad = 0.1 * i;
  }
  recs[4].index = 0;
  recs[4].outcome = Outcome::kCrash;
  recs[4].error = "exception: test";
  const json s = Summarize(m, recs);
  EXPECT_EQ(s["trials"], 5);
  EXPECT_TRUE(s["complete"].get<bool>());
  EXPECT_EQ(s["outcomes"]["landed_on_target"], 3);
  EXPECT_EQ(s["outcomes"]["landed_off_target"], 1);
  EXPECT_EQ(s["outcomes"]["crash"], 1);
  EXPECT_EQ(s["outcomes"]["timeout"], 0);
  EXPECT_EQ(s["outcomes"]["aborted_board_lost"], 0);
  EXPECT_EQ(s["trials_with_error"], 1);
  EXPECT_DOUBLE_EQ(s["success"]["rate"].get<double>(), 0.6);
  const Interval w = WilsonInterval(3, 5);
  EXPECT_DOUBLE_EQ(s["success"]["wilson95"][0].get<double>(), w.lo);
  EXPECT_DOUBLE_EQ(s["success"]["wilson95"][1].get<double>(), w.hi);
  // Errors 1, 2, 3, 5 cm: p50 2.5 cm (h = 1.5), p95 h = 2.85 -> 3 + 0.85 * 2 = 4.7 cm.
  const json& td = s["touchdown_error_m"];
  EXPECT_EQ(td["n"], 4);
  EXPECT_NEAR(td["p50"].get<double>(), 0.025, 1e-12);
  EXPECT_NEAR(td["cep50"].get<double>(), 0.025, 1e-12);
  EXPECT_NEAR(td["p95"].get<double>(), 0.047, 1e-12);
  EXPECT_NEAR(td["max"].get<double>(), 0.05, 1e-12);
  EXPECT_NEAR(td["mean_point_G_m"][0].get<double>(), 0.0025, 1e-12);
  EXPECT_NEAR(td["mean_point_G_m"][1].get<double>(), 0.005, 1e-12);
  EXPECT_NEAR(s["time_to_land_s"]["p50"].get<double>(), 11.5, 1e-12);
  EXPECT_TRUE(s["yaw_error_abs_rad"]["p50"].is_null());  // no record has a yaw error
  // Order of the records does not matter.
  std::reverse(recs.begin(), recs.end());
  EXPECT_EQ(Summarize(m, recs).dump(), s.dump());
  // An incomplete shard.
  m.trials = 7;
  EXPECT_FALSE(Summarize(m, recs)["complete"].get<bool>());
  EXPECT_TRUE(Summarize(m, {})["success"]["rate"].is_null());
}

// ---------- shard text and records ----------

TEST(SweepShard, ParseAndPartition) {
  EXPECT_EQ(ParseShard("1/2"), (Shard{1, 2}));
  EXPECT_EQ(ParseShard("2/2"), (Shard{2, 2}));
  EXPECT_EQ(ParseShard("1/1"), (Shard{1, 1}));
  for (const char* bad : {"3/2", "0/2", "1/0", "a/b", "1/", "/2", " 1/2", "1/2 ", "1/2/3", "-1/2",
                          "+1/2", "", "12", "1.0/2", "99999999999/99999999999"}) {
    EXPECT_THROW(ParseShard(bad), SweepInputError) << "'" << bad << "'";
  }
  try {
    ParseShard("3/2");
  } catch (const SweepInputError& e) {
    EXPECT_NE(std::string(e.what()).find("3/2"), std::string::npos);
  }
  // K is 1-based: shard K/M holds i % M == K - 1; the shards partition the indices.
  std::vector<int> hits(30, 0);
  for (std::uint64_t k = 1; k <= 4; ++k) {
    for (std::uint64_t i = 0; i < 30; ++i) hits[i] += Shard{k, 4}.Contains(i) ? 1 : 0;
  }
  for (int h : hits) EXPECT_EQ(h, 1);
  EXPECT_TRUE((Shard{1, 4}.Contains(0)));
  EXPECT_TRUE((Shard{2, 4}.Contains(5)));
}

TEST(TrialResultJson, RoundTripIsExact) {
  TrialResult r = MachineryTestTrial(3, TrialSeed(42, 3), 0);
  r.index = 3;
  r.seed = TrialSeed(42, 3);
  r.touchdown_error_m = 0.1 + 0.2;  // a double with no short decimal form
  const std::string line = ToJson(r).dump();
  const TrialResult back = TrialResultFromJson(json::parse(line));
  EXPECT_EQ(back.seed, r.seed);
  EXPECT_EQ(*back.touchdown_error_m, *r.touchdown_error_m);  // bit-exact
  EXPECT_EQ(ToJson(back).dump(), line);

  TrialResult failed;
  failed.index = 9;
  failed.error = "worker process died";
  const json j = ToJson(failed);
  EXPECT_TRUE(j["touchdown_error_m"].is_null());
  EXPECT_EQ(j["outcome"], "crash");
  EXPECT_EQ(TrialResultFromJson(j).error, "worker process died");
  for (Outcome o : kAllOutcomes) EXPECT_EQ(OutcomeFromName(OutcomeName(o)), o);
}

TEST(TrialResultJson, RejectsBadRecords) {
  TrialResult r;
  r.max_tilt_rad = NAN;
  EXPECT_THROW(ToJson(r), std::invalid_argument);
  r.max_tilt_rad = 0.0;
  r.time_to_land_s = INFINITY;
  EXPECT_THROW(ToJson(r), std::invalid_argument);
  const json good = ToJson(TrialResult{});
  json j = good;
  j["extra"] = 1;
  EXPECT_THROW(TrialResultFromJson(j), std::invalid_argument);
  j = good;
  j.erase("max_tilt_rad");
  EXPECT_THROW(TrialResultFromJson(j), std::invalid_argument);
  j = good;
  j["outcome"] = "landed";
  EXPECT_THROW(TrialResultFromJson(j), std::invalid_argument);
  j = good;
  j["index"] = -1;
  EXPECT_THROW(TrialResultFromJson(j), std::invalid_argument);
  j = good;
  j["touchdown_xy_D_m"] = json::array({1.0});
  EXPECT_THROW(TrialResultFromJson(j), std::invalid_argument);
  j = good;
  j["touchdown_xy_G_m"] = json::array({0.1, 0.2});  // both names of one point
  EXPECT_THROW(TrialResultFromJson(j), std::invalid_argument);
}

// A record written before the touchdown point's key named its frame reads as the same point,
// so sweeps begun by an earlier version resume and merge.
TEST(TrialResultJson, ReadsTheTouchdownPointUnderItsOldName) {
  TrialResult r;
  r.touchdown_error_m = 0.05;
  r.touchdown_xy_D_m = std::array<double, 2>{0.03, -0.04};
  json old = ToJson(r);
  old["touchdown_xy_G_m"] = old["touchdown_xy_D_m"];
  old.erase("touchdown_xy_D_m");
  const TrialResult back = TrialResultFromJson(old);
  ASSERT_TRUE(back.touchdown_xy_D_m.has_value());
  EXPECT_EQ(*back.touchdown_xy_D_m, *r.touchdown_xy_D_m);
  EXPECT_EQ(ToJson(back), ToJson(r));
  old["touchdown_xy_G_m"] = nullptr;
  EXPECT_FALSE(TrialResultFromJson(old).touchdown_xy_D_m.has_value());
}

// ---------- the engine ----------

TEST(SweepEngine, RunsEveryTrialOnceWithItsSeed) {
  const std::string dir = TempDir("basic");
  const SweepReport rep = ExecuteSweep(Config(dir, 25, 2), TestTrial());
  EXPECT_EQ(rep.ran, 25u);
  EXPECT_EQ(rep.resumed, 0u);
  EXPECT_EQ(rep.errors, 0u);
  const auto recs = RecordsByIndex(dir);
  ASSERT_EQ(recs.size(), 25u);
  for (const auto& [i, line] : recs) {
    const TrialResult r = TrialResultFromJson(json::parse(line));
    EXPECT_EQ(r.seed, TrialSeed(42, i));
    // The record is what the trial function gives for that seed (the worker changed nothing).
    TrialResult expect = MachineryTestTrial(i, r.seed, 0);
    expect.index = i;
    expect.seed = r.seed;
    EXPECT_EQ(ToJson(expect).dump(), line);
  }
  EXPECT_EQ(SummaryFile(dir), rep.summary);
  EXPECT_EQ(rep.summary["trials"], 25);
  EXPECT_TRUE(rep.summary["complete"].get<bool>());
  EXPECT_EQ(json::parse(ReadText(dir + "/sweep.json"))["shard"], "1/1");

  // A rerun has nothing to do and writes the same summary.
  const SweepReport again = ExecuteSweep(Config(dir, 25, 2), TestTrial());
  EXPECT_EQ(again.ran, 0u);
  EXPECT_EQ(again.resumed, 25u);
  EXPECT_EQ(again.summary, rep.summary);
  EXPECT_EQ(Lines(dir + "/trials.jsonl").size(), 25u);
}

TEST(SweepEngine, JobsOneAndTwoGiveIdenticalSummaries) {
  const std::string d1 = TempDir("jobs1");
  const std::string d2 = TempDir("jobs2");
  const SweepReport r1 = ExecuteSweep(Config(d1, 30, 1), TestTrial());
  // Uneven trial durations so that with two workers the completion order differs from index
  // order.
  const SweepReport r2 = ExecuteSweep(Config(d2, 30, 2), [](std::uint64_t i, std::uint64_t s) {
    return MachineryTestTrial(i, s, i % 3 == 0 ? 6 : 1);
  });
  EXPECT_EQ(r1.summary.dump(), r2.summary.dump());
  EXPECT_EQ(ReadText(d1 + "/summary.json"), ReadText(d2 + "/summary.json"));
  EXPECT_EQ(RecordsByIndex(d1), RecordsByIndex(d2));
}

TEST(SweepEngine, ShardsMergedEqualUnsharded) {
  const json whole = ReferenceSummary(21, "unsharded");
  const std::string s1 = TempDir("shard1");
  const std::string s2 = TempDir("shard2");
  const SweepReport a = ExecuteSweep(Config(s1, 21, 2, Shard{1, 2}), TestTrial());
  const SweepReport b = ExecuteSweep(Config(s2, 21, 1, Shard{2, 2}), TestTrial());
  EXPECT_EQ(a.ran, 11u);  // 0, 2, ..., 20
  EXPECT_EQ(b.ran, 10u);  // 1, 3, ..., 19
  for (const auto& [i, line] : RecordsByIndex(s1)) EXPECT_EQ(i % 2, 0u);
  for (const auto& [i, line] : RecordsByIndex(s2)) EXPECT_EQ(i % 2, 1u);
  EXPECT_EQ(a.summary["shard"], "1/2");
  EXPECT_TRUE(a.summary["complete"].get<bool>());

  const std::string merged = TempDir("merged");
  const SweepReport m = MergeSweeps({s2, s1}, merged);
  EXPECT_EQ(m.summary.dump(), whole.dump());
  EXPECT_EQ(SummaryFile(merged).dump(), whole.dump());
  // The merged directory is an ordinary complete sweep: resuming it runs nothing.
  const SweepReport resumed = ExecuteSweep(Config(merged, 21, 2), TestTrial());
  EXPECT_EQ(resumed.ran, 0u);
  EXPECT_EQ(resumed.summary.dump(), whole.dump());

  // Merging only one shard gives an incomplete sweep, which a resume completes.
  const std::string half = TempDir("half");
  EXPECT_FALSE(MergeSweeps({s1}, half).summary["complete"].get<bool>());
  const SweepReport filled = ExecuteSweep(Config(half, 21, 2), TestTrial());
  EXPECT_EQ(filled.ran, 10u);
  EXPECT_EQ(filled.summary.dump(), whole.dump());

  // Shards of different sweeps do not merge; neither does a foreign --out.
  const std::string other = TempDir("other_seed");
  SweepConfig c = Config(other, 21, 1, Shard{2, 2});
  c.manifest.base_seed = 43;
  ExecuteSweep(c, TestTrial(0));
  EXPECT_THROW(MergeSweeps({s1, other}, TempDir("bad_merge")), SweepInputError);
  EXPECT_THROW(MergeSweeps({s1, s2}, other), SweepInputError);
  EXPECT_THROW(MergeSweeps({TempDir("not_a_sweep")}, TempDir("bad_merge2")), SweepInputError);
}

// The message of the SweepInputError that `f` throws ("" if none).
template <typename F>
std::string InputError(F&& f) {
  try {
    f();
  } catch (const SweepInputError& e) {
    return e.what();
  }
  return "";
}

TEST(SweepEngine, MergeRequireCompleteRefusesMissingRepeatedIncompleteOrForeignShards) {
  const json whole = ReferenceSummary(10, "rc_reference");
  std::vector<std::string> dirs;
  for (std::uint64_t k = 1; k <= 3; ++k) {
    dirs.push_back(TempDir("rc_shard" + std::to_string(k)));
    ExecuteSweep(Config(dirs.back(), 10, 1, Shard{k, 3}), TestTrial(0));
  }
  const SweepReport m = MergeSweeps(dirs, TempDir("rc_merged"), /*require_complete=*/true);
  EXPECT_EQ(m.summary.dump(), whole.dump());

  const auto merge = [&](const std::vector<std::string>& in) {
    return InputError([&] { MergeSweeps(in, TempDir("rc_out"), true); });
  };
  EXPECT_NE(merge({dirs[0], dirs[2]}).find("1 of the 3 shards are not among the inputs (2/3)"),
            std::string::npos)
      << merge({dirs[0], dirs[2]});
  EXPECT_NE(merge({dirs[0], dirs[1], dirs[1]}).find("are both shard 2/3"), std::string::npos);
  // Shard 2/4 of the same sweep: a different M.
  const std::string of4 = TempDir("rc_of4");
  ExecuteSweep(Config(of4, 10, 1, Shard{2, 4}), TestTrial(0));
  EXPECT_NE(merge({dirs[0], of4, dirs[2]}).find(of4 + ": shard 2/4 is not one of the 3 shards"),
            std::string::npos);
  // Another seed: named with both values.
  const std::string seed = TempDir("rc_seed");
  SweepConfig c = Config(seed, 10, 1, Shard{2, 3});
  c.manifest.base_seed = 43;
  ExecuteSweep(c, TestTrial(0));
  const std::string e = merge({dirs[0], seed, dirs[2]});
  EXPECT_NE(e.find(seed + ": a different sweep"), std::string::npos) << e;
  EXPECT_NE(e.find("--seed (42 vs 43)"), std::string::npos) << e;
  // Incomplete: a shard that lost its last record; the error names it and the missing trial.
  const std::string part = TempDir("rc_part");
  fs::copy(dirs[1], part, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  std::string lines = ReadText(part + "/trials.jsonl");
  lines.erase(lines.rfind('\n', lines.size() - 2) + 1);
  std::ofstream(part + "/trials.jsonl", std::ios::trunc) << lines;
  const std::string inc = merge({dirs[0], part, dirs[2]});
  EXPECT_NE(inc.find(part + ": shard 2/3 is incomplete: 2 of 3 trials recorded"), std::string::npos)
      << inc;
  // Without require_complete the same inputs merge into an incomplete sweep.
  EXPECT_FALSE(
      MergeSweeps({dirs[0], part, dirs[2]}, TempDir("rc_lenient")).summary["complete"].get<bool>());
}

TEST(SweepEngine, CheckSweepDirWritesNothingAndRefusesAnotherSweep) {
  const std::string dir = TempDir("check");
  EXPECT_EQ(CheckSweepDir(Config(dir, 10, 1).manifest, dir + "/not_yet"), 0u);
  EXPECT_FALSE(fs::exists(dir + "/not_yet"));
  ExecuteSweep(Config(dir, 10, 1, Shard{1, 2}), TestTrial(0));
  const std::string before = ReadText(dir + "/sweep.json") + ReadText(dir + "/trials.jsonl");
  EXPECT_EQ(CheckSweepDir(Config(dir, 10, 1, Shard{1, 2}).manifest, dir), 5u);
  SweepManifest other = Config(dir, 12, 1, Shard{1, 2}).manifest;
  EXPECT_NE(InputError([&] { CheckSweepDir(other, dir); }).find("--trials (10 vs 12)"),
            std::string::npos);
  EXPECT_EQ(ReadText(dir + "/sweep.json") + ReadText(dir + "/trials.jsonl"), before);
}

TEST(SweepEngine, StatusCountsShardsFromThePlanIncludingThoseNotStarted) {
  const std::string dir = TempDir("status");
  std::ofstream(dir + "/plan.json")
      << R"({"scene": "s.yaml", "trials": 10, "shards": 3, "seed": 42})";
  ExecuteSweep(Config(dir + "/shard-0", 10, 1, Shard{1, 3}), TestTrial(0));
  // shard-1: two of its three trials (a run that was stopped).
  ExecuteSweep(Config(dir + "/shard-1", 10, 1, Shard{2, 3}), TestTrial(0));
  std::string lines = ReadText(dir + "/shard-1/trials.jsonl");
  lines.erase(lines.rfind('\n', lines.size() - 2) + 1);
  std::ofstream(dir + "/shard-1/trials.jsonl", std::ios::trunc) << lines << "{\"torn";
  const json st = SweepStatus(dir);
  ASSERT_EQ(st["shards"].size(), 3u);
  EXPECT_EQ(st["shards"][0]["state"], "complete");
  EXPECT_EQ(st["shards"][0]["planned"], 4);
  EXPECT_EQ(st["shards"][1]["state"], "incomplete");
  EXPECT_EQ(st["shards"][1]["done"], 2);
  EXPECT_EQ(st["shards"][2]["state"], "not started");
  EXPECT_EQ(st["shards"][2]["planned"], 3);
  EXPECT_EQ(st["total"]["planned"], 10);
  EXPECT_EQ(st["total"]["done"], 6);
  EXPECT_EQ(st["total"]["shards_complete"], 1);
  EXPECT_EQ(st["total"]["merged"], false);
  std::uint64_t ok = 0;
  for (const auto& [i, line] : RecordsByIndex(dir + "/shard-0")) {
    ok += json::parse(line)["outcome"] == "landed_on_target" ? 1 : 0;
  }
  EXPECT_EQ(st["shards"][0]["success"], ok);
  // Status only reads: the torn line is still there.
  EXPECT_NE(ReadText(dir + "/shard-1/trials.jsonl").find("{\"torn"), std::string::npos);
  // Without a plan: the sweep directories found below.
  const std::string loose = TempDir("status_loose");
  ExecuteSweep(Config(loose + "/b10", 10, 1, Shard{2, 2}), TestTrial(0));
  ExecuteSweep(Config(loose + "/b9", 10, 1, Shard{1, 2}), TestTrial(0));
  const json st2 = SweepStatus(loose);
  ASSERT_EQ(st2["shards"].size(), 2u);
  EXPECT_EQ(st2["shards"][0]["dir"], "b9");
  EXPECT_EQ(st2["total"]["done"], 10);
  EXPECT_FALSE(st2["total"].contains("merged"));
  EXPECT_NE(InputError([&] { SweepStatus(TempDir("status_empty")); }).find("no sweep here"),
            std::string::npos);
}

TEST(SweepEngine, SigkillHalfwayThenResumeRecordsEveryTrialOnce) {
  constexpr std::uint64_t kTrials = 40;
  const json whole = ReferenceSummary(kTrials, "kill_reference");
  const std::string dir = TempDir("kill");
  // Orphans of the killed sweep (its workers) come to this process, so the test can see that
  // they die with it and reap them.
  ASSERT_EQ(::prctl(PR_SET_CHILD_SUBREAPER, 1), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // 10 ms trials, 2 workers: about 0.2 s in all.
    try {
      ExecuteSweep(Config(dir, kTrials, 2), TestTrial(10));
    } catch (...) {
      ::_exit(3);
    }
    ::_exit(0);
  }
  // Kill -9 the sweep once a third of the trials are on disk.
  const std::string path = dir + "/trials.jsonl";
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  std::size_t seen = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string text = ReadText(path);
    seen = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
    if (seen >= kTrials / 3) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_EQ(::kill(child, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
      << "the sweep finished before it was killed; the test did not test anything";
  // The workers die with the sweep (PR_SET_PDEATHSIG): reap them all within a few seconds.
  int orphans = 0;
  const auto reap_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  for (;;) {
    const pid_t p = ::waitpid(-1, &status, WNOHANG);
    if (p > 0) {
      ++orphans;
      continue;
    }
    if (p < 0 && errno == ECHILD) break;
    ASSERT_LT(std::chrono::steady_clock::now(), reap_deadline) << "a worker outlived the sweep";
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ::prctl(PR_SET_CHILD_SUBREAPER, 0);
  // --jobs 2; one may already have been retired if the kill came near the end.
  EXPECT_GE(orphans, 1);
  EXPECT_LE(orphans, 2);
  const std::size_t at_kill = RecordsByIndex(dir).size();
  ASSERT_GE(at_kill, kTrials / 3);
  ASSERT_LT(at_kill, kTrials);

  const SweepReport rep = ExecuteSweep(Config(dir, kTrials, 2), TestTrial());
  EXPECT_EQ(rep.resumed, at_kill);
  EXPECT_EQ(rep.ran, kTrials - at_kill);
  const auto recs = RecordsByIndex(dir);  // also fails on any index recorded twice
  EXPECT_EQ(recs.size(), kTrials);
  EXPECT_EQ(Lines(path).size(), kTrials);
  EXPECT_EQ(rep.summary.dump(), whole.dump());
}

TEST(SweepEngine, TornLastLineIsCutOffAndRerun) {
  const json whole = ReferenceSummary(20, "torn_reference");
  const std::string dir = TempDir("torn");
  ExecuteSweep(Config(dir, 20, 2), TestTrial(0));
  const std::string path = dir + "/trials.jsonl";
  std::vector<std::string> lines = Lines(path);
  ASSERT_EQ(lines.size(), 20u);
  // Keep 15 whole lines and half of the 16th, as a write cut short by a kill leaves it.
  std::string text;
  for (int i = 0; i < 15; ++i) text += lines[i] + "\n";
  text += lines[15].substr(0, lines[15].size() / 2);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;

  const SweepReport rep = ExecuteSweep(Config(dir, 20, 2), TestTrial());
  EXPECT_EQ(rep.torn_bytes, lines[15].size() / 2);
  EXPECT_EQ(rep.resumed, 15u);
  EXPECT_EQ(rep.ran, 5u);
  EXPECT_EQ(RecordsByIndex(dir).size(), 20u);
  EXPECT_EQ(rep.summary.dump(), whole.dump());
}

// ---------- outputs that survive a full disk, an I/O error or a kill ----------

// The sweep stops with OutputError naming trials.jsonl; every line in it is a whole record; a
// rerun with room records the rest and gives the uninterrupted sweep's summary.
void ExpectStoppedWholeAndResumable(const std::string& dir, const json& whole, int child_rc) {
  EXPECT_EQ(child_rc, 0) << "1: no OutputError, 2: wrong message, else a signal";
  EXPECT_FALSE(fs::exists(dir + "/summary.json"));
  const std::string text = ReadText(dir + "/trials.jsonl");
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n') << "torn last line left behind";
  const std::size_t kept = RecordsByIndex(dir).size();  // parses every line
  EXPECT_GT(kept, 0u);
  EXPECT_LT(kept, 30u);
  const SweepReport rep = ExecuteSweep(Config(dir, 30, 2), TestTrial(0));
  EXPECT_EQ(rep.resumed, kept);
  EXPECT_EQ(rep.ran, 30u - kept);
  EXPECT_EQ(rep.torn_bytes, 0u);
  EXPECT_EQ(RecordsByIndex(dir).size(), 30u);
  EXPECT_EQ(rep.summary.dump(), whole.dump());
}

int SweepExpectingOutputError(const std::string& dir, const std::string& reason) {
  try {
    ExecuteSweep(Config(dir, 30, 2), TestTrial(0));
    return 1;
  } catch (const OutputError& e) {
    const std::string what = e.what();
    const bool ok = what.find("trials.jsonl") != std::string::npos &&
                    what.find("cannot record trial") != std::string::npos &&
                    what.find(reason) != std::string::npos;
    if (!ok) std::fprintf(stderr, "message: %s\n", what.c_str());
    return ok ? 0 : 2;
  }
}

TEST(SweepOutputs, FileSizeLimitStopsTheSweepAndKeepsEveryRecordedTrial) {
  const json whole = ReferenceSummary(30, "efbig_reference");
  const std::string dir = TempDir("efbig");
  const int rc =
      testing::InChildWithFileLimit(3000, [&] { return SweepExpectingOutputError(dir, "EFBIG"); });
  ExpectStoppedWholeAndResumable(dir, whole, rc);
}

// A real full file system: a small tmpfs (needs CAP_SYS_ADMIN, as CI's root has; skipped
// without it). The directory is copied to a roomy one to resume.
TEST(SweepOutputs, FullDiskStopsTheSweepWithEnospcAndKeepsEveryRecordedTrial) {
  const json whole = ReferenceSummary(30, "enospc_reference");
  const std::string mnt = TempDir("enospc_mnt");
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=8k") != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  }
  const int rc = SweepExpectingOutputError(mnt + "/out", "ENOSPC");
  const std::string dir = TempDir("enospc");
  fs::copy(mnt + "/out", dir, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  ::umount2(mnt.c_str(), MNT_DETACH);
  ExpectStoppedWholeAndResumable(dir, whole, rc);
}

// A kill can stop the process at any byte of trials.jsonl: cut the file at every 7th byte and
// resume; each time every trial ends up recorded once with the uninterrupted summary.
TEST(SweepOutputs, TrialsFileCutAtAnyByteResumesToTheSameSummary) {
  const std::string ref = TempDir("cut_reference");
  const json whole = ExecuteSweep(Config(ref, 4, 1), TestTrial(0)).summary;
  const std::string text = ReadText(ref + "/trials.jsonl");
  const std::string manifest = ReadText(ref + "/sweep.json");
  for (std::size_t cut = 0; cut <= text.size(); cut += 7) {
    const std::string dir = TempDir("cut");
    std::ofstream(dir + "/sweep.json", std::ios::binary) << manifest;
    std::ofstream(dir + "/trials.jsonl", std::ios::binary) << text.substr(0, cut);
    const SweepReport rep = ExecuteSweep(Config(dir, 4, 1), TestTrial(0));
    ASSERT_EQ(RecordsByIndex(dir).size(), 4u) << "cut at byte " << cut;
    ASSERT_EQ(rep.summary.dump(), whole.dump()) << "cut at byte " << cut;
    ASSERT_EQ(SummaryFile(dir), rep.summary);
  }
}

TEST(SweepEngine, MalformedRecordInTheMiddleIsAnError) {
  const std::string dir = TempDir("corrupt");
  ExecuteSweep(Config(dir, 6, 1), TestTrial(0));
  const std::string path = dir + "/trials.jsonl";
  std::vector<std::string> lines = Lines(path);
  lines[2] = "{\"index\": 2, garbage";
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  for (const std::string& l : lines) out << l << "\n";
  out.close();
  try {
    ExecuteSweep(Config(dir, 6, 1), TestTrial(0));
    FAIL() << "a malformed record was accepted";
  } catch (const SweepInputError& e) {
    EXPECT_NE(std::string(e.what()).find("trials.jsonl:3"), std::string::npos) << e.what();
  }
}

TEST(SweepEngine, RefusesRecordsOfAnotherSweep) {
  const std::string dir = TempDir("refuse");
  ExecuteSweep(Config(dir, 8, 2), TestTrial(0));
  SweepConfig c = Config(dir, 8, 2);
  c.manifest.base_seed = 7;
  EXPECT_THROW(ExecuteSweep(c, TestTrial(0)), SweepInputError);
  c = Config(dir, 9, 2);
  EXPECT_THROW(ExecuteSweep(c, TestTrial(0)), SweepInputError);
  c = Config(dir, 8, 2, Shard{1, 2});
  EXPECT_THROW(ExecuteSweep(c, TestTrial(0)), SweepInputError);
  c = Config(dir, 8, 2);
  c.manifest.scene_hash = "fnv1a64:ffffffffffffffff";
  try {
    ExecuteSweep(c, TestTrial(0));
    FAIL() << "a changed scene was accepted";
  } catch (const SweepInputError& e) {
    EXPECT_NE(std::string(e.what()).find("scene content"), std::string::npos) << e.what();
  }
  // Nothing was touched: the original sweep still resumes cleanly.
  const SweepReport ok = ExecuteSweep(Config(dir, 8, 2), TestTrial(0));
  EXPECT_EQ(ok.resumed, 8u);
  EXPECT_EQ(ok.ran, 0u);
}

TEST(SweepEngine, BadOutputAndArguments) {
  const std::string dir = TempDir("badout");
  const std::string file = dir + "/plain_file";
  std::ofstream(file) << "x";
  // A directory below a regular file cannot be made (even by root).
  EXPECT_THROW(ExecuteSweep(Config(file + "/sub", 3, 1), TestTrial(0)), SweepInputError);
  EXPECT_THROW(ExecuteSweep(Config(file, 3, 1), TestTrial(0)), SweepInputError);
  EXPECT_THROW(ExecuteSweep(Config(dir + "/t0", 0, 1), TestTrial(0)), SweepInputError);
  EXPECT_THROW(ExecuteSweep(Config(dir + "/j", 3, -1), TestTrial(0)), SweepInputError);
  EXPECT_THROW(ExecuteSweep(Config(dir + "/s", 3, 1, Shard{3, 2}), TestTrial(0)), SweepInputError);
  // trials.jsonl without a manifest is not ours.
  const std::string foreign = TempDir("foreign");
  std::ofstream(foreign + "/trials.jsonl") << "{}\n";
  EXPECT_THROW(ExecuteSweep(Config(foreign, 3, 1), TestTrial(0)), SweepInputError);
}

TEST(SweepEngine, TrialFailuresAreRecordedNotLost) {
  const std::string dir = TempDir("crash");
  const std::string flaky_marker = dir + "_flaky_marker";
  ::unlink(flaky_marker.c_str());
  const TrialFunction trial = [flaky_marker](std::uint64_t i, std::uint64_t s) -> TrialResult {
    if (i == 3) std::abort();  // dies every time
    if (i == 5) throw std::runtime_error("boom");
    if (i == 7) {
      // Dies the first time only (a worker killed from outside, say): retried, then fine.
      const int fd = ::open(flaky_marker.c_str(), O_CREAT | O_EXCL | O_WRONLY, 0644);
      if (fd >= 0) ::_exit(9);
    }
    if (i == 8) {
      TrialResult bad = MachineryTestTrial(i, s, 0);
      bad.max_tilt_rad = NAN;
      return bad;
    }
    return MachineryTestTrial(i, s, 1);
  };
  const SweepReport rep = ExecuteSweep(Config(dir, 12, 2), trial);
  ::unlink(flaky_marker.c_str());
  EXPECT_EQ(rep.ran, 12u);
  EXPECT_EQ(rep.errors, 3u);
  EXPECT_EQ(rep.worker_deaths, 3u);  // twice on trial 3, once on trial 7
  const auto recs = RecordsByIndex(dir);
  ASSERT_EQ(recs.size(), 12u);
  const TrialResult r3 = TrialResultFromJson(json::parse(recs.at(3)));
  EXPECT_EQ(r3.outcome, Outcome::kCrash);
  EXPECT_NE(r3.error.find("died 2 times"), std::string::npos) << r3.error;
  EXPECT_NE(r3.error.find("signal 6"), std::string::npos) << r3.error;
  EXPECT_FALSE(r3.touchdown_error_m.has_value());
  const TrialResult r5 = TrialResultFromJson(json::parse(recs.at(5)));
  EXPECT_EQ(r5.outcome, Outcome::kCrash);
  EXPECT_EQ(r5.error, "exception: boom");
  const TrialResult r7 = TrialResultFromJson(json::parse(recs.at(7)));
  EXPECT_TRUE(r7.error.empty());
  TrialResult expect7 = MachineryTestTrial(7, TrialSeed(42, 7), 0);
  expect7.index = 7;
  expect7.seed = TrialSeed(42, 7);
  EXPECT_EQ(ToJson(expect7).dump(), recs.at(7));
  const TrialResult r8 = TrialResultFromJson(json::parse(recs.at(8)));
  EXPECT_NE(r8.error.find("invalid result"), std::string::npos) << r8.error;
  EXPECT_EQ(rep.summary["trials_with_error"], 3);
}

TEST(SweepEngine, ConfigAndFatalErrorsStopTheSweep) {
  const std::string dir = TempDir("config_error");
  const TrialFunction bad_scene = [](std::uint64_t i, std::uint64_t s) -> TrialResult {
    if (i == 2) throw config::ConfigError("scene.yaml", 12, "wind.gust", "must be >= 0");
    return MachineryTestTrial(i, s, 5);
  };
  try {
    ExecuteSweep(Config(dir, 6, 1), bad_scene);
    FAIL() << "no ConfigError";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), "scene.yaml");
    EXPECT_EQ(e.line(), 12);
    EXPECT_EQ(e.key(), "wind.gust");
  }
  for (const auto& [i, line] : RecordsByIndex(dir)) EXPECT_LT(i, 2u);  // 2 itself not recorded

  const std::string dir2 = TempDir("fatal");
  const TrialFunction no_gl = [](std::uint64_t, std::uint64_t) -> TrialResult {
    throw FatalTrialError("no OSMesa context");
  };
  EXPECT_THROW(ExecuteSweep(Config(dir2, 4, 2), no_gl), FatalTrialError);
  EXPECT_TRUE(RecordsByIndex(dir2).empty());
  // With nothing recorded the directory is free for any sweep.
  SweepConfig c = Config(dir2, 5, 2);
  c.manifest.base_seed = 99;
  EXPECT_EQ(ExecuteSweep(c, TestTrial(0)).ran, 5u);
}

TEST(SweepHelpers, HashChangesWithContent) {
  const std::string dir = TempDir("hash");
  std::ofstream(dir + "/a") << "abc";
  std::ofstream(dir + "/b") << "def";
  const std::string h = HashFileContent({dir + "/a", dir + "/b"});
  EXPECT_EQ(h.rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(h.size(), 8u + 16u);
  EXPECT_EQ(HashFileContent({dir + "/a", dir + "/b"}), h);
  EXPECT_NE(HashFileContent({dir + "/b", dir + "/a"}), h);
  std::ofstream(dir + "/b") << "deg";
  EXPECT_NE(HashFileContent({dir + "/a", dir + "/b"}), h);
  EXPECT_THROW(HashFileContent({dir + "/missing"}), SweepInputError);
  EXPECT_GE(DefaultJobs(), 1);
}

}  // namespace
}  // namespace quadland::sim
