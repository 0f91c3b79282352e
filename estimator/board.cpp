#include "estimator/board.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <type_traits>

#include "common/config.h"
#include "common/schema.h"

namespace quadland::estimator {
namespace {

using config::ConfigError;

// A cursor over the text right of '=' on one board line. Errors name the file, the line, the
// 1-based column of the text at fault and the row's key.
class LineScanner {
 public:
  // column: the 1-based column of text[0] in the file's line.
  LineScanner(const std::string& text, const std::string& file, int line, int column,
              std::string key)
      : s_(text), file_(file), line_(line), column_(column), key_(std::move(key)) {}

  void SkipSpace() {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\t')) ++pos_;
    token_ = pos_;
  }
  bool AtEnd() {
    SkipSpace();
    return pos_ >= s_.size();
  }
  void Expect(char c, const std::string& what) {
    SkipSpace();
    if (pos_ >= s_.size() || s_[pos_] != c) Fail("expected " + what);
    ++pos_;
  }
  // A decimal number (strtod syntax, no hex, no inf/nan words) in range.
  double Number(const std::string& what, const std::string& label, const config::Range& range,
                const std::string& unit) {
    SkipSpace();
    const std::size_t start = pos_;
    while (pos_ < s_.size() &&
           (std::isdigit(static_cast<unsigned char>(s_[pos_])) || s_[pos_] == '.' ||
            s_[pos_] == '-' || s_[pos_] == '+' || s_[pos_] == 'e' || s_[pos_] == 'E')) {
      ++pos_;
    }
    const std::string tok = s_.substr(start, pos_ - start);
    double v = 0.0;
    std::size_t used = 0;
    try {
      v = std::stod(tok, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (tok.empty() || used != tok.size()) {
      Fail("expected " + what + ", got '" + Rest(start) + "'");
    }
    if (!std::isfinite(v)) Fail(what + " must be finite, got '" + tok + "'");
    if (!range.Contains(v)) {
      Fail(label + " must be in " + range.Describe() + " " + unit + ", got " + tok);
    }
    return v;
  }
  // At the token last started.
  [[noreturn]] void Fail(const std::string& rule) const {
    throw ConfigError(file_, line_, column_ + static_cast<int>(token_), key_, rule);
  }

 private:
  std::string Rest(std::size_t from) const {
    std::string r = s_.substr(from, 20);
    return r.empty() ? "end of line" : r;
  }
  const std::string& s_;
  const std::string& file_;
  int line_;
  int column_;
  std::string key_;
  std::size_t pos_ = 0;
  std::size_t token_ = 0;
};

// The columns of one kind of board row (the text right of `key =`): each a number or a centre
// (x,y,z), with its unit, range and doc, stated once. They drive the parser, the range checks of
// values set in code, the dump and the key reference.
template <class T>
class RowSchema {
 public:
  explicit RowSchema(std::string row) : row_(std::move(row)) {}

  // A number; `before` (if any) is the literal that precedes it, as in `0.297 x 0.210`.
  RowSchema& Number(const char* name, double T::*m, const char* unit, const char* range,
                    const char* what, const char* label, const char* doc, char before = 0,
                    const char* before_what = "") {
    Column c = Base(name, unit, range, doc);
    const config::Range r = c.range;
    const std::string u = unit, w = what, l = label, bw = before_what;
    c.parse = [=](LineScanner& sc, T& t) {
      if (before) sc.Expect(before, bw);
      t.*m = sc.Number(w, l, r, u);
    };
    c.dump = [m, before](const T& t) {
      return std::string(before ? std::string(" ") + before + " " : " ") +
             config::FormatNumber(t.*m);
    };
    c.check = [m, r, l, u](const T& t) { return Ranged(t.*m, r, l, u); };
    return Add(std::move(c));
  }

  // A centre `(x,y,z)`; optional: it may be left out at the end of the row.
  template <class V>
  RowSchema& Centre(const char* name, V T::*m, const char* unit, const char* range,
                    const char* doc) {
    constexpr bool kOptional = !std::is_same_v<V, Vec3>;
    Column c = Base(name, unit, range, doc);
    c.optional = kOptional;
    const config::Range r = c.range;
    const std::string u = unit;
    c.parse = [m, r, u](LineScanner& sc, T& t) {
      sc.Expect('(', "'(' starting the centre (x,y,z) [m]");
      Vec3 p;
      for (int i = 0; i < 3; ++i) {
        p[i] = sc.Number("a coordinate [m]", "coordinate", r, u);
        if (i < 2) sc.Expect(',', "',' between the coordinates x,y,z");
      }
      sc.Expect(')', "')' closing the centre (x,y,z)");
      t.*m = p;
    };
    const auto get = [m](const T& t) -> const Vec3* {
      if constexpr (kOptional) {
        return (t.*m) ? &*(t.*m) : nullptr;
      } else {
        return &(t.*m);
      }
    };
    c.dump = [get](const T& t) {
      const Vec3* p = get(t);
      if (!p) return std::string();
      return " (" + config::FormatNumber(p->x()) + "," + config::FormatNumber(p->y()) + "," +
             config::FormatNumber(p->z()) + ")";
    };
    c.check = [get, r, u](const T& t) {
      const Vec3* p = get(t);
      for (int i = 0; p && i < 3; ++i) {
        const std::string rule = Ranged((*p)[i], r, "coordinate", u);
        if (!rule.empty()) return rule;
      }
      return std::string();
    };
    return Add(std::move(c));
  }

  // The columns in order; an optional last column may be absent. Nothing may follow.
  void Parse(LineScanner& sc, T* t) const {
    for (const Column& c : columns_) {
      if (c.optional && sc.AtEnd()) break;
      c.parse(sc, *t);
    }
    if (!sc.AtEnd()) sc.Fail("unexpected text after the " + row_);
  }
  // The text right of '=' (leading space included).
  std::string Dump(const T& t) const {
    std::string s;
    for (const Column& c : columns_) s += c.dump(t);
    return s;
  }
  // "" or the first column out of its range: "COLUMN: RULE".
  std::string Check(const T& t) const {
    for (const Column& c : columns_) {
      if (const std::string rule = c.check(t); !rule.empty()) return c.name + ": " + rule;
    }
    return "";
  }
  void Rows(std::vector<config::ReferenceRow>* rows) const {
    for (const Column& c : columns_) {
      rows->push_back(
          {row_ + "." + c.name, c.unit, c.range_text, c.optional ? "absent" : "required", c.doc});
    }
  }

 private:
  struct Column {
    std::string name, unit, range_text, doc;
    config::Range range;
    bool optional = false;
    std::function<void(LineScanner&, T&)> parse;
    std::function<std::string(const T&)> dump;
    std::function<std::string(const T&)> check;
  };

  static std::string Ranged(double v, const config::Range& r, const std::string& label,
                            const std::string& unit) {
    if (std::isfinite(v) && r.Contains(v)) return "";
    return label + " must be in " + r.Describe() + " " + unit + ", got " + config::FormatNumber(v);
  }

  Column Base(const char* name, const char* unit, const char* range, const char* doc) const {
    Column c;
    c.name = name;
    c.unit = unit;
    c.doc = doc;
    c.range_text = range;
    const config::Interval iv = config::Interval::Parse(range);
    c.range = {iv.lo.value, iv.hi.value, iv.lo_open, iv.hi_open};
    return c;
  }
  RowSchema& Add(Column c) {
    columns_.push_back(std::move(c));
    return *this;
  }

  std::string row_;
  std::vector<Column> columns_;
};

// `id = size [(x,y,z)]`: a marker (the id left of '=' is read by ParseBoard).
const RowSchema<BoardMarker>& MarkerRow() {
  static const RowSchema<BoardMarker> row = [] {
    RowSchema<BoardMarker> r("marker");
    r.Number("size", &BoardMarker::size, "m", "(0, 2]", "the marker size [m]", "size",
             "side of the black square (outer edge of the border)");
    r.Centre("centre", &BoardMarker::p_G, "m", "[-1000, 1000]",
             "centre in G, (x,y,z); absent: detectable only, not part of the board pose");
    return r;
  }();
  return row;
}

// `sheet = extent_x x extent_y (x,y,z)`: the printed sheet.
const RowSchema<BoardSheet>& SheetRow() {
  static const RowSchema<BoardSheet> row = [] {
    RowSchema<BoardSheet> r("sheet");
    r.Number("extent_x", &BoardSheet::extent_x, "m", "(0, 10]", "the sheet extent along X_G [m]",
             "sheet extents", "extent along X_G");
    r.Number("extent_y", &BoardSheet::extent_y, "m", "(0, 10]", "the sheet extent along Y_G [m]",
             "sheet extents", "extent along Y_G", 'x',
             "'x' between the sheet extents (e.g. 0.297 x 0.210)");
    r.Centre("centre", &BoardSheet::centre_G, "m", "[-1000, 1000]", "centre in G, (x,y,z)");
    return r;
  }();
  return row;
}

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

// Smallest white gap between two black squares [m]: half a cell of the larger marker. The
// renderer draws each marker with a white quiet zone of a quarter cell, so this leaves room.
double QuietGap(const BoardMarker& a, const BoardMarker& b, int cells) {
  return 0.5 * std::max(a.size, b.size) / cells;
}

// The largest id of any dictionary: longer id text is a syntax error, not a range error.
int MaxAnyId() {
  int n = 0;
  for (const MarkerDictionary& d : MarkerDictionaries()) n = std::max(n, d.size);
  return n - 1;
}

void ParseDictionaryLine(const std::string& rhs, const std::string& file, int line_no,
                         Board* board) {
  if (board->dictionary_line > 0) {
    throw ConfigError(
        file, line_no, 1, "dictionary",
        "dictionary given twice (first on line " + std::to_string(board->dictionary_line) + ")");
  }
  const std::string name = Trim(rhs);
  const MarkerDictionary* d = FindMarkerDictionary(name);
  if (d == nullptr) {
    std::string known;
    for (const MarkerDictionary& k : MarkerDictionaries())
      known += (known.empty() ? "" : ", ") + k.name;
    throw ConfigError(file, line_no, 1, "dictionary",
                      "unknown dictionary '" + name + "' (OpenCV 4.6 names: " + known + ")");
  }
  board->dictionary = *d;
  board->dictionary_line = line_no;
}

}  // namespace

const std::vector<MarkerDictionary>& MarkerDictionaries() {
  // OpenCV 4.6 aruco/dictionary.hpp PREDEFINED_DICTIONARY_NAME, with each dictionary's
  // markerSize and marker count (tests/estimator/board_test.cpp checks them against OpenCV).
  static const std::vector<MarkerDictionary> kAll = {
      {"DICT_4X4_50", 0, 4, 50},
      {"DICT_4X4_100", 1, 4, 100},
      {"DICT_4X4_250", 2, 4, 250},
      {"DICT_4X4_1000", 3, 4, 1000},
      {"DICT_5X5_50", 4, 5, 50},
      {"DICT_5X5_100", 5, 5, 100},
      {"DICT_5X5_250", 6, 5, 250},
      {"DICT_5X5_1000", 7, 5, 1000},
      {"DICT_6X6_50", 8, 6, 50},
      {"DICT_6X6_100", 9, 6, 100},
      {"DICT_6X6_250", 10, 6, 250},
      {"DICT_6X6_1000", 11, 6, 1000},
      {"DICT_7X7_50", 12, 7, 50},
      {"DICT_7X7_100", 13, 7, 100},
      {"DICT_7X7_250", 14, 7, 250},
      {"DICT_7X7_1000", 15, 7, 1000},
      {"DICT_ARUCO_ORIGINAL", 16, 5, 1024},
      {"DICT_APRILTAG_16h5", 17, 4, 30},
      {"DICT_APRILTAG_25h9", 18, 5, 35},
      {"DICT_APRILTAG_36h10", 19, 6, 2320},
      {"DICT_APRILTAG_36h11", 20, 6, 587},
  };
  return kAll;
}

const MarkerDictionary* FindMarkerDictionary(const std::string& name) {
  for (const MarkerDictionary& d : MarkerDictionaries()) {
    if (d.name == name) return &d;
  }
  return nullptr;
}

const MarkerDictionary& DefaultMarkerDictionary() {
  static const MarkerDictionary& kDefault = *FindMarkerDictionary("DICT_ARUCO_ORIGINAL");
  return kDefault;
}

std::array<Vec3, 4> BoardMarker::CornersG() const {
  const Vec3 c = *p_G;
  const double h = 0.5 * size;
  return {c + Vec3(h, h, 0), c + Vec3(h, -h, 0), c + Vec3(-h, -h, 0), c + Vec3(-h, h, 0)};
}

const BoardMarker* Board::Find(int id) const {
  for (const auto& m : markers) {
    if (m.id == id) return &m;
  }
  return nullptr;
}

namespace {

// The sheet of a file without a `sheet` row: the bounding box of the positioned markers grown by
// one cell of the largest marker, at least 10 mm.
void DeriveSheet(Board* board) {
  if (board->sheet.line > 0) return;
  double lo_x = 1e18, lo_y = 1e18, hi_x = -1e18, hi_y = -1e18, z = 0.0, cell = 0.0;
  bool any = false;
  for (const auto& m : board->markers) {
    if (!m.p_G) continue;
    const double h = 0.5 * m.size;
    lo_x = std::min(lo_x, m.p_G->x() - h);
    hi_x = std::max(hi_x, m.p_G->x() + h);
    lo_y = std::min(lo_y, m.p_G->y() - h);
    hi_y = std::max(hi_y, m.p_G->y() + h);
    z = m.p_G->z();
    cell = std::max(cell, m.size / board->MarkerCells());
    any = true;
  }
  if (!any) {
    lo_x = lo_y = -0.01;
    hi_x = hi_y = 0.01;
  }
  const double margin = std::max(cell, 0.01);
  board->sheet.extent_x = hi_x - lo_x + 2 * margin;
  board->sheet.extent_y = hi_y - lo_y + 2 * margin;
  board->sheet.centre_G = Vec3(0.5 * (lo_x + hi_x), 0.5 * (lo_y + hi_y), z);
}

}  // namespace

BoardProblem CheckBoard(const Board& board) {
  const auto marker_key = [](const BoardMarker& m) { return "marker " + std::to_string(m.id); };
  if (board.markers.empty()) return {0, "line", "the board has no marker"};
  const MarkerDictionary& d = board.dictionary;
  for (std::size_t i = 0; i < board.markers.size(); ++i) {
    const BoardMarker& m = board.markers[i];
    if (m.id < 0 || m.id >= d.size) {
      return {m.line, marker_key(m),
              "id outside " + d.name + " (0.." + std::to_string(d.size - 1) + ")" +
                  (board.dictionary_line > 0
                       ? " chosen on line " + std::to_string(board.dictionary_line)
                       : std::string(", the default dictionary"))};
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (board.markers[j].id == m.id) {
        return {m.line, marker_key(m),
                board.markers[j].line > 0
                    ? "duplicate id (first on line " + std::to_string(board.markers[j].line) + ")"
                    : std::string("duplicate id")};
      }
    }
    if (const std::string rule = MarkerRow().Check(m); !rule.empty()) {
      return {m.line, marker_key(m), rule};
    }
  }
  const int cells = board.MarkerCells();

  // Quiet zones must not overlap: a refinement window or a threshold tile that reaches a
  // neighbouring marker's edge pulls corners by pixels (SPEC §3.1).
  for (std::size_t i = 0; i < board.markers.size(); ++i) {
    const BoardMarker& a = board.markers[i];
    if (!a.p_G) continue;
    for (std::size_t j = 0; j < i; ++j) {
      const BoardMarker& b = board.markers[j];
      if (!b.p_G) continue;
      const Vec3 dist = (*a.p_G - *b.p_G).cwiseAbs();
      const double black = 0.5 * (a.size + b.size);
      const double gap = QuietGap(a, b, cells);
      if (dist.z() > 1e-9) continue;  // different planes: not on the same sheet
      // 1e-9 m tolerance for rounding in the file.
      if (dist.x() < black + gap - 1e-9 && dist.y() < black + gap - 1e-9) {
        return {a.line, marker_key(a),
                std::string(dist.x() < black && dist.y() < black ? "overlaps" : "is too close to") +
                    " marker " + std::to_string(b.id) +
                    (b.line > 0 ? " (line " + std::to_string(b.line) + ")" : std::string()) +
                    ": black squares need a white gap of at least half a cell (size/" +
                    std::to_string(2 * cells) + ") of the larger marker between them"};
      }
    }
  }

  // A sheet given (a `sheet` row, or set in code) must hold every positioned marker.
  const BoardSheet& sh = board.sheet;
  const bool given = sh.line > 0 || (board.source.empty() && sh.extent_x > 0.0);
  if (!given) return {};
  if (const std::string rule = SheetRow().Check(sh); !rule.empty()) return {sh.line, "sheet", rule};
  for (const auto& m : board.markers) {
    if (!m.p_G) continue;
    const double h = 0.5 * m.size;
    if (std::fabs(m.p_G->x() - sh.centre_G.x()) + h > 0.5 * sh.extent_x + 1e-9 ||
        std::fabs(m.p_G->y() - sh.centre_G.y()) + h > 0.5 * sh.extent_y + 1e-9 ||
        std::fabs(m.p_G->z() - sh.centre_G.z()) > 1e-9) {
      return {m.line, marker_key(m),
              sh.line > 0 ? "lies outside the sheet given on line " + std::to_string(sh.line)
                          : std::string("lies outside the sheet")};
    }
  }
  return {};
}

void ValidateBoard(const Board& board) {
  const BoardProblem p = CheckBoard(board);
  if (!p.key.empty()) throw std::invalid_argument("board: " + p.key + ": " + p.rule);
}

Board ParseBoard(const std::string& text, const std::string& file) {
  Board board;
  board.source = file;
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string body = Trim(raw.substr(0, raw.find('#')));
    if (body.empty()) continue;
    const int column0 = static_cast<int>(raw.find_first_not_of(" \t\r")) + 1;  // of body[0]
    for (std::size_t i = 0; i < body.size(); ++i) {
      const unsigned char c = body[i];
      if (c != '\t' && (c < 0x20 || c > 0x7e)) {
        throw ConfigError(file, line_no, column0 + static_cast<int>(i), "line",
                          "unexpected character (code " + std::to_string(c) +
                              "): expected 'id = size [(x,y,z)]'");
      }
    }
    const auto eq = body.find('=');
    if (eq == std::string::npos) {
      throw ConfigError(
          file, line_no, column0, "line",
          "expected 'id = size_in_m' or 'id = size_in_m (x,y,z)', got '" + body + "'");
    }
    const std::string lhs = Trim(body.substr(0, eq));
    const std::string rhs = body.substr(eq + 1);
    const int rhs_column = column0 + static_cast<int>(eq) + 1;
    if (lhs == "sheet") {
      LineScanner sc(rhs, file, line_no, rhs_column, "sheet");
      if (board.sheet.line > 0) sc.Fail("sheet given twice");
      SheetRow().Parse(sc, &board.sheet);
      board.sheet.line = line_no;
      continue;
    }
    if (lhs == "dictionary") {
      ParseDictionaryLine(rhs, file, line_no, &board);
      continue;
    }
    if (lhs.empty() || lhs.size() > 9 || lhs.find_first_not_of("0123456789") != std::string::npos) {
      throw ConfigError(file, line_no, column0, "line",
                        "marker id must be a whole number 0.." + std::to_string(MaxAnyId()) +
                            ", got '" + lhs + "'");
    }
    BoardMarker m;
    m.id = std::stoi(lhs);
    m.line = line_no;
    LineScanner sc(rhs, file, line_no, rhs_column, "marker " + lhs);
    if (m.id > MaxAnyId()) {
      throw ConfigError(
          file, line_no, column0, "marker " + lhs,
          "id outside every OpenCV dictionary (0.." + std::to_string(MaxAnyId()) + ")");
    }
    if (const BoardMarker* other = board.Find(m.id)) {
      throw ConfigError(file, line_no, column0, "marker " + lhs,
                        "duplicate id (first on line " + std::to_string(other->line) + ")");
    }
    MarkerRow().Parse(sc, &m);
    board.markers.push_back(m);
  }
  if (board.markers.empty()) {
    throw ConfigError(file, line_no > 0 ? line_no : 1, "", "the board has no marker");
  }
  DeriveSheet(&board);
  if (const BoardProblem p = CheckBoard(board); !p.key.empty()) {
    throw ConfigError(file, p.line, 1, p.key, p.rule);
  }
  return board;
}

std::string DumpBoard(const Board& board) {
  const auto valid = [](const std::string& row, const std::string& rule) {
    if (!rule.empty()) throw std::invalid_argument("board: " + row + ": " + rule);
  };
  std::string out;
  if (board.dictionary_line > 0) out += "dictionary = " + board.dictionary.name + "\n";
  for (const BoardMarker& m : board.markers) {
    valid("marker " + std::to_string(m.id), MarkerRow().Check(m));
    out += std::to_string(m.id) + " =" + MarkerRow().Dump(m) + "\n";
  }
  if (board.sheet.line > 0) {
    valid("sheet", SheetRow().Check(board.sheet));
    out += "sheet =" + SheetRow().Dump(board.sheet) + "\n";
  }
  return out;
}

void BoardFileReference(std::vector<config::ReferenceRow>* rows) {
  rows->push_back({"marker.id", "", "[0, dictionary size - 1]", "required",
                   "left of '=': the marker's id in the board's dictionary, unique"});
  MarkerRow().Rows(rows);
  SheetRow().Rows(rows);
  rows->push_back({"dictionary.name", "", "OpenCV 4.6 predefined names",
                   DefaultMarkerDictionary().name, "`dictionary = NAME`, at most once"});
}

Board LoadBoard(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, 0, "", "cannot open board file");
  std::ostringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  if (text.size() > (1u << 20)) throw ConfigError(path, 0, "", "board file larger than 1 MiB");
  return ParseBoard(text, path);
}

}  // namespace quadland::estimator
