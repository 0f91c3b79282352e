// ArUco marker detection for the board of the docking station (thesis 3.2.1–3.2.2, SPEC §5).
//
// OpenCV 4.6 contrib aruco, in the board's dictionary (board.h; default DICT_ARUCO_ORIGINAL,
// AprilTag dictionaries decode with the same one-cell black border). All marker sizes are found in
// one pass (the size of a marker is looked up by id in the board after decoding, thesis 3.2.2); ids
// that are not on the board are dropped (and counted). Corners are refined to subpixel accuracy
// (cv::cornerSubPix on the full-resolution image).
//
// Speed (issue 4 e): three measures, each switchable in DetectorConfig.
//  1. One adaptive-threshold window instead of stock's three (3, 13, 23 px).
//  2. A pyramid: when the caller predicts the smallest marker's side (tracking), the candidate
//     search and decoding run on the region downscaled so that marker is `pyramid_target_side`
//     pixels (the idea of Aruco3, Romero-Ramirez et al. 2018: a 16-32 px canonical marker decodes
//     reliably); the corners are then refined on the full-resolution image.
//  3. A region of interest: when the caller knows where the board was (the previous camera pose
//     or fused pose), only the box around the projected board plus a margin is searched; when
//     that finds no board marker the whole frame is searched again, so tracking never loses
//     detections that a full-frame search would make.
// The stock baseline (all OpenCV defaults) is available as DetectorConfig::Stock().
//
// Pixels follow OpenCV: (0,0) is the centre of the top-left pixel. Corner order per marker:
// top-left, top-right, bottom-right, bottom-left of the printed marker (board.h).
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "common/camera_model.h"
#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"
#include "estimator/board.h"

namespace quadland::estimator {

struct DetectorConfig {
  // Adaptive thresholding (cv::aruco::DetectorParameters adaptiveThreshWinSize*): windows
  // min, min+step, ... <= max. [px], odd
  int threshold_window_min = 9;
  int threshold_window_max = 9;
  int threshold_window_step = 10;   // [px]
  double threshold_constant = 7.0;  // [grey levels] (adaptiveThreshConstant)
  // Smallest marker contour perimeter as a fraction of the larger image side (of the full
  // frame, also when a region of interest is searched). [-] 0.005..1. 0.03 = a 5 px side at 640.
  double min_marker_perimeter_rate = 0.03;
  // Polygon approximation accuracy as a fraction of the perimeter [-]
  double polygonal_approx_accuracy_rate = 0.03;
  // Minimum corner distance to the (searched region's) border [px]
  int min_distance_to_border = 3;

  // Subpixel corner refinement. "edges" (default): each side's edge is located to subpixel
  // precision at many points along it (the dark-to-bright half-level crossing across the edge,
  // searched within half a code cell), the points are undistorted with the lens model, a line
  // is fitted per side and adjacent lines are intersected; unbiased for straight edges and
  // symmetric blur. "corner": cv::cornerSubPix, which pulls the corner of a black square
  // inwards by 0.1-0.5 px (more the smaller the marker). "none": the contour polygon.
  std::string refinement = "edges";
  bool subpixel = true;     // "corner" mode on/off (kept for the config key `subpixel`)
  int subpixel_window = 3;  // [px] half window (capped at half a cell)
  int subpixel_max_iterations = 30;
  double subpixel_min_accuracy = 0.01;  // [px]

  // Pyramid: downscale the search image by the largest integer factor n >= 2 that keeps the
  // smallest predicted marker at least this big (no pyramid when n < 2); never upscale; only
  // with a prediction (Detect's expected_min_side_px > 0).
  bool pyramid = true;
  int pyramid_target_side = 32;  // [px]
  // Split pyramid (tracked searches only): when the smallest predicted marker is too small for
  // the pyramid (n < 2) but the largest is predicted >= 2 pyramid_target_side (its size from
  // the smallest one's side and the board's size ratio), the region is searched at half
  // resolution for the big markers (kept when >= 2 pyramid_target_side, else searched again),
  // then every positioned board marker not kept there is searched at full resolution in a box
  // of its own, predicted by the homography of the largest kept marker (plus roi_margin_rate of
  // its side, at least roi_margin_min). Nothing kept at half resolution: the whole region at
  // full resolution, as without the split. At 1 m the default board's big markers are 80-120
  // px and its small ones 30 px: a 211 x 342 full-resolution region becomes a 106 x 171 one and
  // one ~100 x 130 box.
  bool pyramid_split = true;

