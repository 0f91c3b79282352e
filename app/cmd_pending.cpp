// Commands whose issue has not landed yet. Each says so and fails (exit 1); none pretends.
// Delete an entry here when its cmd_*.cpp lands.
#include <iostream>

#include "app/commands.h"

namespace quadland::app {
namespace {
int NotYet(const char* name, const char* issue) {
  std::cerr << "quadland " << name << ": not implemented yet (" << issue << ")\n";
  return 1;
}
}  // namespace

int RunLand(const LandOptions&) { return NotYet("land", "issue 5"); }
int RunSweep(const SweepOptions&) { return NotYet("sweep", "issue 5"); }
int RunEstimate(const EstimateOptions&) { return NotYet("estimate", "issue 4"); }
int RunRender(const RenderOptions&) { return NotYet("render", "issue 3"); }
int RunStepResponse(const StepResponseOptions&) { return NotYet("step-response", "issue 2"); }
int RunDynamics(const DynamicsOptions&) { return NotYet("dynamics", "issue 2"); }
int RunBoard(const BoardOptions&) { return NotYet("board", "issue 3"); }

}  // namespace quadland::app
