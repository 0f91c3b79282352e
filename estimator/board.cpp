#include "estimator/board.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "common/config.h"

namespace quadland::estimator {
namespace {

using config::ConfigError;

constexpr double kMaxSize = 2.0;      // [m]
constexpr double kMaxCoord = 1000.0;  // [m] |displacement| bound (catches unit slips)

// A cursor over one line of the board file. Errors name the file and the line.
class LineScanner {
 public:
  LineScanner(const std::string& text, const std::string& file, int line, std::string key)
      : s_(text), file_(file), line_(line), key_(std::move(key)) {}

  void SkipSpace() {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\t')) ++pos_;
  }
  bool AtEnd() {
    SkipSpace();
    return pos_ >= s_.size();
  }
  bool Peek(char c) {
    SkipSpace();
    return pos_ < s_.size() && s_[pos_] == c;
  }
  void Expect(char c, const char* what) {
    SkipSpace();
    if (pos_ >= s_.size() || s_[pos_] != c) Fail(std::string("expected ") + what);
    ++pos_;
  }
  // A decimal number (strtod syntax, no hex, no inf/nan words).
  double Number(const char* what) {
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
      Fail(std::string("expected ") + what + ", got '" + Rest(start) + "'");
    }
    if (!std::isfinite(v)) Fail(std::string(what) + " must be finite, got '" + tok + "'");
    return v;
  }
  [[noreturn]] void Fail(const std::string& rule) const {
    throw ConfigError(file_, line_, key_, rule);
  }
  void set_key(std::string key) { key_ = std::move(key); }

 private:
  std::string Rest(std::size_t from) const {
    std::string r = s_.substr(from, 20);
    return r.empty() ? "end of line" : r;
  }
  const std::string& s_;
  const std::string& file_;
  int line_;
  std::string key_;
  std::size_t pos_ = 0;
};

Vec3 ParseTriple(LineScanner& sc) {
  sc.Expect('(', "'(' starting the centre (x,y,z) [m]");
  Vec3 p;
  for (int i = 0; i < 3; ++i) {
    p[i] = sc.Number("a coordinate [m]");
    if (std::fabs(p[i]) > kMaxCoord) sc.Fail("coordinate beyond 1000 m");
    if (i < 2) sc.Expect(',', "',' between the coordinates x,y,z");
  }
  sc.Expect(')', "')' closing the centre (x,y,z)");
  return p;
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
        file, line_no, "dictionary",
        "dictionary given twice (first on line " + std::to_string(board->dictionary_line) + ")");
  }
  const std::string name = Trim(rhs);
  const MarkerDictionary* d = FindMarkerDictionary(name);
  if (d == nullptr) {
    std::string known;
    for (const MarkerDictionary& k : MarkerDictionaries())
      known += (known.empty() ? "" : ", ") + k.name;
    throw ConfigError(file, line_no, "dictionary",
                      "unknown dictionary '" + name + "' (OpenCV 4.6 names: " + known + ")");
  }
  board->dictionary = *d;
  board->dictionary_line = line_no;
}

