// Issue 6 must-show b: the flight build's program on the simulator's own recorded video gives
// the simulator's own estimates. `quadland land --video` records a short landing (lossless
// frames + per-frame sidecar, sim/replay_recording.h); `quadland-onboard` replays it with the
// link off (the attitude prior of each frame arrives as a MAVLink ATTITUDE message, as on the
// vehicle) and logs its per-frame estimates; on >= 95 % of the frames with a simulator
// estimate, the onboard estimate is within 2 mm (body position: VBPEA and the estimator's best
// position) and 0.2 deg (VBPEA roll, pitch, yaw).
#include <gtest/gtest.h>
#include <unistd.h>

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

double Dist3(const std::map<std::string, std::string>& a,
             const std::map<std::string, std::string>& b, const std::string& prefix) {
  double s = 0;
  for (const char* axis : {"_x", "_y", "_z"}) {
    const double d = Num(a, prefix + axis) - Num(b, prefix + axis);
    s += d * d;
  }
  return std::sqrt(s);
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

double AngleDiff(double a, double b) { return std::abs(std::remainder(a - b, 2 * M_PI)); }

TEST(OnboardReplay, OnboardEstimatesOnTheRecordedVideoMatchTheSimulators) {
  // A short landing: the default scene (1 m above the board) for its first 4 s.
  const std::string dir = Tmp("run");
  const std::string scene = ShortLandingScene(dir + "/short_landing.yaml", "4.0");
  std::string out;
  const int land = Shell("env LP_NUM_THREADS=1 " + std::string(QL_QUADLAND) + " land " + scene +
                             " --seed 5 --video --out " + dir,
                         &out);
  ASSERT_TRUE(land == 0 || land == 1) << out;  // 4 s is a time-limit outcome; both are fine
  const std::string replay = dir + "/replay";
  for (const char* f : {"frames.mkv", "frames.csv", "calibration.yaml", "onboard_args.txt",
                        "estimator.yaml", "fusion.yaml"}) {
    ASSERT_TRUE(fs::exists(replay + "/" + f)) << f;
  }
  EXPECT_TRUE(fs::exists(dir + "/camera.mp4"));  // the annotated one is still written
  std::string args;
  {
    std::ifstream in(replay + "/onboard_args.txt");
    std::getline(in, args);
  }
  ASSERT_EQ(Shell(OnboardBinary() + " " + args + " --link off --log onboard.csv", &out, replay), 0)
      << out;

  const auto sim = ReadCsv(replay + "/frames.csv");
  const auto onb = ReadCsv(replay + "/onboard.csv");
  ASSERT_GE(sim.size(), 40u);
  ASSERT_EQ(onb.size(), sim.size()) << "one onboard log line per recorded frame";
  int sim_ok = 0, agree = 0, same_ok = 0, exact = 0;
  double worst_p = 0, worst_a = 0;
  for (std::size_t i = 0; i < sim.size(); ++i) {
    const auto& s = sim[i];
    const auto& o = onb[i];
    ASSERT_EQ(Num(o, "frame"), static_cast<double>(i));
    EXPECT_NEAR(Num(o, "t"), Num(s, "t_capture"), 1e-9) << "frame " << i;
    const bool so = Num(s, "ok") == 1, oo = Num(o, "ok") == 1;
    same_ok += so == oo;
    if (!so) continue;
    ++sim_ok;
    if (!oo) continue;
    const double dp = std::max(Dist3(s, o, "vbpea"), Dist3(s, o, "best"));
    double da = 0;
    for (const char* a : {"vbpea_roll", "vbpea_pitch", "vbpea_yaw"}) {
      da = std::max(da, AngleDiff(Num(s, a), Num(o, a)));
    }
    worst_p = std::max(worst_p, dp);
    worst_a = std::max(worst_a, da);
    if (dp <= 0.002 && da <= 0.2 * M_PI / 180) ++agree;
    if (dp <= 1e-6 && da <= 1e-6) ++exact;
  }
  const double fraction = sim_ok > 0 ? static_cast<double>(agree) / sim_ok : 0.0;
  std::cout << "replay: " << sim.size() << " frames, " << sim_ok
            << " with a simulator estimate; within 2 mm / 0.2 deg: " << agree << " ("
            << 100.0 * fraction << " %); within 1 um / 1 urad: " << exact
            << "; same detection outcome: " << same_ok << "/" << sim.size()
            << "; worst position difference " << worst_p * 1e3 << " mm, worst angle "
            << worst_a * 180 / M_PI << " deg\n";
  RecordProperty("agreement_fraction", std::to_string(fraction));
  EXPECT_GE(sim_ok, 0.9 * sim.size());
  EXPECT_GE(fraction, 0.95);
  EXPECT_GE(same_ok, 0.95 * sim.size());
}

// A sidecar that does not fit the video is bad input, not a silent mismatch.
TEST(OnboardReplay, AMismatchedAttitudeLogIsBadInput) {
  const std::string dir = Tmp("bad");
  std::ofstream(dir + "/short.csv") << "frame,t_capture,t_deliver,prior_roll,prior_pitch\n"
                                    << "0,0.0,0.05,0.0,0.0\n";
  std::ofstream(dir + "/broken.csv") << "frame,t_capture,prior_roll\n0,0.0,0.0\n";
  std::ofstream(dir + "/nan.csv") << "t_capture,prior_roll,prior_pitch\n0.0,nan,0.0\n";
  // Any video will do: the annotated camera video of a 0.5 s trial.
  const std::string scene = ShortLandingScene(dir + "/tiny.yaml", "0.5");
  std::string out;
  Shell("env LP_NUM_THREADS=1 " + std::string(QL_QUADLAND) + " land " + scene + " --video --out " +
            dir,
        &out);
  ASSERT_TRUE(fs::exists(dir + "/replay/frames.mkv")) << out;
  const std::string base = OnboardBinary() + " --camera file:" + dir +
                           "/replay/frames.mkv --board " + kRoot +
                           "/assets/boards/default.board --calibration " + dir +
                           "/replay/calibration.yaml --attitude-log ";
  EXPECT_EQ(Shell(base + dir + "/short.csv", &out), 2) << out;
  EXPECT_NE(out.find("more frames than the 1 rows"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + dir + "/broken.csv", &out), 2) << out;
  EXPECT_NE(out.find("broken.csv:1: no column 'prior_pitch'"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + dir + "/nan.csv", &out), 2) << out;
  EXPECT_NE(out.find("nan.csv:2: prior_roll = 'nan' is not a finite number"), std::string::npos)
      << out;
}

}  // namespace
