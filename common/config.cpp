#include "common/config.h"

#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/eventhandler.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace quadland::config {
namespace {

std::string Format(const std::string& file, int line, int column, const std::string& key,
                   const std::string& rule) {
  std::ostringstream os;
  os << file;
  if (line > 0) os << ":" << line;
  if (line > 0 && column > 0) os << ":" << column;
  os << ": ";
  if (!key.empty()) os << "key '" << key << "': ";
  os << rule;
  return os.str();
}

std::string Shown(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a sequence";
  if (n.IsMap()) return "a mapping";
  return "null";
}

}  // namespace

ConfigError::ConfigError(std::string file, int line, std::string key, std::string rule)
    : ConfigError(std::move(file), line, 0, std::move(key), std::move(rule)) {}

ConfigError::ConfigError(std::string file, int line, int column, std::string key, std::string rule)
    : std::runtime_error(Format(file, line, column, key, rule)),
      file_(std::move(file)),
      line_(line),
      column_(column),
      key_(std::move(key)),
      rule_(std::move(rule)) {}

bool Range::Contains(double v) const {
  if (min_open ? !(v > min) : !(v >= min)) return false;
  if (max_open ? !(v < max) : !(v <= max)) return false;
  return true;
}

std::string Range::Describe() const {
  std::ostringstream os;
  os << (min_open ? "(" : "[") << min << ", " << max << (max_open ? ")" : "]");
  return os.str();
}

int LineOf(const YAML::Node& node) {
  if (!node.IsDefined()) return 0;
  const YAML::Mark m = node.Mark();
  return m.is_null() ? 0 : m.line + 1;
}

Map::Map(YAML::Node node, std::string file, std::string prefix)
    : node_(std::move(node)),
      file_(std::move(file)),
      prefix_(std::move(prefix)),
      taken_(std::make_shared<std::set<std::string>>()) {
  if (!node_.IsMap()) {
    throw ConfigError(file_, LineOf(node_), prefix_,
                      "must be a mapping of key: value, got " + Shown(node_));
  }
}

std::string Map::FullKey(const std::string& key) const {
  return prefix_.empty() ? key : prefix_ + "." + key;
}

int Map::line() const { return LineOf(node_); }

bool Map::Has(const std::string& key) const {
  const YAML::Node n = node_[key];
  return n.IsDefined() && !n.IsNull();
}

bool Map::Take(const std::string& key) {
  taken_->insert(key);
  return Has(key);
}

void Map::Fail(const std::string& key, const std::string& rule) const {
  const YAML::Node n = node_[key];
  throw ConfigError(file_, n.IsDefined() ? LineOf(n) : line(), FullKey(key), rule);
}

void Map::FailAt(const YAML::Node& node, const std::string& key, const std::string& rule) const {
  throw ConfigError(file_, LineOf(node) > 0 ? LineOf(node) : line(), FullKey(key), rule);
}

YAML::Node Map::Get(const std::string& key) {
  taken_->insert(key);
  const YAML::Node n = node_[key];
  if (!n.IsDefined() || n.IsNull()) {
    throw ConfigError(file_, line(), FullKey(key), "required key is missing");
  }
  return n;
}

YAML::Node Map::Raw(const std::string& key) { return Get(key); }

double Map::ToNumber(const YAML::Node& n, const std::string& key, Range range) const {
  if (!n.IsScalar()) FailAt(n, key, "must be a number, got " + Shown(n));
  double v = 0.0;
  const std::string& s = n.Scalar();
  try {
    std::size_t used = 0;
    v = std::stod(s, &used);
    if (used != s.size()) throw std::invalid_argument(s);
  } catch (const std::exception&) {
    FailAt(n, key, "must be a number, got " + Shown(n));
  }
  if (!std::isfinite(v)) FailAt(n, key, "must be a finite number, got " + Shown(n));
  if (!range.Contains(v)) {
    FailAt(n, key, "must be in " + range.Describe() + ", got " + Shown(n));
  }
  return v;
}

double Map::Number(const std::string& key, Range range) { return ToNumber(Get(key), key, range); }

double Map::Number(const std::string& key, double default_value, Range range) {
  taken_->insert(key);
  if (!Has(key)) return default_value;
  return ToNumber(node_[key], key, range);
}

