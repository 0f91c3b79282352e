#include "controller/params.h"

namespace quadland::controller {

const config::Schema<ControllerParams>& ControllerParamsSchema() {
  static const config::Schema<ControllerParams> schema = [] {
    config::Schema<ControllerParams> s("controller params");
    s.Section("hover", &ControllerParams::hover, HoverParamsSchema());
    s.Section("landing", &ControllerParams::landing, LandingTuningSchema());
    return s;
  }();
  return schema;
}

ControllerParams ParseControllerParams(config::Map& m) { return ControllerParamsSchema().Parse(m); }

}  // namespace quadland::controller
