// One field table per configuration struct: key, member, unit, range and a one-line doc, stated
// once (as PX4 states each parameter's metadata once; a visitor over the fields as Drake's
// Serialize). From the table come
//   Parse     the strict reading through config::Map (file:line:key errors, unknown keys);
//   Validate  the same ranges and rules for values set in code (std::invalid_argument);
//   Dump      YAML that parses back to the same struct;
//   Sample    random valid values (tests);
//   Reference the key reference (markdown).
// Defaults are the struct's member initialisers: absent keys keep the value the struct has, and
// the reference prints the default instance's values.
// A range is interval text, "(0, 0.5]", "[-pi, pi]", "[0, inf)"; a bound may name an earlier
// numeric field of the same table, "[cut_height, 2]".
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "common/config.h"

namespace quadland::config {

// The shortest decimal text that reads back (std::stod) to exactly v; "inf", "-inf", "nan".
std::string FormatNumber(double v);

// An interval whose bounds are numbers or keys of other fields.
struct Interval {
  struct Bound {
    double value = 0.0;
    std::string key;  // non-empty: the value of that field
  };
  std::string text;
  Bound lo, hi;
  bool lo_open = false, hi_open = false;

  // "(0, 0.5]", "[cut_height, 2]", "[-pi, pi]", "(0, inf)". Throws std::logic_error.
  static Interval Parse(const std::string& text);
};

// A broken range or rule: the dotted key (relative to the table) and what is wrong.
struct Problem {
  std::string key;
  std::string rule;
};

// Rows of the key reference: dotted key, unit, range, default, doc.
struct ReferenceRow {
  std::string key, unit, range, default_value, doc;
};
// The rows as a markdown table.
void WriteReferenceTable(std::ostream& os, const std::vector<ReferenceRow>& rows);

// "" when v is finite and in r, else the rule broken (shared by every Schema).
std::string CheckInRange(double v, const Range& r);
// "" when s is UTF-8 without control characters (tab allowed), else the rule it breaks: what a
// text key accepts, so that its dump parses back to the same string.
std::string CheckText(const std::string& s);
// p made absolute and normal (lexically), for dumps that must name the same file from anywhere.
std::string AbsolutePath(const std::string& p);
// Uniform in r (a closed bound drawn now and then; infinite bounds at +-1e6).
double SampleInRange(const Range& r, const std::function<double()>& u);
int SampleWholeInRange(const Range& r, const std::function<double()>& u);

template <class T>
class Schema {
 public:
  using Uniform = std::function<double()>;  // uniform in [0, 1)

  // name: the struct as validation messages call it ("landing params").
  explicit Schema(std::string name) : name_(std::move(name)) {}

  Schema& Number(const char* key, double T::*m, const char* unit, const char* range,
                 const char* doc) {
    Field f = Base(key, unit, range, doc);
    const Bounds b = f.bounds;
    f.number = [m](const T& t) { return t.*m; };
    f.parse = [m, key, b](Map& map, T& t) { t.*m = map.Number(key, t.*m, b.At(t)); };
    f.check = [m, b](const T& t) { return CheckInRange(t.*m, b.At(t)); };
    f.dump = [m](const T& t) { return YAML::Node(FormatNumber(t.*m)); };
    f.sample = [m, b](T& t, const Uniform& u) { t.*m = SampleInRange(b.At(t), u); };
    f.equal = [m](const T& a, const T& b) { return Same(a.*m, b.*m); };
    f.text = [m](const T& t) { return FormatNumber(t.*m); };
    return Add(std::move(f));
  }

  Schema& Integer(const char* key, int T::*m, const char* unit, const char* range,
                  const char* doc) {
    Field f = Base(key, unit, range, doc);
    const Bounds b = f.bounds;
    f.number = [m](const T& t) { return double(t.*m); };
    f.parse = [m, key, b](Map& map, T& t) { t.*m = map.Integer(key, t.*m, b.At(t)); };
    f.check = [m, b](const T& t) { return CheckInRange(t.*m, b.At(t)); };
    f.dump = [m](const T& t) { return YAML::Node(std::to_string(t.*m)); };
    f.sample = [m, b](T& t, const Uniform& u) { t.*m = SampleWholeInRange(b.At(t), u); };
    f.equal = [m](const T& a, const T& b) { return a.*m == b.*m; };
    f.text = [m](const T& t) { return std::to_string(t.*m); };
    return Add(std::move(f));
  }

