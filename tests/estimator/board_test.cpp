#include "estimator/board.h"

#include <gtest/gtest.h>

#include <opencv2/aruco.hpp>
#include <string>

#include "common/config.h"
#include "common/rng.h"
#include "estimator/detector.h"

namespace quadland::estimator {
namespace {

const std::string kBad = std::string(QL_SOURCE_DIR) + "/tests/estimator/bad_input/";

TEST(Board, DefaultBoardMatchesSpecLayout) {
  const Board b = LoadBoard(std::string(QL_SOURCE_DIR) + "/assets/boards/default.board");
  ASSERT_EQ(b.markers.size(), 4u);
  struct Want {
    int id;
    double size, x, y;
  };
  const Want want[] = {{201, 0.158, 0.1525, 0.0545},
                       {100, 0.107, 0.0, 0.094},
                       {3, 0.039, 0.028, 0.0},
                       {6, 0.039, -0.028, 0.0}};
  for (const Want& w : want) {
    const BoardMarker* m = b.Find(w.id);
    ASSERT_NE(m, nullptr) << w.id;
    EXPECT_DOUBLE_EQ(m->size, w.size);
    ASSERT_TRUE(m->p_G.has_value());
    EXPECT_NEAR(m->p_G->x(), w.x, 1e-12);
    EXPECT_NEAR(m->p_G->y(), w.y, 1e-12);
    EXPECT_NEAR(m->p_G->z(), 0.0, 1e-12);
  }
  // A4 portrait; reference point 159.5 mm from the left edge, 237.5 mm from the top edge.
  EXPECT_EQ(b.sheet.line, 13);
  EXPECT_DOUBLE_EQ(b.sheet.extent_x, 0.297);
  EXPECT_DOUBLE_EQ(b.sheet.extent_y, 0.210);
  EXPECT_NEAR(b.sheet.centre_G.x() + 0.5 * b.sheet.extent_x, 0.2375, 1e-12);
  EXPECT_NEAR(b.sheet.centre_G.y() + 0.5 * b.sheet.extent_y, 0.1595, 1e-12);
  EXPECT_EQ(b.Find(7), nullptr);
}

TEST(Board, CornerOrderIsTopLeftFirstClockwise) {
  const Board b = ParseBoard("5 = 0.1 (1,2,0)\n", "mem");
  const auto c = b.markers[0].CornersG();
  // top = +X_G, left = +Y_G (SPEC §3.1)
  EXPECT_EQ(c[0], Vec3(1.05, 2.05, 0));
  EXPECT_EQ(c[1], Vec3(1.05, 1.95, 0));
  EXPECT_EQ(c[2], Vec3(0.95, 1.95, 0));
  EXPECT_EQ(c[3], Vec3(0.95, 2.05, 0));
}

TEST(Board, ThesisFormatVariants) {
  const Board b = ParseBoard(
      "## id = size_in_m\n# comment\n  7=0.05\n8 = 0.06(0.1, -0.2 ,0)   # trailing comment\n"
      "9 =0.02 ( 1e-1 ,0.3,0)\r\n",
      "mem");
  ASSERT_EQ(b.markers.size(), 3u);
  EXPECT_FALSE(b.markers[0].p_G.has_value());
  EXPECT_EQ(b.markers[0].line, 3);
  EXPECT_EQ(*b.markers[1].p_G, Vec3(0.1, -0.2, 0));
  EXPECT_NEAR(b.markers[2].p_G->x(), 0.1, 1e-15);
  // Derived sheet covers all positioned markers.
  EXPECT_EQ(b.sheet.line, 0);
  EXPECT_GT(b.sheet.extent_y, 0.5);
}

struct BadCase {
  const char* file;
  int line;
  const char* key;
  const char* words;  // part of the rule
};

class BadBoard : public testing::TestWithParam<BadCase> {};

TEST_P(BadBoard, ConfigErrorWithFileAndLine) {
  const BadCase& c = GetParam();
  const std::string path = kBad + c.file;
  try {
    LoadBoard(path);
    FAIL() << c.file << " accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), c.line) << e.what();
    EXPECT_EQ(e.key(), c.key) << e.what();
    EXPECT_NE(e.rule().find(c.words), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path + ":" + std::to_string(c.line) + ":"),
              std::string::npos);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Files, BadBoard,
    testing::Values(BadCase{"board_syntax.board", 2, "line", "expected 'id = size"},
                    BadCase{"board_unclosed.board", 2, "marker 100", "expected ','"},
                    BadCase{"board_id_range.board", 3, "marker 1024", "outside DICT_ARUCO"},
                    BadCase{"board_duplicate.board", 4, "marker 3", "duplicate id"},
                    BadCase{"board_size_zero.board", 2, "marker 6", "size must be in (0, 2]"},
                    BadCase{"board_size_negative.board", 2, "marker 6", "size must be"},
                    BadCase{"board_overlap.board", 3, "marker 6", "overlaps marker 3"},
                    BadCase{"board_garbage.board", 1, "line", "unexpected character"},
                    BadCase{"board_empty.board", 3, "", "no marker"},
                    BadCase{"board_trailing.board", 2, "marker 100", "unexpected text"},
                    BadCase{"board_nan.board", 1, "marker 201", "expected a coordinate"},
                    BadCase{"board_dictionary_unknown.board", 3, "dictionary",
                            "unknown dictionary 'DICT_APRILTAG_36H11'"},
                    BadCase{"board_dictionary_id_range.board", 4, "marker 587",
                            "outside DICT_APRILTAG_36h11 (0..586) chosen on line 2"},
                    BadCase{"board_dictionary_twice.board", 2, "dictionary", "given twice"}));

TEST(Board, DictionaryTableIsOpenCvs) {
  // Every OpenCV 4.6 predefined dictionary, with its code size and marker count.
  ASSERT_EQ(MarkerDictionaries().size(), 21u);
  for (const MarkerDictionary& d : MarkerDictionaries()) {
    const auto cv_dict = cv::aruco::getPredefinedDictionary(d.opencv_id);
    EXPECT_EQ(d.bits, cv_dict->markerSize) << d.name;
    EXPECT_EQ(d.size, cv_dict->bytesList.rows) << d.name;
    EXPECT_EQ(FindMarkerDictionary(d.name), &d);
  }
  EXPECT_EQ(FindMarkerDictionary("DICT_APRILTAG_36h11")->opencv_id, cv::aruco::DICT_APRILTAG_36h11);
  EXPECT_EQ(FindMarkerDictionary("DICT_4X4_50")->opencv_id, cv::aruco::DICT_4X4_50);
  EXPECT_EQ(FindMarkerDictionary("DICT_ARUCO_ORIGINAL")->opencv_id, cv::aruco::DICT_ARUCO_ORIGINAL);
  EXPECT_EQ(FindMarkerDictionary("dict_4x4_50"), nullptr);
}

TEST(Board, DictionaryLine) {
  const Board def = ParseBoard("5 = 0.1 (0,0,0)\n", "mem");
  EXPECT_EQ(def.dictionary.name, "DICT_ARUCO_ORIGINAL");
  EXPECT_EQ(def.dictionary_line, 0);
  EXPECT_EQ(def.MarkerCells(), 7);
  // The line may come after the markers; ids are checked against it once the file is read.
  const Board tag =
      ParseBoard("586 = 0.1 (0,0,0)\n dictionary =  DICT_APRILTAG_36h11  # tags\n", "mem");
  EXPECT_EQ(tag.dictionary.name, "DICT_APRILTAG_36h11");
  EXPECT_EQ(tag.dictionary_line, 2);
  EXPECT_EQ(tag.MarkerCells(), 8);
  EXPECT_EQ(ParseBoard("dictionary = DICT_4X4_50\n49 = 0.1\n", "mem").MarkerCells(), 6);
  EXPECT_THROW(ParseBoard("dictionary = DICT_4X4_50\n50 = 0.1\n", "mem"), config::ConfigError);
  // The quiet gap is half a cell of the board's cells: 8 cells make it 1/16 of the side.
  EXPECT_NO_THROW(
      ParseBoard("dictionary = DICT_APRILTAG_36h11\n1 = 0.08 (0,0,0)\n"
                 "2 = 0.08 (0.085,0,0)\n",
                 "mem"));
  EXPECT_THROW(ParseBoard("1 = 0.08 (0,0,0)\n2 = 0.08 (0.085,0,0)\n", "mem"), config::ConfigError);
}

TEST(Board, AprilTagBoardHasTheDefaultLayout) {
  const Board def = LoadBoard(std::string(QL_SOURCE_DIR) + "/assets/boards/default.board");
  const Board tag = LoadBoard(std::string(QL_SOURCE_DIR) + "/assets/boards/apriltag_36h11.board");
  EXPECT_EQ(tag.dictionary.name, "DICT_APRILTAG_36h11");
  ASSERT_EQ(tag.markers.size(), def.markers.size());
  for (std::size_t i = 0; i < def.markers.size(); ++i) {
    EXPECT_EQ(tag.markers[i].size, def.markers[i].size);
    EXPECT_EQ(*tag.markers[i].p_G, *def.markers[i].p_G);
  }
  EXPECT_EQ(tag.sheet.extent_x, def.sheet.extent_x);
  EXPECT_EQ(tag.sheet.extent_y, def.sheet.extent_y);
  EXPECT_EQ(tag.sheet.centre_G, def.sheet.centre_G);
}

// Random valid boards: unique ids of a random dictionary, markers on a 0.7 m grid (no two
// closer than the quiet gap), some detectable only, an explicit sheet around them or none.
Board RandomBoard(Rng& rng) {
  Board b;
  const auto& all = MarkerDictionaries();
  if (rng.Uniform() < 0.5) {
    b.dictionary = all[std::min(all.size() - 1, std::size_t(rng.Uniform() * all.size()))];
    b.dictionary_line = 1;
  }
  const int n = 1 + static_cast<int>(rng.Uniform() * 8);
  const double z = rng.Uniform() < 0.5 ? 0.0 : rng.Uniform(-1.0, 1.0);
  for (int i = 0; i < n && i < b.dictionary.size; ++i) {
    BoardMarker m;
    do {
      m.id = static_cast<int>(rng.Uniform() * b.dictionary.size);
    } while (b.Find(m.id));
    m.size = rng.Uniform() < 0.1 ? 2.0 : rng.Uniform(1e-3, 0.3);
    if (rng.Uniform() < 0.7) {
      m.size = std::min(m.size, 0.3);
      m.p_G =
          Vec3(0.7 * (i % 3) + rng.Uniform(-0.1, 0.1), 0.7 * (i / 3) + rng.Uniform(-0.1, 0.1), z);
    }
    b.markers.push_back(m);
  }
  if (rng.Uniform() < 0.5) {
    b.sheet = {3.0 + rng.Uniform(), 3.0 + rng.Uniform(), Vec3(0.7, 0.7, z), 1};
  }
  return b;
}

void ExpectSameBoard(const Board& a, const Board& b, const std::string& text) {
  ASSERT_EQ(a.markers.size(), b.markers.size()) << text;
  for (std::size_t i = 0; i < a.markers.size(); ++i) {
    EXPECT_EQ(a.markers[i].id, b.markers[i].id) << text;
    EXPECT_EQ(a.markers[i].size, b.markers[i].size) << text;
    EXPECT_EQ(a.markers[i].p_G.has_value(), b.markers[i].p_G.has_value()) << text;
    if (a.markers[i].p_G && b.markers[i].p_G) {
      EXPECT_EQ(*a.markers[i].p_G, *b.markers[i].p_G) << text;
    }
  }
  EXPECT_EQ(a.sheet.line > 0, b.sheet.line > 0) << text;
  if (a.sheet.line > 0 && b.sheet.line > 0) {
    EXPECT_EQ(a.sheet.extent_x, b.sheet.extent_x) << text;
    EXPECT_EQ(a.sheet.extent_y, b.sheet.extent_y) << text;
    EXPECT_EQ(a.sheet.centre_G, b.sheet.centre_G) << text;
  }
  EXPECT_EQ(a.dictionary.name, b.dictionary.name) << text;
  EXPECT_EQ(a.dictionary_line > 0, b.dictionary_line > 0) << text;
}

TEST(Board, DumpParsesBack) {
  Rng rng(11, Stream::kScene);
  std::vector<Board> boards = {
      LoadBoard(std::string(QL_SOURCE_DIR) + "/assets/boards/default.board")};
  for (int i = 0; i < 300; ++i) boards.push_back(RandomBoard(rng));
  for (const Board& b : boards) {
    const std::string text = DumpBoard(b);
    Board back;
    ASSERT_NO_THROW(back = ParseBoard(text, "dump.board")) << text;
    ExpectSameBoard(back, b, text);
    EXPECT_EQ(DumpBoard(back), text);
  }
  // The column ranges hold for values set in code too.
  Board bad = boards.front();
  bad.markers[1].size = 2.5;
  EXPECT_THROW(DumpBoard(bad), std::invalid_argument);
}

TEST(Board, ErrorsNameLineColumnAndKey) {
  struct Case {
    const char* text;
    int line, column;
    const char* key;
    const char* words;
  };
  const Case cases[] = {
      {"1 = 3\n", 1, 5, "marker 1", "size must be in (0, 2] m"},
      {"# c\n  12 = 0.1 (0,x,0)\n", 2, 15, "marker 12", "expected a coordinate"},
      {"1 = 0.1 (0,0,0) extra\n", 1, 17, "marker 1", "unexpected text"},
      {"1 = 0.1\nsheet = 1 x 0 (0,0,0)\n", 2, 13, "sheet", "sheet extents must be in (0, 10]"},
      {"1 = 0.1\nsheet = 1 y 1 (0,0,0)\n", 2, 11, "sheet", "expected 'x'"},
      {"1 = 0.1\n 2 = 0.1 (0,0\n", 2, 14, "marker 2", "expected ','"},
      {"1 = 0.1\n\t\xff\n", 2, 2, "line", "unexpected character"},
  };
  for (const Case& c : cases) {
    try {
      ParseBoard(c.text, "mem");
      ADD_FAILURE() << "accepted: " << c.text;
    } catch (const config::ConfigError& e) {
      EXPECT_EQ(e.line(), c.line) << e.what();
      EXPECT_EQ(e.column(), c.column) << e.what();
      EXPECT_EQ(e.key(), c.key) << e.what();
      EXPECT_NE(e.rule().find(c.words), std::string::npos) << e.what();
      EXPECT_EQ(
          std::string(e.what()).rfind(
              "mem:" + std::to_string(c.line) + ":" + std::to_string(c.column) + ": key '", 0),
          0u)
          << e.what();
    }
  }
}

TEST(Board, MoreRules) {
  auto fails = [](const std::string& text, const std::string& words) {
    try {
      ParseBoard(text, "mem");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const config::ConfigError& e) {
      EXPECT_NE(e.rule().find(words), std::string::npos) << e.what();
    }
  };
  fails("1 = 0.1 (0,0,0)\n2 = 0.1 (0.104,0,0)\n", "too close");  // 4 mm gap < 7.1 mm
  fails("1 = 0.1 (0,0,0)\n2 = 0.1 (0.05,0.05,0)\n", "overlaps");
  fails("1 = 3\n", "size must be in (0, 2]");
  fails("-1 = 0.1\n", "whole number");
  fails("1 = 0.1 (0,0,0,0)\n", "expected ')'");
  fails("1 = 0.1 (0,0,0)\nsheet = 0.05 x 0.05 (0,0,0)\n", "outside the sheet");
  fails("1 = 0.1\nsheet = 1 x 1 (0,0,0)\nsheet = 1 x 1 (0,0,0)\n", "sheet given twice");
  fails("1 = 0.1\nsheet = 0 x 1 (0,0,0)\n", "sheet extents");
  fails("1 = 0.1 (0,0,0)\n2 = 0.1 (5000,0,0)\n", "coordinate must be in [-1000, 1000] m");
  // Markers with a gap of exactly half a cell are fine; in other planes they never clash.
  EXPECT_NO_THROW(ParseBoard("1 = 0.07 (0,0,0)\n2 = 0.07 (0.075,0,0)\n", "mem"));
  EXPECT_NO_THROW(ParseBoard("1 = 0.1 (0,0,0)\n2 = 0.1 (0,0,0.5)\n", "mem"));
}

// The board-level rules hold for boards built in code: the detector, the estimator's door,
// rejects a board that ParseBoard would reject, naming the marker and the rule.
TEST(Board, RulesHoldForBoardsBuiltInCode) {
  const auto marker = [](int id, double size, std::optional<Vec3> p_G) {
    BoardMarker m;
    m.id = id;
    m.size = size;
    m.p_G = p_G;
    return m;
  };
  const auto rule = [](const Board& b) {
    try {
      MarkerDetector detector(b, DetectorConfig{});
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  Board b;
  b.markers = {marker(1, 0.1, Vec3(0, 0, 0)), marker(2, 0.1, Vec3(0.2, 0, 0))};
  EXPECT_EQ(rule(b), "");
  EXPECT_EQ(CheckBoard(b).key, "");

  Board close = b;
  close.markers[1].p_G = Vec3(0.104, 0, 0);
  EXPECT_NE(rule(close).find("board: marker 2: is too close to marker 1"), std::string::npos)
      << rule(close);
  Board twice = b;
  twice.markers[1].id = 1;
  EXPECT_NE(rule(twice).find("duplicate id"), std::string::npos) << rule(twice);
  Board outside_dictionary = b;
  outside_dictionary.markers[1].id = 1024;
  EXPECT_NE(rule(outside_dictionary).find("id outside DICT_ARUCO_ORIGINAL"), std::string::npos)
      << rule(outside_dictionary);
  Board too_big = b;
  too_big.markers[0].size = 3.0;
  EXPECT_NE(rule(too_big).find("size must be in (0, 2]"), std::string::npos) << rule(too_big);
  Board small_sheet = b;
  small_sheet.sheet.extent_x = small_sheet.sheet.extent_y = 0.15;
  EXPECT_NE(rule(small_sheet).find("marker 2: lies outside the sheet"), std::string::npos)
      << rule(small_sheet);
  EXPECT_NE(rule(Board{}).find("the board has no marker"), std::string::npos);
  // The same rule, in the same words, as for the file.
  try {
    ParseBoard("1 = 0.1 (0,0,0)\n2 = 0.1 (0.104,0,0)\n", "mem");
    ADD_FAILURE() << "accepted markers 4 mm apart";
  } catch (const config::ConfigError& e) {
    std::string file_rule = e.rule();
    file_rule.erase(file_rule.find(" (line 1)"), 9);
    EXPECT_EQ(file_rule, CheckBoard(close).rule);
  }
}

TEST(Board, UnreadableFile) {
  EXPECT_THROW(LoadBoard(kBad + "no_such_file.board"), config::ConfigError);
}

}  // namespace
}  // namespace quadland::estimator