  // Region-of-interest tracking (used when Detect() is given a hint).
  bool track_roi = true;
  double roi_margin_rate = 0.25;  // [-] 0..2, margin added on each side, fraction of box size
  int roi_margin_min = 16;        // [px] 0..640, at least this margin on each side
  // In a tracked search with a predicted smallest side s (Detect's expected_min_side_px > 0),
  // contours shorter than this fraction of that marker's predicted perimeter 4 s are skipped
  // before polygon fitting and decoding (noise specks, code-cell blobs); never below
  // min_marker_perimeter_rate. 0 disables. [-] 0..1. 0.5 leaves room for a marker that shrinks
  // to half its predicted side between frames (at 15 Hz a climb from 0.15 m to 0.3 m).
  double roi_min_perimeter_fraction = 0.5;

  // All OpenCV defaults, no ROI, no pyramid: the stock baseline of the benchmark.
  static DetectorConfig Stock();
  // Fills cv::aruco::DetectorParameters from this config.
  cv::Ptr<cv::aruco::DetectorParameters> ToOpenCv() const;
};

const config::Schema<DetectorConfig>& DetectorConfigSchema();

// Looking again for board markers the detection missed, where a camera pose puts them
// (MarkerDetector::Recover). A leaf or a cable that touches a marker's border merges with it
// into one contour, and one over its code cells corrupts the code: ArUco drops both.
struct RecoveryConfig {
  bool enabled = false;
  double min_side = 18.0;       // [px] a missing marker is looked for when predicted this big
  double search = 8.0;          // [px] translation searched around the prediction, at least
  double search_rate = 0.5;     // [-] ... this fraction of the marker's predicted side
  int max_cell_errors = 8;      // [cells] of the marker's cells (7 x 7 for a 5 x 5 code) read wrong
  int min_rotation_margin = 6;  // [cells] by which each other rotation of the code reads worse
  double min_contrast = 25.0;   // [grey levels] white cells' mean over black cells'
  int max_frames = 3;           // [frames] an earlier frame's pose predicts this many frames on
  // [s] the flight stack's fused pose predicts for this long after the latest detection
  double max_prediction_age = 1.0;
  // [px] With no pose to predict from and no board marker found, the frame is searched again
  // after a grey closing (square kernels 3, 5, ... up to this side; 0: never), which fills dark
  // strokes narrower than the kernel: a cable across a marker's border or code, while the
  // marker's cells, wider, stay (MarkerDetector::DetectClosed).
  int close_max = 5;
};
const config::Schema<RecoveryConfig>& RecoveryConfigSchema();
// Rejects unknown keys (config::Map::Finish), a window max below its min or an even window size.
DetectorConfig ParseDetectorConfig(config::Map& m);

struct MarkerDetection {
  int id = 0;
  double size = 0.0;                   // [m] from the board
  bool positioned = false;             // the board gives its position (takes part in pose)
  std::array<cv::Point2f, 4> corners;  // [px] TL, TR, BR, BL
};

struct Detections {
  std::vector<MarkerDetection> markers;  // board markers only, ascending id
  // Decoded ids that are not on the board (ignored). Filled by full-frame searches only: a
  // tracked region search decodes against the board's ids alone when the dictionary corrects
  // no bits (DICT_ARUCO_ORIGINAL and OpenCV 4.6's AprilTag ones), so it finds exactly the same
  // board markers without scanning every code for each dark blob that passes the border check).
  std::vector<int> unknown_ids;
  bool used_roi = false;       // the result came from the region of interest
  cv::Rect searched;           // the region that produced the result [px]
  double pyramid_scale = 1.0;  // [-] downscale of the search image (1: full resolution)
};

class MarkerDetector {
 public:
  // camera: the lens model for "edges" refinement (edges are straight only once undistorted);
  // without it the lines are fitted in pixels.
  MarkerDetector(const Board& board, const DetectorConfig& config,
                 std::optional<CameraModel> camera = std::nullopt);

  // Precondition: image is CV_8UC1 or CV_8UC3 (BGR, converted to grey), non-empty.
  // Throws std::invalid_argument otherwise. roi_hint: the region where the board is expected
  // (PredictBoardRoi); ignored when config.track_roi is false.
  // expected_min_side_px: the predicted side of the smallest marker fully in view [px] (0:
  // unknown), used by the pyramid.
  Detections Detect(const cv::Mat& image, const std::optional<cv::Rect>& roi_hint = {},
                    double expected_min_side_px = 0.0) const;

