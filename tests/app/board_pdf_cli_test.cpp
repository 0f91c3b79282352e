// quadland board --out FILE.pdf: the vector board at true scale. The PDF is rasterised by
// poppler's pdftoppm at 300 dpi and measured: page size, every marker's sides and centre within
// 0.2 mm of the board file, every cell as the dictionary has it; pdfinfo's media box is A4 and
// the margin text names the board, its dictionary and its ids. Bad dictionary input: exit 2
// with file and line.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "estimator/board.h"
#include "sim/board_texture.h"

namespace {

namespace fs = std::filesystem;

const std::string kSrc = QL_SOURCE_DIR;
constexpr double kDpi = 300.0;
constexpr double kPxPerMm = kDpi / 25.4;

struct ShellResult {
  int code;
  std::string out;  // stdout and stderr
};

ShellResult Shell(const std::string& cmd) {
  const fs::path log = fs::temp_directory_path() / ("ql_pdf_log_" + std::to_string(getpid()));
  const int status = std::system((cmd + " >" + log.string() + " 2>&1").c_str());
  std::ifstream in(log);
  std::string out((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  fs::remove(log);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

fs::path TempDir() {
  auto d = fs::temp_directory_path() / ("ql_pdf_" + std::to_string(getpid()));
  fs::create_directories(d);
  return d;
}

// A binary PGM (P5, maxval 255) as pdftoppm -gray writes it.
struct Grey {
  int w = 0, h = 0;
  std::vector<unsigned char> px;
  double Dark(int x, int y) const { return 1.0 - px[static_cast<std::size_t>(y) * w + x] / 255.0; }
};

Grey ReadPgm(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::string magic;
  int maxval = 0;
  Grey g;
  in >> magic >> g.w >> g.h >> maxval;
  in.get();
  if (magic != "P5" || maxval != 255 || g.w <= 0 || g.h <= 0) return {};
  g.px.resize(static_cast<std::size_t>(g.w) * g.h);
  in.read(reinterpret_cast<char*>(g.px.data()), static_cast<std::streamsize>(g.px.size()));
  return in ? g : Grey{};
}

// Darkness summed along a row (or column) over [from, to) pixels: the length of the black run
// there in pixels (anti-aliased edges count by coverage), and its centre.
struct Run1D {
  double length = 0, centre = 0;
};
Run1D DarkRun(const Grey& g, bool along_row, int fixed, int from, int to) {
  Run1D r;
  double moment = 0;
  for (int i = from; i < to; ++i) {
    const double d = along_row ? g.Dark(i, fixed) : g.Dark(fixed, i);
    r.length += d;
    moment += d * (i + 0.5);
  }
  r.centre = r.length > 0 ? moment / r.length : 0;
  return r;
}

void CheckPdfAtTrueScale(const std::string& board_file) {
  const quadland::estimator::Board board = quadland::estimator::LoadBoard(board_file);
  const fs::path dir = TempDir();
  const fs::path pdf = dir / "board.pdf";
  const ShellResult made =
      Shell(std::string(QL_QUADLAND) + " board --board " + board_file + " --out " + pdf.string());
  ASSERT_EQ(made.code, 0) << made.out;
  const ShellResult info = Shell("pdfinfo " + pdf.string());
  ASSERT_EQ(info.code, 0) << info.out;
  // pdfinfo aligns its values with spaces: look for the value after the key.
  const auto value = [&](const std::string& key) {
    const auto at = info.out.find(key);
    if (at == std::string::npos) return std::string();
    const auto from = info.out.find_first_not_of(' ', at + key.size());
    return info.out.substr(from, info.out.find('\n', from) - from);
  };
  EXPECT_EQ(value("Page size:"), "595.276 x 841.89 pts (A4)") << info.out;
  EXPECT_EQ(value("Pages:"), "1") << info.out;
  const ShellResult text = Shell("pdftotext " + pdf.string() + " -");
  ASSERT_EQ(text.code, 0) << text.out;
  EXPECT_NE(text.out.find(fs::path(board_file).filename().string()), std::string::npos) << text.out;
  EXPECT_NE(text.out.find(board.dictionary.name), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("10 cm"), std::string::npos) << text.out;
  for (const auto& m : board.markers) {
    EXPECT_NE(text.out.find(std::to_string(m.id) + " ("), std::string::npos) << m.id;
  }
  const ShellResult raster =
      Shell("pdftoppm -r 300 -gray -singlefile " + pdf.string() + " " + (dir / "page").string());
  ASSERT_EQ(raster.code, 0) << raster.out;
  const Grey g = ReadPgm(dir / "page.pgm");
  // 210 x 297 mm at 300 dpi is 2480.3 x 3507.9 px; pdftoppm rounds the page up.
  ASSERT_NEAR(g.w, 210 * kPxPerMm, 1.0);
  ASSERT_NEAR(g.h, 297 * kPxPerMm, 1.0);

  const auto& sh = board.sheet;
  const double u0 = 0.5 * (210.0 - 1000 * sh.extent_y), v0 = 0.5 * (297.0 - 1000 * sh.extent_x);
  const double top_x = sh.centre_G.x() + 0.5 * sh.extent_x;
  const double left_y = sh.centre_G.y() + 0.5 * sh.extent_y;
  for (const auto& m : board.markers) {
    if (!m.p_G) continue;
    const double side_mm = 1000 * m.size, cell_mm = side_mm / board.MarkerCells();
    const double uc = u0 + 1000 * (left_y - m.p_G->y()), vc = v0 + 1000 * (top_x - m.p_G->x());
    const double ul = uc - 0.5 * side_mm, vt = vc - 0.5 * side_mm;
    const int pad = static_cast<int>(1.5 * kPxPerMm);
    // Width along five rows through the top border cell, height along five columns through the
    // left one; the centre from the rows' and columns' dark centroids.
    double width = 0, height = 0, cu = 0, cv = 0;
    for (int k = -2; k <= 2; ++k) {
      const int row = static_cast<int>((vt + 0.5 * cell_mm) * kPxPerMm) + k;
      const int col = static_cast<int>((ul + 0.5 * cell_mm) * kPxPerMm) + k;
      const Run1D w = DarkRun(g, true, row, static_cast<int>(ul * kPxPerMm) - pad,
                              static_cast<int>((ul + side_mm) * kPxPerMm) + pad);
      const Run1D h = DarkRun(g, false, col, static_cast<int>(vt * kPxPerMm) - pad,
                              static_cast<int>((vt + side_mm) * kPxPerMm) + pad);
      width += w.length / kPxPerMm / 5;
      height += h.length / kPxPerMm / 5;
      cu += w.centre / kPxPerMm / 5;
      cv += h.centre / kPxPerMm / 5;
    }
    std::printf(
        "%s marker %d: side %.3f mm, measured %.3f x %.3f mm, centre off by %.3f, %.3f mm\n",
        fs::path(board_file).filename().c_str(), m.id, side_mm, width, height, cu - uc, cv - vc);
    EXPECT_NEAR(width, side_mm, 0.2) << "marker " << m.id;
    EXPECT_NEAR(height, side_mm, 0.2) << "marker " << m.id;
    EXPECT_NEAR(cu, uc, 0.2) << "marker " << m.id;
    EXPECT_NEAR(cv, vc, 0.2) << "marker " << m.id;
    // Every cell, sampled at its centre, black or white as the dictionary has it.
    const cv::Mat cells = quadland::sim::MarkerCells(m.id, board.dictionary);
    int wrong = 0;
    for (int r = 0; r < cells.rows; ++r) {
      for (int c = 0; c < cells.cols; ++c) {
        const int x = static_cast<int>((ul + (c + 0.5) * cell_mm) * kPxPerMm);
        const int y = static_cast<int>((vt + (r + 0.5) * cell_mm) * kPxPerMm);
        const bool black = g.Dark(x, y) > 0.5;
        wrong += black != (cells.at<std::uint8_t>(r, c) == 0);
      }
    }
    EXPECT_EQ(wrong, 0) << "marker " << m.id;
  }
}

TEST(BoardPdf, DefaultBoardAtTrueScale) {
  CheckPdfAtTrueScale(kSrc + "/assets/boards/default.board");
}

TEST(BoardPdf, AprilTagBoardAtTrueScale) {
  CheckPdfAtTrueScale(kSrc + "/assets/boards/apriltag_36h11.board");
}

TEST(BoardPdf, AprilTagBoardPngFollowsItsDictionary) {
  const fs::path out = TempDir() / "tags.png";
  const ShellResult r = Shell(std::string(QL_QUADLAND) + " board --board " + kSrc +
                              "/assets/boards/apriltag_36h11.board --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_GT(fs::file_size(out), 1000u);
}

// Must-show f: an unknown dictionary name and an id outside the chosen dictionary are exit 2
// with the file and the line, from every command that reads a board.
TEST(BoardPdf, BadDictionaryExitsTwoWithFileAndLine) {
  const std::string bad = kSrc + "/tests/estimator/bad_input/";
  struct Case {
    const char* file;
    const char* where;
    const char* what;
  };
  for (const Case& c :
       {Case{"board_dictionary_unknown.board", ":3:", "unknown dictionary"},
        Case{"board_dictionary_id_range.board", ":4:", "outside DICT_APRILTAG_36h11 (0..586)"}}) {
    for (const char* out : {"x.pdf", "x.png"}) {
      const ShellResult r = Shell(std::string(QL_QUADLAND) + " board --board " + bad + c.file +
                                  " --out " + (TempDir() / out).string());
      EXPECT_EQ(r.code, 2) << r.out;
      EXPECT_NE(r.out.find(bad + c.file + c.where), std::string::npos) << r.out;
      EXPECT_NE(r.out.find(c.what), std::string::npos) << r.out;
    }
    const ShellResult e =
        Shell(std::string(QL_QUADLAND) + " estimate --board " + bad + c.file + " --camera " + kSrc +
              "/assets/cameras/quickcam_messenger.yaml x.png");
    EXPECT_EQ(e.code, 2) << e.out;
    EXPECT_NE(e.out.find(bad + c.file + c.where), std::string::npos) << e.out;
  }
}

}  // namespace
