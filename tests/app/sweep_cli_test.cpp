// `quadland sweep` on the command line: bad input exits 2 with a clear message (issue 5
// must-show g), and `--merge` joins shard directories. The sweep engine itself is tested in
// tests/sim/sweep_test.cpp.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "common/rng.h"

namespace {

namespace fs = std::filesystem;

const std::string kScene = std::string(QL_SOURCE_DIR) + "/scenes/landing.yaml";

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "ql_sweepcli_" + std::to_string(::getpid()) + "_" + name;
}

struct Result {
  int status = -1;
  std::string out;
  std::string err;
};

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Result Sweep(const std::string& args) {
  const std::string out = TempPath("stdout.txt"), err = TempPath("stderr.txt");
  const std::string cmd = std::string(QL_QUADLAND) + " sweep " + args + " >" + out + " 2>" + err;
  const int rc = std::system(cmd.c_str());
  Result r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  r.out = ReadText(out);
  r.err = ReadText(err);
  return r;
}

void ExpectUsageError(const std::string& args, const std::string& message) {
  const Result r = Sweep(args);
  EXPECT_EQ(r.status, 2) << args << "\n" << r.err;
  EXPECT_NE(r.err.find(message), std::string::npos) << args << "\nstderr: " << r.err;
}

TEST(SweepCli, BadArgumentsExit2WithAClearMessage) {
  const std::string out = " --out " + TempPath("out");
  ExpectUsageError(kScene + " --trials 0" + out, "--trials");
  ExpectUsageError(kScene + " --trials -5" + out, "--trials");
  ExpectUsageError(kScene + out, "--trials");  // not given
  ExpectUsageError(kScene + " --trials 10 --shard 3/2" + out, "--shard '3/2'");
  ExpectUsageError(kScene + " --trials 10 --shard 0/2" + out, "--shard '0/2'");
  ExpectUsageError(kScene + " --trials 10 --shard 1-2" + out, "--shard '1-2'");
  ExpectUsageError(kScene + " --trials 10 --shard 1/" + out, "--shard '1/'");
  ExpectUsageError(kScene + " --trials 10 --jobs -1" + out, "--jobs");
  ExpectUsageError("--trials 10" + out, "SCENE");
  // --out is required by the parser itself.
  EXPECT_EQ(Sweep(kScene + " --trials 10").status, 2);
}

TEST(SweepCli, UnwritableOutExits2) {
  const std::string file = TempPath("a_file");
  std::ofstream(file) << "not a directory\n";
  // Below a regular file no directory can be made, not even by root.
  ExpectUsageError(kScene + " --trials 3 --out " + file + "/sub", "--out " + file + "/sub");
  ExpectUsageError(kScene + " --trials 3 --out " + file, "--out " + file + ":");
}

TEST(SweepCli, InvalidSceneExits2NamingTheFile) {
  const std::string missing = TempPath("missing.yaml");
  ExpectUsageError(missing + " --trials 3 --out " + TempPath("o1"), missing);
  const std::string syntax = TempPath("syntax.yaml");
  std::ofstream(syntax) << "vehicle: [unclosed\n";
  ExpectUsageError(syntax + " --trials 3 --out " + TempPath("o2"), syntax);
  const std::string unknown = TempPath("unknown.yaml");
  std::ofstream(unknown) << "no_such_key: 1\n";
  ExpectUsageError(unknown + " --trials 3 --out " + TempPath("o3"), unknown);
}

// A shard directory written by hand: manifest plus one record per index.
void WriteShard(const std::string& dir, const std::string& shard,
                std::initializer_list<std::uint64_t> indices) {
  fs::create_directories(dir);
  std::ofstream(dir + "/sweep.json") << nlohmann::json{{"format", 1},
                                                       {"scene", "s.yaml"},
                                                       {"scene_hash", "fnv1a64:00000000000000aa"},
                                                       {"base_seed", 5},
                                                       {"trials", 3},
                                                       {"shard", shard}}
                                            .dump();
  std::ofstream lines(dir + "/trials.jsonl");
  for (std::uint64_t i : indices) {
    const double e = 0.01 * static_cast<double>(i + 1);
    lines << nlohmann::json{{"index", i},
                            {"seed", quadland::TrialSeed(5, i)},
                            {"outcome", "landed_on_target"},
                            {"touchdown_error_m", e},
                            {"touchdown_xy_G_m", {e, 0.0}},
                            {"yaw_error_rad", 0.0},
                            {"time_to_land_s", 20.0},
                            {"v_vertical_contact_mps", 0.3},
                            {"v_horizontal_contact_mps", 0.0},
                            {"max_tilt_rad", 0.1},
                            {"frames_used", 100},
                            {"sampled", nlohmann::json::object()}}
                 .dump()
          << "\n";
  }
}

