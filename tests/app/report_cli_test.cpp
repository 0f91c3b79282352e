// quadland report SWEEP_DIR: the page from a sweep directory (records through the sweep's own
// Summarize, as a sweep writes them): self-contained, every section, the worst trials with their
// rerun commands, one point per touchdown; bad input exit 2 naming the file and the line. The
// browser test (tests/report/report-browser-test) opens a real sweep's page in Chromium.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "common/rng.h"
#include "sim/sweep.h"
#include "sim/trial_result.h"

namespace {

namespace fs = std::filesystem;
using quadland::sim::Outcome;
using quadland::sim::TrialResult;

const std::string kSrc = QL_SOURCE_DIR;

struct ShellResult {
  int code;
  std::string out;
};

ShellResult Shell(const std::string& cmd) {
  const fs::path log = fs::temp_directory_path() / ("ql_rep_log_" + std::to_string(getpid()));
  const int status = std::system((cmd + " >" + log.string() + " 2>&1").c_str());
  std::ifstream in(log);
  std::string out((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  fs::remove(log);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::string ReadFile(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::size_t Count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

// A sweep directory of 40 records of the regression scene: mostly on target, some off target,
// a timeout and a crash, with two sampled parameters; summary.json from the sweep's Summarize.
fs::path MakeSweepDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("ql_rep_" + std::to_string(getpid())) / name;
  fs::create_directories(dir);
  quadland::sim::SweepManifest m;
  m.scene_path = kSrc + "/tests/regression/scene.yaml";
  m.scene_hash = "fnv1a64:0000000000000000";
  m.base_seed = 3;
  m.trials = 40;
  std::vector<TrialResult> records;
  std::ofstream lines(dir / "trials.jsonl");
  for (std::uint64_t i = 0; i < m.trials; ++i) {
    TrialResult r;
    r.index = i;
    r.seed = quadland::TrialSeed(m.base_seed, i);
    const double e = 0.002 + 0.0005 * static_cast<double>(i);
    r.outcome = i % 13 == 5  ? Outcome::kTimeout
                : i == 7     ? Outcome::kCrash
                : e > 0.0181 ? Outcome::kLandedOffTarget
                             : Outcome::kLandedOnTarget;
    if (r.outcome != Outcome::kTimeout) {
      r.touchdown_error_m = e;
      r.touchdown_xy_D_m = std::array<double, 2>{0.6 * e, -0.8 * e};
      r.yaw_error_rad = 0.01;
      r.time_to_land_s = 12.0 + 0.1 * static_cast<double>(i);
      r.v_vertical_contact_mps = 0.9;
      r.v_horizontal_contact_mps = 0.01;
    }
    r.max_tilt_rad = 0.1;
    r.frames_used = 200;
    r.sampled = {{"initial.position[2]", 1.0 + 0.05 * static_cast<double>(i)},
                 {"camera_sim.drop_probability", i % 2 ? 0.1 : 0.0}};
    lines << quadland::sim::ToJson(r).dump() << "\n";
    records.push_back(r);
  }
  std::ofstream(dir / "summary.json") << quadland::sim::Summarize(m, records).dump(2) << "\n";
  std::ofstream(dir / "sweep.json") << quadland::sim::ToJson(m).dump(2) << "\n";
  return dir;
}

TEST(ReportCli, SelfContainedPageWithEverySection) {
  const fs::path dir = MakeSweepDir("ok");
  const ShellResult r = Shell(std::string(QL_QUADLAND) + " report " + dir.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string html = ReadFile(dir / "report.html");
  ASSERT_FALSE(html.empty());
  // Nothing fetched: no scheme, no external resource.
  EXPECT_EQ(html.find("http:"), std::string::npos);
  EXPECT_EQ(html.find("https:"), std::string::npos);
  EXPECT_EQ(html.find(" src="), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  for (const char* id : {"summary", "cdf", "touchdown", "outcomes", "worst", "parameters"}) {
    EXPECT_NE(html.find("<section id=\"" + std::string(id) + "\""), std::string::npos) << id;
  }
  // 37 touchdowns (3 timeouts), drawn in the whole-sheet view and in the zoom.
  EXPECT_EQ(Count(html, "<circle class=\"td\""), 2u * 37u);
  // The board of the scene, its four markers cell by cell, in both views.
  EXPECT_EQ(Count(html, "<path class=\"marker\""), 2u * 4u);
  // The Wilson interval of the summary: 29 on target of 40.
  const auto w = quadland::sim::WilsonInterval(29, 40);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f - %.2f %%", 100 * w.lo, 100 * w.hi);
  EXPECT_NE(html.find(buf), std::string::npos) << buf;
  // The worst 10: failures first (the timeouts, which have no error, then the largest errors);
  // each with its seed and the command that reruns it.
  EXPECT_EQ(Count(html, "<tr data-trial="), 10u);
  const auto first = html.find("<tr data-trial=\"5\"");
  ASSERT_NE(first, std::string::npos);
  EXPECT_LT(first, html.find("<tr data-trial=\"39\""));
  EXPECT_NE(html.find("quadland land " + kSrc + "/tests/regression/scene.yaml --seed " +
                      std::to_string(quadland::TrialSeed(3, 39)) + " --out rerun/trial-39"),
            std::string::npos);
  // One chart per sampled parameter; drop_probability has two values, so two bins.
  EXPECT_EQ(Count(html, "<figure class=\"param\">"), 2u);
  // Deterministic: the same directory gives the same bytes.
  const fs::path again = dir / "again.html";
  ASSERT_EQ(
      Shell(std::string(QL_QUADLAND) + " report " + dir.string() + " --out " + again.string()).code,
      0);
  EXPECT_EQ(ReadFile(again), html);
}

TEST(ReportCli, BadInputExitsTwoNamingFileAndLine) {
  const ShellResult none = Shell(std::string(QL_QUADLAND) + " report /nonexistent/sweep");
  EXPECT_EQ(none.code, 2) << none.out;
  EXPECT_NE(none.out.find("no such sweep directory"), std::string::npos) << none.out;

  const fs::path torn = MakeSweepDir("torn");
  { std::ofstream(torn / "trials.jsonl", std::ios::app) << "{\"index\": 40, \"seed\"\n"; }
  const ShellResult t = Shell(std::string(QL_QUADLAND) + " report " + torn.string());
  EXPECT_EQ(t.code, 2) << t.out;
  EXPECT_NE(t.out.find((torn / "trials.jsonl").string() + ":41:"), std::string::npos) << t.out;

  const fs::path nosum = MakeSweepDir("nosum");
  fs::remove(nosum / "summary.json");
  const ShellResult s = Shell(std::string(QL_QUADLAND) + " report " + nosum.string());
  EXPECT_EQ(s.code, 2) << s.out;
  EXPECT_NE(s.out.find("summary.json"), std::string::npos) << s.out;

  const fs::path dir = MakeSweepDir("badscene");
  const ShellResult sc =
      Shell(std::string(QL_QUADLAND) + " report " + dir.string() + " --scene /nonexistent.yaml");
  EXPECT_EQ(sc.code, 2) << sc.out;
}

}  // namespace
