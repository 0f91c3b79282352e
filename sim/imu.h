// IMU model: gyro and accelerometer with white noise, bias random walk, turn-on bias (issue 2).
#pragma once

#include "common/config.h"

namespace quadland::sim {

struct ImuParams {};

// Reads the section; rejects unknown keys (config::Map::Finish).
ImuParams ParseImuParams(config::Map& m);

}  // namespace quadland::sim
