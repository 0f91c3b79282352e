#include "sim/randomize.h"

#include <gtest/gtest.h>

#include <fstream>

#include "common/config.h"

namespace quadland::sim {
namespace {

const std::string kScenes = std::string(QL_SOURCE_DIR) + "/scenes/";

// A copy of the default scene with a randomize section, written next to the original so that
// its relative asset paths still resolve.
std::string WriteScene(const std::string& name, const std::string& randomize) {
  std::ifstream in(kScenes + "landing.yaml");
  std::stringstream text;
  text << in.rdbuf() << "\n" << randomize;
  const std::string path = kScenes + ".test_" + name + ".yaml";
  std::ofstream(path) << text.str();
  return path;
}

TEST(Randomize, SameSeedSameDrawsOtherSeedOthers) {
  const std::string p = WriteScene("rand_ok",
                                   "randomize:\n"
                                   "  initial.position[0]: {uniform: [-0.5, 0.5]}\n"
                                   "  initial.position[2]: {uniform: [1.0, 2.5]}\n"
                                   "  initial.yaw: {uniform: [-3.0, 3.0]}\n"
                                   "  wind.mean[1]: {normal: [0.0, 0.5], clip: [-1, 1]}\n");
  const SampledScene a = LoadSampledScene(p, 7);
  const SampledScene b = LoadSampledScene(p, 7);
  const SampledScene c = LoadSampledScene(p, 8);
  ASSERT_EQ(a.sampled.size(), 4u);
  EXPECT_EQ(a.sampled, b.sampled);
  EXPECT_NE(a.sampled, c.sampled);
  EXPECT_DOUBLE_EQ(a.scene.initial.position.x(), a.sampled[0].second);
  EXPECT_DOUBLE_EQ(a.scene.initial.position.z(), a.sampled[1].second);
  EXPECT_DOUBLE_EQ(a.scene.initial.yaw, a.sampled[2].second);
  EXPECT_GE(a.scene.initial.position.z(), 1.0);
  EXPECT_LE(std::abs(a.scene.wind.mean_G.y()), 1.0);
  // Nominal load: the section is checked and dropped, written values stand.
  const SampledScene n = LoadSampledScene(p, std::nullopt);
  EXPECT_TRUE(n.sampled.empty());
  EXPECT_DOUBLE_EQ(n.scene.initial.position.z(), 1.0);
  std::remove(p.c_str());
}

TEST(Randomize, DrawOfOnePathIgnoresTheOthers) {
  const std::string p1 = WriteScene("rand_one", "randomize:\n  initial.yaw: {uniform: [-3, 3]}\n");
  const std::string p2 = WriteScene("rand_two",
                                    "randomize:\n  initial.position[0]: {uniform: [-1, 1]}\n"
                                    "  initial.yaw: {uniform: [-3, 3]}\n");
  EXPECT_DOUBLE_EQ(LoadSampledScene(p1, 3).scene.initial.yaw,
                   LoadSampledScene(p2, 3).scene.initial.yaw);
  std::remove(p1.c_str());
  std::remove(p2.c_str());
}

// A choice of words writes the drawn word (the key parses it) and records its index.
TEST(Randomize, AChoiceOfWordsWritesTheWord) {
  const std::string p =
      WriteScene("rand_words",
                 "randomize:\n"
                 "  camera_sim.ground.type: {choice: [grass, concrete, asphalt]}\n");
  const std::vector<GroundType> types = {GroundType::kGrass, GroundType::kConcrete,
                                         GroundType::kAsphalt};
  int seen[3] = {0, 0, 0};
  for (std::uint64_t seed = 1; seed <= 60; ++seed) {
    const SampledScene s = LoadSampledScene(p, seed);
    ASSERT_EQ(s.sampled.size(), 1u);
    const int i = static_cast<int>(s.sampled[0].second);
    ASSERT_TRUE(i >= 0 && i < 3) << i;
    ASSERT_TRUE(s.scene.camera_sim.has_value());
    EXPECT_EQ(s.scene.camera_sim->ground.type, types[i]) << seed;
    ++seen[i];
  }
  for (const int n : seen) EXPECT_GT(n, 5);
  std::remove(p.c_str());
}

TEST(Randomize, BadEntriesNameFileLineAndPath) {
  const std::vector<std::string> bad = {
      "  initial.yaw: {uniform: [1, 0]}\n",                // lo > hi
      "  initial.yaw: {gaussian: [0, 1]}\n",               // unknown distribution
      "  initial.yaw: 3\n",                                // not a distribution
      "  initial.position[7]: {uniform: [0, 1]}\n",        // index out of range
      "  initial..yaw: {uniform: [0, 1]}\n",               // malformed path
      "  initial.nonsense: {uniform: [0, 1]}\n",           // unknown key (strict parse)
      "  initial.yaw: {uniform: [-10, -9]}\n",             // drawn value out of the key's range
      "  initial.yaw: {normal: [0, -1]}\n",                // negative sigma
      "  vehicle: {uniform: [0, 1]}\n",                    // not randomisable
      "  camera_sim.ground.type: {choice: [grass, 1]}\n",  // numbers and words mixed
      "  camera_sim.ground.type: {choice: [moss]}\n",      // a word the key does not know
  };
  for (std::size_t i = 0; i < bad.size(); ++i) {
    const std::string p = WriteScene("rand_bad" + std::to_string(i), "randomize:\n" + bad[i]);
    try {
      LoadSampledScene(p, 1);
      ADD_FAILURE() << "accepted: " << bad[i];
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
      EXPECT_GT(e.line(), 0) << e.what();
    }
    std::remove(p.c_str());
  }
}

}  // namespace
}  // namespace quadland::sim