  // The positioned board markers missing from `found` that the camera pose T_G_C predicts fully
  // in view and at least config.min_side big, each looked for near its prediction: the shift
  // within config.search px (or config.search_rate of its side) whose cells best match its code,
  // then its edges (a robust line fit per side, so an occluded stretch does not pull it). Kept only
  // when the cells read as its code at most max_cell_errors wrong, every other rotation of the
  // code at least min_rotation_margin worse, white over black by min_contrast. Needs the
  // camera model (constructor); without it returns nothing. Ascending id.
  std::vector<MarkerDetection> Recover(const cv::Mat& image, const Detections& found,
                                       const Pose& T_G_C, const RecoveryConfig& config) const;

  // The whole frame searched after a grey closing with a square kernel of side 3, then 5, ...
  // up to max_kernel, until one finds a positioned board marker; the corners are then measured
  // again on the frame itself, as Recover measures them. Empty when none does.
  Detections DetectClosed(const cv::Mat& image, int max_kernel) const;

  const DetectorConfig& config() const { return config_; }
  const Board& board() const { return board_; }

 private:
  // min_perimeter_px: contours shorter than this [px, full resolution] are skipped (0: the
  // config's min_marker_perimeter_rate). board_only: decode against the board's ids alone.
  Detections DetectIn(const cv::Mat& grey, const cv::Rect& region, double scale,
                      double min_perimeter_px = 0.0, bool board_only = false,
                      bool refine = true) const;
  // The split pyramid (DetectorConfig::pyramid_split); nullopt when nothing was kept at half
  // resolution. roi: the tracked region; min_side, max_side: predicted marker sides [px].
  std::optional<Detections> DetectSplit(const cv::Mat& grey, const cv::Rect& roi, double min_side,
                                        double max_side) const;
  // Subpixel refinement of detected corners on the full-resolution image (config.refinement).
  void Refine(const cv::Mat& grey, std::vector<MarkerDetection>* markers) const;

  // The grey levels of a marker's ink and of the paper around it.
  struct EdgeLevels {
    double ink = 0.0, paper = 255.0;
  };
  // With levels (Recover): a profile counts only when it runs from near the ink's level to at
  // least halfway to the paper's (the vehicle's shadow darkens the paper; a leaf's or a cable's
  // edge stays darker), and each side's line is fitted again without its outlying points. False
  // when the corners were kept as they were.
  bool RefineEdges(const cv::Mat& grey, MarkerDetection* m,
                   const EdgeLevels* levels = nullptr) const;

  Board board_;
  DetectorConfig config_;
  std::optional<CameraModel> camera_;
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  // The board's ids only (row i is board id board_dictionary_ids_[i]); null when the
  // dictionary corrects bits (then a subset could accept a code the full set gives another id).
  cv::Ptr<cv::aruco::Dictionary> board_dictionary_;
  std::vector<int> board_dictionary_ids_;
  cv::Ptr<cv::aruco::DetectorParameters> params_;
  // Per board marker (board order): its cells, border included, row-major from the printed
  // top-left, 1 = white; empty for an id outside the dictionary.
  std::vector<std::vector<std::uint8_t>> cells_;
};

// The image box of the positioned board markers seen from camera pose T_G_C (camera in G),
// grown by the config's margin and clipped to the image. nullopt when the board is behind the
// camera or the box misses the image. min_side_px (optional out): the smallest side [px] of the
// positioned markers predicted fully inside the image (0 when none).
std::optional<cv::Rect> PredictBoardRoi(const Board& board, const CameraModel& camera,
                                        const Pose& T_G_C, const DetectorConfig& config,
                                        double* min_side_px = nullptr);

// The OpenCV dictionary of the board (board.dictionary; default DICT_ARUCO_ORIGINAL, the 10-bit
// code of thesis 3.2.1).
cv::Ptr<cv::aruco::Dictionary> BoardDictionary(const Board& board);

// The half-resolution image: each pixel the rounded mean of a 2 x 2 block, (a + b + c + d + 2)
// / 4, the same bytes as cv::resize INTER_AREA by a factor of 2 at a fraction of its cost.
// Precondition: CV_8UC1 with even width and height.
void HalveImage(const cv::Mat& src, cv::Mat* dst);

}  // namespace quadland::estimator