  Schema& Flag(const char* key, bool T::*m, const char* doc) {
    Field f = Base(key, "", "", doc);
    f.range_text = "true, false";
    f.parse = [m, key](Map& map, T& t) { t.*m = map.Boolean(key, t.*m); };
    f.check = [](const T&) { return std::string(); };
    f.dump = [m](const T& t) { return YAML::Node(t.*m ? "true" : "false"); };
    f.sample = [m](T& t, const Uniform& u) { t.*m = u() < 0.5; };
    f.equal = [m](const T& a, const T& b) { return a.*m == b.*m; };
    f.text = [m](const T& t) { return std::string(t.*m ? "true" : "false"); };
    return Add(std::move(f));
  }

  // One of named values (an enum, or a std::string member with names == values).
  template <class E>
  Schema& Choice(const char* key, E T::*m, std::vector<std::pair<std::string, E>> names,
                 const char* doc) {
    Field f = Base(key, "", "", doc);
    std::vector<std::string> words;
    for (const auto& n : names) words.push_back(n.first);
    for (const auto& w : words) f.range_text += (f.range_text.empty() ? "" : ", ") + w;
    const auto name_of = [m, names](const T& t) {
      for (const auto& n : names) {
        if (n.second == t.*m) return n.first;
      }
      return std::string();
    };
    f.parse = [m, key, names, words, name_of](Map& map, T& t) {
      const std::string w = map.Choice(key, words, name_of(t));
      for (const auto& n : names) {
        if (n.first == w) t.*m = n.second;
      }
    };
    const std::string all = f.range_text;
    f.check = [name_of, all](const T& t) {
      return name_of(t).empty() ? "must be one of {" + all + "}" : std::string();
    };
    f.dump = [name_of](const T& t) { return YAML::Node(name_of(t)); };
    f.sample = [m, names](T& t, const Uniform& u) {
      t.*m = names[std::min(names.size() - 1, std::size_t(u() * names.size()))].second;
    };
    f.equal = [m](const T& a, const T& b) { return a.*m == b.*m; };
    f.text = name_of;
    return Add(std::move(f));
  }

  // A fixed-size Eigen vector member, [x, y(, z)]; range per element.
  template <class V>
  Schema& Vector(const char* key, V T::*m, const char* unit, const char* range, const char* doc) {
    std::vector<std::function<double&(T&)>> refs;
    for (int i = 0; i < V::RowsAtCompileTime; ++i) {
      refs.push_back([m, i](T& t) -> double& { return (t.*m)(i); });
    }
    return Numbers(key, std::move(refs), unit, range, doc);
  }

  // A fixed-size Eigen vector inside a member struct (`p_B_C` of a CameraMount member).
  template <class S, class V>
  Schema& Vector(const char* key, S T::*outer, V S::*inner, const char* unit, const char* range,
                 const char* doc) {
    std::vector<std::function<double&(T&)>> refs;
    for (int i = 0; i < V::RowsAtCompileTime; ++i) {
      refs.push_back([outer, inner, i](T& t) -> double& { return ((t.*outer).*inner)(i); });
    }
    return Numbers(key, std::move(refs), unit, range, doc);
  }

  // Scalar members written as one sequence: `target: [x, y]` for (target_x, target_y).
  Schema& Tuple(const char* key, std::vector<double T::*> members, const char* unit,
                const char* range, const char* doc) {
    std::vector<std::function<double&(T&)>> refs;
    for (auto m : members) refs.push_back([m](T& t) -> double& { return t.*m; });
    return Numbers(key, std::move(refs), unit, range, doc);
  }

  // A sequence of min_n..max_n numbers, each in range.
  Schema& List(const char* key, std::vector<double> T::*m, std::size_t min_n, std::size_t max_n,
               const char* unit, const char* range, const char* doc) {
    Field f = Base(key, unit, range, doc);
    const Bounds b = f.bounds;
    f.parse = [m, key, b, min_n, max_n](Map& map, T& t) {
      if (map.Take(key)) t.*m = map.NumberList(key, min_n, max_n, b.At(t));
    };
    f.check = [m, b, min_n, max_n](const T& t) {
      const std::vector<double>& v = t.*m;
      if (v.size() < min_n || v.size() > max_n) {
        return "must have " + std::to_string(min_n) + ".." + std::to_string(max_n) +
               " numbers, got " + std::to_string(v.size());
      }
      for (std::size_t i = 0; i < v.size(); ++i) {
        const std::string rule = CheckInRange(v[i], b.At(t));
        if (!rule.empty()) return "element " + std::to_string(i) + " " + rule;
      }
      return std::string();
    };
    f.dump = [m](const T& t) {
      YAML::Node s(YAML::NodeType::Sequence);
      for (double x : t.*m) s.push_back(FormatNumber(x));
      s.SetStyle(YAML::EmitterStyle::Flow);
      return s;
    };
    f.sample = [m, b, min_n, max_n](T& t, const Uniform& u) {
      const std::size_t n = std::min(max_n, min_n + std::size_t(u() * (max_n - min_n + 1)));
      (t.*m).resize(n);
      for (double& x : t.*m) x = SampleInRange(b.At(t), u);
    };
    f.equal = [m](const T& x, const T& y) {
      return std::equal((x.*m).begin(), (x.*m).end(), (y.*m).begin(), (y.*m).end(), Same);
    };
    f.text = [m](const T& t) {
      std::string s = "[";
      for (std::size_t i = 0; i < (t.*m).size(); ++i)
        s += (i ? ", " : "") + FormatNumber((t.*m)[i]);
      return s + "]";
    };
    return Add(std::move(f));
  }

