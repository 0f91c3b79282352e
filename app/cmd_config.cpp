// `quadland config SCENE [--seed N]`: the scene resolved for one trial (sim/resolved_scene.h);
// `quadland config --keys`: the key reference of every configuration table (common/schema.h),
// as docs/config-keys.md holds it.
#include <iostream>

#include "app/commands.h"
#include "common/schema.h"
#include "flight/flight_stack.h"
#include "sim/resolved_scene.h"

namespace quadland::app {
namespace {

void WriteKeyReference(std::ostream& os) {
  std::vector<config::ReferenceRow> rows;
  flight::FlightConfigSchema().Rows(flight::FlightConfig{}, "", &rows);
  sim::TrialParamsSchema().Rows(sim::TrialParams{}, "trial.", &rows);
  sim::WindParamsSchema().Rows(sim::WindParams{}, "wind.", &rows);
  sim::DockParamsSchema().Rows(sim::DockParams{}, "dock.", &rows);
  sim::PrecLandParamsSchema().Rows(sim::PrecLandParams{}, "precland.", &rows);
  os << "# Configuration keys\n\n"
        "Generated from the field tables (`common/schema.h`) by `quadland config --keys`;\n"
        "`tests/app/config_cli_test.cpp` checks that this file is current. Scenes hold the\n"
        "sections `estimator`, `fusion`, `controller`, `trial`, `wind`, `dock` and `precland`;\n"
        "`quadland-onboard --flight FILE` reads the first three, `vehicle`, `pad` and `stack`\n"
        "(in a scene the vehicle asset and the dock give `vehicle` and `pad`). A range bound\n"
        "may name another key of the section.\n";
  config::WriteReferenceTable(os, rows);
}

}  // namespace

int RunConfig(const ConfigOptions& o) {
  if (o.keys == !o.scene.empty()) throw UsageError("config: give SCENE or --keys");
  if (o.keys) {
    WriteKeyReference(std::cout);
    return 0;
  }
  const std::uint64_t seed = sim::TrialSeedOf(o.scene, o.seed);
  std::cout << sim::ResolvedSceneYaml(sim::LoadSampledScene(o.scene, seed), seed);
  return 0;
}

}  // namespace quadland::app
