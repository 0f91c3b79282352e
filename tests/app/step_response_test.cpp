// `quadland step-response` as a user runs it (SPEC §7): the figures it prints, the CSV it writes,
// determinism (issue 2 must-show e: one seed -> byte-identical CSV, another seed -> other noise)
// and bad input (exit 2).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace {

const std::string kScene = std::string(QL_SOURCE_DIR) + "/scenes/hover.yaml";

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "ql_step_" + std::to_string(::getpid()) + "_" + name;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Result {
  int status = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

Result RunQuadland(const std::string& args) {
  const std::string out = TempPath("stdout.txt"), err = TempPath("stderr.txt");
  const std::string cmd = std::string(QL_QUADLAND) + " " + args + " >" + out + " 2>" + err;
  const int rc = std::system(cmd.c_str());
  Result r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  r.out = ReadFile(out);
  r.err = ReadFile(err);
  return r;
}

nlohmann::json LastJsonLine(const std::string& out) {
  const auto end = out.find_last_not_of('\n');
  const auto start = out.rfind('\n', end);
  return nlohmann::json::parse(out.substr(start == std::string::npos ? 0 : start + 1));
}

TEST(StepResponseCommand, PrintsTheThesisFiguresAndWritesTheCsv) {
  const std::string csv = TempPath("roll.csv");
  const Result r = RunQuadland("step-response " + kScene + " --axis roll --step 0.1 --out " + csv);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("rise time"), std::string::npos);
  EXPECT_NE(r.out.find("settling time"), std::string::npos);
  EXPECT_NE(r.out.find("overshoot"), std::string::npos);
  const nlohmann::json j = LastJsonLine(r.out);
  EXPECT_NEAR(j.at("rise_time_s").get<double>(), 0.25, 0.0625);
  EXPECT_NEAR(j.at("settling_time_s").get<double>(), 1.8, 0.45);
  EXPECT_NEAR(j.at("overshoot_pct").get<double>(), 20.0, 5.0);
  const std::string text = ReadFile(csv);
  EXPECT_EQ(text.rfind("t,cmd_roll,cmd_pitch,cmd_yaw_rate,roll,pitch,yaw,", 0), 0u);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1 + 4000);  // header + 4 s at 1 kHz
}

TEST(StepResponseCommand, SameSeedByteIdenticalOtherSeedDifferentNoise) {
  const std::string a = TempPath("a.csv"), b = TempPath("b.csv"), c = TempPath("c.csv");
  const std::string base = "step-response " + kScene + " --step 0.01 --noise --duration 2";
  ASSERT_EQ(RunQuadland(base + " --seed 42 --out " + a).status, 0);
  ASSERT_EQ(RunQuadland(base + " --seed 42 --out " + b).status, 0);
  const Result rc = RunQuadland(base + " --seed 43 --out " + c);
  ASSERT_EQ(rc.status, 0);
  const std::string ta = ReadFile(a), tb = ReadFile(b), tc = ReadFile(c);
  ASSERT_FALSE(ta.empty());
  EXPECT_EQ(ta, tb);
  EXPECT_NE(ta, tc);
  EXPECT_EQ(ta.size() > 0 && tc.size() > 0, true);
  EXPECT_TRUE(LastJsonLine(rc.out).contains("peak_error_after_settling"));
}

TEST(StepResponseCommand, BadInputExitsTwo) {
  const std::string out = " --out " + TempPath("bad.csv");
  EXPECT_EQ(RunQuadland("step-response " + kScene + " --step 0" + out).status, 2);
  EXPECT_EQ(RunQuadland("step-response " + kScene + " --step 5" + out).status, 2);
  EXPECT_EQ(RunQuadland("step-response " + kScene + " --duration 0.5" + out).status, 2);
  EXPECT_EQ(RunQuadland("step-response " + kScene + " --axis sideways" + out).status, 2);
  const Result missing = RunQuadland("step-response /nonexistent/scene.yaml" + out);
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("/nonexistent/scene.yaml"), std::string::npos) << missing.err;
}

}  // namespace