  // A number that may be absent (std::nullopt: not given, not dumped).
  Schema& OptionalNumber(const char* key, std::optional<double> T::*m, const char* unit,
                         const char* range, const char* doc) {
    Field f = Base(key, unit, range, doc);
    const Bounds b = f.bounds;
    f.parse = [m, key, b](Map& map, T& t) {
      if (map.Take(key)) t.*m = map.Number(key, b.At(t));
    };
    f.check = [m, b](const T& t) { return t.*m ? CheckInRange(*(t.*m), b.At(t)) : std::string(); };
    f.given = [m](const T& t) { return (t.*m).has_value(); };
    f.dump = [m](const T& t) { return YAML::Node(FormatNumber(*(t.*m))); };
    f.sample = [m, b](T& t, const Uniform& u) {
      t.*m = std::nullopt;
      if (u() < 0.5) t.*m = SampleInRange(b.At(t), u);
    };
    f.equal = [m](const T& a, const T& b) {
      return (a.*m).has_value() == (b.*m).has_value() && (!(a.*m) || Same(*(a.*m), *(b.*m)));
    };
    f.text = [m](const T& t) { return t.*m ? FormatNumber(*(t.*m)) : std::string("absent"); };
    return Add(std::move(f));
  }

  // A list of at most max_n intervals [t0, t1] with t0 < t1, both in range.
  Schema& Intervals(const char* key, std::vector<std::pair<double, double>> T::*m,
                    std::size_t max_n, const char* unit, const char* range, const char* doc) {
    Field f = Base(key, unit, range, doc);
    const Bounds b = f.bounds;
    f.parse = [m, key, b, max_n](Map& map, T& t) {
      if (map.Take(key)) t.*m = map.Intervals(key, max_n, b.At(t));
    };
    f.check = [m, b, max_n](const T& t) {
      const auto& v = t.*m;
      if (v.size() > max_n) return "must have at most " + std::to_string(max_n) + " intervals";
      for (std::size_t i = 0; i < v.size(); ++i) {
        std::string rule = CheckInRange(v[i].first, b.At(t));
        if (rule.empty()) rule = CheckInRange(v[i].second, b.At(t));
        if (rule.empty() && !(v[i].first < v[i].second)) rule = "must have t0 < t1";
        if (!rule.empty()) return "interval " + std::to_string(i) + " " + rule;
      }
      return std::string();
    };
    f.dump = [m](const T& t) {
      YAML::Node s(YAML::NodeType::Sequence);
      for (const auto& iv : t.*m) {
        YAML::Node pair(YAML::NodeType::Sequence);
        pair.push_back(FormatNumber(iv.first));
        pair.push_back(FormatNumber(iv.second));
        pair.SetStyle(YAML::EmitterStyle::Flow);
        s.push_back(pair);
      }
      s.SetStyle(YAML::EmitterStyle::Flow);
      return s;
    };
    f.sample = [m, b, max_n](T& t, const Uniform& u) {
      (t.*m).resize(std::min<std::size_t>(max_n, std::size_t(u() * 4)));
      for (auto& iv : t.*m) {
        const double x = SampleInRange(b.At(t), u), y = SampleInRange(b.At(t), u);
        iv = {std::min(x, y), std::max(x, y)};
      }
    };
    f.equal = [m](const T& x, const T& y) {
      const auto same = [](const auto& a, const auto& b) {
        return Same(a.first, b.first) && Same(a.second, b.second);
      };
      return std::equal((x.*m).begin(), (x.*m).end(), (y.*m).begin(), (y.*m).end(), same);
    };
    f.text = [m](const T& t) {
      std::string s = "[";
      for (std::size_t i = 0; i < (t.*m).size(); ++i) {
        s += std::string(i ? ", " : "") + "[" + FormatNumber((t.*m)[i].first) + ", " +
             FormatNumber((t.*m)[i].second) + "]";
      }
      return s + "]";
    };
    return Add(std::move(f));
  }

