// quadland report SWEEP_DIR [--out FILE.html] [--scene FILE]: the one-page sweep report
// (app/sweep_report.h) from SWEEP_DIR/summary.json and SWEEP_DIR/trials.jsonl.
//
// The scene (for the board drawing, the target tolerance and the rerun commands) is --scene, or
// the summary's scene path looked up from the working directory and then from the sweep
// directory and its parents (a sweep records the path it was given). Without it the page is made
// all the same, without the board. Bad input (no such directory, a missing or malformed file, a
// record line that is not a trial record) is exit 2 naming the file and the line.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "app/commands.h"
#include "app/sweep_report.h"
#include "common/config.h"
#include "sim/scene.h"

namespace quadland::app {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json ReadJsonFile(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw UsageError(p.string() + ": cannot open (is it a sweep directory?)");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw UsageError(p.string() + ": not valid JSON: " + e.what());
  }
}

std::vector<sim::TrialResult> ReadRecords(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw UsageError(p.string() + ": cannot open (is it a sweep directory?)");
  std::vector<sim::TrialResult> out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    try {
      out.push_back(sim::TrialResultFromJson(json::parse(line)));
    } catch (const std::exception& e) {
      throw UsageError(p.string() + ":" + std::to_string(line_no) +
                       ": not a trial record: " + e.what());
    }
  }
  std::sort(out.begin(), out.end(),
            [](const sim::TrialResult& a, const sim::TrialResult& b) { return a.index < b.index; });
  return out;
}

// The scene as recorded, from the working directory, else from the sweep directory upwards.
std::optional<fs::path> FindScene(const std::string& recorded, const fs::path& sweep_dir) {
  if (recorded.empty()) return std::nullopt;
  const fs::path rec(recorded);
  if (fs::is_regular_file(rec)) return rec;
  if (rec.is_absolute()) return std::nullopt;
  for (fs::path d = fs::absolute(sweep_dir); !d.empty(); d = d.parent_path()) {
    if (fs::is_regular_file(d / rec)) return d / rec;
    if (d == d.parent_path()) break;
  }
  return std::nullopt;
}

void LoadSceneInto(const std::string& path, ReportInput* in) {
  const sim::Scene scene = sim::LoadScene(path);
  in->board = estimator::LoadBoard(scene.board_path);
  in->target_tolerance_m = scene.trial.target_tolerance;
}

}  // namespace

int RunReport(const ReportOptions& o) {
  const fs::path dir(o.sweep_dir);
  if (!fs::is_directory(dir)) throw UsageError("'" + o.sweep_dir + "': no such sweep directory");
  ReportInput in;
  in.sweep_dir = o.sweep_dir;
  in.summary = ReadJsonFile(dir / "summary.json");
  if (!in.summary.is_object()) {
    throw UsageError((dir / "summary.json").string() + ": not a sweep summary (not an object)");
  }
  in.records = ReadRecords(dir / "trials.jsonl");
  const std::string recorded = in.summary.value("scene", std::string());
  if (!o.scene.empty() && !fs::is_regular_file(o.scene)) {
    throw UsageError("--scene '" + o.scene + "': no such file");
  }
  const std::optional<fs::path> scene_path =
      o.scene.empty() ? FindScene(recorded, dir) : std::optional<fs::path>(o.scene);
  in.scene_command_path = recorded.empty() ? "SCENE" : recorded;
  if (!o.scene.empty()) {
    LoadSceneInto(o.scene, &in);  // given: its errors are the user's (exit 2)
    in.scene_command_path = o.scene;
  } else if (scene_path) {
    try {
      LoadSceneInto(scene_path->string(), &in);
    } catch (const config::ConfigError& e) {
      in.note = "The scene found for this sweep (" + scene_path->string() +
                ") could not be read: " + e.what() + ". The board is not drawn.";
      std::cerr << "quadland report: warning: " << in.note << "\n";
    }
  } else {
    in.note = "The scene '" + recorded +
              "' was not found (give it with --scene): the board is not drawn and the target "
              "tolerance shown is the default.";
    std::cerr << "quadland report: warning: " << in.note << "\n";
  }
  if (in.summary.contains("trials") && in.summary["trials"].is_number() &&
      in.summary["trials"].get<std::size_t>() != in.records.size()) {
    in.note += (in.note.empty() ? "" : " ") + std::string("summary.json counts ") +
               in.summary["trials"].dump() + " trials but trials.jsonl holds " +
               std::to_string(in.records.size()) + " (a sweep still running?).";
  }
  const std::string out_path = o.out.empty() ? (dir / "report.html").string() : o.out;
  const std::string html = SweepReportHtml(in);
  std::ofstream out(out_path, std::ios::binary);
  out.write(html.data(), static_cast<std::streamsize>(html.size()));
  out.close();
  if (!out) throw UsageError("--out '" + out_path + "': cannot write the file");
  std::cout << out_path << "\n";
  return 0;
}

}  // namespace quadland::app
