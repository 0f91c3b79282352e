#include "sim/randomize.h"

#include <cmath>
#include <cstdio>

#include "common/config.h"
#include "common/rng.h"

namespace quadland::sim {
namespace {

using config::ConfigError;
using config::LineOf;

std::uint64_t Fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (char c : s) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ull;
  }
  return h;
}

struct Segment {
  std::string key;
  std::optional<std::size_t> index;
};

// "a.b[2].c" -> {a}, {b,2}, {c}. Returns nullopt when malformed.
std::optional<std::vector<Segment>> SplitPath(const std::string& path) {
  std::vector<Segment> out;
  std::size_t i = 0;
  while (i <= path.size()) {
    std::size_t j = path.find('.', i);
    if (j == std::string::npos) j = path.size();
    std::string part = path.substr(i, j - i);
    if (part.empty()) return std::nullopt;
    Segment seg;
    const std::size_t br = part.find('[');
    if (br != std::string::npos) {
      if (part.back() != ']' || br == 0) return std::nullopt;
      const std::string digits = part.substr(br + 1, part.size() - br - 2);
      if (digits.empty() || digits.size() > 6 ||
          digits.find_first_not_of("0123456789") != std::string::npos) {
        return std::nullopt;
      }
      seg.index = std::stoul(digits);
      part = part.substr(0, br);
    }
    if (part.find_first_of("[] \t") != std::string::npos) return std::nullopt;
    seg.key = part;
    out.push_back(seg);
    i = j + 1;
  }
  return out;
}

std::string Number17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

double Pair(const YAML::Node& spec, const std::string& kind, int which, const std::string& file,
            const std::string& path) {
  const YAML::Node v = spec[kind];
  if (!v.IsSequence() || v.size() != 2) {
    throw ConfigError(file, LineOf(v), "randomize." + path, kind + " needs [a, b]");
  }
  double x = 0;
  try {
    x = v[which].as<double>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file, LineOf(v), "randomize." + path, kind + " bounds must be numbers");
  }
  if (!std::isfinite(x)) {
    throw ConfigError(file, LineOf(v), "randomize." + path, kind + " bounds must be finite");
  }
  return x;
}

// One draw: a number, or for a choice of words the word (and its index as the number).
struct Drawn {
  double value = 0.0;
  std::string word;
};

// Draws one value from the distribution `spec`; validates it fully even when rng is null.
Drawn Draw(const YAML::Node& spec, const std::string& file, const std::string& path, Rng* rng) {
  const std::string key = "randomize." + path;
  if (!spec.IsMap()) {
    throw ConfigError(file, LineOf(spec), key,
                      "must be a distribution such as {uniform: [lo, hi]}");
  }
  std::string kind;
  for (auto it = spec.begin(); it != spec.end(); ++it) {
    const std::string k = it->first.as<std::string>();
    if (k == "clip") continue;
    if (k != "uniform" && k != "normal" && k != "loguniform" && k != "choice" && k != "integer") {
      throw ConfigError(
          file, LineOf(it->first), key,
          "unknown distribution '" + k + "' (uniform, normal, loguniform, choice, integer)");
    }
    if (!kind.empty()) throw ConfigError(file, LineOf(spec), key, "give exactly one distribution");
    kind = k;
  }
  if (kind.empty()) throw ConfigError(file, LineOf(spec), key, "no distribution given");
  double v = 0.0;
  if (kind == "choice") {
    const YAML::Node c = spec["choice"];
    if (!c.IsSequence() || c.size() == 0 || c.size() > 10000) {
      throw ConfigError(file, LineOf(c), key, "choice needs a non-empty list of numbers or words");
    }
    // All numbers, or all words (the names of a choice key such as camera_sim.ground.type).
    std::vector<double> values;
    std::vector<std::string> words;
    for (const auto& e : c) {
      double x = 0;
      if (!e.IsScalar()) throw ConfigError(file, LineOf(e), key, "choice values must be scalars");
      if (YAML::convert<double>::decode(e, x)) {
        if (!std::isfinite(x))
          throw ConfigError(file, LineOf(e), key, "choice values must be finite");
        values.push_back(x);
      } else {
        words.push_back(e.as<std::string>());
      }
      if (!values.empty() && !words.empty()) {
        throw ConfigError(file, LineOf(e), key, "choice values must be all numbers or all words");
      }
    }
    const std::size_t n = values.size() + words.size();
    const std::size_t i =
        std::min(rng ? static_cast<std::size_t>(rng->Uniform() * n) : std::size_t{0}, n - 1);
    if (!words.empty()) return {static_cast<double>(i), words[i]};
    v = values[i];
  } else {
    const double a = Pair(spec, kind, 0, file, path);
    const double b = Pair(spec, kind, 1, file, path);
    if (kind == "uniform") {
      if (!(a <= b)) throw ConfigError(file, LineOf(spec), key, "uniform needs lo <= hi");
      v = rng ? rng->Uniform(a, b) : a;
    } else if (kind == "normal") {
      if (!(b >= 0)) throw ConfigError(file, LineOf(spec), key, "normal needs sigma >= 0");
      v = rng ? rng->Normal(a, b) : a;
    } else if (kind == "loguniform") {
      if (!(a > 0 && a <= b)) {
        throw ConfigError(file, LineOf(spec), key, "loguniform needs 0 < lo <= hi");
      }
      v = rng ? std::exp(rng->Uniform(std::log(a), std::log(b))) : a;
    } else {  // integer
      if (a != std::floor(a) || b != std::floor(b) || !(a <= b) || b - a > 1e9) {
        throw ConfigError(file, LineOf(spec), key, "integer needs whole numbers lo <= hi");
      }
      v = rng ? a + std::floor(rng->Uniform() * (b - a + 1.0)) : a;
      v = std::min(v, b);
    }
  }
  if (spec["clip"]) {
    const double lo = Pair(spec, "clip", 0, file, path);
    const double hi = Pair(spec, "clip", 1, file, path);
    if (!(lo <= hi)) throw ConfigError(file, LineOf(spec["clip"]), key, "clip needs lo <= hi");
    v = std::min(std::max(v, lo), hi);
  }
  return {v, ""};
}

