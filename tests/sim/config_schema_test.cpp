// A range lives in one place: the range of controller.landing.z_step in its table is what the
// scene parser, the validator of values set in code, the check of randomised values and the key
// reference all state (a change of that one string changes all four; see also
// tests/common/schema_test.cpp, Schema.OneRangeMovesParserValidatorAndReference).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "common/config.h"
#include "sim/randomize.h"
#include "tests/common/schema_roundtrip.h"

namespace quadland::sim {
namespace {

const std::string kScenes = std::string(QL_SOURCE_DIR) + "/scenes/";

std::string WriteScene(const std::string& name, const std::string& extra) {
  std::ifstream in(kScenes + "landing.yaml");
  std::stringstream text;
  text << in.rdbuf() << "\n" << extra;
  const std::string path = kScenes + ".test_" + name + ".yaml";
  std::ofstream(path) << text.str();
  return path;
}

std::string LoadError(const std::string& path, std::optional<std::uint64_t> seed) {
  try {
    LoadSampledScene(path, seed);
  } catch (const config::ConfigError& e) {
    EXPECT_GT(e.line(), 0) << e.what();
    EXPECT_EQ(e.key(), "controller.landing.z_step") << e.what();
    return e.rule();
  }
  ADD_FAILURE() << "accepted " << path;
  return "";
}

TEST(ConfigSchema, OneRangeForParserValidatorRandomisationAndReference) {
  const auto& schema = controller::LandingTuningSchema();
  const std::string range = schema.RangeText("z_step");
  ASSERT_EQ(range, "(0, 0.5]");
  const std::string stated = "must be in " + range;

  // Written in the scene.
  const std::string written = WriteScene("z_step_written", "  landing:\n    z_step: 0.6\n");
  EXPECT_EQ(LoadError(written, std::nullopt), stated + ", got '0.6'");
  std::remove(written.c_str());
  // Drawn by the randomisation.
  const std::string drawn = WriteScene("z_step_drawn",
                                       "  landing:\n    z_step: 0.05\nrandomize:\n"
                                       "  controller.landing.z_step: {uniform: [0.6, 0.7]}\n");
  EXPECT_EQ(LoadError(drawn, 3).rfind(stated + ", got '0.6", 0), 0u);
  std::remove(drawn.c_str());
  // Set in code.
  controller::LandingParams p;
  p.tuning.z_step = 0.6;
  try {
    controller::ValidateLandingParams(p);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "landing params: key 'z_step': " + stated + ", got 0.6");
  }
  // The reference.
  std::vector<config::ReferenceRow> rows;
  schema.Rows(controller::LandingTuning{}, "", &rows);
  bool found = false;
  for (const auto& r : rows) found = found || (r.key == "z_step" && r.range == range);
  EXPECT_TRUE(found);
}

TEST(ConfigSchema, SceneSectionsDumpParsesBack) {
  config::ExpectRoundTrip(TrialParamsSchema(), 100);
  config::ExpectRoundTrip(WindParamsSchema(), 100);
  config::ExpectRoundTrip(PrecLandParamsSchema(), 100);
}

}  // namespace
}  // namespace quadland::sim
