// The marker board of the docking station (thesis Table 3.2 format, SPEC §3.1).
//
// File format, one marker a line, '#' starts a comment, spaces optional:
//   id = size_in_m                          -> detectable, takes no part in the board pose
//   id = size_in_m (disp_x,disp_y,disp_z)   -> centre of the marker relative to the
//                                              reference point, in G [m]
// Markers lie in the board plane, printed upright: corner order top-left, top-right,
// bottom-right, bottom-left (OpenCV / Eq. 3.1), "top" = +X_G, "left" = +Y_G, so the marker of
// side s centred at c has corners c + (s/2, s/2, 0), c + (s/2, -s/2, 0), c + (-s/2, -s/2, 0),
// c + (-s/2, s/2, 0). Dictionary: DICT_ARUCO_ORIGINAL (ids 0..1023).
//
// Extension (not in the thesis' table, optional, at most once): the printed sheet,
//   sheet = extent_x x extent_y (centre_x,centre_y,centre_z)
// its extent along X_G and Y_G [m] and its centre in G [m] (the default A4 portrait board:
// `sheet = 0.297 x 0.210 (0.089,0.0545,0)`). Without it the sheet is the bounding box of the
// positioned markers grown by one marker cell (s/7) of the largest marker, at least 10 mm.
//
// Rules checked (ConfigError with file and line): syntax, id in 0..1023, unique ids,
// 0 < size <= 2 m, finite numbers, no two positioned markers (in one plane) overlapping or
// closer than half a cell (size/14) of the larger one (the white gap the detector needs),
// every positioned marker inside an explicit sheet, at least one marker.
#pragma once

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/geometry.h"

namespace quadland::estimator {

struct BoardMarker {
  int id = 0;
  double size = 0.0;        // [m] side of the black square (outer edge of the border)
  std::optional<Vec3> p_G;  // [m] centre in G; nullopt: detectable only
  int line = 0;             // 1-based line in the board file (for messages)

  // The four corners in G, TL, TR, BR, BL. Precondition: p_G has a value.
  std::array<Vec3, 4> CornersG() const;
};

// The printed sheet, axis-aligned in G.
struct BoardSheet {
  double extent_x = 0.0;         // [m] along X_G
  double extent_y = 0.0;         // [m] along Y_G
  Vec3 centre_G = Vec3::Zero();  // [m]
  int line = 0;                  // 0: derived, not from the file
};

// Number of cells across a DICT_ARUCO_ORIGINAL marker including its black border (5 + 2).
inline constexpr int kMarkerCells = 7;

struct Board {
  std::vector<BoardMarker> markers;  // file order
  std::string source;                // file it came from ("" if built in code)
  BoardSheet sheet;                  // explicit (line > 0) or derived by ParseBoard

  const BoardMarker* Find(int id) const;  // nullptr when the id is not on the board
  // Reference point in G is the origin by definition.
};

// Parses board text; `file` is only used in messages. Throws config::ConfigError (file, line,
// key = the marker id or "line", rule) for: bad syntax, id outside 0..1023, duplicate id,
// size <= 0 or > 2 m, non-finite numbers, overlapping positioned markers, an empty board.
Board ParseBoard(const std::string& text, const std::string& file);
// Reads and parses a board file (ConfigError when unreadable).
Board LoadBoard(const std::string& path);

}  // namespace quadland::estimator
