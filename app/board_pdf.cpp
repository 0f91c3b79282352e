#include "app/board_pdf.h"

#include <cairo-pdf.h>
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "app/commands.h"
#include "sim/board_texture.h"

namespace quadland::app {
namespace {

using estimator::Board;
using estimator::BoardMarker;

constexpr double kPtPerMm = 72.0 / 25.4;
constexpr double kPrinterEdgeMm = 5.0;     // most printers leave this unprinted
constexpr double kScaleBarMm = 100.0;      // the 10 cm scale bar
constexpr double kMarginLengthMm = 110.0;  // a label area holds the bar and its labels
constexpr double kMinQuietMm = 3.0;        // text keeps at least this from a marker

// Where G lands on the page [mm], u to the right, v down: the sheet centred on the page, top of
// the sheet = +X_G, left = +Y_G (as printed, estimator/board.h).
struct PagePlacement {
  double top_x = 0, left_y = 0, u0 = 0, v0 = 0;
  double U(double y_G) const { return u0 + (left_y - y_G) * 1000.0; }
  double V(double x_G) const { return v0 + (top_x - x_G) * 1000.0; }
};

PagePlacement Place(const Board& b) {
  PagePlacement p;
  p.top_x = b.sheet.centre_G.x() + 0.5 * b.sheet.extent_x;
  p.left_y = b.sheet.centre_G.y() + 0.5 * b.sheet.extent_y;
  p.u0 = 0.5 * (kA4WidthMm - b.sheet.extent_y * 1000.0);
  p.v0 = 0.5 * (kA4HeightMm - b.sheet.extent_x * 1000.0);
  return p;
}

// One marker: its black cells as one filled path, each run of black cells in a row one
// rectangle (a single fill, so rasterisers leave no seams between cells).
void DrawMarker(cairo_t* cr, const Board& board, const BoardMarker& m, const PagePlacement& pp) {
  const cv::Mat cells = sim::MarkerCells(m.id, board.dictionary);
  const double cell_mm = m.size * 1000.0 / cells.cols;
  const double u_left = pp.U(m.p_G->y() + 0.5 * m.size);
  const double v_top = pp.V(m.p_G->x() + 0.5 * m.size);
  for (int r = 0; r < cells.rows; ++r) {
    for (int c = 0; c < cells.cols;) {
      if (cells.at<std::uint8_t>(r, c)) {
        ++c;
        continue;
      }
      int end = c;
      while (end < cells.cols && !cells.at<std::uint8_t>(r, end)) ++end;
      cairo_rectangle(cr, u_left + c * cell_mm, v_top + r * cell_mm, (end - c) * cell_mm, cell_mm);
      c = end;
    }
  }
  cairo_fill(cr);
}

// The label area: a free rectangle of the page [mm] clear of every marker's quiet zone.
struct LabelArea {
  double u = 0, v = 0, width = 0, height = 0;  // page mm, u right, v down
  bool vertical = false;                       // its long side runs up the page
  double Thickness() const { return vertical ? width : height; }
  double Length() const { return vertical ? height : width; }
};

// Free 1 mm cells of the page (printer edge, markers grown by half a cell, at least 3 mm, and
// the reference dot blocked).
std::vector<std::vector<bool>> FreeGrid(const Board& b, const PagePlacement& pp, double edge) {
  const int cols = static_cast<int>(kA4WidthMm), rows = static_cast<int>(kA4HeightMm);
  std::vector<std::vector<bool>> free(rows, std::vector<bool>(cols, true));
  auto block = [&](double u0, double v0, double u1, double v1) {
    const int c0 = std::max(0, static_cast<int>(std::floor(u0)));
    const int c1 = std::min(cols, static_cast<int>(std::ceil(u1)));
    const int r0 = std::max(0, static_cast<int>(std::floor(v0)));
    const int r1 = std::min(rows, static_cast<int>(std::ceil(v1)));
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c) free[r][c] = false;
  };
  block(0, 0, kA4WidthMm, edge);
  block(0, kA4HeightMm - edge, kA4WidthMm, kA4HeightMm);
  block(0, 0, edge, kA4HeightMm);
  block(kA4WidthMm - edge, 0, kA4WidthMm, kA4HeightMm);
  for (const BoardMarker& m : b.markers) {
    if (!m.p_G) continue;
    const double q = std::max(kMinQuietMm, 0.5 * m.size * 1000.0 / b.MarkerCells());
    const double h = 0.5 * m.size * 1000.0;
    const double u = pp.U(m.p_G->y()), v = pp.V(m.p_G->x());
    block(u - h - q, v - h - q, u + h + q, v + h + q);
  }
  block(pp.U(0) - 4, pp.V(0) - 4, pp.U(0) + 4, pp.V(0) + 4);
  return free;
}

// The thickest free rectangle at least kMarginLengthMm long, up the page or across it.
LabelArea FindLabelArea(const std::vector<std::vector<bool>>& free) {
  const int rows = static_cast<int>(free.size()), cols = static_cast<int>(free[0].size());
  const int need = static_cast<int>(kMarginLengthMm);
  LabelArea best;
  // Up the page: per row, the free run length upwards in each column; columns whose run is long
  // enough form the candidates.
  std::vector<int> up(cols, 0);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) up[c] = free[r][c] ? up[c] + 1 : 0;
    for (int c = 0; c < cols;) {
      if (up[c] < need) {
        ++c;
        continue;
      }
      int end = c, len = up[c];
      while (end < cols && up[end] >= need) len = std::min(len, up[end++]);
      if (end - c > best.Thickness()) {
        best = {static_cast<double>(c), static_cast<double>(r + 1 - len),
                static_cast<double>(end - c), static_cast<double>(len), true};
      }
      c = end;
    }
  }
  // Across the page: the same with rows and columns exchanged.
  std::vector<int> left(rows, 0);
  for (int c = 0; c < cols; ++c) {
    for (int r = 0; r < rows; ++r) left[r] = free[r][c] ? left[r] + 1 : 0;
    for (int r = 0; r < rows;) {
      if (left[r] < need) {
        ++r;
        continue;
      }
      int end = r, len = left[r];
      while (end < rows && left[end] >= need) len = std::min(len, left[end++]);
      if (end - r > best.Thickness()) {
        best = {static_cast<double>(c + 1 - len), static_cast<double>(r), static_cast<double>(len),
                static_cast<double>(end - r), false};
      }
      r = end;
    }
  }
  return best;
}

