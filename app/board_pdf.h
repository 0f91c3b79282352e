// The printable board as a vector PDF (cairo): an A4 portrait page (media box 595.28 x 841.89
// pt) at true scale, each marker one filled path of its black cells (runs of cells along a row
// as rectangles), the reference dot, a 10 cm scale bar, and the board's name, dictionary and
// ids in the largest free margin of the page (rotated along it when it runs up the page).
#pragma once

#include <string>

#include "estimator/board.h"

namespace quadland::app {

inline constexpr double kA4WidthMm = 210.0;
inline constexpr double kA4HeightMm = 297.0;

// Writes `board` (its sheet centred on the page, as the PNG) to `path`. `name` is printed in
// the margin. Throws UsageError when the sheet does not fit A4 or the file cannot be written.
void WriteBoardPdf(const estimator::Board& board, const std::string& name, const std::string& path);

}  // namespace quadland::app
