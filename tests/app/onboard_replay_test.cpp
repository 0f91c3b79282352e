// The vehicle's program on a simulated flight makes the simulator's decisions, tick by tick:
// `quadland land --video` records everything the flight computer was handed (frames, the
// autopilot's MAVLink bytes, the control ticks; sim/replay_recording.h) and `quadland-onboard
// --events` replays it through the same bridge and flight stack.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
const std::string kRoot = QL_SOURCE_DIR;

std::string Tmp(const std::string& name) {
  const fs::path d =
      fs::path(::testing::TempDir()) / ("ql_replay_" + std::to_string(::getpid()) + "_" + name);
  fs::create_directories(d);
  return d.string();
}

std::string OnboardBinary() {
  return (fs::path(QL_QUADLAND).parent_path() / "quadland-onboard").string();
}

// Runs cmd (in directory cwd when given) with a time limit; *out: its stdout and stderr.
int Shell(const std::string& cmd, std::string* out, const std::string& cwd = "") {
  const std::string log = Tmp("log") + "/out.txt";
  const std::string cd = cwd.empty() ? "" : "cd " + cwd + " && ";
  const int rc = std::system((cd + "timeout 300 " + cmd + " >" + log + " 2>&1").c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// A CSV with a header: one map column -> value per row.
std::vector<std::map<std::string, std::string>> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::map<std::string, std::string>> rows;
  std::string line;
  if (!std::getline(in, line)) return rows;
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) header.push_back(c);
  }
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string c;
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; std::getline(ss, c, ','); ++i) {
      if (i < header.size()) row[header[i]] = c;
    }
    rows.push_back(row);
  }
  return rows;
}

double Num(const std::map<std::string, std::string>& row, const std::string& key) {
  const auto it = row.find(key);
  if (it == row.end()) {
    ADD_FAILURE() << "no column " << key;
    return NAN;
  }
  return std::strtod(it->second.c_str(), nullptr);
}

// The default landing scene, cut to `duration` [s], written to `path` with absolute asset paths.
std::string ShortLandingScene(const std::string& path, const std::string& duration) {
  std::ifstream in(kRoot + "/scenes/landing.yaml");
  std::ofstream out(path);
  std::string line;
  while (std::getline(in, line)) {
    for (std::size_t p; (p = line.find("../assets/")) != std::string::npos;) {
      line.replace(p, 10, kRoot + "/assets/");
    }
    if (line.rfind("duration:", 0) == 0) line = "duration: " + duration;
    out << line << "\n";
  }
  return path;
}

// Records `scene` (the default landing with `extra` appended) with --video, replays it through
// quadland-onboard and compares every control step of onboard.csv with trace.csv: the same
// steps, the same state and rotor flag, the same commands (float32 rounding allowed), the same
// estimates. Returns the simulator's sequence of states.
std::vector<std::string> ReplayMatchesTheTrial(const std::string& name, const std::string& extra,
                                               int seed) {
  const std::string dir = Tmp(name);
  const std::string scene = ShortLandingScene(dir + "/scene.yaml", "60.0");
  std::ofstream(scene, std::ios::app) << extra << "\n";
  std::string out;
  const int land = Shell("env LP_NUM_THREADS=1 " + std::string(QL_QUADLAND) + " land " + scene +
                             " --seed " + std::to_string(seed) + " --video --out " + dir,
                         &out);
  EXPECT_TRUE(land == 0 || land == 1) << out;
  const std::string replay = dir + "/replay";
  for (const char* f :
       {"frames.mkv", "events.csv", "flight.yaml", "calibration.yaml", "onboard_args.txt"}) {
    EXPECT_TRUE(fs::exists(replay + "/" + f)) << f;
  }
  std::string args;
  {
    std::ifstream in(replay + "/onboard_args.txt");
    std::getline(in, args);
  }
  EXPECT_EQ(Shell(OnboardBinary() + " " + args + " --link off --log onboard.csv", &out, replay), 0)
      << out;
  const auto sim = ReadCsv(dir + "/trace.csv");
  const auto onb = ReadCsv(replay + "/onboard.csv");
  EXPECT_GE(sim.size(), 100u);
  EXPECT_EQ(onb.size(), sim.size()) << "one onboard step per simulated control step";
  std::vector<std::string> states;
  int exact = 0, cut_sim = -1, cut_onb = -1;
  double worst = 0;
  for (std::size_t i = 0; i < std::min(sim.size(), onb.size()); ++i) {
    const auto& s = sim[i];
    const auto& o = onb[i];
    EXPECT_EQ(o.at("t"), s.at("t")) << "step " << i;
    EXPECT_EQ(o.at("state"), s.at("state")) << "step " << i;
    EXPECT_EQ(o.at("motors_on"), s.at("motors_on")) << "step " << i;
    EXPECT_EQ(o.at("cmd_valid"), s.at("cmd_valid")) << "step " << i;
    if (states.empty() || states.back() != s.at("state")) states.push_back(s.at("state"));
    if (cut_sim < 0 && s.at("motors_on") == "0") cut_sim = static_cast<int>(i);
    if (cut_onb < 0 && o.at("motors_on") == "0") cut_onb = static_cast<int>(i);
    bool same = true;
    for (const char* c : {"cmd_thrust", "cmd_roll", "cmd_pitch", "cmd_yaw_rate", "est_x", "est_y",
                          "est_z", "est_yaw"}) {
      const double a = Num(s, c), b = Num(o, c);
      const double d = std::abs(a - b) / std::max(1.0, std::abs(a));
      worst = std::max(worst, d);
      EXPECT_LE(d, 1e-6) << c << " at step " << i;  // float32 rounding
      same = same && s.at(c) == o.at(c);
    }
    exact += same;
  }
  EXPECT_EQ(cut_onb, cut_sim) << "the same motor-cut tick";
  std::cout << name << ": " << sim.size() << " steps, " << exact
            << " with every command and estimate field identical, worst relative difference "
            << worst << ", cut at step " << cut_sim << "\n";
  return states;
}

