// Scenes and the vehicle asset (issue 2): the shipped files load with the documented values; every
// malformed file of tests/sim/bad_input/ is a ConfigError naming the file and a line (must-show f;
// tests/app/bad_input_test.cpp checks the same files through the command line, exit 2).
#include "sim/scene.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace quadland::sim {
namespace {

const std::string kRoot = QL_SOURCE_DIR;

TEST(Scene, LandingSceneLoads) {
  const Scene s = LoadScene(kRoot + "/scenes/landing.yaml");
  EXPECT_DOUBLE_EQ(s.physics.rate, 1000.0);
  EXPECT_DOUBLE_EQ(s.physics.gravity, 9.81);
  EXPECT_DOUBLE_EQ(s.dock.height, 0.3);
  EXPECT_DOUBLE_EQ(s.dock.centre_x, 0.09);
  EXPECT_EQ(s.initial.position, Vec3(0, 0, 1));
  EXPECT_DOUBLE_EQ(s.vehicle.mass, 1.0);
  EXPECT_EQ(s.vehicle.inertia, Vec3(0.0105, 0.0105, 0.019));
  EXPECT_DOUBLE_EQ(s.vehicle.rotors.b, 8e-6);
  EXPECT_DOUBLE_EQ(s.vehicle.rotors.d, 2e-7);
  EXPECT_DOUBLE_EQ(s.vehicle.rotors.l, 0.2);
  EXPECT_DOUBLE_EQ(s.vehicle.rotors.omega_max, 900.0);
  EXPECT_DOUBLE_EQ(s.vehicle.rotors.motor_time_constant, 0.03);
  EXPECT_DOUBLE_EQ(s.vehicle.linear_drag, 0.1);
  EXPECT_DOUBLE_EQ(s.vehicle.gear.drop, 0.08);  // thesis 3.5.1
  EXPECT_LT(s.vehicle.p_B_C.z(), 0.0);
  // Asset paths resolve relative to the scene file.
  EXPECT_TRUE(std::filesystem::is_regular_file(s.vehicle_path));
  EXPECT_TRUE(std::filesystem::is_regular_file(s.camera_path));
  EXPECT_TRUE(std::filesystem::is_regular_file(s.board_path));
  EXPECT_NE(s.vehicle_path.find("assets/vehicles/ux4001.yaml"), std::string::npos);
}

TEST(Scene, HoverSceneLoadsWithWind) {
  const Scene s = LoadScene(kRoot + "/scenes/hover.yaml");
  EXPECT_EQ(s.wind.mean_G, Vec3(0.5, 0, 0));
  EXPECT_DOUBLE_EQ(s.wind.w20, 1.0);
}

std::vector<std::string> BadFiles() {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(kRoot + "/tests/sim/bad_input")) {
    out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Scene, EveryMalformedFileIsRejectedWithFileAndLine) {
  const std::vector<std::string> files = BadFiles();
  ASSERT_GE(files.size(), 15u);
  for (const std::string& f : files) {
    const std::string name = std::filesystem::path(f).filename().string();
    const bool is_vehicle = name.rfind("vehicle_", 0) == 0;
    try {
      if (is_vehicle) {
        LoadVehicle(f);
      } else {
        LoadScene(f);
      }
      ADD_FAILURE() << name << " was accepted";
    } catch (const config::ConfigError& e) {
      const std::string what = e.what();
      std::printf("%-36s %s\n", name.c_str(), what.substr(what.find(name)).c_str());
      // The message names the file that is wrong (the scene, or the asset it names) and a line.
      if (name == "scene_missing_asset.yaml") {
        EXPECT_NE(what.find("no_such_vehicle.yaml"), std::string::npos) << what;
      }
      EXPECT_NE(what.find(name), std::string::npos) << what;
      EXPECT_GE(e.line(), 1) << what;
      EXPECT_FALSE(e.rule().empty());
    } catch (const std::exception& e) {
      ADD_FAILURE() << name << ": not a ConfigError: " << e.what();
    }
  }
}

TEST(Scene, ErrorsPointAtTheOffendingLine) {
  const std::string dir = kRoot + "/tests/sim/bad_input/";
  struct Case {
    const char* file;
    int line;
    const char* key;
  } cases[] = {
      {"scene_unknown_key.yaml", 6, "gravity"},
      {"scene_wrong_type.yaml", 6, "duration"},
      {"scene_nan_gravity.yaml", 6, "physics.gravity"},
      {"scene_absurd_rate.yaml", 5, "physics.rate"},
      {"scene_inf_position.yaml", 5, "initial.position[2]"},
      {"scene_bad_landing_control.yaml", 5, "trial.landing_control"},
      {"scene_bad_precland_radius.yaml", 7, "precland.pld_hacc_rad"},
      {"scene_removed_precland_nav.yaml", 7, "precland.nav_vel_sigma"},
      {"scene_ground_image_missing.yaml", 9, "camera_sim.ground.image"},
      {"scene_ground_not_an_image.yaml", 7, "camera_sim.ground.image"},
      {"vehicle_negative_mass.yaml", 5, "mass"},
      {"vehicle_unknown_autopilot_key.yaml", 31, "autopilot.attitude_pk"},
  };
  for (const Case& c : cases) {
    try {
      if (std::string(c.file).rfind("vehicle_", 0) == 0) {
        LoadVehicle(dir + c.file);
      } else {
        LoadScene(dir + c.file);
      }
      ADD_FAILURE() << c.file << " accepted";
    } catch (const config::ConfigError& e) {
      EXPECT_EQ(e.line(), c.line) << e.what();
      EXPECT_EQ(e.key(), c.key) << e.what();
    }
  }
}

}  // namespace
}  // namespace quadland::sim
