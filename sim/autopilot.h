// Noisy autopilot (thesis 5.6-5.7): trpy in, inner attitude loop, rotor speeds out. Owned by the autopilot work (issue 2).
#pragma once

#include "common/config.h"

namespace quadland::sim {

struct AutopilotParams {};

// Reads the section; rejects unknown keys (config::Map::Finish).
AutopilotParams ParseAutopilotParams(config::Map& m);

}  // namespace quadland::sim
