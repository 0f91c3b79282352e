// A range lives in one place: the range of controller.landing.z_step in its table is what the
// scene parser, the validator of values set in code, the check of randomised values and the key
// reference all state (a change of that one string changes all four; see also
// tests/common/schema_test.cpp, Schema.OneRangeMovesParserValidatorAndReference).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "common/config.h"
#include "sim/dynamics.h"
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
    EXPECT_EQ(e.key(), "flight.controller.landing.z_step") << e.what();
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
  const std::string written = WriteScene("z_step_written", "    landing:\n      z_step: 0.6\n");
  EXPECT_EQ(LoadError(written, std::nullopt), stated + ", got '0.6'");
  std::remove(written.c_str());
  // Drawn by the randomisation.
  const std::string drawn =
      WriteScene("z_step_drawn",
                 "    landing:\n      z_step: 0.05\nrandomize:\n"
                 "  flight.controller.landing.z_step: {uniform: [0.6, 0.7]}\n");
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

// The first error of a scene: file, line, key and rule.
config::ConfigError SceneError(const std::string& path) {
  try {
    LoadScene(path);
  } catch (const config::ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted " << path;
  return config::ConfigError("", 0, "", "");
}

TEST(SceneFlight, OneSectionForEstimatorFusionControllerAndStack) {
  const Scene landing = LoadScene(kScenes + "landing.yaml");
  EXPECT_DOUBLE_EQ(landing.flight.controller.hover.xy.kp, 0.32);  // flight.controller.hover.xy
  const std::string path =
      WriteScene("flight_stack", "  stack:\n    max_imu_gap: 0.5\n  fusion:\n    history: 1.5\n");
  const Scene s = LoadScene(path);
  std::remove(path.c_str());
  EXPECT_DOUBLE_EQ(s.flight.stack.max_imu_gap, 0.5);
  EXPECT_DOUBLE_EQ(s.flight.fusion.history, 1.5);
  // Today's top-level sections still read, into the same place.
  const std::string old = WriteScene("flight_old", "fusion:\n  history: 1.5\n");
  EXPECT_DOUBLE_EQ(LoadScene(old).flight.fusion.history, 1.5);
  std::remove(old.c_str());
}

TEST(SceneFlight, MisplacedKeysNameFileLineKeyAndTheRightPlace) {
  const std::pair<const char*, const char*> bad[] = {
      {"controller:\n  hover: {max_tilt: 0.2}\n", "controller"},     // also flight.controller
      {"  vehicle:\n    gear_spread: 0.1\n", "flight.vehicle"},      // the vehicle asset's
      {"  pad:\n    min: [0, 0]\n    max: [1, 1]\n", "flight.pad"},  // the dock's
      {"  stack:\n    control_rate: 20\n", "flight.stack.control_rate"},
      {"  stack:\n    imu_rate: 100\n", "flight.stack.imu_rate"}};
  const char* where[] = {"flight.controller", "vehicle asset", "dock", "trial.control_rate",
                         "imu.rate"};
  for (std::size_t i = 0; i < std::size(bad); ++i) {
    const std::string path = WriteScene("flight_bad", bad[i].first);
    const config::ConfigError e = SceneError(path);
    std::remove(path.c_str());
    EXPECT_EQ(e.key(), bad[i].second) << e.what();
    EXPECT_GT(e.line(), 0) << e.what();
    EXPECT_NE(std::string(e.what()).find(".test_flight_bad.yaml"), std::string::npos) << e.what();
    EXPECT_NE(e.rule().find(where[i]), std::string::npos) << e.what();
  }
}

TEST(ConfigSchema, SceneSectionsDumpParsesBack) {
  config::ExpectRoundTrip(TrialParamsSchema(), 100);
  config::ExpectRoundTrip(WindParamsSchema(), 100);
  config::ExpectRoundTrip(PrecLandParamsSchema(), 100);
  config::ExpectRoundTrip(PhysicsParamsSchema(), 100);
  config::ExpectRoundTrip(InitialParamsSchema(), 100);
  config::ExpectRoundTrip(LightingParamsSchema(), 100);
  config::ExpectRoundTrip(CameraSimParamsSchema(), 100);
  config::ExpectRoundTrip(FaultParamsSchema(), 300);
  config::ExpectRoundTrip(flight::SceneFlightConfigSchema(), 30);
}

TEST(ConfigSchema, VehicleSectionsDumpParsesBack) {
  config::ExpectRoundTrip(ImuParamsSchema(), 100);
  config::ExpectRoundTrip(BarometerParamsSchema(), 100);
  config::ExpectRoundTrip(AutopilotNoiseParamsSchema(), 100);
  config::ExpectRoundTrip(AutopilotParamsSchema(), 100);
  config::ExpectRoundTrip(GnssParamsSchema(), 100);
  config::ExpectRoundTrip(RotorParamsSchema(), 100);
  config::ExpectRoundTrip(LandingGearParamsSchema(), 100);
  config::ExpectRoundTrip(VehicleShapeParamsSchema(), 100);
  config::ExpectRoundTrip(VehicleParamsSchema(), 100);
}

// The whole scene file, top level included: paths to real assets (a path is not drawn), every
// section at random valid values.
TEST(ConfigSchema, SceneDumpParsesBack) {
  Scene start;
  const std::string assets = std::string(QL_SOURCE_DIR) + "/assets/";
  start.vehicle_path = assets + "vehicles/ux4001.yaml";
  start.camera_path = assets + "cameras/quickcam_messenger.yaml";
  start.board_path = assets + "boards/default.board";
  config::ExpectRoundTrip(SceneSchema(), 30, 1, start);
}

// A vehicle built in code meets the file's rules: VehicleSim checks it with the same table.
TEST(ConfigSchema, VehicleSimChecksTheVehicleTable) {
  VehicleParams v;
  v.rotors.omega_min = 500.0;
  v.rotors.omega_max = 400.0;
  try {
    VehicleSim sim(v, WorldParams{});
    ADD_FAILURE() << "accepted omega_max < omega_min";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("rotors.omega_max"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("greater than omega_min"), std::string::npos) << e.what();
  }
  v = VehicleParams{};
  v.p_B_C.z() = 0.01;
  EXPECT_THROW(VehicleSim(v, WorldParams{}), std::invalid_argument);
  v = VehicleParams{};
  v.gear.foot_radius = 0.04;
  v.gear.drop = 0.03;
  EXPECT_THROW(VehicleSim(v, WorldParams{}), std::invalid_argument);
}

TEST(ConfigSchema, InitialPositionIsRequired) {
  config::Map m(config::ParseYaml("velocity: [0, 0, 0]\n", "scene.yaml"), "scene.yaml", "initial");
  try {
    InitialParamsSchema().Parse(m);
    ADD_FAILURE();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.key(), "initial.position");
    EXPECT_EQ(e.rule(), "required key is missing");
  }
}