bool Has(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

TEST(OnboardReplay, BoardHiddenMidDescentReplaysTickByTick) {
  const auto states = ReplayMatchesTheTrial("hidden", "faults:\n  board_hidden: [[3.0, 6.0]]", 11);
  EXPECT_TRUE(Has(states, "hold_lost"));
  EXPECT_TRUE(Has(states, "climb_search"));
  EXPECT_TRUE(Has(states, "motors_off"));
}

TEST(OnboardReplay, PlainLandingReplaysTickByTick) {
  const auto states = ReplayMatchesTheTrial("plain", "", 1);
  EXPECT_TRUE(Has(states, "final_descent"));
  EXPECT_EQ(states.back(), "motors_off");
}

TEST(OnboardReplay, DeadCameraReplaysTickByTick) {
  const auto states = ReplayMatchesTheTrial("dead", "faults:\n  camera_dead_after: 4.0", 3);
  EXPECT_TRUE(Has(states, "hold_lost"));
}

// An event log that does not fit the video is bad input, not a silent mismatch.
TEST(OnboardReplay, AMismatchedEventLogIsBadInput) {
  const std::string dir = Tmp("bad");
  std::ofstream(dir + "/short.csv") << "tick,0\nframe,0.05,0.0,0.01\n";
  std::ofstream(dir + "/kind.csv") << "tick,0\nimu,0.1,0\n";
  std::ofstream(dir + "/nan.csv") << "tick,nan\n";
  std::ofstream(dir + "/back.csv") << "tick,0.2\ntick,0.1\n";
  // Any video will do: the replay frames of a 0.5 s trial.
  const std::string scene = ShortLandingScene(dir + "/tiny.yaml", "0.5");
  std::string out;
  Shell("env LP_NUM_THREADS=1 " + std::string(QL_QUADLAND) + " land " + scene + " --video --out " +
            dir,
        &out);
  ASSERT_TRUE(fs::exists(dir + "/replay/frames.mkv")) << out;
  const std::string base =
      OnboardBinary() + " --camera file:" + dir + "/replay/frames.mkv --board " + kRoot +
      "/assets/boards/default.board --calibration " + dir + "/replay/calibration.yaml --events ";
  EXPECT_EQ(Shell(base + dir + "/short.csv", &out), 2) << out;
  EXPECT_NE(out.find("has more frames than"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + dir + "/kind.csv", &out), 2) << out;
  EXPECT_NE(out.find("kind.csv:2: unknown event 'imu'"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + dir + "/nan.csv", &out), 2) << out;
  EXPECT_NE(out.find("nan.csv:1: t = 'nan' is not a finite number"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + dir + "/back.csv", &out), 2) << out;
  EXPECT_NE(out.find("back.csv:2: time runs back"), std::string::npos) << out;
}

}  // namespace