int Map::Integer(const std::string& key, Range range) {
  const YAML::Node n = Get(key);
  const double v = ToNumber(n, key, range);
  if (v != std::floor(v) || std::fabs(v) > 2e9) {
    FailAt(n, key, "must be a whole number, got " + Shown(n));
  }
  return static_cast<int>(v);
}

int Map::Integer(const std::string& key, int default_value, Range range) {
  taken_->insert(key);
  if (!Has(key)) return default_value;
  return Integer(key, range);
}

std::uint64_t Map::Unsigned64(const std::string& key, std::uint64_t default_value) {
  taken_->insert(key);
  if (!Has(key)) return default_value;
  const YAML::Node n = node_[key];
  if (!n.IsScalar()) FailAt(n, key, "must be a whole number >= 0, got " + Shown(n));
  const std::string& s = n.Scalar();
  if (s.empty() || s.size() > 20 || s.find_first_not_of("0123456789") != std::string::npos) {
    FailAt(n, key, "must be a whole number >= 0, got " + Shown(n));
  }
  try {
    return std::stoull(s);
  } catch (const std::exception&) {
    FailAt(n, key, "must be a whole number below 2^64, got " + Shown(n));
  }
}

bool Map::Boolean(const std::string& key) {
  const YAML::Node n = Get(key);
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) {
    FailAt(n, key, "must be true or false, got " + Shown(n));
  }
  return v;
}

bool Map::Boolean(const std::string& key, bool default_value) {
  taken_->insert(key);
  if (!Has(key)) return default_value;
  return Boolean(key);
}

std::string Map::String(const std::string& key) {
  const YAML::Node n = Get(key);
  if (!n.IsScalar()) FailAt(n, key, "must be a string, got " + Shown(n));
  return n.Scalar();
}

std::string Map::String(const std::string& key, const std::string& default_value) {
  taken_->insert(key);
  if (!Has(key)) return default_value;
  return String(key);
}

std::string Map::Choice(const std::string& key, const std::vector<std::string>& choices) {
  const std::string v = String(key);
  for (const auto& c : choices) {
    if (c == v) return v;
  }
  std::string all;
  for (const auto& c : choices) all += (all.empty() ? "" : ", ") + c;
  Fail(key, "must be one of {" + all + "}, got '" + v + "'");
}

std::string Map::Choice(const std::string& key, const std::vector<std::string>& choices,
                        const std::string& default_value) {
  taken_->insert(key);
  if (!Has(key)) return default_value;
  return Choice(key, choices);
}

std::vector<double> Map::NumberList(const std::string& key, std::size_t min_n, std::size_t max_n,
                                    Range range) {
  const YAML::Node n = Get(key);
  if (!n.IsSequence()) FailAt(n, key, "must be a sequence of numbers, got " + Shown(n));
  if (n.size() < min_n || n.size() > max_n) {
    FailAt(n, key,
           "must have " +
               (min_n == max_n ? std::to_string(min_n)
                               : std::to_string(min_n) + ".." + std::to_string(max_n)) +
               " numbers, got " + std::to_string(n.size()));
  }
  std::vector<double> out;
  out.reserve(n.size());
  for (std::size_t i = 0; i < n.size(); ++i) {
    out.push_back(ToNumber(n[i], key + "[" + std::to_string(i) + "]", range));
  }
  return out;
}

std::vector<double> Map::Numbers(const std::string& key, std::size_t count, Range range) {
  return NumberList(key, count, count, range);
}

std::vector<std::pair<double, double>> Map::Intervals(const std::string& key, std::size_t max_n,
                                                      Range range) {
  const YAML::Node n = Get(key);
  if (!n.IsSequence() || n.size() > max_n) {
    FailAt(n, key,
           "must be a list of at most " + std::to_string(max_n) + " intervals [t0, t1], got " +
               Shown(n));
  }
  std::vector<std::pair<double, double>> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const YAML::Node iv = n[i];
    const std::string at = key + "[" + std::to_string(i) + "]";
    if (!iv.IsSequence() || iv.size() != 2) {
      FailAt(iv, at, "must be an interval [t0, t1], got " + Shown(iv));
    }
    const double t0 = ToNumber(iv[0], at + "[0]", range);
    const double t1 = ToNumber(iv[1], at + "[1]", range);
    if (!(t0 < t1)) FailAt(iv, at, "must have t0 < t1, got " + Shown(iv));
    out.emplace_back(t0, t1);
  }
  return out;
}

