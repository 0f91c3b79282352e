#include "sim/imu.h"

namespace quadland::sim {

ImuParams ParseImuParams(config::Map& m) {
  ImuParams p;
  m.Finish();
  return p;
}

}  // namespace quadland::sim
