// Scene files with the whole scene schema (sim/scene.h) and their randomisation
// (sim/randomize.h): a Scene or a ConfigError. The input is read as a file in scenes/, so the
// seeds' relative asset paths resolve.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/config.h"
#include "sim/randomize.h"
#include "sim/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace quadland;
  static const std::string file = std::string(QL_SOURCE_DIR) + "/scenes/fuzz_input.yaml";
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    YAML::Node root = config::ParseYaml(text, file);
    sim::ApplyRandomization(root, file, std::uint64_t{7});
    config::Map m(root, file, "");
    const sim::Scene s = sim::ParseScene(m);
    (void)s.World();
    (void)s.Initial();
  } catch (const config::ConfigError&) {
  }
  return 0;
}
