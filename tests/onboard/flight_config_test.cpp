// The flight configuration's tables (common/schema.h): Parse(Dump(c)) == c over random valid
// values for every struct, and the defaults are valid.
#include <gtest/gtest.h>

#include "flight/flight_stack.h"
#include "tests/common/schema_roundtrip.h"

namespace quadland::flight {
namespace {

using config::ExpectRoundTrip;

TEST(FlightConfigSchema, DumpParsesBackForEveryStruct) {
  ExpectRoundTrip(controller::PidGainsSchema(), 100);
  ExpectRoundTrip(controller::HoverParamsSchema(), 100);
  ExpectRoundTrip(controller::LandingTuningSchema(), 100);
  ExpectRoundTrip(controller::VehicleGeometrySchema(), 100);
  ExpectRoundTrip(controller::PadGeometrySchema(), 100);
  ExpectRoundTrip(controller::ControllerParamsSchema(), 30);
  ExpectRoundTrip(estimator::DetectorConfigSchema(), 100);
  ExpectRoundTrip(estimator::VbpeaConfigSchema(), 100);
  ExpectRoundTrip(estimator::VisionNoiseModelSchema(), 100);
  ExpectRoundTrip(estimator::PriorBiasConfigSchema(), 100);
  ExpectRoundTrip(estimator::AttitudeFilterConfigSchema(), 100);
  ExpectRoundTrip(estimator::EstimatorConfigSchema(), 30);
  ExpectRoundTrip(estimator::FusionConfigSchema(), 100);
  ExpectRoundTrip(StackParamsSchema(), 100);
  ExpectRoundTrip(FlightConfigSchema(), 30);
}

TEST(FlightConfigSchema, DefaultsAreValidAndDumpParsesBack) {
  const FlightConfig c;
  EXPECT_NO_THROW(FlightConfigSchema().Validate(c));
  const std::string text = config::EmitYaml(FlightConfigSchema().Dump(c));
  config::Map m(config::ParseYaml(text, "flight.yaml"), "flight.yaml", "");
  EXPECT_TRUE(FlightConfigSchema().Equal(ParseFlightConfig(m), c)) << text;
}

TEST(FlightConfigSchema, StackRejectsOutOfRangeValuesSetInCode) {
  FlightConfig c;
  c.stack.control_rate = 0;
  try {
    FlightConfigSchema().Validate(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "flight config: key 'stack.control_rate': must be in (0, 1000], got 0");
  }
  c = FlightConfig{};
  c.controller.landing.z_step = 0.6;
  EXPECT_THROW(FlightConfigSchema().Validate(c), std::invalid_argument);
}

TEST(FlightConfigSchema, VehicleAndPadRulesNameFileLineAndKey) {
  const std::pair<const char*, const char*> bad[] = {
      {"vehicle:\n  gear_below_camera: 0.5\n", "vehicle"},
      {"controller:\n  landing:\n    target: [0.2, 0]\npad:\n  min: [-0.2, -0.2]\n"
       "  max: [0.1, 0.2]\n",
       "pad"},
      {"controller:\n  landing:\n    camera_position_B: [0, 0, -0.06]\n",
       "controller.landing.camera_position_B"}};
  for (const auto& [text, key] : bad) {
    config::Map m(config::ParseYaml(text, "flight.yaml"), "flight.yaml", "");
    try {
      ParseFlightConfig(m);
      ADD_FAILURE() << text;
    } catch (const config::ConfigError& e) {
      EXPECT_GT(e.line(), 0) << e.what();
      EXPECT_EQ(e.key(), key) << e.what();
      EXPECT_NE(std::string(e.what()).find("flight.yaml"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace quadland::flight
