// The one-page sweep report of `quadland report SWEEP_DIR`: a self-contained HTML file (inline
// CSS, SVG and a few lines of JavaScript; nothing fetched) made from the sweep's summary.json and
// trials.jsonl:
//  - the summary: success with its Wilson 95 % interval, touchdown error and time to land
//    percentiles, completeness;
//  - the touchdown error CDF (the landed trials, with p50, p95 and the target tolerance);
//  - the touchdown points over the drawn board (sheet, markers cell by cell in the board's
//    dictionary, reference point, tolerance circle), the whole sheet and a zoom on the target;
//  - outcome counts;
//  - the worst 10 trials (failures first, then by touchdown error) with their seeds and the
//    `quadland land` command that reruns each (a trial's seed reruns it, sim/trial.h);
//  - the failure rate (not landed on target) against each sampled parameter, binned (10 equal
//    bins over the drawn range; each value its own bin when there are at most 8), with Wilson
//    95 % intervals.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "estimator/board.h"
#include "sim/trial_result.h"

namespace quadland::app {

struct ReportInput {
  std::string sweep_dir;                  // as given (shown in the page)
  nlohmann::json summary;                 // summary.json
  std::vector<sim::TrialResult> records;  // trials.jsonl, sorted by index
  std::string scene_command_path;         // the scene path the rerun commands name
  std::optional<estimator::Board> board;  // the scene's board, when the scene was found
  double target_tolerance_m = 0.05;       // the scene's trial.target_tolerance
  std::string note;                       // shown under the title when non-empty
};

// The page. Deterministic: the same input gives the same bytes.
std::string SweepReportHtml(const ReportInput& in);

}  // namespace quadland::app