  // An enum written as its number 0..count-1 (so that `randomize: {integer: [a, b]}` draws it).
  template <class E>
  Schema& Numbered(const char* key, E T::*m, int count, const char* doc) {
    const std::string range = "[0, " + std::to_string(count - 1) + "]";
    Field f = Base(key, "", range.c_str(), doc);
    const Bounds b = f.bounds;
    f.number = [m](const T& t) { return double(t.*m); };
    f.parse = [m, key, b](Map& map, T& t) {
      t.*m = static_cast<E>(map.Integer(key, static_cast<int>(t.*m), b.At(t)));
    };
    f.check = [m, b](const T& t) { return CheckInRange(static_cast<int>(t.*m), b.At(t)); };
    f.dump = [m](const T& t) { return YAML::Node(std::to_string(static_cast<int>(t.*m))); };
    f.sample = [m, b](T& t, const Uniform& u) {
      t.*m = static_cast<E>(SampleWholeInRange(b.At(t), u));
    };
    f.equal = [m](const T& a, const T& b) { return a.*m == b.*m; };
    f.text = [m](const T& t) { return std::to_string(static_cast<int>(t.*m)); };
    return Add(std::move(f));
  }

  // A nested table that may be absent (`key:` not given: std::nullopt, not dumped).
  template <class S>
  Schema& OptionalSection(const char* key, std::optional<S> T::*m, const Schema<S>& sub) {
    Field f;
    f.key = key;
    f.sub = [m, &sub, key](const T& t, const std::string& prefix, std::vector<ReferenceRow>* rows) {
      sub.Rows((t.*m).value_or(S{}), prefix + key + ".", rows);
    };
    f.parse = [m, &sub, key](Map& map, T& t) {
      if (auto s = map.OptionalSubMap(key)) {
        S v = (t.*m).value_or(S{});
        sub.Parse(*s, &v);
        t.*m = v;
      }
    };
    f.check_problem = [m, &sub, key](const T& t) {
      if (!(t.*m)) return Problem{};
      Problem p = sub.Check(*(t.*m));
      if (!p.key.empty()) p.key = std::string(key) + "." + p.key;
      return p;
    };
    f.given = [m](const T& t) { return (t.*m).has_value(); };
    f.dump = [m, &sub](const T& t) { return sub.Dump(*(t.*m)); };
    f.sample = [m, &sub](T& t, const Uniform& u) {
      t.*m = std::nullopt;
      if (u() < 0.5) t.*m = sub.Sample(u);
    };
    f.equal = [m, &sub](const T& a, const T& b) {
      return (a.*m).has_value() == (b.*m).has_value() && (!(a.*m) || sub.Equal(*(a.*m), *(b.*m)));
    };
    return Add(std::move(f));
  }

  // A string (not dumped when empty).
  Schema& Text(const char* key, std::string T::*m, const char* doc) {
    Field f = Base(key, "", "", doc);
    f.range_text = "text";
    f.parse = [m, key](Map& map, T& t) {
      t.*m = map.String(key, t.*m);
      if (const std::string rule = CheckText(t.*m); !rule.empty()) map.Fail(key, rule);
    };
    f.check = [m](const T& t) { return CheckText(t.*m); };
    f.given = [m](const T& t) { return !(t.*m).empty(); };
    f.dump = [m](const T& t) { return YAML::Node(t.*m); };
    f.sample = [m](T& t, const Uniform& u) {
      (t.*m).clear();
      for (int i = 0, n = int(u() * 12); i < n; ++i) t.*m += char('a' + int(u() * 26) % 26);
    };
    f.equal = [m](const T& a, const T& b) { return a.*m == b.*m; };
    f.text = [m](const T& t) { return t.*m; };
    return Add(std::move(f));
  }

  // A file path, relative to the file being read; parsed to the resolved path (the file must
  // exist), dumped as that path made absolute, so a dump read from anywhere names the same file.
  Schema& Path(const char* key, std::string T::*m, const char* doc) {
    Field f = Base(key, "", "", doc);
    f.range_text = "path";
    f.parse = [m, key](Map& map, T& t) {
      if (map.Has(key)) t.*m = map.Path(key);
    };
    f.check = [m](const T& t) {
      return (t.*m).empty() ? std::string("must name a file") : CheckText(t.*m);
    };
    f.dump = [m](const T& t) { return YAML::Node(AbsolutePath(t.*m)); };
    f.sample = [](T&, const Uniform&) {};  // a path is not drawn: it keeps the value it has
    f.equal = [m](const T& a, const T& b) { return a.*m == b.*m; };
    f.text = [m](const T& t) { return t.*m; };
    return Add(std::move(f));
  }

