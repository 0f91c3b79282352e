#include "sim/autopilot.h"

namespace quadland::sim {

AutopilotParams ParseAutopilotParams(config::Map& m) {
  AutopilotParams p;
  m.Finish();
  return p;
}

}  // namespace quadland::sim