// The first error of a `faults:` section given as YAML text.
config::ConfigError FaultsError(const std::string& yaml) {
  config::Map m(config::ParseYaml(yaml, "scene.yaml"), "scene.yaml", "faults");
  try {
    FaultParamsSchema().Parse(m);
  } catch (const config::ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted " << yaml;
  return config::ConfigError("", 0, "", "");
}

TEST(FaultParams, RequiredKeysIntervalsAndSelectNameFileLineKey) {
  struct Case {
    const char* yaml;
    int line;
    const char* key;
    const char* rule;
  };
  const Case cases[] = {
      {"board_absent: false\nrotor_loss: {at: 3, fraction: 0.2}\n", 2, "faults.rotor_loss.rotor",
       "required key is missing"},
      {"imu_stop:\n  duration: 1\n", 2, "faults.imu_stop.at", "required key is missing"},
      {"board_hidden: [[1, 2], [4, 3]]\n", 1, "faults.board_hidden[1]", "must have t0 < t1"},
      {"board_hidden:\n  - [1, 2]\n  - [-1, 3]\n", 3, "faults.board_hidden[1][0]",
       "must be in [0, 1e+09]"},
      {"board_hidden: [[1, 2, 3]]\n", 1, "faults.board_hidden[0]", "must be an interval"},
      {"select: 9\n", 1, "faults.select", "must be in [0, 8]"},
      {"link_loss: {at: 1, duration: 2, rate: 3}\n", 1, "faults.link_loss.rate", "unknown key"},
  };

  for (const Case& c : cases) {
    const config::ConfigError e = FaultsError(c.yaml);
    EXPECT_EQ(e.file(), "scene.yaml") << e.what();
    EXPECT_EQ(e.line(), c.line) << e.what();
    EXPECT_EQ(e.key(), c.key) << e.what();
    EXPECT_EQ(e.rule().rfind(c.rule, 0), 0u) << e.what();
  }
}

TEST(FaultParams, SelectKeepsTheWrittenFaultsAndRemovesTheOthersInEffect) {
  const Scene s = LoadSampledScene(kScenes + "sweep_faults.yaml", 5).scene;
  const FaultParams& written = s.faults;
  ASSERT_NE(written.select, Fault::kAll);
  // Every fault as written (the dump needs them), one of them in effect.
  EXPECT_TRUE(written.gyro_bias_step && written.accel_spike && written.imu_stop &&
              written.attitude_jump && written.rotor_loss && written.camera_frozen &&
              written.frame_time_jump && written.link_loss);
  const FaultParams f = written.InEffect();
  const int given = int(bool(f.gyro_bias_step)) + bool(f.accel_spike) + bool(f.imu_stop) +
                    bool(f.attitude_jump) + bool(f.rotor_loss) + bool(f.camera_frozen) +
                    bool(f.frame_time_jump) + bool(f.link_loss);
  EXPECT_EQ(given, 1);
  const bool kept[] = {bool(f.gyro_bias_step),  bool(f.accel_spike), bool(f.imu_stop),
                       bool(f.attitude_jump),   bool(f.rotor_loss),  bool(f.camera_frozen),
                       bool(f.frame_time_jump), bool(f.link_loss)};
  EXPECT_TRUE(kept[static_cast<int>(written.select) - 1]);
  // The dump keeps select and every written fault: it parses back to the same struct.
  const std::string text = config::EmitYaml(FaultParamsSchema().Dump(written));
  config::Map m(config::ParseYaml(text, "dump.yaml"), "dump.yaml", "faults");
  EXPECT_TRUE(FaultParamsSchema().Equal(FaultParamsSchema().Parse(m), written)) << text;
}

}  // namespace
}  // namespace quadland::sim
