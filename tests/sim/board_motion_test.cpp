// The board's own motion (estimator/board_motion.h) in a closed-loop trial on a moving dock:
// the autopilot's GNSS-aided velocity (sim/gnss.h) reaches the flight stack as
// LOCAL_POSITION_NED over either link alike, and at 1 m/s on a turning rover (three seeds) the
// estimate of the board's velocity is within 5 cm/s RMS of the truth once the vehicle tracks the
// board (align, descend, final descent).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "sim/gnss.h"
#include "sim/randomize.h"
#include "sim/trial.h"

namespace quadland::sim {
namespace {

namespace fs = std::filesystem;

constexpr std::uint64_t kSeed = 1;

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("quadland_" + name);
  fs::create_directories(d);
  return d.string();
}

// The trace's columns by name, one map per row.
std::vector<std::map<std::string, std::string>> ReadTrace(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  {
    std::stringstream ss(line);
    for (std::string n; std::getline(ss, n, ',');) names.push_back(n);
  }
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::map<std::string, std::string> row;
    std::string v;
    for (std::size_t i = 0; i < names.size() && std::getline(ss, v, ','); ++i) row[names[i]] = v;
    rows.push_back(std::move(row));
  }
  return rows;
}

TEST(Gnss, VelocityErrorIsStationaryGaussMarkovAndSeeded) {
  GnssParams p;
  Gnss a(p, 7), b(p, 7), c(p, 8);
  double sum2 = 0.0, lag1 = 0.0, prev = 0.0;
  int n = 0;
  bool differs = false;
  for (int k = 0; k < 200000; ++k) {
    const double t = k / p.rate_hz;
    const auto sa = a.Step(t, Vec3(1, 2, 3), Vec3(1.0, -0.5, 0.2));
    const auto sb = b.Step(t, Vec3(1, 2, 3), Vec3(1.0, -0.5, 0.2));
    const auto sc = c.Step(t, Vec3(1, 2, 3), Vec3(1.0, -0.5, 0.2));
    ASSERT_TRUE(sa && sb && sc);
    ASSERT_EQ(sa->v_G, sb->v_G);
    differs = differs || sa->v_G != sc->v_G;
    EXPECT_DOUBLE_EQ(sa->v_G.x() - sa->v_error.x(), 1.0);
    const double e = sa->v_error.x();
    sum2 += e * e;
    if (k > 0) lag1 += e * prev;
    prev = e;
    ++n;
  }
  EXPECT_TRUE(differs) << "another seed must give other errors";
  const double var = sum2 / n;
  EXPECT_NEAR(std::sqrt(var), p.vel_sigma, 0.1 * p.vel_sigma);
  // One sample apart the correlation is exp(-period / tau).
  EXPECT_NEAR(lag1 / (n - 1) / var, std::exp(-1.0 / (p.rate_hz * p.vel_tau)), 0.02);
}

TEST(BoardMotion, TracksATurningRoverAtOneMetrePerSecondOverEitherLink) {
  const std::string scene = std::string(QL_SOURCE_DIR) + "/scenes/moving_rover.yaml";
  const std::string dir = TempDir("board_motion");
  double sum2 = 0.0;
  int n = 0;
  std::string first_trace;
  SampledScene first;
  for (std::uint64_t seed : {1, 2, 3}) {
    SampledScene direct = LoadSampledScene(scene, seed);
    ASSERT_TRUE(direct.scene.flight.board_motion.enabled);
    ASSERT_TRUE(direct.scene.dock.motion.has_circle);
    ASSERT_NEAR(direct.scene.dock.motion.circle.speed, 1.0, 1e-12);
    TrialOptions opt;
    opt.trace_csv = dir + "/trace" + std::to_string(seed) + ".csv";
    const TrialRun run = RunTrial(direct, seed, opt);
    EXPECT_EQ(run.result.outcome, Outcome::kLandedOnTarget) << "seed " << seed;
    int n_seed = 0;
    for (const auto& r : ReadTrace(opt.trace_csv)) {
      const std::string& state = r.at("state");
      const bool tracking = state == "align" || state == "descend" || state == "final_descent";
      if (r.at("board_motion_valid") != "1" || !tracking) continue;
      const double ex = std::stod(r.at("board_vx")) - std::stod(r.at("deck_vx"));
      const double ey = std::stod(r.at("board_vy")) - std::stod(r.at("deck_vy"));
      sum2 += ex * ex + ey * ey;
      ++n_seed;
    }
    EXPECT_GT(n_seed, 100) << "seed " << seed << ": at least 2 s of tracking with the estimate";
    n += n_seed;
    if (seed == 1) {
      first_trace = opt.trace_csv;
      first = direct;
    }
  }
  const double rms = std::sqrt(sum2 / n);
  EXPECT_LE(rms, 0.05) << "board velocity error RMS [m/s] over " << n << " steps";
  std::printf("board velocity error RMS %.4f m/s over %d steps\n", rms, n);

  // The same trial over MAVLink 2 bytes: LOCAL_POSITION_NED encoded and parsed, trace identical.
  SampledScene mavlink = first;
  mavlink.scene.trial.flight_link = FlightLink::kMavlink;
  TrialOptions mopt;
  mopt.trace_csv = dir + "/trace_mavlink.csv";
  RunTrial(mavlink, kSeed, mopt);
  EXPECT_EQ(Slurp(mopt.trace_csv), Slurp(first_trace));
}

}  // namespace
}  // namespace quadland::sim