std::string Mm(double m) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g mm", std::round(m * 1e4) / 10.0);
  return buf;
}

// The label's text lines: name and printing note, dictionary, ids (wrapped to `width` mm).
std::vector<std::string> LabelLines(cairo_t* cr, const Board& b, const std::string& name,
                                    double width) {
  std::vector<std::string> lines = {name + " - print at 100 % (actual size) on A4",
                                    "dictionary " + b.dictionary.name + " (" +
                                        std::to_string(b.MarkerCells()) + " x " +
                                        std::to_string(b.MarkerCells()) + " cells)"};
  std::string line = "ids:";
  for (const BoardMarker& m : b.markers) {
    std::string item =
        " " + std::to_string(m.id) + " (" + Mm(m.size) + (m.p_G ? "" : ", detect only") + ")";
    if (&m != &b.markers.back()) item += ",";
    cairo_text_extents_t ext;
    cairo_text_extents(cr, (line + item).c_str(), &ext);
    if (ext.x_advance > width && line != "ids:") {
      lines.push_back(line);
      line = "    ";
    }
    line += item;
  }
  lines.push_back(line);
  return lines;
}

void DrawText(cairo_t* cr, double x, double y, const std::string& text, bool right = false) {
  cairo_text_extents_t ext;
  cairo_text_extents(cr, text.c_str(), &ext);
  cairo_move_to(cr, right ? x - ext.x_advance : x, y);
  cairo_show_text(cr, text.c_str());
}

