// Simulated camera: render, distortion, exposure, noise, blur, rate, latency, drops (issue 3).
#pragma once

#include "common/config.h"

namespace quadland::sim {

struct CameraSimParams {};

// Reads the section; rejects unknown keys (config::Map::Finish).
CameraSimParams ParseCameraSimParams(config::Map& m);

}  // namespace quadland::sim
