// The marker board of the docking station (thesis Table 3.2 format, SPEC §3.1).
//
// File format, one marker a line, '#' starts a comment, spaces optional:
//   id = size_in_m                          -> detectable, takes no part in the board pose
//   id = size_in_m (disp_x,disp_y,disp_z)   -> centre of the marker relative to the
//                                              reference point, in G [m]
// Markers lie in the board plane, printed upright: corner order top-left, top-right,
// bottom-right, bottom-left (OpenCV / Eq. 3.1), "top" = +X_G, "left" = +Y_G, so the marker of
// side s centred at c has corners c + (s/2, s/2, 0), c + (s/2, -s/2, 0), c + (-s/2, -s/2, 0),
// c + (-s/2, s/2, 0).
//
// Dictionary (optional, at most once, anywhere in the file): `dictionary = NAME`, any OpenCV 4.6
// predefined dictionary by its OpenCV name (DICT_4X4_50 ... DICT_7X7_1000, DICT_ARUCO_ORIGINAL,
// DICT_APRILTAG_16h5, DICT_APRILTAG_25h9, DICT_APRILTAG_36h10, DICT_APRILTAG_36h11). Default
// DICT_ARUCO_ORIGINAL (ids 0..1023). Every marker is its code cells plus a black border one
// cell wide (OpenCV's markerBorderBits = 1, the AprilTag black ring): 7 x 7 cells for
// DICT_ARUCO_ORIGINAL, 8 x 8 for DICT_APRILTAG_36h11; `size` is the side of that black square.
//
// Extension (not in the thesis' table, optional, at most once): the printed sheet,
//   sheet = extent_x x extent_y (centre_x,centre_y,centre_z)
// its extent along X_G and Y_G [m] and its centre in G [m] (the default A4 portrait board:
// `sheet = 0.297 x 0.210 (0.089,0.0545,0)`). Without it the sheet is the bounding box of the
// positioned markers grown by one marker cell (s/7 for 7 cells) of the largest marker, at least
// 10 mm.
//
// Each row's columns (unit, range, doc) are stated once, in the row tables of board.cpp: they
// drive parsing, the range checks, DumpBoard and the key reference (docs/config-keys.md).
// Rules checked (ConfigError with file, line and column): syntax, a known dictionary name, id
// inside the dictionary (0..size-1), unique ids, 0 < size <= 2 m, finite numbers, no two positioned
// markers (in one plane) overlapping or closer than half a cell (size/14 for 7 cells) of the larger
// one (the white gap the detector needs), every positioned marker inside an explicit sheet, at
// least one marker.
#pragma once

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/geometry.h"

namespace quadland::config {
struct ReferenceRow;
}  // namespace quadland::config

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

// One OpenCV 4.6 predefined marker dictionary (cv::aruco::PREDEFINED_DICTIONARY_NAME).
struct MarkerDictionary {
  std::string name;    // OpenCV's name, e.g. "DICT_APRILTAG_36h11"
  int opencv_id = 16;  // cv::aruco::PREDEFINED_DICTIONARY_NAME value
  int bits = 5;        // code cells across (Dictionary::markerSize)
  int size = 1024;     // number of markers: ids 0..size-1
  // Cells across a marker including its one-cell black border.
  int Cells() const { return bits + 2; }
};

// Every predefined dictionary of OpenCV 4.6, in its enum order.
const std::vector<MarkerDictionary>& MarkerDictionaries();
// The dictionary called `name` (OpenCV's spelling), nullptr when there is none.
const MarkerDictionary* FindMarkerDictionary(const std::string& name);
// DICT_ARUCO_ORIGINAL, the 10-bit code of thesis 3.2.1: the board default.
const MarkerDictionary& DefaultMarkerDictionary();

struct Board {
  std::vector<BoardMarker> markers;                         // file order
  std::string source;                                       // file it came from ("" if in code)
  BoardSheet sheet;                                         // explicit (line > 0) or derived
  MarkerDictionary dictionary = DefaultMarkerDictionary();  // the `dictionary` line or default
  int dictionary_line = 0;                                  // 0: the default, not from the file

  // Cells across one of this board's markers (border included).
  int MarkerCells() const { return dictionary.Cells(); }

  const BoardMarker* Find(int id) const;  // nullptr when the id is not on the board
  // Reference point in G is the origin by definition.
};

// The board file as text that ParseBoard reads back to the same markers, sheet (when given) and
// dictionary (when given), one row a line, numbers in their shortest exact form. Throws
// std::invalid_argument for a value outside its column's range.
std::string DumpBoard(const Board& board);
// The board file's row tables (columns with unit, range and doc) as key reference rows.
void BoardFileReference(std::vector<config::ReferenceRow>* rows);

// A board-level rule broken: the row it is blamed on (its line; 0 for a board built in code), the
// key ("marker ID", "sheet" or "line") and the rule; key "" when every rule holds.
struct BoardProblem {
  int line = 0;
  std::string key;
  std::string rule;
};
// The rules of a whole board, for boards read from a file and built in code alike: at least one
// marker; ids inside the dictionary and unique; each row's column ranges; no two positioned
// markers in one plane overlapping or closer than half a cell of the larger one; every positioned
// marker on a given sheet (a `sheet` row, or one set in code on a board with no source).
BoardProblem CheckBoard(const Board& board);
// CheckBoard for a board built in code: std::invalid_argument "board: KEY: RULE".
void ValidateBoard(const Board& board);

// Parses board text; `file` is only used in messages. Throws config::ConfigError (file, line,
// key = the marker id, "dictionary" or "line", rule) for: bad syntax, an unknown dictionary,
// an id outside the dictionary, duplicate id,
// size <= 0 or > 2 m, non-finite numbers, overlapping positioned markers, an empty board.
Board ParseBoard(const std::string& text, const std::string& file);
// Reads and parses a board file (ConfigError when unreadable).
Board LoadBoard(const std::string& path);

}  // namespace quadland::estimator