// The scale bar and the text, in the area's frame: x along its length, y across it.
void DrawLabel(cairo_t* cr, const Board& b, const std::string& name, const LabelArea& a) {
  cairo_save(cr);
  if (a.vertical) {
    cairo_translate(cr, a.u, a.v + a.height);
    cairo_rotate(cr, -M_PI / 2);  // x up the page, y to the right
  } else {
    cairo_translate(cr, a.u, a.v);
  }
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  // Nominal layout 2.5 mm text; scaled down when the area is thinner than it needs.
  double s = 1.0;
  std::vector<std::string> lines;
  for (int pass = 0; pass < 3; ++pass) {
    cairo_set_font_size(cr, 2.5 * s);
    lines = LabelLines(cr, b, name, a.Length() - 2.0);
    const double need = 11.5 + 3.4 * static_cast<double>(lines.size() - 1) + 1.0;
    s = std::min(1.0, a.Thickness() / need);
  }
  cairo_set_font_size(cr, 2.5 * s);
  const double x0 = 1.0, y0 = 1.0 * s, bar_h = 3.0 * s;
  cairo_set_line_width(cr, 0.15);
  for (int k = 0; k < 10; ++k) {
    cairo_rectangle(cr, x0 + k * kScaleBarMm / 10, y0, kScaleBarMm / 10, bar_h);
    if (k % 2 == 0) cairo_fill_preserve(cr);
    cairo_stroke(cr);
  }
  DrawText(cr, x0, y0 + bar_h + 3.0 * s, "0");
  DrawText(cr, x0 + 0.5 * kScaleBarMm - 0.8 * s, y0 + bar_h + 3.0 * s, "5");
  DrawText(cr, x0 + kScaleBarMm, y0 + bar_h + 3.0 * s, "10 cm", true);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    DrawText(cr, x0, (11.5 + 3.4 * static_cast<double>(i)) * s, lines[i]);
  }
  cairo_restore(cr);
}

struct CairoDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};

}  // namespace

void WriteBoardPdf(const Board& board, const std::string& name, const std::string& path) {
  const estimator::BoardSheet& sh = board.sheet;
  if (sh.extent_y * 1000.0 > kA4WidthMm + 1e-6 || sh.extent_x * 1000.0 > kA4HeightMm + 1e-6) {
    throw UsageError(board.source + ": the board's sheet does not fit an A4 page");
  }
  const PagePlacement pp = Place(board);
  LabelArea area = FindLabelArea(FreeGrid(board, pp, kPrinterEdgeMm));
  if (area.Thickness() <= 0) area = FindLabelArea(FreeGrid(board, pp, 1.0));
  if (area.Thickness() <= 0) {
    throw UsageError(board.source + ": no free margin of " + Mm(kMarginLengthMm / 1000.0) +
                     " on the page for the scale bar and the label");
  }
  std::unique_ptr<cairo_surface_t, CairoDeleter> surface(
      cairo_pdf_surface_create(path.c_str(), kA4WidthMm * kPtPerMm, kA4HeightMm * kPtPerMm));
  cairo_pdf_surface_set_metadata(surface.get(), CAIRO_PDF_METADATA_TITLE, name.c_str());
  cairo_pdf_surface_set_metadata(surface.get(), CAIRO_PDF_METADATA_CREATOR, "quadland board");
  std::unique_ptr<cairo_t, CairoDeleter> cr(cairo_create(surface.get()));
  cairo_scale(cr.get(), kPtPerMm, kPtPerMm);  // user units: millimetres of the page
  cairo_set_source_rgb(cr.get(), 0, 0, 0);
  cairo_set_fill_rule(cr.get(), CAIRO_FILL_RULE_WINDING);
  for (const BoardMarker& m : board.markers) {
    if (m.p_G) DrawMarker(cr.get(), board, m, pp);
  }
  cairo_arc(cr.get(), pp.U(0), pp.V(0), 0.5 * sim::kReferenceDotDiameter * 1000.0, 0, 2 * M_PI);
  cairo_fill(cr.get());
  DrawLabel(cr.get(), board, name, area);
  cairo_show_page(cr.get());
  cr.reset();
  cairo_surface_finish(surface.get());
  const cairo_status_t st = cairo_surface_status(surface.get());
  if (st != CAIRO_STATUS_SUCCESS) {
    throw UsageError("--out '" + path + "': cannot write the PDF (" + cairo_status_to_string(st) +
                     ")");
  }
}

}  // namespace quadland::app
