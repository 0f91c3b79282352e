#include "sim/scene.h"

#include <cmath>

#include "sim/randomize.h"

namespace quadland::sim {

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

const config::Schema<Scene>& SceneSchema() {
  static const config::Schema<Scene> schema = [] {
    config::Schema<Scene> s("scene");
    s.OptionalUnsigned64("seed", &Scene::seed,
                         "a resolved scene's trial seed: `land` uses it unless --seed is given; "
                         "a sweep rejects it");
    s.Path("vehicle", &Scene::vehicle_path, "vehicle asset (sim/vehicle.h)").Required();
    s.Path("camera", &Scene::camera_path, "camera calibration (common/camera_model.h)").Required();
    s.Path("board", &Scene::board_path, "marker board file (estimator/board.h)").Required();
    s.Section("physics", &Scene::physics, PhysicsParamsSchema());
    s.Section("dock", &Scene::dock, DockParamsSchema());
    s.Section("initial", &Scene::initial, InitialParamsSchema()).Required();
    s.Section("wind", &Scene::wind, WindParamsSchema());
    s.Number("duration", &Scene::duration, "s", "(0, 36000]", "simulated time limit").Required();
    s.OptionalSection("camera_sim", &Scene::camera_sim, CameraSimParamsSchema());
    s.Section("flight", &Scene::flight, flight::SceneFlightConfigSchema());
    s.Section("trial", &Scene::trial, TrialParamsSchema());
    s.Section("faults", &Scene::faults, FaultParamsSchema());
    s.Section("precland", &Scene::precland, PrecLandParamsSchema());
    s.Section("errors", &Scene::errors, ErrorBudgetSchema());
    return s;
  }();
  return schema;
}

Scene ParseScene(config::Map& m) {
  Scene s;
  s.file = m.file();
  ParseTopLevelFlightSections(m, &s.flight);
  SceneSchema().Parse(m, &s);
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