  // A file path that may be absent (empty: none, not dumped); given, as Path.
  Schema& OptionalPath(const char* key, std::string T::*m, const char* doc) {
    Path(key, m, doc);
    Field& f = fields_.back();
    f.check = [m](const T& t) { return (t.*m).empty() ? std::string() : CheckText(t.*m); };
    f.given = [m](const T& t) { return !(t.*m).empty(); };
    return *this;
  }

  // A whole number in [0, 2^64) that may be absent (a seed).
  Schema& OptionalUnsigned64(const char* key, std::optional<std::uint64_t> T::*m, const char* doc) {
    Field f = Base(key, "", "", doc);
    f.range_text = "[0, 2^64 - 1]";
    f.parse = [m, key](Map& map, T& t) {
      if (map.Has(key)) t.*m = map.Unsigned64(key, 0);
    };
    f.check = [](const T&) { return std::string(); };
    f.given = [m](const T& t) { return (t.*m).has_value(); };
    f.dump = [m](const T& t) { return YAML::Node(std::to_string(*(t.*m))); };
    f.sample = [m](T& t, const Uniform& u) {
      t.*m = std::nullopt;
      if (u() < 0.5)
        t.*m = std::uint64_t(u() * 4294967296.0) << 32 | std::uint64_t(u() * 4294967296.0);
    };
    f.equal = [m](const T& a, const T& b) { return a.*m == b.*m; };
    f.text = [m](const T& t) { return t.*m ? std::to_string(*(t.*m)) : std::string("absent"); };
    return Add(std::move(f));
  }

  // A required key with one accepted value (a format tag such as `distortion_model: plumb_bob`).
  Schema& Constant(const char* key, const char* value, const char* doc) {
    Field f = Base(key, "", "", doc);
    f.range_text = value;
    f.required = true;
    const std::string v = value;
    f.parse = [key, v](Map& map, T&) { map.Choice(key, {v}); };
    f.check = [](const T&) { return std::string(); };
    f.dump = [v](const T&) { return YAML::Node(v); };
    f.sample = [](T&, const Uniform&) {};
    f.equal = [](const T&, const T&) { return true; };
    f.text = [v](const T&) { return v; };
    return Add(std::move(f));
  }

  // One cell of a Matrix: a member, a fixed value the file must hold, or anything (not kept).
  struct Cell {
    std::function<double&(T&)> ref;  // empty: fixed or free
    double fixed = 0.0;
    bool free = false;
  };
  static Cell Member(double T::*m) {
    return {[m](T& t) -> double& { return t.*m; }};
  }
  template <std::size_t N>
  static Cell Element(std::array<double, N> T::*m, std::size_t i) {
    return {[m, i](T& t) -> double& { return (t.*m)[i]; }};
  }
  static Cell Fixed(double v) { return {nullptr, v}; }
  static Cell Free() { return {nullptr, 0.0, true}; }