// Writes v at path inside root, creating a missing final mapping key.
void Write(YAML::Node root, const std::vector<Segment>& segs, const Drawn& d,
           const std::string& file, int line, const std::string& path) {
  const std::string text = d.word.empty() ? Number17(d.value) : d.word;
  const std::string key = "randomize." + path;
  YAML::Node cur = root;
  for (std::size_t s = 0; s < segs.size(); ++s) {
    const Segment& seg = segs[s];
    const bool last = s + 1 == segs.size();
    if (!cur.IsMap()) {
      throw ConfigError(file, line, key, "'" + seg.key + "' is not inside a mapping of the scene");
    }
    YAML::Node next = cur[seg.key];
    if (seg.index) {
      if (!next.IsDefined() || !next.IsSequence() || *seg.index >= next.size()) {
        throw ConfigError(
            file, line, key,
            "'" + seg.key + "' is not a sequence with element " + std::to_string(*seg.index));
      }
      YAML::Node elem = next[*seg.index];
      next.reset(elem);  // reset, not operator=: assigning a Node writes through into the tree
    } else if (!next.IsDefined() || next.IsNull()) {
      if (last) {
        cur[seg.key] = text;
        return;
      }
      cur[seg.key] = YAML::Node(YAML::NodeType::Map);
      YAML::Node created = cur[seg.key];
      next.reset(created);
    }
    if (last) {
      if (!next.IsScalar()) {
        throw ConfigError(file, line, key, "the scene's value at this path is not a scalar");
      }
      next = text;  // writes the scalar into the tree
      return;
    }
    cur.reset(next);
  }
}

}  // namespace

SampledValues ApplyRandomization(YAML::Node root, const std::string& file,
                                 std::optional<std::uint64_t> seed) {
  SampledValues out;
  if (!root.IsMap() || !root["randomize"]) return out;
  const YAML::Node spec = root["randomize"];
  root.remove("randomize");
  if (spec.IsNull()) return out;
  if (!spec.IsMap()) {
    throw ConfigError(file, LineOf(spec), "randomize", "must map parameter paths to distributions");
  }
  for (auto it = spec.begin(); it != spec.end(); ++it) {
    const std::string path = it->first.as<std::string>();
    const int line = LineOf(it->first);
    const auto segs = SplitPath(path);
    if (!segs) {
      throw ConfigError(file, line, "randomize." + path,
                        "malformed path (use keys joined by '.', elements as key[i])");
    }
    if ((*segs)[0].key == "randomize" || (*segs)[0].key == "vehicle" ||
        (*segs)[0].key == "camera" || (*segs)[0].key == "board") {
      throw ConfigError(file, line, "randomize." + path, "this key cannot be randomised");
    }
    std::optional<Rng> rng;
    if (seed) rng.emplace(Mix64(*seed ^ Fnv1a(path)), Stream::kScene);
    const Drawn d = Draw(it->second, file, path, rng ? &*rng : nullptr);
    if (seed) {
      Write(root, *segs, d, file, line, path);
      out.emplace_back(path, d.value);
    }
  }
  return out;
}

SampledScene LoadSampledScene(const std::string& path, std::optional<std::uint64_t> seed) {
  YAML::Node root = config::LoadYamlNode(path);
  // The line of each randomize entry: a drawn value written where the scene had no section
  // has no line of its own, so its errors point at the entry.
  std::vector<std::pair<std::string, int>> entry_lines;
  if (root.IsMap() && root["randomize"] && root["randomize"].IsMap()) {
    for (const auto& e : root["randomize"]) {
      entry_lines.emplace_back(e.first.as<std::string>(), LineOf(e.first));
    }
  }
  SampledScene out;
  out.sampled = ApplyRandomization(root, path, seed);
  config::Map m(root, path, "");
  try {
    out.scene = ParseScene(m);
  } catch (const ConfigError& e) {
    if (e.line() > 0) throw;
    for (const auto& [entry, line] : entry_lines) {
      if (entry == e.key()) throw ConfigError(e.file(), line, e.key(), e.rule());
    }
    throw;
  }
  out.root = root;
  return out;
}

}  // namespace quadland::sim
