// `quadland dynamics` (SPEC §7) as a user runs it, and must-show f through the command line:
// every malformed scene/vehicle file of tests/sim/bad_input/ gives exit 2 and a message naming
// the file and a line; never a crash, hang or silent default.
#include <gtest/gtest.h>
#include <unistd.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
const std::string kRoot = QL_SOURCE_DIR;

struct CliResult {
  int status = -1;  // exit status, or -1 when killed by a signal
  std::string err;
};

std::string Dir() {
  // One directory per test process: ctest runs the cases of this file in parallel.
  const fs::path d =
      fs::path(testing::TempDir()) / ("ql_dynamics_cli_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d.string();
}

// Runs quadland with a time limit (a hang is a failure, not a stuck CI job).
CliResult Quadland(const std::string& args) {
  const std::string err = Dir() + "/stderr.txt";
  const std::string cmd =
      "timeout 60 " + std::string(QL_QUADLAND) + " " + args + " >/dev/null 2>" + err;
  const int rc = std::system(cmd.c_str());
  CliResult r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::ifstream in(err);
  std::stringstream ss;
  ss << in.rdbuf();
  r.err = ss.str();
  return r;
}

std::string Write(const std::string& name, const std::string& text) {
  const std::string p = Dir() + "/" + name;
  std::ofstream(p) << text;
  return p;
}

std::string Slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const char* kInputs =
    "t,U1,U2,U3,U4\n"
    "0,9.81,0,0,0\n"
    "0.5,10.5,0.002,-0.001,0.003\n"
    "1.0,9.81,0,0,0\n";

TEST(DynamicsCli, WritesTheTrajectory) {
  const std::string u = Write("u.csv", kInputs);
  const std::string out = Dir() + "/traj.csv";
  const CliResult r =
      Quadland("dynamics " + kRoot + "/scenes/hover.yaml --inputs " + u + " --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  std::ifstream in(out);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("t,x,y,z,roll,pitch,yaw", 0), 0u) << line;
  std::vector<std::string> rows;
  while (std::getline(in, line)) rows.push_back(line);
  EXPECT_EQ(rows.size(), 1001u);  // t = 0 and 1000 steps of 1 ms
  // First 0.5 s hover at the initial height (1 m); then the extra thrust lifts the vehicle.
  auto z_at = [&](std::size_t k) {
    std::stringstream ss(rows[k]);
    std::string c;
    for (int i = 0; i < 4; ++i) std::getline(ss, c, ',');
    return std::stod(c);
  };
  EXPECT_NEAR(z_at(500), 1.0, 1e-3);
  EXPECT_GT(z_at(1000), 1.0 + 0.5 * 0.5 * 0.5 * 0.5 * (10.5 - 9.81) / 1.0);
}

TEST(DynamicsCli, SameInputsGiveByteIdenticalOutput) {
  const std::string u = Write("u2.csv", kInputs);
  const std::string a = Dir() + "/a.csv", b = Dir() + "/b.csv";
  const std::string scene = kRoot + "/scenes/landing.yaml";
  ASSERT_EQ(Quadland("dynamics " + scene + " --inputs " + u + " --out " + a).status, 0);
  ASSERT_EQ(Quadland("dynamics " + scene + " --inputs " + u + " --out " + b).status, 0);
  EXPECT_EQ(Slurp(a), Slurp(b));
  EXPECT_GT(Slurp(a).size(), 10000u);
}

TEST(DynamicsCli, MalformedInputsCsvNamesFileAndLine) {
  struct Case {
    const char* text;
    int line;
  } cases[] = {
      {"", 0},
      {"time,U1,U2,U3,U4\n0,1,0,0,0\n1,1,0,0,0\n", 1},
      {"t,U1,U2,U3,U4\n0,1,0,0\n1,1,0,0,0\n", 2},
      {"t,U1,U2,U3,U4\n0,1,0,0,0\n1,abc,0,0,0\n", 3},
      {"t,U1,U2,U3,U4\n0,1,0,0,0\n1,nan,0,0,0\n", 3},
      {"t,U1,U2,U3,U4\n0,1,0,0,0\n# comment\n0.5,1,0,0,0\n0.5,1,0,0,0\n", 5},
      {"t,U1,U2,U3,U4\n0.1,1,0,0,0\n1,1,0,0,0\n", 2},
      {"t,U1,U2,U3,U4\n0,1,0,0,0\n1e9,1,0,0,0\n", 3},
      {"t,U1,U2,U3,U4\n0,1,0,0,0\n", 2},
      {"t,U1,U2,U3,U4\n0,1e30,0,0,0\n1,1,0,0,0\n", 2},
  };
  int k = 0;
  for (const Case& c : cases) {
    const std::string name = "bad_inputs_" + std::to_string(k++) + ".csv";
    const std::string u = Write(name, c.text);
    const CliResult r = Quadland("dynamics " + kRoot + "/scenes/landing.yaml --inputs " + u +
                                 " --out " + Dir() + "/x.csv");
    EXPECT_EQ(r.status, 2) << name << ": " << r.err;
    EXPECT_NE(r.err.find(name + ":" + std::to_string(c.line) + ":"), std::string::npos)
        << name << ": " << r.err;
  }
}

TEST(DynamicsCli, EveryMalformedSceneOrVehicleExitsTwoNamingFileAndLine) {
  const std::string bad = kRoot + "/tests/sim/bad_input";
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(bad)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 15u);
  const std::string u = Write("ok.csv", kInputs);
  for (const fs::path& f : files) {
    const std::string name = f.filename().string();
    std::string scene = f.string();
    if (name.rfind("vehicle_", 0) == 0) {
      // A vehicle asset is reached through a scene that names it.
      scene = Write("wrap_" + name, "vehicle: " + f.string() + "\ncamera: " + kRoot +
                                        "/assets/cameras/quickcam_messenger.yaml\nboard: " + kRoot +
                                        "/assets/boards/default.board\n"
                                        "initial:\n  position: [0, 0, 1]\nduration: 1\n");
    }
    const CliResult r =
        Quadland("dynamics " + scene + " --inputs " + u + " --out " + Dir() + "/y.csv");
    EXPECT_EQ(r.status, 2) << name << ": " << r.err;
    // The file at fault, then ":LINE:" with LINE >= 1.
    const std::regex file_line(std::regex_replace(name, std::regex(R"([.])"), R"(\.)") +
                               ":[1-9][0-9]*:");
    EXPECT_TRUE(std::regex_search(r.err, file_line)) << name << ": " << r.err;
    EXPECT_LT(r.err.size(), 2000u) << name;  // a message, not a dump
  }
}

}  // namespace