  // A ROS/OpenCV matrix `key: {rows: R, cols: C, data: [row-major R*C numbers]}`, each number in
  // range; a fixed cell that differs fails with `form` (what the matrix must look like). A
  // matrix of free cells only is checked for shape, not kept and not dumped.
  Schema& Matrix(const char* key, int rows, int cols, std::vector<Cell> cells, const char* unit,
                 const char* range, const char* form, const char* doc) {
    Field f = Base(key, unit, range, doc);
    const Bounds b = f.bounds;
    const std::string shape = std::to_string(rows) + "x" + std::to_string(cols);
    const std::string form_rule = form;
    bool kept = false;
    for (const Cell& c : cells) kept = kept || bool(c.ref);
    f.parse = [=](Map& map, T& t) {
      auto sub = map.OptionalSubMap(key);
      if (!sub) return;
      const int r = sub->Integer("rows", Range::Closed(1, 16));
      const int c = sub->Integer("cols", Range::Closed(1, 16));
      if (r != rows || c != cols) {
        sub->Fail("rows", "must be a " + shape + " matrix, got " + std::to_string(r) + "x" +
                              std::to_string(c));
      }
      const std::vector<double> data = sub->Numbers("data", cells.size(), b.At(t));
      sub->Finish();
      for (std::size_t i = 0; i < cells.size(); ++i) {
        if (cells[i].ref) {
          cells[i].ref(t) = data[i];
        } else if (!cells[i].free && data[i] != cells[i].fixed) {
          map.Fail(key, "must be " + form_rule);
        }
      }
    };
    const auto get = [cells](const T& t, std::size_t i) {
      return cells[i].ref ? cells[i].ref(const_cast<T&>(t)) : cells[i].fixed;
    };
    f.check = [cells, b, get](const T& t) {
      for (std::size_t i = 0; i < cells.size(); ++i) {
        if (!cells[i].ref) continue;
        const std::string rule = CheckInRange(get(t, i), b.At(t));
        if (!rule.empty()) return "element " + std::to_string(i) + " " + rule;
      }
      return std::string();
    };
    f.given = [kept](const T&) { return kept; };
    f.dump = [rows, cols, cells, get](const T& t) {
      YAML::Node n(YAML::NodeType::Map);
      n["rows"] = std::to_string(rows);
      n["cols"] = std::to_string(cols);
      YAML::Node data(YAML::NodeType::Sequence);
      for (std::size_t i = 0; i < cells.size(); ++i) data.push_back(FormatNumber(get(t, i)));
      data.SetStyle(YAML::EmitterStyle::Flow);
      n["data"] = data;
      return n;
    };
    f.sample = [cells, b](T& t, const Uniform& u) {
      for (const Cell& c : cells) {
        if (c.ref) c.ref(t) = SampleInRange(b.At(t), u);
      }
    };
    f.equal = [cells, get](const T& x, const T& y) {
      for (std::size_t i = 0; i < cells.size(); ++i) {
        if (!Same(get(x, i), get(y, i))) return false;
      }
      return true;
    };
    f.text = [cells, get, kept](const T& t) {
      if (!kept) return std::string("any (shape checked)");
      std::string s = "[";
      for (std::size_t i = 0; i < cells.size(); ++i) s += (i ? ", " : "") + FormatNumber(get(t, i));
      return s + "]";
    };
    return Add(std::move(f));
  }

  // A nested table, `key: {...}`.
  template <class S>
  Schema& Section(const char* key, S T::*m, const Schema<S>& sub) {
    Field f;
    f.key = key;
    f.sub = [m, &sub, key](const T& t, const std::string& prefix, std::vector<ReferenceRow>* rows) {
      sub.Rows(t.*m, prefix + key + ".", rows);
    };
    f.parse = [m, &sub, key](Map& map, T& t) {
      if (auto s = map.OptionalSubMap(key)) sub.Parse(*s, &(t.*m));
    };
    f.check_problem = [m, &sub, key](const T& t) {
      Problem p = sub.Check(t.*m);
      if (!p.key.empty()) p.key = std::string(key) + "." + p.key;
      return p;
    };
    f.dump = [m, &sub](const T& t) { return sub.Dump(t.*m); };
    f.sample = [m, &sub](T& t, const Uniform& u) { sub.Sample(u, &(t.*m)); };
    f.equal = [m, &sub](const T& a, const T& b) { return sub.Equal(a.*m, b.*m); };
    return Add(std::move(f));
  }

  // A nested key whose fields are members of T itself (`camera_mount: {position}` for a
  // member of the vehicle): sub is a table over T.
  Schema& Group(const char* key, const Schema<T>& sub) {
    Field f;
    f.key = key;
    f.sub = [&sub, key](const T& t, const std::string& prefix, std::vector<ReferenceRow>* rows) {
      sub.Rows(t, prefix + key + ".", rows);
    };
    f.parse = [&sub, key](Map& map, T& t) {
      if (auto s = map.OptionalSubMap(key)) sub.Parse(*s, &t);
    };
    f.check_problem = [&sub, key](const T& t) {
      Problem p = sub.Check(t);
      if (!p.key.empty()) p.key = std::string(key) + "." + p.key;
      return p;
    };
    f.dump = [&sub](const T& t) { return sub.Dump(t); };
    f.sample = [&sub](T& t, const Uniform& u) { sub.SampleFields(u, &t); };
    f.equal = [&sub](const T& a, const T& b) { return sub.Equal(a, b); };
    return Add(std::move(f));
  }

  // The fields added last, count of them, are given together or not at all; *flag records
  // which (false: they keep their values, are not checked and not dumped).
  Schema& Together(bool T::*flag, int count) {
    for (std::size_t i = fields_.size() - count; i < fields_.size(); ++i) fields_[i].present = flag;
    return *this;
  }

  // A rule over several fields: returns "" when it holds, else what is wrong; blamed on the
  // first of keys present in the file (else the first).
  Schema& Rule(std::vector<std::string> keys, std::function<std::string(const T&)> rule) {
    rules_.push_back({std::move(keys), std::move(rule)});
    return *this;
  }

