// The quadland subcommands (SPEC §7). main.cpp parses the command line into these option structs;
// each cmd_*.cpp runs one command and returns the exit status (0 ok, 1 run failed). Bad input is
// reported by throwing config::ConfigError or app::UsageError, which main turns into exit 2.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadland::app {

// A bad command line or input that is not a configuration file (exit 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct LandOptions {
  std::string scene;
  std::optional<std::uint64_t> seed;  // else the scene's `seed:` (a resolved scene), else 1
  std::string out = "out/land";
  bool video = false;
};
int RunLand(const LandOptions& o);

struct SweepOptions {
  std::string scene;
  int trials = 0;
  int jobs = 0;  // 0: number of cores
  std::uint64_t seed = 1;
  std::string shard;  // "K/M" or empty
  std::string out;
  std::vector<std::string> merge;  // --merge DIR...: merge these sweep directories into out
  bool require_complete = false;   // with --merge: the inputs are all M shards, each complete
  std::string status;              // --status DIR: progress of the sweep(s) under DIR
  bool dry_run = false;            // check the scene and --out, run nothing
};
int RunSweep(const SweepOptions& o);

struct ConfigOptions {
  std::string scene;                  // print this scene resolved for one trial
  std::optional<std::uint64_t> seed;  // else the scene's `seed:`, else 1 (as quadland land)
  bool keys = false;                  // print the key reference
};
int RunConfig(const ConfigOptions& o);

struct EstimateOptions {
  std::string board;
  std::string camera;
  std::vector<std::string> images;
  std::string imu;  // "roll,pitch" [rad] or empty
};
int RunEstimate(const EstimateOptions& o);

struct RenderOptions {
  std::string scene;
  std::string pose;    // "x,y,z,roll,pitch,yaw" [m, rad], body pose in G
  std::string motion;  // "vx,vy,vz,yaw_rate" [m/s, rad/s] over the exposure window; empty: still
  int frames = 1;      // frames 0..frames-1 exposed, the last one written
  std::string out;
  std::uint64_t seed = 1;
};
int RunRender(const RenderOptions& o);

struct StepResponseOptions {
  std::string scene;
  std::string axis = "roll";
  double step = 0.1;  // [rad]
  std::string out;    // CSV path; empty: step_response.csv in the working directory
  bool noise = false;
  double duration = 4.0;  // [s]
  std::uint64_t seed = 1;
};
int RunStepResponse(const StepResponseOptions& o);

struct DynamicsOptions {
  std::string scene;
  std::string inputs;
  std::string out;
};
int RunDynamics(const DynamicsOptions& o);

struct BoardOptions {
  std::string board;  // empty: the default board asset
  std::string out;
  int dpi = 300;
};
int RunBoard(const BoardOptions& o);

struct ReportOptions {
  std::string sweep_dir;
  std::string out;    // empty: SWEEP_DIR/report.html
  std::string scene;  // empty: the summary's scene path, looked up (cmd_report.cpp)
};
int RunReport(const ReportOptions& o);

// Parses "a,b,c" into exactly n finite numbers; throws UsageError naming `what`.
std::vector<double> ParseNumberList(const std::string& text, std::size_t n,
                                    const std::string& what);

}  // namespace quadland::app
