#include "sim/scene.h"

#include "sim/randomize.h"

#include <cmath>

namespace quadland::sim {

using config::Range;

WorldParams Scene::World() const {
  WorldParams w;
  w.gravity = physics.gravity;
  w.contact = true;
  w.dock = dock;
  return w;
}

InitialState Scene::Initial() const {
  InitialState s;
  s.p_G_B = initial.position;
  Vec3 v_deck_G = DeckAt(dock.motion, 0.0).PointVelocity(initial.position);
  v_deck_G.z() = 0.0;  // the vehicle escorts the dock; it does not ride the heave
  s.v_G = initial.velocity + v_deck_G;
  s.R_G_B = RotationFromEuler({0.0, 0.0, initial.yaw});
  return s;
}

Scene ParseScene(config::Map& m) {
  Scene s;
  s.file = m.file();
  s.vehicle_path = m.Path("vehicle");
  s.camera_path = m.Path("camera");
  s.board_path = m.Path("board");

  if (auto p = m.OptionalSubMap("physics")) {
    s.physics.rate = p->Number("rate", s.physics.rate, Range::Closed(1.0, 1e5));
    s.physics.gravity = p->Number("gravity", s.physics.gravity, Range::Closed(0.0, 100.0));
    p->Finish();
  }
  if (auto d = m.OptionalSubMap("dock")) s.dock = ParseDockParams(*d);
  {
    config::Map i = m.SubMap("initial");
    s.initial.position = i.Vec3("position", Range::Closed(-1000.0, 1000.0));
    s.initial.velocity = i.Vec3("velocity", s.initial.velocity, Range::Closed(-100.0, 100.0));
    s.initial.yaw = i.Number("yaw", 0.0, Range::Closed(-M_PI, M_PI));
    i.Finish();
  }
  if (auto w = m.OptionalSubMap("wind")) s.wind = ParseWindParams(*w);
  s.duration = m.Number("duration", Range::Positive(36000.0));
  if (m.Has("seed")) s.seed = m.Unsigned64("seed", 0);
  if (auto c = m.OptionalSubMap("camera_sim")) s.camera_sim = ParseCameraSimParams(*c);
  if (auto c = m.OptionalSubMap("controller")) s.controller = controller::ParseControllerParams(*c);
  if (auto c = m.OptionalSubMap("estimator")) s.estimator = estimator::ParseEstimatorConfig(*c);
  if (auto c = m.OptionalSubMap("fusion")) s.fusion = estimator::ParseFusionConfig(*c);
  if (auto c = m.OptionalSubMap("trial")) s.trial = ParseTrialParams(*c);
  if (auto c = m.OptionalSubMap("faults")) s.faults = ParseFaultParams(*c);
  if (auto c = m.OptionalSubMap("precland")) s.precland = ParsePrecLandParams(*c);
  if (auto c = m.OptionalSubMap("errors")) s.errors = ParseErrorBudget(*c);
  m.Finish();

  // The vehicle asset last, so that errors in the scene itself come first.
  s.vehicle = LoadVehicle(s.vehicle_path);
  return s;
}

Scene LoadScene(const std::string& path) {
  // A `randomize:` section (sim/randomize.h) is checked and dropped: single runs use the
  // scene's written values.
  return LoadSampledScene(path, std::nullopt).scene;
}

}  // namespace quadland::sim
