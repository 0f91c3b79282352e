// Strict YAML configuration reading shared by every quadland loader.
//
// Contract: every value a loader takes goes through a config::Map, which
//  - rejects keys the loader never asked for (typos are errors, not silent defaults),
//  - rejects missing required keys, wrong types, non-finite numbers and values out of range,
//  - names the file, the 1-based line, the dotted key and the rule broken in every error.
// Loaders catch nothing: a ConfigError reaches the command line, which prints what() and
// exits 2. No file access happens here except in LoadYamlFile().
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <limits>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace quadland::config {

// A configuration error: "FILE:LINE: key 'a.b': RULE", or "FILE:LINE:COLUMN: ..." for text
// tables. line and column are 0 when unknown.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, int line, std::string key, std::string rule);
  ConfigError(std::string file, int line, int column, std::string key, std::string rule);
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  int column() const { return column_; }
  const std::string& key() const { return key_; }
  const std::string& rule() const { return rule_; }

 private:
  std::string file_;
  int line_;
  int column_ = 0;
  std::string key_;
  std::string rule_;
};

// A closed/open numeric interval. Every number read states one.
struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;
  bool max_open = false;

  static Range Any() { return {}; }
  // (0, max]
  static Range Positive(double max = 1e9) { return {0.0, max, true, false}; }
  // [0, max]
  static Range NonNegative(double max = 1e9) { return {0.0, max, false, false}; }
  // [lo, hi]
  static Range Closed(double lo, double hi) { return {lo, hi, false, false}; }
  bool Contains(double v) const;
  std::string Describe() const;
};

// One YAML mapping being read. Keys taken are recorded; Finish() rejects the others.
class Map {
 public:
  // node must be a mapping (checked); file is the path shown in errors; prefix the dotted key
  // of this map ("" at the root).
  Map(YAML::Node node, std::string file, std::string prefix);

  bool Has(const std::string& key) const;
  // Marks the key taken (a null value is then not an unknown key) and returns Has(key).
  bool Take(const std::string& key);

  double Number(const std::string& key, Range range);
  double Number(const std::string& key, double default_value, Range range);
  int Integer(const std::string& key, Range range);
  int Integer(const std::string& key, int default_value, Range range);
  std::uint64_t Unsigned64(const std::string& key, std::uint64_t default_value);
  bool Boolean(const std::string& key);
  bool Boolean(const std::string& key, bool default_value);
  std::string String(const std::string& key);
  std::string String(const std::string& key, const std::string& default_value);
  // One of the given words.
  std::string Choice(const std::string& key, const std::vector<std::string>& choices);
  std::string Choice(const std::string& key, const std::vector<std::string>& choices,
                     const std::string& default_value);
  // A sequence of exactly n numbers, each in range.
  std::vector<double> Numbers(const std::string& key, std::size_t n, Range range);
  // A sequence of any length (min_n..max_n) of numbers, each in range.
  std::vector<double> NumberList(const std::string& key, std::size_t min_n, std::size_t max_n,
                                 Range range);
  // A sequence of at most max_n intervals [t0, t1], t0 < t1, both in range.
  std::vector<std::pair<double, double>> Intervals(const std::string& key, std::size_t max_n,
                                                   Range range);
  Eigen::Vector3d Vec3(const std::string& key, Range range);
  Eigen::Vector3d Vec3(const std::string& key, const Eigen::Vector3d& default_value, Range range);

  // A path, resolved relative to the directory of this map's file; the file must exist.
  std::string Path(const std::string& key);

  // Nested mappings. SubMap requires the key; OptionalSubMap returns nullopt when absent.
  Map SubMap(const std::string& key);
  std::optional<Map> OptionalSubMap(const std::string& key);

  // Raw access for loaders with their own forms (distributions, lists of maps). Marks the key
  // taken. Throws if missing.
  YAML::Node Raw(const std::string& key);

  // Throws ConfigError for the first key present in the file but never taken.
  void Finish() const;

  // Error helpers for loaders with their own rules.
  [[noreturn]] void Fail(const std::string& key, const std::string& rule) const;
  [[noreturn]] void FailAt(const YAML::Node& node, const std::string& key,
                           const std::string& rule) const;

  const std::string& file() const { return file_; }
  const std::string& prefix() const { return prefix_; }
  int line() const;  // 1-based line of this mapping, 0 if unknown
  std::string FullKey(const std::string& key) const;

 private:
  YAML::Node Get(const std::string& key);  // required; marks taken
  double ToNumber(const YAML::Node& n, const std::string& key, Range range) const;

  YAML::Node node_;
  std::string file_;
  std::string prefix_;
  std::shared_ptr<std::set<std::string>> taken_;
};

// 1-based line of a node, 0 when yaml-cpp has no mark for it.
int LineOf(const YAML::Node& node);

// Parses YAML text (`file` names it in errors). Errors are ConfigErrors with the line and, where
// there is one, the dotted key: empty, syntax, NUL bytes, over 16 MiB, nested deeper than 64,
// more than one document (or content after it), anchors/aliases, explicit tags (!!binary, ...),
// duplicate keys, keys that are not scalars.
YAML::Node ParseYaml(const std::string& text, const std::string& file);
// Reads and parses a YAML file whose root must be a mapping. Errors (unreadable, ParseYaml's,
// not a mapping) are ConfigErrors naming the file and line.
Map LoadYamlFile(const std::string& path);
// The same checks, returning the root node (a mapping or not) for loaders that rewrite it.
YAML::Node LoadYamlNode(const std::string& path);

// Resolves `relative` against the directory containing `base_file` (absolute paths pass).
std::string ResolveRelative(const std::string& base_file, const std::string& relative);

}  // namespace quadland::config
