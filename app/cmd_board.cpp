// quadland board [--board FILE] --out FILE.png|FILE.pdf [--dpi N] (SPEC §7, issue 3).
//
// Writes the printable board at true scale on an A4 portrait page (210 x 297 mm), in the board's
// dictionary: as an 8-bit grey PNG at --dpi (default 300) with its physical resolution recorded
// in a pHYs chunk (pixels per metre, PNG spec §11.3.5.3), so that printing at "100 % / actual
// size" gives true scale; or as a vector PDF (app/board_pdf.h). The board's sheet (board.h) is
// centred on the page; a sheet larger than A4 is an error.
#include <zlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "app/board_pdf.h"
#include "app/commands.h"
#include "estimator/board.h"
#include "sim/board_texture.h"

#ifndef QL_SOURCE_DIR
#define QL_SOURCE_DIR "."
#endif

namespace quadland::app {
namespace {

constexpr double kA4Width = 0.210;   // [m]
constexpr double kA4Height = 0.297;  // [m]

void PutBigEndian(std::vector<std::uint8_t>& v, std::uint32_t x) {
  for (int s = 24; s >= 0; s -= 8) v.push_back(static_cast<std::uint8_t>(x >> s));
}

// Inserts a pHYs chunk (unit: metre) right after IHDR, where the PNG spec wants it (before IDAT).
std::vector<std::uint8_t> WithPhys(const std::vector<std::uint8_t>& png, std::uint32_t ppm) {
  constexpr std::size_t kAfterIhdr = 8 + 4 + 4 + 13 + 4;  // signature + IHDR chunk
  if (png.size() < kAfterIhdr || std::string(png.begin() + 12, png.begin() + 16) != "IHDR") {
    throw std::runtime_error("unexpected PNG layout from the encoder");
  }
  std::vector<std::uint8_t> chunk;
  PutBigEndian(chunk, 9);
  const std::size_t type_at = chunk.size();
  for (char c : std::string("pHYs")) chunk.push_back(static_cast<std::uint8_t>(c));
  PutBigEndian(chunk, ppm);
  PutBigEndian(chunk, ppm);
  chunk.push_back(1);  // unit: metre
  const uLong crc = crc32(0L, chunk.data() + type_at, static_cast<uInt>(chunk.size() - type_at));
  PutBigEndian(chunk, static_cast<std::uint32_t>(crc));
  std::vector<std::uint8_t> out(png.begin(), png.begin() + kAfterIhdr);
  out.insert(out.end(), chunk.begin(), chunk.end());
  out.insert(out.end(), png.begin() + kAfterIhdr, png.end());
  return out;
}

}  // namespace

int RunBoard(const BoardOptions& o) {
  const std::string path =
      o.board.empty() ? std::string(QL_SOURCE_DIR) + "/assets/boards/default.board" : o.board;
  const estimator::Board board = estimator::LoadBoard(path);
  const std::string ext = o.out.size() >= 4 ? o.out.substr(o.out.size() - 4) : "";
  if (ext == ".pdf" || ext == ".PDF") {
    WriteBoardPdf(board, std::filesystem::path(path).filename().string(), o.out);
    return 0;
  }
  if (ext != ".png" && ext != ".PNG") {
    throw UsageError("--out '" + o.out + "': PNG or PDF output (name it *.png or *.pdf)");
  }
  if (o.dpi < 300) throw UsageError("--dpi must be at least 300 for a printable board");
  const estimator::BoardSheet& sh = board.sheet;
  if (sh.extent_y > kA4Width + 1e-9 || sh.extent_x > kA4Height + 1e-9) {
    throw UsageError(path + ": the board's sheet (" + std::to_string(sh.extent_y * 1000) + " x " +
                     std::to_string(sh.extent_x * 1000) + " mm) does not fit an A4 page");
  }
  const double px_per_m = o.dpi / 0.0254;
  const cv::Mat sheet = sim::PrintableSheet(board, px_per_m);
  cv::Mat page(static_cast<int>(std::lround(kA4Height * px_per_m)),
               static_cast<int>(std::lround(kA4Width * px_per_m)), CV_8UC1, cv::Scalar(255));
  const int x0 = (page.cols - sheet.cols) / 2, y0 = (page.rows - sheet.rows) / 2;
  sheet.copyTo(page(cv::Rect(x0, y0, sheet.cols, sheet.rows)));

  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", page, png)) throw std::runtime_error("PNG encoding failed");
  png = WithPhys(png, static_cast<std::uint32_t>(std::lround(px_per_m)));
  std::ofstream out(o.out, std::ios::binary);
  out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  if (!out) throw UsageError("--out '" + o.out + "': cannot write the file");
  return 0;
}

}  // namespace quadland::app
