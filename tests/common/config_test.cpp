#include "common/config.h"

#include <gtest/gtest.h>

#include <cmath>

namespace quadland::config {
namespace {

Map FromText(const std::string& text) { return Map(YAML::Load(text), "test.yaml", ""); }

TEST(ConfigMap, ReadsValuesAndRejectsUnknownKeys) {
  Map m = FromText("a: 1.5\nb: [1, 2, 3]\ntypo: 2\n");
  EXPECT_DOUBLE_EQ(m.Number("a", Range::Positive()), 1.5);
  EXPECT_EQ(m.Vec3("b", Range::Any()), Eigen::Vector3d(1, 2, 3));
  try {
    m.Finish();
    FAIL() << "unknown key accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_EQ(e.key(), "typo");
    EXPECT_NE(std::string(e.what()).find("test.yaml:3"), std::string::npos);
  }
}

TEST(ConfigMap, MissingKeyNamesParentLine) {
  Map root = FromText("x: 1\nsub:\n  y: 2\n");
  root.Number("x", Range::Any());
  Map sub = root.SubMap("sub");
  try {
    sub.Number("z", Range::Any());
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "sub.z");
    EXPECT_EQ(e.line(), 3);
  }
}

TEST(ConfigMap, RejectsBadNumbers) {
  for (const char* text : {"a: .nan", "a: .inf", "a: -1", "a: abc", "a: [1]", "a: 1e400"}) {
    Map m = FromText(text);
    EXPECT_THROW(m.Number("a", Range::Positive()), ConfigError) << text;
  }
  Map m = FromText("a: 2.5");
  EXPECT_THROW(m.Integer("a", Range::Any()), ConfigError);
}

TEST(ConfigMap, DefaultsApplyOnlyWhenAbsent) {
  Map m = FromText("a: 3");
  EXPECT_DOUBLE_EQ(m.Number("a", 1.0, Range::Any()), 3.0);
  EXPECT_DOUBLE_EQ(m.Number("b", 1.0, Range::Any()), 1.0);
  EXPECT_NO_THROW(m.Finish());
}

TEST(ConfigLoad, EmptyAndSyntaxErrorsNameTheFile) {
  const std::string dir = ::testing::TempDir();
  auto write = [&](const std::string& name, const std::string& text) {
    const std::string p = dir + "/" + name;
    FILE* f = std::fopen(p.c_str(), "w");
    std::fputs(text.c_str(), f);
    std::fclose(f);
    return p;
  };
  EXPECT_THROW(LoadYamlFile(write("empty.yaml", "")), ConfigError);
  try {
    LoadYamlFile(write("bad.yaml", "a: 1\nb: [1, 2\nc: 3\n"));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_GT(e.line(), 0);
    EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos);
  }
  EXPECT_THROW(LoadYamlFile(write("list.yaml", "- 1\n- 2\n")), ConfigError);
  EXPECT_THROW(LoadYamlFile(dir + "/does_not_exist.yaml"), ConfigError);
  std::string deep;
  for (int i = 0; i < 5000; ++i) deep += "[";
  EXPECT_THROW(LoadYamlFile(write("deep.yaml", deep)), ConfigError);
}

}  // namespace
}  // namespace quadland::config
