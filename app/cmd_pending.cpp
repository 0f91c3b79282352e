// Commands whose issue has not landed yet. Each says so and fails (exit 1); none pretends.
// Delete an entry here when its cmd_*.cpp lands.
#include <iostream>

#include "app/commands.h"
#include "sim/sweep.h"
#include "sim/trial.h"

namespace quadland::app {
namespace {
int NotYet(const char* name, const char* issue) {
  std::cerr << "quadland " << name << ": not implemented yet (" << issue << ")\n";
  return 1;
}
}  // namespace

int RunLand(const LandOptions&) { return NotYet("land", "issue 5"); }
int RunRender(const RenderOptions&) { return NotYet("render", "issue 3"); }
int RunBoard(const BoardOptions&) { return NotYet("board", "issue 3"); }

}  // namespace quadland::app

// The closed-loop trial that `quadland sweep` runs (issue 5 item 2). Delete this definition when
// the real sim::RunLandingTrial lands. It stops the sweep (FatalTrialError: exit 1) before any
// trial is recorded, so nothing pretends to be a result.
namespace quadland::sim {
TrialResult RunLandingTrial(const std::string&, std::uint64_t) {
  throw FatalTrialError("sim::RunLandingTrial is not implemented yet (issue 5 item 2)");
}
}  // namespace quadland::sim
