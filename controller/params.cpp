#include "controller/params.h"

namespace quadland::controller {

ControllerParams ParseControllerParams(config::Map& m) {
  ControllerParams p;
  if (auto hover = m.OptionalSubMap("hover")) p.hover = ParseHoverParams(*hover);
  if (auto landing = m.OptionalSubMap("landing")) p.landing = ParseLandingParams(*landing);
  m.Finish();
  return p;
}

}  // namespace quadland::controller