  // The field added last must be given (no default).
  Schema& Required() {
    fields_.back().required = true;
    return *this;
  }

  // A key no longer read: its presence is an error saying why.
  Schema& Removed(const char* key, const char* why) {
    removed_.emplace_back(key, why);
    return *this;
  }

  // Reads m into *out (absent keys keep its values) and calls m.Finish(). Throws ConfigError.
  void Parse(Map& m, T* out) const {
    for (const auto& r : removed_) {
      if (m.Has(r.first)) m.Fail(r.first, r.second);
    }
    for (const Field& f : fields_) {
      if (f.present) {
        bool any = false;
        for (const Field& g : fields_) any = any || (g.present == f.present && m.Has(g.key));
        if (!any) continue;
        if (!m.Has(f.key)) m.Fail(f.key, "required key is missing (given with the others)");
        out->*f.present = true;
      }
      if (f.required && !m.Has(f.key)) m.Fail(f.key, "required key is missing");
      f.parse(m, *out);
    }
    for (const auto& r : rules_) {
      const std::string broken = r.rule(*out);
      if (broken.empty()) continue;
      std::string blamed = r.keys.front();
      for (const auto& k : r.keys) {
        if (m.Has(k)) {
          blamed = k;
          break;
        }
      }
      m.Fail(blamed, broken);
    }
    m.Finish();
  }
  T Parse(Map& m) const {
    T t;
    Parse(m, &t);
    return t;
  }

  // The first broken range or rule (key empty: none).
  Problem Check(const T& t) const {
    for (const Field& f : fields_) {
      if (f.present && !(t.*f.present)) continue;
      if (f.check_problem) {
        Problem p = f.check_problem(t);
        if (!p.key.empty()) return p;
      } else if (std::string rule = f.check(t); !rule.empty()) {
        return {f.key, rule};
      }
    }
    for (const auto& r : rules_) {
      if (std::string broken = r.rule(t); !broken.empty()) return {r.keys.front(), broken};
    }
    return {};
  }
  // Throws std::invalid_argument "NAME: key 'K': RULE" for the first broken range or rule.
  void Validate(const T& t) const {
    const Problem p = Check(t);
    if (!p.key.empty()) throw std::invalid_argument(name_ + ": key '" + p.key + "': " + p.rule);
  }

  YAML::Node Dump(const T& t) const {
    YAML::Node n(YAML::NodeType::Map);
    for (const Field& f : fields_) {
      if ((!f.present || t.*f.present) && (!f.given || f.given(t))) n[f.key] = f.dump(t);
    }
    return n;
  }

  bool Equal(const T& a, const T& b) const {
    for (const Field& f : fields_) {
      if (f.present && a.*f.present != b.*f.present) return false;
      if (f.present && !(a.*f.present)) continue;
      if (!f.equal(a, b)) return false;
    }
    return true;
  }

  // Random valid values (every field drawn in its range, rules met by redrawing) over *t.
  void Sample(const Uniform& u, T* t) const {
    for (int attempt = 0; attempt < 100000; ++attempt) {
      T c = *t;
      SampleFields(u, &c);
      if (Check(c).key.empty()) {
        *t = c;
        return;
      }
    }
    throw std::logic_error(name_ + ": no random values meet the rules");
  }
  T Sample(const Uniform& u) const {
    T t;
    Sample(u, &t);
    return t;
  }
  // The key reference of this table and its sections (defaults: the values of `defaults`).
  void Rows(const T& defaults, const std::string& prefix, std::vector<ReferenceRow>* rows) const {
    for (const Field& f : fields_) {
      if (f.sub) continue;
      rows->push_back({prefix + f.key, f.unit, f.range_text,
                       f.required                            ? "required"
                       : f.present && !(defaults.*f.present) ? "absent"
                                                             : f.text(defaults),
                       f.doc});
    }
    for (const Field& f : fields_) {
      if (f.sub) f.sub(defaults, prefix, rows);
    }
  }

  const std::string& name() const { return name_; }
  // The interval text of a field (std::logic_error if there is none).
  const std::string& RangeText(const std::string& key) const { return Find(key).range_text; }

 private:
  void SampleFields(const Uniform& u, T* t) const {
    bool* last_flag = nullptr;
    for (const Field& f : fields_) {
      if (f.present) {
        bool* flag = &(t->*f.present);
        if (flag != last_flag) *flag = u() < 0.5;
        last_flag = flag;
        if (!*flag) continue;
      }
      f.sample(*t, u);
    }
  }