Eigen::Vector3d Map::Vec3(const std::string& key, Range range) {
  const auto v = Numbers(key, 3, range);
  return {v[0], v[1], v[2]};
}

Eigen::Vector3d Map::Vec3(const std::string& key, const Eigen::Vector3d& default_value,
                          Range range) {
  taken_->insert(key);
  if (!Has(key)) return default_value;
  return Vec3(key, range);
}

std::string Map::Path(const std::string& key) {
  const std::string rel = String(key);
  if (rel.empty()) Fail(key, "must name a file, got an empty string");
  const std::string resolved = ResolveRelative(file_, rel);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(resolved, ec)) {
    Fail(key, "file '" + resolved + "' does not exist or is not a regular file");
  }
  return resolved;
}

Map Map::SubMap(const std::string& key) {
  const YAML::Node n = Get(key);
  if (!n.IsMap()) FailAt(n, key, "must be a mapping, got " + Shown(n));
  return Map(n, file_, FullKey(key));
}

std::optional<Map> Map::OptionalSubMap(const std::string& key) {
  taken_->insert(key);
  if (!Has(key)) return std::nullopt;
  return SubMap(key);
}

void Map::Finish() const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const YAML::Node k = it->first;
    const std::string name = k.IsScalar() ? k.Scalar() : "?";
    if (!k.IsScalar()) {
      throw ConfigError(file_, LineOf(k), FullKey(name), "keys must be plain strings");
    }
    if (!taken_->count(name)) {
      // A key inserted by scene randomisation has no mark: point at this mapping instead.
      throw ConfigError(file_, LineOf(k) > 0 ? LineOf(k) : line(), FullKey(name), "unknown key");
    }
  }
}

std::string ResolveRelative(const std::string& base_file, const std::string& relative) {
  namespace fs = std::filesystem;
  const fs::path rel(relative);
  if (rel.is_absolute()) return rel.lexically_normal().string();
  return (fs::path(base_file).parent_path() / rel).lexically_normal().string();
}

namespace {

// First pass over the parser's events: rejects what yaml-cpp 0.7 accepts silently or handles
// badly (content after the first document, as in a stray ","; anchors and aliases, which can
// make a node contain itself; explicit tags such as !!binary, which the loaders would ignore;
// duplicate keys; non-scalar keys; nesting deeper than kMaxDepth), naming the dotted key.
class YamlChecker : public YAML::EventHandler {
 public:
  static constexpr int kMaxDepth = 64;

  explicit YamlChecker(const std::string& file) : file_(file) {}

  void OnDocumentStart(const YAML::Mark& mark) override {
    start_line_ = mark.is_null() ? 0 : mark.line + 1;
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t anchor) override {
    Node(mark, "", anchor, nullptr);
  }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override {
    Fail(mark, Path(), "aliases (*name) are not supported: write the value out");
  }
  void OnScalar(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor,
                const std::string& value) override {
    Node(mark, tag, anchor, &value);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor,
                       YAML::EmitterStyle::value) override {
    Open(mark, tag, anchor, false);
  }
  void OnSequenceEnd() override { Close(); }
  void OnMapStart(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor,
                  YAML::EmitterStyle::value) override {
    Open(mark, tag, anchor, true);
  }
  void OnMapEnd() override { Close(); }
  void OnAnchor(const YAML::Mark& mark, const std::string&) override { AnchorError(mark); }

 private:
  struct Frame {
    bool map = false;
    bool want_key = true;   // map: the next node is a key
    std::string key;        // map: the current key
    std::size_t index = 0;  // sequence: the current element
    std::set<std::string> keys;
  };

  [[noreturn]] void Fail(const YAML::Mark& mark, const std::string& key,
                         const std::string& rule) const {
    throw ConfigError(file_, mark.is_null() ? 0 : mark.line + 1, key, rule);
  }
  [[noreturn]] void AnchorError(const YAML::Mark& mark) const {
    Fail(mark, Path(), "anchors (&name) are not supported: write the value out");
  }

