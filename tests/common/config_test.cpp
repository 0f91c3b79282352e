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


// What yaml-cpp 0.7 would accept silently or mishandle is a ConfigError naming file, line and,
// where there is one, the key.
struct Rejected {
  const char* text;
  int line;
  const char* key;
  const char* rule;  // part of the message
};

TEST(ConfigParse, Yaml07DefectsAreClearErrors) {
  std::string deep_block;
  for (int i = 0; i < 80; ++i) deep_block += std::string(i, ' ') + "k" + std::to_string(i) + ":\n";
  deep_block += std::string(80, ' ') + "v: 1\n";
  const std::string deep_flow =
      "a:\n  b: " + std::string(3000, '[') + std::string(3000, ']') + "\n";
  const std::string deep_map = "a: " + [] {
    std::string s;
    for (int i = 0; i < 200; ++i) s += "{x: ";
    return s;
  }();
  const Rejected cases[] = {
      // A stray ',' ends the document early; yaml-cpp then yields empty documents for ever
      // (LoadAll never returns) and Load silently drops what follows.
      {",", 1, "", "content after the end of the YAML document"},
      {"\"a\",", 1, "", "content after the end of the YAML document"},
      {"- x: 1\n  y: 2\n\"z\",\n", 3, "", "content after the end of the YAML document"},
      {"a: 1\n---\nb: 2\n", 2, "", "one document"},
      // Explicit tags: the loaders read the text and would ignore the tag.
      {"a: 1\nb:\n  c: !!binary AAAA\n", 3, "b.c", "tags"},
      {"a: !!str 5\n", 1, "a", "tags"},
      {"a: [1, !x 2]\n", 1, "a[1]", "tags"},
      // Anchors and aliases: an alias can make a node hold itself.
      {"a: &x [*x]\n", 1, "a", "anchors"},
      {"a: 1\nb: *a\n", 2, "", "anchor"},
      {"a: 1\na: 2\n", 2, "a", "duplicate key"},
      {"? [1, 2]\n: 3\n", 1, "", "keys must be plain strings"},
      {deep_block.c_str(), 65, "k0.k1.k2", "nested deeper than 64"},
      {deep_flow.c_str(), 2, "a.b[0][0]", "nested deeper than 64"},
      {deep_map.c_str(), 1, "a.x.x", "nested deeper than 64"},
  };
  for (const Rejected& c : cases) {
    try {
      ParseYaml(c.text, "t.yaml");
      ADD_FAILURE() << "accepted: " << std::string(c.text).substr(0, 60);
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.file(), "t.yaml");
      EXPECT_EQ(e.line(), c.line) << e.what();
      EXPECT_EQ(e.key().substr(0, std::string(c.key).size()), c.key) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.rule), std::string::npos) << e.what();
    }
  }
}

TEST(ConfigParse, OrdinaryYamlStillParses) {
  const YAML::Node n = ParseYaml(
      "--- # one document\na: 'q'\nb: \"x\"\nc: [1, {d: 2}]\ne:\n  - f: |\n      text, [ ]\n"
      "g: it's\n...\n",
      "t.yaml");
  EXPECT_EQ(n["a"].Scalar(), "q");
  EXPECT_EQ(n["c"][1]["d"].Scalar(), "2");
  EXPECT_EQ(n["e"][0]["f"].Scalar(), "text, [ ]\n");
  EXPECT_EQ(n["g"].Scalar(), "it's");
}

}  // namespace
}  // namespace quadland::config
