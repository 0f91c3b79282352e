#include "sim/camera_sim.h"

namespace quadland::sim {

CameraSimParams ParseCameraSimParams(config::Map& m) {
  CameraSimParams p;
  m.Finish();
  return p;
}

}  // namespace quadland::sim