TEST(SweepCli, MergeJoinsShards) {
  const std::string a = TempPath("shard_a"), b = TempPath("shard_b"), m = TempPath("merged");
  fs::remove_all(a);
  fs::remove_all(b);
  fs::remove_all(m);
  WriteShard(a, "1/2", {0, 2});
  WriteShard(b, "2/2", {1});
  const Result r = Sweep("--merge " + a + " " + b + " --out " + m);
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json s = nlohmann::json::parse(ReadText(m + "/summary.json"));
  EXPECT_EQ(s["trials"], 3);
  EXPECT_TRUE(s["complete"].get<bool>());
  EXPECT_EQ(s["shard"], "1/1");
  EXPECT_DOUBLE_EQ(s["touchdown_error_m"]["p50"].get<double>(), 0.02);
  EXPECT_NE(r.out.find("3/3 trials"), std::string::npos) << r.out;

  ExpectUsageError("--merge " + TempPath("nowhere") + " --out " + TempPath("m2"),
                   "not a sweep directory");
  ExpectUsageError(kScene + " --merge " + a + " --out " + TempPath("m3"), "--merge");
}

TEST(SweepCli, StatusAndRequireCompleteMerge) {
  const std::string d = TempPath("status_dir");
  fs::remove_all(d);
  WriteShard(d + "/shard-0", "1/2", {0, 2});
  WriteShard(d + "/shard-1", "2/2", {});
  Result r = Sweep("--status " + d);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("shard-0  shard 1/2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2/2 done  success 2/2  errors 0  complete"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("0/1 done  success 0/0  errors 0  incomplete"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("total: 2/3 trials done (66.7 %), success 2/2 (100.0 %), 0 with error, "
                       "1/2 shards complete"),
            std::string::npos)
      << r.out;
  ExpectUsageError(
      "--merge " + d + "/shard-0 " + d + "/shard-1 --require-complete --out " + TempPath("rc_m"),
      d + "/shard-1: shard 2/2 is incomplete: 0 of 1 trials recorded");
  ExpectUsageError("--status " + TempPath("nowhere"), "not a directory");
  ExpectUsageError("--status " + d + " --out " + TempPath("x"), "--status DIR takes nothing else");
  ExpectUsageError(kScene + " --trials 3 --require-complete --out " + TempPath("x"),
                   "--require-complete goes with --merge");
}

TEST(SweepCli, DryRunChecksTheSceneAndTheDirectoryAndRunsNothing) {
  const std::string out = TempPath("dry");
  fs::remove_all(out);
  Result r = Sweep(kScene + " --trials 3 --seed 5 --shard 1/2 --dry-run --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("ok, shard 1/2 of 3 trials, 0 already recorded"), std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(out));
  // A directory of another sweep (WriteShard's scene hash is not this scene's).
  WriteShard(out, "1/2", {0});
  ExpectUsageError(kScene + " --trials 3 --seed 5 --shard 1/2 --dry-run --out " + out,
                   "differs in: scene content");
  const std::string bad = TempPath("dry_bad.yaml");
  std::ofstream(bad) << "no_such_key: 1\n";
  ExpectUsageError(bad + " --trials 3 --dry-run --out " + TempPath("dry2"), bad);
}

}  // namespace

// Issue 5 must-show e on real closed-loop trials (Bullet, OSMesa, estimator, controller), not
// the engine's machinery trials: --jobs 1 and --jobs 2 record the same trials and the same
// summary, and a sweep killed with SIGKILL after its first recorded trial, then rerun, ends
// with every trial exactly once and that same summary.
TEST(SweepCli, RealTrialsAgreeAcrossJobsAndAfterSigkill) {
  const std::string scene = std::string(QL_SOURCE_DIR) + "/scenes/sweep_nominal.yaml";
  const std::string j1 = TempPath("real_j1"), j2 = TempPath("real_j2"), k = TempPath("real_kill");
  for (const auto& d : {j1, j2, k}) fs::remove_all(d);
  const std::string args = scene + " --trials 4 --seed 7";
  Result r1 = Sweep(args + " --jobs 1 --out " + j1);
  ASSERT_EQ(r1.status, 0) << r1.err;
  Result r2 = Sweep(args + " --jobs 2 --out " + j2);
  ASSERT_EQ(r2.status, 0) << r2.err;
  const std::string s1 = ReadText(j1 + "/summary.json");
  EXPECT_EQ(s1, ReadText(j2 + "/summary.json"));
  EXPECT_EQ(nlohmann::json::parse(s1)["trials"], 4);

  // Kill the whole process group (parent and its forked workers) once one trial is on disk.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::setpgid(0, 0);
    const std::string cmd =
        std::string(QL_QUADLAND) + " sweep " + args + " --jobs 2 --out " + k + " >/dev/null 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::setpgid(child, child);
  const std::string jsonl = k + "/trials.jsonl";
  bool killed = false;
  for (int i = 0; i < 6000 && !killed; ++i) {  // at most 600 s
    std::ifstream in(jsonl);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) ++n;
    if (n >= 1 && n < 4) {
      ::kill(-child, SIGKILL);
      killed = true;
    } else if (n >= 4) {
      break;
    }
    ::usleep(100000);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(killed) << "the sweep finished before it could be killed halfway";
  Result r3 = Sweep(args + " --jobs 2 --out " + k);
  ASSERT_EQ(r3.status, 0) << r3.err;
  std::ifstream in(jsonl);
  std::string line;
  std::map<std::uint64_t, int> seen;
  while (std::getline(in, line)) ++seen[nlohmann::json::parse(line)["index"].get<std::uint64_t>()];
  ASSERT_EQ(seen.size(), 4u);
  for (const auto& [i, count] : seen) EXPECT_EQ(count, 1) << "trial " << i;
  EXPECT_EQ(ReadText(k + "/summary.json"), s1);
}
