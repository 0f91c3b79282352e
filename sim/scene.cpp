#include "sim/scene.h"

#include <cmath>

#include "sim/randomize.h"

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

const config::Schema<PhysicsParams>& PhysicsParamsSchema() {
  using P = PhysicsParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("physics params");
    s.Number("rate", &P::rate, "Hz", "[1, 1e5]", "fixed physics step rate");
    s.Number("gravity", &P::gravity, "m/s^2", "[0, 100]", "gravitational acceleration");
    return s;
  }();
  return schema;
}

const config::Schema<InitialParams>& InitialParamsSchema() {
  using P = InitialParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("initial state");
    s.Vector("position", &P::position, "m", "[-1000, 1000]", "CM in G").Required();
    s.Vector("velocity", &P::velocity, "m/s", "[-100, 100]",
             "CM velocity in G relative to the deck's under the vehicle at t = 0");
    s.Number("yaw", &P::yaw, "rad", "[-pi, pi]", "heading (level start)");
    return s;
  }();
  return schema;
}

namespace {

// The sections of `flight:` that earlier scenes wrote at the top level: read the same way; a
// section in both places is an error.
void ParseTopLevelFlightSections(config::Map& m, flight::FlightConfig* f) {
  const auto in_flight = [&](const char* key) {
    const YAML::Node n = m.Raw("flight");
    return n.IsMap() && n[key];
  };
  for (const char* key : {"estimator", "fusion", "controller"}) {
    if (m.Has(key) && m.Has("flight") && in_flight(key)) {
      m.Fail(key, std::string("given twice: here and as flight.") + key + " (keep one)");
    }
  }
  if (auto c = m.OptionalSubMap("estimator")) {
    estimator::EstimatorConfigSchema().Parse(*c, &f->estimator);
  }
  if (auto c = m.OptionalSubMap("fusion")) estimator::FusionConfigSchema().Parse(*c, &f->fusion);
  if (auto c = m.OptionalSubMap("controller")) {
    controller::ControllerParamsSchema().Parse(*c, &f->controller);
  }
}

}  // namespace

Scene ParseScene(config::Map& m) {
  Scene s;
  s.file = m.file();
  s.vehicle_path = m.Path("vehicle");
  s.camera_path = m.Path("camera");
  s.board_path = m.Path("board");

  if (auto p = m.OptionalSubMap("physics")) PhysicsParamsSchema().Parse(*p, &s.physics);
  if (auto d = m.OptionalSubMap("dock")) s.dock = ParseDockParams(*d);
  {
    config::Map i = m.SubMap("initial");
    InitialParamsSchema().Parse(i, &s.initial);
  }
  if (auto w = m.OptionalSubMap("wind")) s.wind = ParseWindParams(*w);
  s.duration = m.Number("duration", Range::Positive(36000.0));
  if (m.Has("seed")) s.seed = m.Unsigned64("seed", 0);
  if (auto c = m.OptionalSubMap("camera_sim")) s.camera_sim = ParseCameraSimParams(*c);
  if (auto f = m.OptionalSubMap("flight")) flight::SceneFlightConfigSchema().Parse(*f, &s.flight);
  ParseTopLevelFlightSections(m, &s.flight);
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