  // An interval whose named bounds read earlier fields of the struct.
  struct Bounds {
    Interval interval;
    std::function<double(const T&)> lo, hi;
    Range At(const T& t) const {
      Range r{interval.lo.value, interval.hi.value, interval.lo_open, interval.hi_open};
      if (lo) r.min = lo(t);
      if (hi) r.max = hi(t);
      return r;
    }
  };
  struct Field {
    std::string key, unit, doc, range_text;
    Bounds bounds;
    bool T::*present = nullptr;
    bool required = false;
    std::function<double(const T&)> number;  // numeric fields: bounds may name them
    std::function<void(Map&, T&)> parse;
    std::function<std::string(const T&)> check;
    std::function<Problem(const T&)> check_problem;  // sections
    std::function<bool(const T&)> given;  // optional members: false when absent (not dumped)
    std::function<YAML::Node(const T&)> dump;
    std::function<void(T&, const Uniform&)> sample;
    std::function<bool(const T&, const T&)> equal;
    std::function<std::string(const T&)> text;
    std::function<void(const T&, const std::string&, std::vector<ReferenceRow>*)> sub;
  };
  struct RuleEntry {
    std::vector<std::string> keys;
    std::function<std::string(const T&)> rule;
  };

  Field Base(const char* key, const char* unit, const char* range, const char* doc) const {
    Field f;
    f.key = key;
    f.unit = unit;
    f.doc = doc;
    if (range[0] == '\0') return f;
    f.range_text = range;
    f.bounds.interval = Interval::Parse(range);
    const auto ref = [&](const std::string& k) -> std::function<double(const T&)> {
      if (k.empty()) return nullptr;
      if (!Find(k).number) {
        throw std::logic_error(name_ + "." + key + ": bound '" + k + "' is not a numeric field");
      }
      return Find(k).number;
    };
    f.bounds.lo = ref(f.bounds.interval.lo.key);
    f.bounds.hi = ref(f.bounds.interval.hi.key);
    return f;
  }

  Schema& Add(Field f) {
    for (const Field& g : fields_) {
      if (g.key == f.key) throw std::logic_error(name_ + ": key '" + f.key + "' twice");
    }
    fields_.push_back(std::move(f));
    return *this;
  }

  const Field& Find(const std::string& key) const {
    for (const Field& f : fields_) {
      if (f.key == key) return f;
    }
    throw std::logic_error(name_ + ": no key '" + key + "'");
  }

  Schema& Numbers(const char* key, std::vector<std::function<double&(T&)>> refs, const char* unit,
                  const char* range, const char* doc) {
    Field f = Base(key, unit, range, doc);
    const Bounds b = f.bounds;
    const auto get = [refs](const T& t, std::size_t i) { return refs[i](const_cast<T&>(t)); };
    const std::size_t n = refs.size();
    f.parse = [refs, key, b, n](Map& map, T& t) {
      if (!map.Take(key)) return;
      const auto v = map.Numbers(key, n, b.At(t));
      for (std::size_t i = 0; i < n; ++i) refs[i](t) = v[i];
    };
    f.check = [get, b, n](const T& t) {
      for (std::size_t i = 0; i < n; ++i) {
        const std::string rule = CheckInRange(get(t, i), b.At(t));
        if (!rule.empty()) return "element " + std::to_string(i) + " " + rule;
      }
      return std::string();
    };
    f.dump = [get, n](const T& t) {
      YAML::Node s(YAML::NodeType::Sequence);
      for (std::size_t i = 0; i < n; ++i) s.push_back(FormatNumber(get(t, i)));
      s.SetStyle(YAML::EmitterStyle::Flow);
      return s;
    };
    f.sample = [refs, b](T& t, const Uniform& u) {
      for (const auto& r : refs) r(t) = SampleInRange(b.At(t), u);
    };
    f.equal = [get, n](const T& x, const T& y) {
      for (std::size_t i = 0; i < n; ++i) {
        if (!Same(get(x, i), get(y, i))) return false;
      }
      return true;
    };
    f.text = [get, n](const T& t) {
      std::string s = "[";
      for (std::size_t i = 0; i < n; ++i) s += (i ? ", " : "") + FormatNumber(get(t, i));
      return s + "]";
    };
    return Add(std::move(f));
  }

  static bool Same(double a, double b) { return a == b || (a != a && b != b); }

  std::string name_;
  std::vector<Field> fields_;
  std::vector<RuleEntry> rules_;
  std::vector<std::pair<std::string, std::string>> removed_;
};

// YAML text of a dump (17 significant digits at most, flow-style vectors).
std::string EmitYaml(const YAML::Node& node);

}  // namespace quadland::config
