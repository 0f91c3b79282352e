// quadland: the command line of SPEC §7. Exit 0 on success, 1 when a run fails, 2 for bad input.
#include <CLI/CLI.hpp>
#include <cmath>
#include <csignal>
#include <iostream>
#include <sstream>

#include "app/commands.h"
#include "common/config.h"
#include "common/crash_report.h"

namespace quadland::app {

std::vector<double> ParseNumberList(const std::string& text, std::size_t n,
                                    const std::string& what) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      const double v = std::stod(item, &used);
      if (used != item.size() || !std::isfinite(v)) throw std::invalid_argument(item);
      out.push_back(v);
    } catch (const std::exception&) {
      throw UsageError(what + ": '" + item + "' is not a finite number");
    }
  }
  if (out.size() != n) {
    throw UsageError(what + ": expected " + std::to_string(n) + " comma-separated numbers, got " +
                     std::to_string(out.size()));
  }
  return out;
}

}  // namespace quadland::app

int main(int argc, char** argv) {
  using namespace quadland::app;
  // Over a file size limit (ulimit -f) write() fails with EFBIG, reported like a full disk,
  // instead of the signal killing the run with no message.
  std::signal(SIGXFSZ, SIG_IGN);
  quadland::InstallCrashReport("quadland");
  CLI::App app{"quadland: vision-based quadcopter landing simulator and flight library"};
  app.require_subcommand(1);

  LandOptions land;
  auto* c_land = app.add_subcommand("land", "one closed-loop landing trial");
  c_land->add_option("scene", land.scene, "scene YAML")->required();
  c_land->add_option("--seed", land.seed, "trial seed");
  c_land->add_option("--out", land.out, "output directory");
  c_land->add_flag("--video", land.video, "write camera.mp4");

  SweepOptions sweep;
  auto* c_sweep = app.add_subcommand("sweep", "Monte Carlo sweep of landing trials");
  c_sweep->add_option("scene", sweep.scene, "scene YAML (not with --merge)");
  c_sweep->add_option("--trials", sweep.trials, "number of trials (required unless --merge)");
  c_sweep->add_option("--jobs", sweep.jobs, "worker processes (default: cores)");
  c_sweep->add_option("--seed", sweep.seed, "base seed");
  c_sweep->add_option("--shard", sweep.shard, "K/M: run the K-th of M shards");
  c_sweep->add_option("--out", sweep.out, "output directory (required unless --status)");
  c_sweep->add_option("--merge", sweep.merge, "merge these sweep directories (shards) into --out");
  c_sweep->add_flag("--require-complete", sweep.require_complete,
                    "with --merge: refuse unless the inputs are all M shards, each complete");
  c_sweep->add_option("--status", sweep.status, "progress of the sweep or shards under DIR");
  c_sweep->add_flag("--dry-run", sweep.dry_run,
                    "check the scene and that --out can run or resume this sweep; run nothing");

  EstimateOptions est;
  auto* c_est = app.add_subcommand("estimate", "run the estimator on image files");
  c_est->add_option("--board", est.board, "marker board file")->required();
  c_est->add_option("--camera", est.camera, "camera calibration YAML")->required();
  c_est->add_option("--imu", est.imu, "roll,pitch [rad] attitude prior");
  c_est->add_option("images", est.images, "image files")->required();

  RenderOptions render;
  auto* c_render = app.add_subcommand("render", "render the camera image for a body pose");
  c_render->add_option("scene", render.scene, "scene YAML")->required();
  c_render->add_option("--pose", render.pose, "x,y,z,roll,pitch,yaw [m, rad]")->required();
  c_render->add_option("--out", render.out, "image file (.png)")->required();
  c_render->add_option("--seed", render.seed, "noise seed");
  c_render->add_option(
      "--motion", render.motion,
      "vx,vy,vz,yaw_rate [m/s, rad/s] during the exposure (blur, rolling shutter)");
  c_render
      ->add_option("--frames", render.frames,
                   "expose this many frames of the view, write the last (auto-exposure)")
      ->check(CLI::Range(1, 100000));

  StepResponseOptions step;
  auto* c_step = app.add_subcommand("step-response", "autopilot attitude step response");
  c_step->add_option("scene", step.scene, "scene YAML")->required();
  c_step->add_option("--axis", step.axis, "roll, pitch or yaw")
      ->check(CLI::IsMember({"roll", "pitch", "yaw"}));
  c_step->add_option("--step", step.step, "step size [rad]");
  c_step->add_option("--out", step.out, "CSV output (default step_response.csv)");
  c_step->add_flag("--noise", step.noise, "autopilot noise and drift on");
  c_step->add_option("--duration", step.duration, "[s]");
  c_step->add_option("--seed", step.seed, "noise seed");

  DynamicsOptions dyn;
  auto* c_dyn = app.add_subcommand("dynamics", "open-loop dynamics from a table of U");
  c_dyn->add_option("scene", dyn.scene, "scene YAML")->required();
  c_dyn->add_option("--inputs", dyn.inputs, "CSV t,U1,U2,U3,U4")->required();
  c_dyn->add_option("--out", dyn.out, "trajectory CSV")->required();

  BoardOptions board;
  auto* c_board = app.add_subcommand("board", "the printable marker board at true scale");
  c_board->add_option("--board", board.board, "marker board file (default: the default board)");
  c_board->add_option("--out", board.out, "output file (.png or .pdf)")->required();
  c_board->add_option("--dpi", board.dpi, "resolution for PNG")->check(CLI::Range(72, 2400));

  ReportOptions report;
  auto* c_report = app.add_subcommand("report", "one self-contained HTML page of a sweep");
  c_report
      ->add_option("sweep_dir", report.sweep_dir, "sweep directory (summary.json, trials.jsonl)")
      ->required();
  c_report->add_option("--out", report.out, "HTML file (default SWEEP_DIR/report.html)");
  c_report->add_option("--scene", report.scene, "the sweep's scene (default: as recorded)");

  ConfigOptions conf;
  auto* c_conf =
      app.add_subcommand("config", "a scene resolved for one trial, or the key reference");
  c_conf->add_option("scene", conf.scene, "scene YAML");
  c_conf->add_option("--seed", conf.seed, "trial seed");
  c_conf->add_flag("--keys", conf.keys, "print the reference of every configuration key");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }

  try {
    if (*c_land) return RunLand(land);
    if (*c_sweep) return RunSweep(sweep);
    if (*c_est) return RunEstimate(est);
    if (*c_render) return RunRender(render);
    if (*c_step) return RunStepResponse(step);
    if (*c_dyn) return RunDynamics(dyn);
    if (*c_board) return RunBoard(board);
    if (*c_report) return RunReport(report);
    if (*c_conf) return RunConfig(conf);
  } catch (const quadland::config::ConfigError& e) {
    std::cerr << "quadland: error: " << e.what() << "\n";
    return 2;
  } catch (const UsageError& e) {
    std::cerr << "quadland: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "quadland: run failed: " << e.what() << "\n";
    return 1;
  }
  return 2;
}
