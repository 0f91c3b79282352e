#include "common/schema.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

namespace quadland::config {

std::string AbsolutePath(const std::string& p) {
  return std::filesystem::absolute(p).lexically_normal().string();
}

namespace {

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t");
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

Interval::Bound ParseBound(const std::string& text, const std::string& whole) {
  const std::string t = Trim(text);
  Interval::Bound b;
  if (t == "pi" || t == "-pi") {
    b.value = t[0] == '-' ? -M_PI : M_PI;
  } else if (t == "inf" || t == "-inf") {
    b.value = t[0] == '-' ? -HUGE_VAL : HUGE_VAL;
  } else if (!t.empty() && (std::isalpha(static_cast<unsigned char>(t[0])) || t[0] == '_')) {
    b.key = t;
  } else {
    char* end = nullptr;
    b.value = std::strtod(t.c_str(), &end);
    if (t.empty() || *end != '\0') throw std::logic_error("bad interval '" + whole + "'");
  }
  return b;
}

}  // namespace

std::string FormatNumber(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  if (v == std::floor(v) && std::fabs(v) < 1e15) {
    std::snprintf(buf, sizeof buf, "%.0f", v);  // whole numbers without an exponent
    return buf;
  }
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

Interval Interval::Parse(const std::string& text) {
  const std::string t = Trim(text);
  const auto comma = t.find(',');
  if (t.size() < 5 || (t.front() != '(' && t.front() != '[') ||
      (t.back() != ')' && t.back() != ']') || comma == std::string::npos) {
    throw std::logic_error("bad interval '" + text + "'");
  }
  Interval iv;
  iv.text = t;
  iv.lo_open = t.front() == '(';
  iv.hi_open = t.back() == ')';
  iv.lo = ParseBound(t.substr(1, comma - 1), text);
  iv.hi = ParseBound(t.substr(comma + 1, t.size() - comma - 2), text);
  return iv;
}

std::string CheckText(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      if ((c < 0x20 && c != '\t') || c == 0x7f) return "must be text without control characters";
      ++i;
      continue;
    }
    // Lead byte: sequence length and the smallest code point it may encode (no overlongs).
    const int n = (c & 0xe0) == 0xc0 ? 2 : (c & 0xf0) == 0xe0 ? 3 : (c & 0xf8) == 0xf0 ? 4 : 0;
    if (n == 0 || i + n > s.size()) return "must be UTF-8 text";
    std::uint32_t cp = c & (0x7f >> n);
    for (int k = 1; k < n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      if ((b & 0xc0) != 0x80) return "must be UTF-8 text";
      cp = (cp << 6) | (b & 0x3f);
    }
    const std::uint32_t min_cp = n == 2 ? 0x80 : n == 3 ? 0x800 : 0x10000;
    if (cp < min_cp || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) {
      return "must be UTF-8 text";
    }
    i += n;
  }
  return "";
}

std::string CheckInRange(double v, const Range& r) {
  if (!std::isfinite(v)) return "must be a finite number, got " + FormatNumber(v);
  if (!r.Contains(v)) return "must be in " + r.Describe() + ", got " + FormatNumber(v);
  return "";
}

double SampleInRange(const Range& r, const std::function<double()>& u) {
  const double lo = std::max(r.min, -1e6), hi = std::min(r.max, 1e6);
  const double pick = u();
  if (pick < 0.05 && !r.min_open && std::isfinite(r.min)) return r.min;
  if (pick > 0.95 && !r.max_open && std::isfinite(r.max)) return r.max;
  for (int i = 0; i < 100; ++i) {
    const double v = lo + (hi - lo) * u();
    if (r.Contains(v)) return v;
  }
  return 0.5 * (lo + hi);
}

int SampleWholeInRange(const Range& r, const std::function<double()>& u) {
  double lo = std::ceil(std::max(r.min, -1e6)), hi = std::floor(std::min(r.max, 1e6));
  if (r.min_open && lo == r.min) lo += 1;
  if (r.max_open && hi == r.max) hi -= 1;
  return static_cast<int>(std::min(hi, lo + std::floor(u() * (hi - lo + 1))));
}

void WriteReferenceTable(std::ostream& os, const std::vector<ReferenceRow>& rows) {
  const auto cell = [](std::string s) {
    for (std::size_t p = 0; (p = s.find('|', p)) != std::string::npos; p += 2)
      s.replace(p, 1, "\\|");
    return s;
  };
  std::string section = "?";
  for (const ReferenceRow& r : rows) {
    const auto dot = r.key.rfind('.');
    const std::string prefix = dot == std::string::npos ? "" : r.key.substr(0, dot);
    if (prefix != section) {
      section = prefix;
      os << "\n### `" << (prefix.empty() ? "(top level)" : prefix) << "`\n\n"
         << "| key | unit | range | default | meaning |\n| --- | --- | --- | --- | --- |\n";
    }
    os << "| `" << r.key << "` | " << cell(r.unit) << " | " << cell(r.range) << " | "
       << cell(r.default_value) << " | " << cell(r.doc) << " |\n";
  }
}

std::string EmitYaml(const YAML::Node& node) {
  YAML::Emitter e;
  e << node;
  return std::string(e.c_str()) + "\n";
}

}  // namespace quadland::config