  // Dotted key of the node being read ("a.b[2]").
  std::string Path() const {
    std::string p;
    for (const Frame& f : stack_) {
      if (f.map) {
        if (f.want_key) break;
        p += (p.empty() ? "" : ".") + f.key;
      } else {
        p += "[" + std::to_string(f.index) + "]";
      }
    }
    return p;
  }

  void CheckProperties(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor) {
    if (anchor != YAML::NullAnchor) AnchorError(mark);
    if (!tag.empty() && tag != "?" && tag != "!") {
      Fail(mark, Path(), "YAML tags (" + tag + ") are not supported: write a plain value");
    }
  }

  // A scalar or null (value == nullptr) node.
  void Node(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor,
            const std::string* value) {
    CheckProperties(mark, tag, anchor);
    if (!stack_.empty() && stack_.back().map && stack_.back().want_key) {
      Frame& f = stack_.back();
      if (value == nullptr) Fail(mark, Path(), "keys must be plain strings, got null");
      if (!f.keys.insert(*value).second) {
        f.key = *value;
        f.want_key = false;
        Fail(mark, Path(), "duplicate key");
      }
      f.key = *value;
      f.want_key = false;
      return;
    }
    Advance();
  }

  void Open(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor, bool map) {
    CheckProperties(mark, tag, anchor);
    if (!stack_.empty() && stack_.back().map && stack_.back().want_key) {
      Fail(mark, Path(),
           "keys must be plain strings, got a " + std::string(map ? "mapping" : "sequence"));
    }
    if (static_cast<int>(stack_.size()) >= kMaxDepth) {
      Fail(mark, Path(), "nested deeper than " + std::to_string(kMaxDepth) + " levels");
    }
    stack_.push_back(Frame{map, true, "", 0, {}});
  }

  void Close() {
    stack_.pop_back();
    Advance();
  }

  // The current node of the innermost collection is complete.
  void Advance() {
    if (stack_.empty()) return;
    Frame& f = stack_.back();
    if (f.map) {
      f.want_key = true;
    } else {
      ++f.index;
    }
  }

  const std::string& file_;
  std::vector<Frame> stack_;
  int start_line_ = 0;

 public:
  int start_line() const { return start_line_; }
};

}  // namespace

YAML::Node ParseYaml(const std::string& text, const std::string& file) {
  if (text.size() > (16u << 20)) throw ConfigError(file, 0, "", "file larger than 16 MiB");
  if (const std::size_t nul = text.find('\0'); nul != std::string::npos) {
    const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + nul, '\n'));
    throw ConfigError(file, line, "", "binary data (NUL byte) in a YAML file");
  }
  const auto syntax = [&](const YAML::Exception& e) {
    const int line = e.mark.is_null() ? 0 : e.mark.line + 1;
    // yaml-cpp 0.7 reports its own recursion limit as "bad file".
    const std::string msg =
        dynamic_cast<const YAML::DeepRecursion*>(&e) != nullptr ? "nested too deeply" : e.msg;
    return ConfigError(file, line, "", "YAML syntax error: " + msg);
  };
  try {
    std::istringstream in(text);
    YAML::Parser parser(in);
    YamlChecker checker(file);
    if (!parser.HandleNextDocument(checker)) {
      throw ConfigError(file, 1, "", "file is empty: expected a mapping of key: value");
    }
    // yaml-cpp ends the first document early at some stray characters (a "," at the top
    // level) and would yield empty documents for ever; one document is all a config has.
    YamlChecker rest(file);
    if (parser.HandleNextDocument(rest)) {
      throw ConfigError(file, rest.start_line(), "",
                        "content after the end of the YAML document (a stray ',', ']' or "
                        "'---'?): a config file holds one document");
    }
  } catch (const YAML::Exception& e) {
    throw syntax(e);
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw syntax(e);
  }
  if (!root.IsDefined() || root.IsNull()) {
    throw ConfigError(file, 1, "", "file is empty: expected a mapping of key: value");
  }
  return root;
}

YAML::Node LoadYamlNode(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, 0, "", "cannot open file");
  std::ostringstream buf;
  buf << in.rdbuf();
  return ParseYaml(buf.str(), path);
}

Map LoadYamlFile(const std::string& path) { return Map(LoadYamlNode(path), path, ""); }

}  // namespace quadland::config
