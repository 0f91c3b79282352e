// The randomize: section (sim/randomize.h) on the default scene: the input is the section's
// mapping; draws for two seeds and the nominal check must give a Scene or a ConfigError.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "common/config.h"
#include "sim/randomize.h"
#include "sim/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace quadland;
  static const std::string file = std::string(QL_SOURCE_DIR) + "/scenes/landing.yaml";
  static const YAML::Node nominal = config::LoadYamlNode(file);
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (const std::optional<std::uint64_t> seed :
       {std::optional<std::uint64_t>{}, std::optional<std::uint64_t>{1},
        std::optional<std::uint64_t>{0xfeedfacecafebeefull}}) {
    try {
      const YAML::Node spec = config::ParseYaml(text, file);
      YAML::Node root = YAML::Clone(nominal);
      root["randomize"] = spec;
      const sim::SampledValues drawn = sim::ApplyRandomization(root, file, seed);
      if (seed && drawn.empty() && spec.IsMap() && spec.size() > 0) __builtin_trap();
      config::Map m(root, file, "");
      (void)sim::ParseScene(m);
    } catch (const config::ConfigError&) {
    }
  }
  return 0;
}
