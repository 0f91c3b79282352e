// Board textures generated from the ArUco dictionary at load time (issue 3; never a stored
// picture). Used by the OSMesa renderer (sim/renderer.h) and by `quadland board` (printing).
//
// A marker is (bits + 2) x (bits + 2) cells: a black border one cell wide around the code bits of
// the board's dictionary (bit 1 = white): 7 x 7 for DICT_ARUCO_ORIGINAL, 8 x 8 for
// DICT_APRILTAG_36h11 (estimator/board.h). The cell grid is drawn exactly: cell edges lie on
// texel edges, so with bilinear filtering an edge between a black and a white cell lies exactly
// where the geometry puts it, at every mipmap level whose cell is at least one texel wide.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "estimator/board.h"

namespace quadland::sim {

// Albedos (reflectance, 0..1) of the printed sheet.
struct PrintAlbedo {
  double paper = 0.90;  // [-] white paper
  double ink = 0.04;    // [-] black laser-printer toner
};

// The cells of marker `id` of `dict` (CV_8UC1, dict.Cells() square, 0 = black, 1 = white), from
// the dictionary's bytes. Throws std::invalid_argument unless 0 <= id < dict.size.
cv::Mat MarkerCells(int id,
                    const estimator::MarkerDictionary& dict = estimator::DefaultMarkerDictionary());

// A marker texture: the cells at `texels_per_cell` each, surrounded by a white quiet zone of
// `margin_texels` on every side; grey levels = albedo * 255. Size cells * tpc + 2 * margin square.
cv::Mat MarkerTexture(
    int id, int texels_per_cell, int margin_texels, const PrintAlbedo& albedo,
    const estimator::MarkerDictionary& dict = estimator::DefaultMarkerDictionary());

// Box-filtered mipmap chain of `level0` (each level the exact 2x2 mean of the previous),
// `levels` images including level 0. Precondition: the size is divisible by 2^(levels-1).
std::vector<cv::Mat> MipChain(const cv::Mat& level0, int levels);

// The reference-dot texture: a black disc of diameter 0.75 * size centred on a white square
// (anti-aliased by 8x8 supersampling). size in texels.
cv::Mat ReferenceDotTexture(int size, const PrintAlbedo& albedo);
// Physical size [m] of the reference-dot texture's square and of the black disc.
inline constexpr double kReferenceDotSquare = 0.004;
inline constexpr double kReferenceDotDiameter = 0.003;

// Procedural ground texture: smooth multi-octave value noise (concrete/grass-like blotches),
// grey levels in about [60, 170], tileable, fixed seed (deterministic). Low contrast and no
// sharp square edges so it never forms a marker candidate. size must be a power of two.
cv::Mat GroundTexture(int size);

// The ground's look (scene section camera_sim.ground). The procedural types are tileable, from
// fixed seeds, and differ in mean grey, contrast and how much of it is fine grain (texels are
// ~4 mm on the 2 m tile; "grain" = the share of the standard deviation left after a Gaussian
// blur of 2 texels):
//   clouds    GroundTexture: mean ~110, sd ~20, grain ~0.03 (smooth blotches; the default)
//   grass     mean 90, sd 20, grain ~0.8 (blade-sized speckle over darker and lighter tufts)
//   concrete  mean 150, sd 9, grain ~0.55 (light, faint speckle and wide stains)
//   asphalt   mean 65, sd 13, grain ~0.95 (dark aggregate with sparse bright stones)
//   image     a grey image file (`image`), stretched over the tile
enum class GroundType { kClouds, kGrass, kConcrete, kAsphalt, kImage };
struct GroundParams {
  GroundType type = GroundType::kClouds;
  std::string image;  // the file for kImage (resolved path)
  bool operator==(const GroundParams& o) const { return type == o.type && image == o.image; }
};
// The ground tile for `g`, size x size CV_8UC1 (size a power of two >= 64). Throws
// std::runtime_error when the image cannot be read.
cv::Mat GroundTexture(const GroundParams& g, int size);

// The printable sheet at `px_per_m` (CV_8UC1, white 255, black 0): markers at their place,
// the reference dot at the origin, the sheet as in board.sheet. Image rows run along -X_G
// (top = +X_G, printed top), columns along -Y_G (left = +Y_G). Only positioned markers are
// drawn, in the board's dictionary. Cell edges are rounded to the nearest pixel (error <= half a
// pixel).
cv::Mat PrintableSheet(const estimator::Board& board, double px_per_m);

}  // namespace quadland::sim
