// `quadland land` end to end (issue 5): the default scene lands on the board, writes its files,
// and repeats itself exactly for one seed; every committed scene loads and renders headless.
#include <gtest/gtest.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace {

namespace fs = std::filesystem;
const std::string kRoot = QL_SOURCE_DIR;

std::string Tmp(const std::string& name) {
  const fs::path d =
      fs::path(::testing::TempDir()) / ("ql_land_" + std::to_string(::getpid()) + "_" + name);
  fs::create_directories(d);
  return d.string();
}

int Quadland(const std::string& args, std::string* out = nullptr) {
  const std::string log = Tmp("log") + "/stdout.txt";
  const int rc = std::system(
      ("timeout 300 " + std::string(QL_QUADLAND) + " " + args + " >" + log + " 2>&1").c_str());
  if (out) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    *out = ss.str();
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(LandCommand, DefaultSceneLandsOnTheBoardAndRepeatsExactly) {
  const std::string a = Tmp("a"), b = Tmp("b");
  std::string out;
  ASSERT_EQ(Quadland("land " + kRoot + "/scenes/landing.yaml --seed 3 --out " + a, &out), 0) << out;
  EXPECT_NE(out.find("landed_on_target"), std::string::npos) << out;
  const auto j = nlohmann::json::parse(Slurp(a + "/summary.json"));
  EXPECT_EQ(j["outcome"], "landed_on_target");
  EXPECT_LT(j["touchdown_error_m"].get<double>(), 0.05);
  EXPECT_LT(j["time_to_land_s"].get<double>(), 60.0);
  EXPECT_LT(j["max_tilt_rad"].get<double>(), 0.35);
  EXPECT_GT(j["frames_used"].get<int>(), 30);
  ASSERT_EQ(Quadland("land " + kRoot + "/scenes/landing.yaml --seed 3 --out " + b), 0);
  const std::string ta = Slurp(a + "/trace.csv");
  EXPECT_GT(ta.size(), 1000u);
  EXPECT_EQ(ta, Slurp(b + "/trace.csv")) << "same scene and seed must give the same trace";
}

// The default landing with the simulated autopilot and the flight computer talking MAVLink 2
// bytes (trial.flight_link: mavlink) is the same trial as with the messages handed over in
// memory: same outcome, trace byte for byte.
TEST(LandCommand, MavlinkLinkGivesTheSameTrialAsDirect) {
  const std::string a = Tmp("direct"), b = Tmp("mavlink");
  std::string scene = Slurp(kRoot + "/scenes/landing.yaml");
  for (std::size_t p; (p = scene.find("../assets/")) != std::string::npos;) {
    scene.replace(p, 10, kRoot + "/assets/");
  }
  ASSERT_EQ(scene.find("\ntrial:"), std::string::npos) << "the test appends its own trial:";
  std::ofstream(b + "/scene.yaml") << scene << "\ntrial:\n  flight_link: mavlink\n";
  std::string out;
  ASSERT_EQ(Quadland("land " + kRoot + "/scenes/landing.yaml --seed 2 --out " + a, &out), 0) << out;
  ASSERT_EQ(Quadland("land " + b + "/scene.yaml --seed 2 --out " + b, &out), 0) << out;
  const auto ja = nlohmann::json::parse(Slurp(a + "/summary.json"));
  const auto jb = nlohmann::json::parse(Slurp(b + "/summary.json"));
  EXPECT_EQ(ja["outcome"], jb["outcome"]);
  EXPECT_EQ(ja["touchdown_error_m"], jb["touchdown_error_m"]);
  EXPECT_EQ(Slurp(a + "/trace.csv"), Slurp(b + "/trace.csv"));
}

TEST(LandCommand, UnwritableOutIsBadInput) {
  EXPECT_EQ(Quadland("land " + kRoot + "/scenes/landing.yaml --out /proc/ql_no_such_dir"), 2);
  EXPECT_EQ(Quadland("land " + kRoot + "/scenes/no_such_scene.yaml --out " + Tmp("x")), 2);
}

// Every committed scene loads (randomisation included) and renders headless.
TEST(Scenes, EveryCommittedSceneLoadsAndRenders) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(kRoot + "/scenes")) {
    if (e.path().extension() != ".yaml" || e.path().filename().string()[0] == '.') continue;
    const std::string img = Tmp("scenes") + "/" + e.path().stem().string() + ".png";
    std::string out;
    EXPECT_EQ(Quadland("render " + e.path().string() + " --pose 0,0,1,0,0,0.3 --out " + img, &out),
              0)
        << e.path() << ": " << out;
    EXPECT_TRUE(fs::exists(img)) << e.path();
    ++n;
  }
  EXPECT_GE(n, 4);
}

}  // namespace

// A run that dies of a fatal signal says so on stderr, with a backtrace, and still dies of that
// signal (exit status 128 + 11 through the shell). The hover scene runs ~3 s; the signal is sent
// once the output directory exists, which RunLand makes after the handlers are installed.
TEST(LandCommand, AFatalSignalIsReportedWithABacktrace) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "under AddressSanitizer its own report replaces the handler";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  GTEST_SKIP() << "under AddressSanitizer its own report replaces the handler";
#endif
#endif
  const std::string dir = Tmp("crash");
  fs::remove_all(dir);
  const std::string log = Tmp("crash_log") + "/stderr.txt";
  const std::string cmd = "sh -c '" + std::string(QL_QUADLAND) + " land " + kRoot +
                          "/scenes/hover.yaml --out " + dir + " 2>" + log +
                          " & pid=$!; while [ ! -d " + dir +
                          " ]; do sleep 0.01; done; kill -SEGV $pid; wait $pid'";
  const int rc = std::system(("timeout 120 " + cmd).c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 128 + SIGSEGV);
  const std::string err = Slurp(log);
  EXPECT_NE(err.find("quadland: fatal signal SEGV, backtrace:"), std::string::npos) << err;
  EXPECT_NE(err.find("quadland("), std::string::npos) << "frames name the module: " << err;
}