// Every id must be a code of the board's dictionary (known only once the whole file is read).
void CheckIdsInDictionary(const Board& board, const std::string& file) {
  const MarkerDictionary& d = board.dictionary;
  for (const BoardMarker& m : board.markers) {
    if (m.id >= d.size) {
      throw ConfigError(file, m.line, "marker " + std::to_string(m.id),
                        "id outside " + d.name + " (0.." + std::to_string(d.size - 1) + ")" +
                            (board.dictionary_line > 0
                                 ? " chosen on line " + std::to_string(board.dictionary_line)
                                 : std::string(", the default dictionary")));
    }
  }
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

Board ParseBoard(const std::string& text, const std::string& file) {
  Board board;
  board.source = file;
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  bool have_sheet = false;
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string body = Trim(raw.substr(0, raw.find('#')));
    if (body.empty()) continue;
    for (unsigned char c : body) {
      if (c != '\t' && (c < 0x20 || c > 0x7e)) {
        throw ConfigError(file, line_no, "line",
                          "unexpected character (code " + std::to_string(c) +
                              "): expected 'id = size [(x,y,z)]'");
      }
    }
    const auto eq = body.find('=');
    if (eq == std::string::npos) {
      throw ConfigError(
          file, line_no, "line",
          "expected 'id = size_in_m' or 'id = size_in_m (x,y,z)', got '" + body + "'");
    }
    const std::string lhs = Trim(body.substr(0, eq));
    const std::string rhs = body.substr(eq + 1);
    if (lhs == "sheet") {
      LineScanner sc(rhs, file, line_no, "sheet");
      if (have_sheet) sc.Fail("sheet given twice");
      have_sheet = true;
      BoardSheet& sh = board.sheet;
      sh.extent_x = sc.Number("the sheet extent along X_G [m]");
      sc.Expect('x', "'x' between the sheet extents (e.g. 0.297 x 0.210)");
      sh.extent_y = sc.Number("the sheet extent along Y_G [m]");
      if (!(sh.extent_x > 0 && sh.extent_y > 0 && sh.extent_x <= 10 && sh.extent_y <= 10)) {
        sc.Fail("sheet extents must be in (0, 10] m");
      }
      sh.centre_G = ParseTriple(sc);
      if (!sc.AtEnd()) sc.Fail("unexpected text after the sheet centre");
      sh.line = line_no;
      continue;
    }
    if (lhs == "dictionary") {
      ParseDictionaryLine(rhs, file, line_no, &board);
      continue;
    }
    if (lhs.empty() || lhs.size() > 9 || lhs.find_first_not_of("0123456789") != std::string::npos) {
      throw ConfigError(file, line_no, "line",
                        "marker id must be a whole number 0.." + std::to_string(MaxAnyId()) +
                            ", got '" + lhs + "'");
    }
    BoardMarker m;
    m.id = std::stoi(lhs);
    m.line = line_no;
    LineScanner sc(rhs, file, line_no, "marker " + lhs);
    if (m.id > MaxAnyId()) {
      sc.Fail("id outside every OpenCV dictionary (0.." + std::to_string(MaxAnyId()) + ")");
    }
    if (const BoardMarker* other = board.Find(m.id)) {
      sc.Fail("duplicate id (first on line " + std::to_string(other->line) + ")");
    }
    m.size = sc.Number("the marker size [m]");
    if (!(m.size > 0.0) || m.size > kMaxSize) {
      sc.Fail("size must be in (0, 2] m, got " + std::to_string(m.size));
    }
    if (!sc.AtEnd()) m.p_G = ParseTriple(sc);
    if (!sc.AtEnd()) sc.Fail("unexpected text after the marker");
    board.markers.push_back(m);
  }
  if (board.markers.empty()) {
    throw ConfigError(file, line_no > 0 ? line_no : 1, "", "the board has no marker");
  }
  CheckIdsInDictionary(board, file);
  const int cells = board.MarkerCells();

  // Quiet zones must not overlap: a refinement window or a threshold tile that reaches a
  // neighbouring marker's edge pulls corners by pixels (SPEC §3.1).
  for (std::size_t i = 0; i < board.markers.size(); ++i) {
    const BoardMarker& a = board.markers[i];
    if (!a.p_G) continue;
    for (std::size_t j = 0; j < i; ++j) {
      const BoardMarker& b = board.markers[j];
      if (!b.p_G) continue;
      const Vec3 d = (*a.p_G - *b.p_G).cwiseAbs();
      const double black = 0.5 * (a.size + b.size);
      const double gap = QuietGap(a, b, cells);
      if (d.z() > 1e-9) continue;  // different planes: not on the same sheet
      // 1e-9 m tolerance for rounding in the file.
      if (d.x() < black + gap - 1e-9 && d.y() < black + gap - 1e-9) {
        throw ConfigError(
            file, a.line, "marker " + std::to_string(a.id),
            std::string(d.x() < black && d.y() < black ? "overlaps" : "is too close to") +
                " marker " + std::to_string(b.id) + " (line " + std::to_string(b.line) +
                "): black squares need a white gap of at least half a cell (size/" +
                std::to_string(2 * cells) + ") of the larger marker between them");
      }
    }
  }

  // The sheet: derived when not given; every positioned marker must lie on it.
  double lo_x = 1e18, lo_y = 1e18, hi_x = -1e18, hi_y = -1e18, z = 0.0, cell = 0.0;
  bool any = false;
  for (const auto& m : board.markers) {
    if (!m.p_G) continue;
    const double h = 0.5 * m.size;
    lo_x = std::min(lo_x, m.p_G->x() - h);
    hi_x = std::max(hi_x, m.p_G->x() + h);
    lo_y = std::min(lo_y, m.p_G->y() - h);
    hi_y = std::max(hi_y, m.p_G->y() + h);
    z = m.p_G->z();
    cell = std::max(cell, m.size / cells);
    any = true;
  }
  if (!any) {
    lo_x = lo_y = -0.01;
    hi_x = hi_y = 0.01;
  }
  if (board.sheet.line == 0) {
    const double margin = std::max(cell, 0.01);
    board.sheet.extent_x = hi_x - lo_x + 2 * margin;
    board.sheet.extent_y = hi_y - lo_y + 2 * margin;
    board.sheet.centre_G = Vec3(0.5 * (lo_x + hi_x), 0.5 * (lo_y + hi_y), z);
  } else {
    const BoardSheet& sh = board.sheet;
    for (const auto& m : board.markers) {
      if (!m.p_G) continue;
      const double h = 0.5 * m.size;
      if (std::fabs(m.p_G->x() - sh.centre_G.x()) + h > 0.5 * sh.extent_x + 1e-9 ||
          std::fabs(m.p_G->y() - sh.centre_G.y()) + h > 0.5 * sh.extent_y + 1e-9 ||
          std::fabs(m.p_G->z() - sh.centre_G.z()) > 1e-9) {
        throw ConfigError(file, m.line, "marker " + std::to_string(m.id),
                          "lies outside the sheet given on line " + std::to_string(sh.line));
      }
    }
  }
  return board;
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
