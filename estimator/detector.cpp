#include "estimator/detector.h"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace quadland::estimator {

DetectorConfig DetectorConfig::Stock() {
  DetectorConfig c;
  const cv::aruco::DetectorParameters d;
  c.threshold_window_min = d.adaptiveThreshWinSizeMin;
  c.threshold_window_max = d.adaptiveThreshWinSizeMax;
  c.threshold_window_step = d.adaptiveThreshWinSizeStep;
  c.threshold_constant = d.adaptiveThreshConstant;
  c.min_marker_perimeter_rate = d.minMarkerPerimeterRate;
  c.polygonal_approx_accuracy_rate = d.polygonalApproxAccuracyRate;
  c.min_distance_to_border = d.minDistanceToBorder;
  c.subpixel = false;  // stock: CORNER_REFINE_NONE
  c.refinement = "none";
  c.pyramid = false;
  c.pyramid_split = false;
  c.track_roi = false;
  return c;
}

cv::Ptr<cv::aruco::DetectorParameters> DetectorConfig::ToOpenCv() const {
  auto p = cv::aruco::DetectorParameters::create();
  p->adaptiveThreshWinSizeMin = threshold_window_min;
  p->adaptiveThreshWinSizeMax = threshold_window_max;
  p->adaptiveThreshWinSizeStep = threshold_window_step;
  p->adaptiveThreshConstant = threshold_constant;
  p->minMarkerPerimeterRate = min_marker_perimeter_rate;
  p->polygonalApproxAccuracyRate = polygonal_approx_accuracy_rate;
  p->minDistanceToBorder = min_distance_to_border;
  // Subpixel refinement is done here (Detect), at full resolution and with a window that
  // shrinks with the marker, so OpenCV's own refinement stays off.
  p->cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE;
  p->useAruco3Detection = false;  // our own pyramid (Detect), which never drops small markers
  return p;
}

const config::Schema<DetectorConfig>& DetectorConfigSchema() {
  using C = DetectorConfig;
  static const config::Schema<C> schema = [] {
    config::Schema<C> s("detector config");
    s.Integer("threshold_window_min", &C::threshold_window_min, "px", "[3, 151]",
              "smallest adaptive-threshold window (odd)");
    s.Integer("threshold_window_max", &C::threshold_window_max, "px", "[threshold_window_min, 151]",
              "largest adaptive-threshold window");
    s.Integer("threshold_window_step", &C::threshold_window_step, "px", "[1, 100]", "window step");
    s.Number("threshold_constant", &C::threshold_constant, "grey levels", "[0, 100]",
             "adaptiveThreshConstant");
    s.Number("min_marker_perimeter_rate", &C::min_marker_perimeter_rate, "", "[0.005, 1]",
             "smallest contour perimeter, fraction of the larger image side");
    s.Number("polygonal_approx_accuracy_rate", &C::polygonal_approx_accuracy_rate, "",
             "[0.005, 0.2]", "polygon approximation accuracy, fraction of the perimeter");
    s.Integer("min_distance_to_border", &C::min_distance_to_border, "px", "[0, 50]",
              "smallest corner distance to the searched region's border");
    s.Choice("refinement", &C::refinement,
             {{"edges", "edges"}, {"corner", "corner"}, {"none", "none"}},
             "subpixel corners: edge lines, cv::cornerSubPix, or the contour polygon");
    s.Flag("subpixel", &C::subpixel, "corner mode on/off");
    s.Integer("subpixel_window", &C::subpixel_window, "px", "[1, 20]",
              "half window (capped at half a cell)");
    s.Integer("subpixel_max_iterations", &C::subpixel_max_iterations, "", "[1, 200]",
              "cornerSubPix iterations");
    s.Number("subpixel_min_accuracy", &C::subpixel_min_accuracy, "px", "[1e-4, 1]",
             "cornerSubPix accuracy");
    s.Flag("pyramid", &C::pyramid, "search a downscaled image when tracking");
    s.Integer("pyramid_target_side", &C::pyramid_target_side, "px", "[12, 128]",
              "the smallest predicted marker's side after downscaling");
    s.Flag("pyramid_split", &C::pyramid_split,
           "big markers at half resolution, small ones in boxes of their own");
    s.Flag("track_roi", &C::track_roi, "search only around the predicted board");
    s.Number("roi_margin_rate", &C::roi_margin_rate, "", "[0, 2]",
             "margin on each side, fraction of the box size");
    s.Integer("roi_margin_min", &C::roi_margin_min, "px", "[0, 640]", "at least this margin");
    s.Number("roi_min_perimeter_fraction", &C::roi_min_perimeter_fraction, "", "[0, 1]",
             "tracked search: skip contours shorter than this of the predicted perimeter");
    s.Rule({"threshold_window_min"},
           [](const C& c) { return c.threshold_window_min % 2 == 1 ? "" : "must be odd"; });
    return s;
  }();
  return schema;
}

DetectorConfig ParseDetectorConfig(config::Map& m) { return DetectorConfigSchema().Parse(m); }

const config::Schema<RecoveryConfig>& RecoveryConfigSchema() {
  using R = RecoveryConfig;
  static const config::Schema<R> schema = [] {
    config::Schema<R> s("recovery config");
    s.Flag("enabled", &R::enabled, "look again where the pose puts a missed board marker");
    s.Number("min_side", &R::min_side, "px", "[8, 640]", "smallest predicted side looked for");
    s.Number("search", &R::search, "px", "[0, 64]", "translation searched around the prediction");
    s.Number("search_rate", &R::search_rate, "", "[0, 0.5]",
             "at least this fraction of the marker's predicted side");
    s.Integer("max_cell_errors", &R::max_cell_errors, "cells", "[0, 20]",
              "marker cells (border included) that may read wrong");
    s.Integer("min_rotation_margin", &R::min_rotation_margin, "cells", "[1, 40]",
              "by how much every other rotation of the code must read worse");
    s.Number("min_contrast", &R::min_contrast, "grey levels", "[1, 255]",
             "white cells' mean over the black cells'");
    s.Integer("max_frames", &R::max_frames, "frames", "[0, 30]",
              "an earlier frame's pose predicts this many frames on (0: this frame's only)");
    s.Number("max_prediction_age", &R::max_prediction_age, "s", "[0, 10]",
             "the flight stack's fused pose predicts this long after the latest detection");
    s.Integer("close_max", &R::close_max, "px", "[0, 15]",
              "no pose, no marker: search again closed with kernels 3, 5, ... up to this");
    return s;
  }();
  return schema;
}

cv::Ptr<cv::aruco::Dictionary> BoardDictionary(const Board& board) {
  return cv::aruco::getPredefinedDictionary(board.dictionary.opencv_id);
}

MarkerDetector::MarkerDetector(const Board& board, const DetectorConfig& config,
                               std::optional<CameraModel> camera)
    : board_(board),
      config_(config),
      camera_(std::move(camera)),
      dictionary_(BoardDictionary(board)),
      params_(config.ToOpenCv()) {
  ValidateBoard(board_);
  const int n = board_.MarkerCells(), bits = dictionary_->markerSize;
  for (const BoardMarker& m : board_.markers) {
    std::vector<std::uint8_t> cells;
    if (m.id >= 0 && m.id < dictionary_->bytesList.rows && n == bits + 2) {
      const cv::Mat code = cv::aruco::Dictionary::getBitsFromByteList(
          dictionary_->bytesList.rowRange(m.id, m.id + 1), bits);
      cells.assign(static_cast<std::size_t>(n * n), 0);
      for (int r = 0; r < bits; ++r)
        for (int c = 0; c < bits; ++c)
          cells[static_cast<std::size_t>((r + 1) * n + c + 1)] = code.at<std::uint8_t>(r, c);
    }
    cells_.push_back(std::move(cells));
  }
  if (dictionary_->maxCorrectionBits == 0) {
    cv::Mat rows;
    for (const BoardMarker& m : board_.markers) {
      if (m.id < 0 || m.id >= dictionary_->bytesList.rows) continue;
      rows.push_back(dictionary_->bytesList.row(m.id));
      board_dictionary_ids_.push_back(m.id);
    }
    if (!board_dictionary_ids_.empty()) {
      board_dictionary_ = cv::makePtr<cv::aruco::Dictionary>(rows, dictionary_->markerSize, 0);
    }
  }
}

namespace {

// The image in grey (shared pixels when it is grey already). Throws unless 8-bit grey or BGR.
cv::Mat Grey(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return image;
  if (image.type() != CV_8UC3) {
    throw std::invalid_argument("detector: image must be 8-bit grey or BGR");
  }
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

}  // namespace

Detections MarkerDetector::Detect(const cv::Mat& image, const std::optional<cv::Rect>& roi_hint,
                                  double expected_min_side_px) const {
  if (image.empty()) throw std::invalid_argument("detector: empty image");
  const cv::Mat grey = Grey(image);
  const cv::Rect full(0, 0, grey.cols, grey.rows);
  if (config_.track_roi && roi_hint) {
    cv::Rect roi = *roi_hint & full;
    double scale = 1.0;
    if (config_.pyramid && expected_min_side_px > 0.0) {
      // An integer factor n (smallest marker still >= the target side) and a region whose size
      // is a multiple of n: cv::resize INTER_AREA then takes its fast n x n block-average path
      // (the general fractional-area path costs about as much as the detection it saves).
      const int n =
          static_cast<int>(std::floor(expected_min_side_px / config_.pyramid_target_side));
      if (n >= 2 && roi.width >= 8 * n && roi.height >= 8 * n) {
        roi.width -= roi.width % n;
        roi.height -= roi.height % n;
        scale = 1.0 / n;
      } else if (n < 2 && config_.pyramid_split && roi.area() > 0) {
        // The big markers' predicted side: the smallest one's scaled by the board's size ratio
        // (exact when the smallest marker in view is the board's smallest, an overestimate
        // otherwise, which at worst costs one wasted half-resolution search).
        double s_min = 1e18, s_max = 0.0;
        for (const BoardMarker& m : board_.markers) {
          if (!m.p_G) continue;
          s_min = std::min(s_min, m.size);
          s_max = std::max(s_max, m.size);
        }
        const double max_side = s_max > 0.0 ? expected_min_side_px * s_max / s_min : 0.0;
        if (max_side >= 2.0 * config_.pyramid_target_side) {
          if (auto d = DetectSplit(grey, roi, expected_min_side_px, max_side)) return *d;
        }
      }
    }
    if (roi.area() > 0 && (roi != full || scale < 1.0)) {
      const double min_perimeter = expected_min_side_px > 0.0 ? config_.roi_min_perimeter_fraction *
                                                                    4.0 * expected_min_side_px
                                                              : 0.0;
      Detections d = DetectIn(grey, roi, scale, min_perimeter, true);
      if (!d.markers.empty()) {
        d.used_roi = true;
        return d;
      }
    }
  }
  return DetectIn(grey, full, 1.0);
}

std::optional<Detections> MarkerDetector::DetectSplit(const cv::Mat& grey, const cv::Rect& roi_in,
                                                      double min_side, double max_side) const {
  const cv::Rect full(0, 0, grey.cols, grey.rows);
  cv::Rect roi = roi_in;
  roi.width -= roi.width % 2;
  roi.height -= roi.height % 2;
  if (roi.width < 16 || roi.height < 16) return std::nullopt;
  const double keep_side = 2.0 * config_.pyramid_target_side;  // [px] full resolution
  // Half resolution: only the big markers matter here, so the perimeter floor follows them.
  Detections coarse = DetectIn(
      grey, roi, 0.5, config_.roi_min_perimeter_fraction * 4.0 * std::min(keep_side, max_side),
      true, false);
  std::vector<MarkerDetection> kept;
  for (const MarkerDetection& m : coarse.markers) {
    double side = 1e18;
    for (int k = 0; k < 4; ++k)
      side = std::min(side, cv::norm(m.corners[(k + 1) % 4] - m.corners[k]));
    if (side >= keep_side) kept.push_back(m);
  }
  if (kept.empty()) return std::nullopt;
  Refine(grey, &kept);
  // The plane-to-pixel homography of the largest kept positioned marker (exact for its four
  // corners; the lens distortion it ignores is covered by the box margin).
  // Preferably a marker clear of the image border: one cut by it has a corner on the border
  // (the contour follows the border), and a homography through that corner mispredicts the
  // others by tens of pixels.
  const double border = std::max(4.0, 2.0 * config_.min_distance_to_border);  // [px]
  const auto inside = [&](const cv::Point2f& p, double m) {
    return p.x >= m && p.y >= m && p.x <= grey.cols - 1 - m && p.y <= grey.rows - 1 - m;
  };
  const MarkerDetection* ref = nullptr;
  bool ref_clear = false;
  for (const MarkerDetection& m : kept) {
    if (!m.positioned) continue;
    const bool clear = std::all_of(m.corners.begin(), m.corners.end(),
                                   [&](const cv::Point2f& p) { return inside(p, border); });
    if (ref == nullptr || (clear && !ref_clear) || (clear == ref_clear && m.size > ref->size)) {
      ref = &m;
      ref_clear = clear;
    }
  }
  std::vector<int> expected;  // missing markers predicted well inside the image
  Detections out;
  out.used_roi = true;
  out.searched = roi;
  out.pyramid_scale = 0.5;
  out.markers = kept;
  if (ref != nullptr) {
    const std::array<Vec3, 4> c_ref = board_.Find(ref->id)->CornersG();
    std::vector<cv::Point2f> src, dst(ref->corners.begin(), ref->corners.end());
    for (const Vec3& p : c_ref)
      src.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    const cv::Mat H = cv::getPerspectiveTransform(src, dst);  // CV_64F
    // The boxes of the missing markers, merged where they overlap.
    std::vector<std::pair<cv::Rect, double>> boxes;  // box, smallest predicted side [px]
    for (const BoardMarker& bm : board_.markers) {
      if (!bm.p_G) continue;
      if (std::any_of(kept.begin(), kept.end(),
                      [&](const MarkerDetection& m) { return m.id == bm.id; }))
        continue;
      std::vector<cv::Point2f> g, px;
      for (const Vec3& p : bm.CornersG())
        g.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
      cv::perspectiveTransform(g, px, H);
      float u0 = 1e9f, u1 = -1e9f, v0 = 1e9f, v1 = -1e9f;
      double side = 1e18;
      for (int k = 0; k < 4; ++k) {
        if (!std::isfinite(px[k].x) || !std::isfinite(px[k].y)) return std::nullopt;
        u0 = std::min(u0, px[k].x);
        u1 = std::max(u1, px[k].x);
        v0 = std::min(v0, px[k].y);
        v1 = std::max(v1, px[k].y);
        side = std::min(side, static_cast<double>(cv::norm(px[(k + 1) % 4] - px[k])));
      }
      const double margin = std::max(config_.roi_margin_rate * side, 1.0 * config_.roi_margin_min);
      const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::floor(u0 - margin)),
                                              static_cast<int>(std::floor(v0 - margin))),
                                    cv::Point(static_cast<int>(std::ceil(u1 + margin)) + 1,
                                              static_cast<int>(std::ceil(v1 + margin)) + 1)) &
                           full;
      if (box.area() <= 0) continue;
      boxes.emplace_back(box, side);
      if (std::all_of(px.begin(), px.end(), [&](const cv::Point2f& p) {
            return inside(p, std::max(border, 0.25 * side));
          })) {
        expected.push_back(bm.id);
      }
    }
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      for (std::size_t j = i + 1; j < boxes.size(); ++j) {
        if ((boxes[i].first & boxes[j].first).area() > 0) {
          boxes[i].first |= boxes[j].first;
          boxes[i].second = std::min(boxes[i].second, boxes[j].second);
          boxes.erase(boxes.begin() + static_cast<std::ptrdiff_t>(j));
          j = i;  // rescan: the grown box may now meet boxes already passed
        }
      }
    }
    for (const auto& [box, side] : boxes) {
      const Detections d = DetectIn(
          grey, box, 1.0, config_.roi_min_perimeter_fraction * 4.0 * std::min(side, min_side), true,
          false);
      for (const MarkerDetection& m : d.markers) {
        if (std::none_of(out.markers.begin(), out.markers.end(),
                         [&](const MarkerDetection& o) { return o.id == m.id; })) {
          std::vector<MarkerDetection> one{m};
          Refine(grey, &one);
          out.markers.push_back(one[0]);
        }
      }
    }
    // A marker predicted well inside but not found in its box (misprediction, blur, occlusion):
    // the whole region at full resolution decides, exactly as without the split.
    for (int id : expected) {
      if (std::none_of(out.markers.begin(), out.markers.end(),
                       [&](const MarkerDetection& o) { return o.id == id; })) {
        return std::nullopt;
      }
    }
  }
  std::sort(out.markers.begin(), out.markers.end(),
            [](const MarkerDetection& a, const MarkerDetection& b) { return a.id < b.id; });
  return out;
}

Detections MarkerDetector::DetectIn(const cv::Mat& grey, const cv::Rect& region, double pyr,
                                    double min_perimeter_px, bool board_only, bool refine) const {
  Detections out;
  out.searched = region;
  out.pyramid_scale = pyr;
  cv::Mat view = grey(region);
  if (pyr < 1.0) {
    // The size is fixed here (not by fx, fy) so the mapping below uses the exact ratio resize
    // applied: with an explicit dsize, cv::resize scales by dsize / region size.
    const cv::Size dsize(std::max(1, static_cast<int>(std::lround(region.width * pyr))),
                         std::max(1, static_cast<int>(std::lround(region.height * pyr))));
    // (With Detect's integer factors dsize * n equals the region size exactly.)
    // Factor 2: the 2 x 2 block average (INTER_AREA's fast path). Larger factors: INTER_LINEAR,
    // which samples each n x n block at its centre (the mean of its central 2 x 2 pixels for
    // even n, the central pixel for odd n) and so reads 4 pixels per output pixel instead of
    // n^2; near touchdown (n = 4..6 over most of the frame) the full block average cost more
    // than the whole detection on the small image. The small image only has to find and decode
    // markers >= pyramid_target_side; their corners are refined on the full-resolution image.
    cv::Mat small;
    const int n = static_cast<int>(std::lround(1.0 / pyr));
    if (n == 2 && dsize.width * 2 == region.width && dsize.height * 2 == region.height) {
      HalveImage(view, &small);
    } else {
      cv::resize(view, small, dsize, 0.0, 0.0, n <= 2 ? cv::INTER_AREA : cv::INTER_LINEAR);
    }
    view = small;
  }
  // Back to full-resolution pixels of the whole image: small pixel centre i lies at region
  // pixel (i + 0.5) * inv - 0.5 (pixel centres at integers, OpenCV), plus the region's offset.
  // Why explicit: before this mapping existed, pyramid detections came back in downscaled
  // coordinates, every other tracked frame (issue 4: the alternating reference pixel).
  const double inv_x = static_cast<double>(region.width) / static_cast<double>(view.cols);
  const double inv_y = static_cast<double>(region.height) / static_cast<double>(view.rows);
  const auto to_full = [&](const cv::Point2f& q) {
    return cv::Point2f(static_cast<float>((q.x + 0.5) * inv_x - 0.5 + region.x),
                       static_cast<float>((q.y + 0.5) * inv_y - 0.5 + region.y));
  };

  // The perimeter limits are rates of the searched image's larger side; keep them fixed in
  // pixels of the full frame so a region finds exactly the markers the full frame would.
  cv::Ptr<cv::aruco::DetectorParameters> params = params_;
  const double scale = static_cast<double>(std::max(grey.cols, grey.rows)) /
                       static_cast<double>(std::max(region.width, region.height));
  // A perimeter limit in full-resolution pixels as a rate of the full frame's larger side.
  const double min_rate =
      std::max(config_.min_marker_perimeter_rate,
               min_perimeter_px / static_cast<double>(std::max(grey.cols, grey.rows)));
  if (region.size() != grey.size() || min_rate != config_.min_marker_perimeter_rate) {
    params = cv::makePtr<cv::aruco::DetectorParameters>(*params_);
    params->minMarkerPerimeterRate = min_rate * scale;
    params->maxMarkerPerimeterRate = params_->maxMarkerPerimeterRate * scale;
  }

  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  const bool subset = board_only && board_dictionary_;
  cv::aruco::detectMarkers(view, subset ? board_dictionary_ : dictionary_, corners, ids, params);
  if (subset) {
    for (int& id : ids) id = board_dictionary_ids_[id];
  }

  for (std::size_t i = 0; i < ids.size(); ++i) {
    const BoardMarker* bm = board_.Find(ids[i]);
    if (bm == nullptr) {
      out.unknown_ids.push_back(ids[i]);
      continue;
    }
    if (corners[i].size() != 4) continue;
    MarkerDetection m;
    m.id = ids[i];
    m.size = bm->size;
    m.positioned = bm->p_G.has_value();
    for (int k = 0; k < 4; ++k) m.corners[k] = to_full(corners[i][k]);
    out.markers.push_back(m);
  }
  // A duplicated id (two prints of one marker, or a false decode) makes the correspondence
  // ambiguous: drop every copy rather than guess.
  std::sort(out.markers.begin(), out.markers.end(),
            [](const MarkerDetection& a, const MarkerDetection& b) { return a.id < b.id; });
  std::vector<MarkerDetection> unique;
  for (std::size_t i = 0; i < out.markers.size(); ++i) {
    const bool dup_prev = i > 0 && out.markers[i - 1].id == out.markers[i].id;
    const bool dup_next = i + 1 < out.markers.size() && out.markers[i + 1].id == out.markers[i].id;
    if (!dup_prev && !dup_next) unique.push_back(out.markers[i]);
  }
  out.markers = std::move(unique);
  if (refine) Refine(grey, &out.markers);
  return out;
}

void MarkerDetector::Refine(const cv::Mat& grey, std::vector<MarkerDetection>* markers) const {
  if (config_.refinement == "edges") {
    for (MarkerDetection& m : *markers) RefineEdges(grey, &m);
  } else if (config_.refinement == "corner" && config_.subpixel && !markers->empty()) {
    // Full-resolution refinement. The half window is at most half a code cell (side / 14 for 7
    // cells) so
    // the window never reaches the marker's inner bits or the edge of the sheet (the default
    // board leaves only 6 mm, about a quarter cell, between its big markers and the sheet edge).
    const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                config_.subpixel_max_iterations, config_.subpixel_min_accuracy);
    for (MarkerDetection& m : *markers) {
      double side = 0.0;
      for (int k = 0; k < 4; ++k) {
        side += cv::norm(m.corners[k] - m.corners[(k + 1) % 4]);
      }
      side /= 4.0;
      const int half = std::clamp(static_cast<int>(std::floor(side / (2.0 * board_.MarkerCells()))),
                                  1, config_.subpixel_window);
      if (half < 1) continue;  // a marker under 14 px: keep the polygon's corners
      std::vector<cv::Point2f> pts(m.corners.begin(), m.corners.end());
      cv::cornerSubPix(grey, pts, cv::Size(half, half), cv::Size(-1, -1), crit);
      for (int k = 0; k < 4; ++k) m.corners[k] = pts[k];
    }
  }
}

namespace {

// Bilinear grey value at (x, y); false outside the image.
bool Sample(const cv::Mat& g, double x, double y, double* v) {
  if (!(x >= 0.0 && y >= 0.0 && x <= g.cols - 1.001 && y <= g.rows - 1.001)) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const unsigned char* r0 = g.ptr<unsigned char>(y0);
  const unsigned char* r1 = g.ptr<unsigned char>(y0 + 1);
  *v =
      (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
  return true;
}

// The points of a side minus those off the line fitted through them: residuals above 0.5 px and
// above three times their median are dropped and the line fitted again (at least 4 points
// left). px_per_unit: pixels per unit of the points' coordinates.
bool FitWithoutOutliers(std::vector<cv::Point2d>* pts, cv::Vec4d* line, double px_per_unit) {
  const auto residual = [&](const cv::Point2d& p) {
    return px_per_unit *
           std::abs(((*line)[0] * (p.y - (*line)[3]) - (*line)[1] * (p.x - (*line)[2])));
  };
  std::vector<double> r;
  for (const cv::Point2d& p : *pts) r.push_back(residual(p));
  std::vector<double> sorted = r;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double limit = std::max(0.5, 3.0 * sorted[sorted.size() / 2]);
  std::vector<cv::Point2d> kept;
  for (std::size_t i = 0; i < pts->size(); ++i)
    if (r[i] <= limit) kept.push_back((*pts)[i]);
  if (kept.size() < 4) return false;
  if (kept.size() < pts->size()) cv::fitLine(kept, *line, cv::DIST_L2, 0, 1e-6, 1e-6);
  *pts = std::move(kept);
  return true;
}

}  // namespace

bool MarkerDetector::RefineEdges(const cv::Mat& grey, MarkerDetection* m,
                                 const EdgeLevels* levels) const {
  // Why: cv::cornerSubPix on the outer corner of a black square converges a fraction of a pixel
  // inside it (the gradients near the rounded, blurred tip are diagonal). That shrinks the
  // marker, biasing Z by 2 b / side and the tilt by the difference between markers. Edges, by
  // contrast, are located without bias by their half-level crossing.
  std::array<cv::Point2d, 4> c;
  for (int k = 0; k < 4; ++k) c[k] = cv::Point2d(m->corners[k].x, m->corners[k].y);
  const cv::Point2d centre = (c[0] + c[1] + c[2] + c[3]) * 0.25;
  double side = 0.0;
  for (int k = 0; k < 4; ++k) side += cv::norm(c[(k + 1) % 4] - c[k]);
  side /= 4.0;
  const double cell = side / board_.MarkerCells();
  if (cell < 1.5) return false;  // too small to profile; keep the polygon
  // Search range across the edge: half a cell each way, at most 4 px (the quiet zone outside
  // may be as narrow as a quarter cell at the sheet edge, the first code cell inside may be
  // white, so never further than half a cell).
  const double reach = std::min(0.5 * cell, 4.0);
  const double step = 0.25;
  const int n_prof = static_cast<int>(std::ceil(reach / step));
  std::array<cv::Vec4d, 4> lines;  // (vx, vy, x0, y0) in the fitting domain
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = c[k], b = c[(k + 1) % 4];
    const cv::Point2d dir = (b - a) / std::max(1e-9, cv::norm(b - a));
    cv::Point2d nrm(dir.y, -dir.x);
    if ((0.5 * (a + b) - centre).dot(nrm) < 0) nrm = -nrm;  // outward
    // Stay a cell away from both corners (the other side's edge and the tip's blur).
    const double len = cv::norm(b - a);
    const double margin = std::max(1.0 * cell, 2.0);
    const int n_samp = std::clamp(static_cast<int>((len - 2 * margin) / 1.0), 0, 16);
    std::vector<cv::Point2d> pts;
    for (int i = 0; i < n_samp; ++i) {
      const double s = margin + (len - 2 * margin) * (i + 0.5) / n_samp;
      const cv::Point2d p0 = a + dir * s;
      std::vector<double> prof(2 * n_prof + 1);
      bool inside = true;
      for (int j = -n_prof; j <= n_prof && inside; ++j) {
        const cv::Point2d q = p0 + nrm * (j * step);
        inside = Sample(grey, q.x, q.y, &prof[j + n_prof]);
      }
      if (!inside) continue;
      const auto [lo_it, hi_it] = std::minmax_element(prof.begin(), prof.end());
      const double lo = *lo_it, hi = *hi_it;
      if (hi - lo < 20.0) continue;  // no edge contrast here
      if (levels) {
        const double range = levels->paper - levels->ink;
        if (lo > levels->ink + 0.3 * range || hi < levels->ink + 0.5 * range) continue;
      }
      const double mid = 0.5 * (lo + hi);
      // The crossing nearest the initial edge position (j = 0), dark (inside) to bright.
      double best = 1e9;
      for (int j = 0; j + 1 < static_cast<int>(prof.size()); ++j) {
        if (prof[j] < mid && prof[j + 1] >= mid) {
          const double t = (mid - prof[j]) / (prof[j + 1] - prof[j]);
          const double off = (j + t - n_prof) * step;
          if (std::abs(off) < std::abs(best)) best = off;
        }
      }
      if (std::abs(best) > reach) continue;
      pts.push_back(p0 + nrm * best);
    }
    if (pts.size() < 4) return false;  // keep the polygon corners of this marker
    std::vector<cv::Point2d> fit = pts;
    if (camera_) {
      // The model's exact Newton inverse (camera_model.h), point by point: cheaper than a
      // cv::undistortPoints call per side and not limited to its 5 fixed-point iterations.
      for (cv::Point2d& q : fit) {
        const Eigen::Vector2d n = camera_->Undistort(Eigen::Vector2d(q.x, q.y));
        q = cv::Point2d(n.x(), n.y());
      }
    }
    cv::Vec4d line;
    cv::fitLine(fit, line, cv::DIST_L2, 0, 1e-6, 1e-6);
    if (levels && !FitWithoutOutliers(&fit, &line, camera_ ? camera_->fx : 1.0)) return false;
    lines[k] = line;
  }
  // Corner k is where side k-1 (from corner k-1 to k) meets side k.
  std::array<cv::Point2f, 4> out;
  for (int k = 0; k < 4; ++k) {
    const cv::Vec4d& l1 = lines[(k + 3) % 4];
    const cv::Vec4d& l2 = lines[k];
    const double det = l1[0] * (-l2[1]) - l1[1] * (-l2[0]);
    if (std::abs(det) < 1e-9) return false;
    const double dx = l2[2] - l1[2], dy = l2[3] - l1[3];
    const double t = (dx * (-l2[1]) - dy * (-l2[0])) / det;
    double x = l1[2] + t * l1[0], y = l1[3] + t * l1[1];
    if (camera_) {
      const Eigen::Vector2d px = camera_->Project(Vec3(x, y, 1.0));
      x = px.x();
      y = px.y();
    }
    if (!std::isfinite(x) || !std::isfinite(y)) return false;
    // Farther is implausible; recovered markers, aligned to a pixel already, move less.
    const double limit = levels ? std::max(1.5, 0.4 * cell) : std::max(2.0, 0.5 * cell);
    if (std::hypot(x - c[k].x, y - c[k].y) > limit) return false;
    out[k] = cv::Point2f(static_cast<float>(x), static_cast<float>(y));
  }
  m->corners = out;
  return true;
}

void HalveImage(const cv::Mat& src, cv::Mat* dst) {
  CV_Assert(src.type() == CV_8UC1 && src.cols % 2 == 0 && src.rows % 2 == 0);
  dst->create(src.rows / 2, src.cols / 2, CV_8UC1);
  const int w = dst->cols;
  for (int y = 0; y < dst->rows; ++y) {
    const std::uint8_t* a = src.ptr<std::uint8_t>(2 * y);
    const std::uint8_t* b = src.ptr<std::uint8_t>(2 * y + 1);
    std::uint8_t* d = dst->ptr<std::uint8_t>(y);
    int x = 0;
#if defined(__SSE2__)
    // Sixteen outputs from 32 bytes of each row: pair sums in 16-bit lanes.
    const __m128i lo8 = _mm_set1_epi16(0x00ff), two = _mm_set1_epi16(2);
    const auto pairs = [&](const std::uint8_t* p) {
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
      return _mm_add_epi16(_mm_and_si128(v, lo8), _mm_srli_epi16(v, 8));
    };
    for (; x + 16 <= w; x += 16) {
      const __m128i s0 = _mm_add_epi16(_mm_add_epi16(pairs(a + 2 * x), pairs(b + 2 * x)), two);
      const __m128i s1 =
          _mm_add_epi16(_mm_add_epi16(pairs(a + 2 * x + 16), pairs(b + 2 * x + 16)), two);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(d + x),
                       _mm_packus_epi16(_mm_srli_epi16(s0, 2), _mm_srli_epi16(s1, 2)));
    }
#endif
    for (; x < w; ++x) {
      d[x] =
          static_cast<std::uint8_t>((a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1] + 2) >> 2);
    }
  }
}

std::optional<cv::Rect> PredictBoardRoi(const Board& board, const CameraModel& camera,
                                        const Pose& T_G_C, const DetectorConfig& config,
                                        double* min_side_px) {
  const Pose T_C_G = T_G_C.inverse();
  if (min_side_px) *min_side_px = 0.0;
  double min_side = 1e18;
  double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
  int n = 0;
  for (const BoardMarker& m : board.markers) {
    if (!m.p_G) continue;
    std::array<Eigen::Vector2d, 4> px;
    bool in_view = true;
    int k = 0;
    for (const Vec3& p_G : m.CornersG()) {
      const Vec3 p_C = T_C_G * p_G;
      if (!(p_C.z() > 1e-3)) return std::nullopt;  // board (partly) behind the camera
      const Eigen::Vector2d uv = camera.Project(p_C);
      if (!uv.allFinite()) return std::nullopt;
      px[k++] = uv;
      in_view = in_view && uv.x() >= 0 && uv.y() >= 0 && uv.x() <= camera.width - 1 &&
                uv.y() <= camera.height - 1;
      umin = std::min(umin, uv.x());
      umax = std::max(umax, uv.x());
      vmin = std::min(vmin, uv.y());
      vmax = std::max(vmax, uv.y());
      ++n;
    }
    if (in_view) {
      for (int j = 0; j < 4; ++j) min_side = std::min(min_side, (px[(j + 1) % 4] - px[j]).norm());
    }
  }
  if (n == 0) return std::nullopt;
  if (min_side_px && min_side < 1e17) *min_side_px = min_side;
  const double mu = std::max(config.roi_margin_rate * (umax - umin), 1.0 * config.roi_margin_min);
  const double mv = std::max(config.roi_margin_rate * (vmax - vmin), 1.0 * config.roi_margin_min);
  const double x0 = std::max(0.0, std::floor(umin - mu));
  const double y0 = std::max(0.0, std::floor(vmin - mv));
  const double x1 = std::min(static_cast<double>(camera.width), std::ceil(umax + mu) + 1.0);
  const double y1 = std::min(static_cast<double>(camera.height), std::ceil(vmax + mv) + 1.0);
  if (x1 <= x0 || y1 <= y0) return std::nullopt;
  return cv::Rect(static_cast<int>(x0), static_cast<int>(y0), static_cast<int>(x1 - x0),
                  static_cast<int>(y1 - y0));
}

namespace {

// The marker's cell grid through the homography of its four corners (TL, TR, BR, BL).
struct CellGrid {
  cv::Matx33d H;  // unit square (u right, v down from the printed top-left) -> pixels
  int n = 0;      // cells across

  CellGrid(const std::array<cv::Point2f, 4>& corners, int cells) : n(cells) {
    const std::vector<cv::Point2f> src{{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    const std::vector<cv::Point2f> dst(corners.begin(), corners.end());
    H = cv::Matx33d(cv::getPerspectiveTransform(src, dst));
  }
  cv::Point2d At(double u, double v) const {
    const cv::Vec3d p = H * cv::Vec3d(u, v, 1.0);
    return {p[0] / p[2], p[1] / p[2]};
  }
};

// Cell means from a 3 x 3 grid of bilinear samples around each cell's centre (a quarter cell
// apart); false when a sample falls outside the image.
bool ReadCells(const cv::Mat& grey, const CellGrid& g, std::vector<double>* out) {
  out->assign(static_cast<std::size_t>(g.n * g.n), 0.0);
  for (int r = 0; r < g.n; ++r) {
    for (int c = 0; c < g.n; ++c) {
      double sum = 0.0;
      for (int i = -1; i <= 1; ++i) {
        for (int j = -1; j <= 1; ++j) {
          const cv::Point2d p = g.At((c + 0.5 + 0.25 * j) / g.n, (r + 0.5 + 0.25 * i) / g.n);
          double v = 0.0;
          if (!Sample(grey, p.x, p.y, &v)) return false;
          sum += v;
        }
      }
      (*out)[static_cast<std::size_t>(r * g.n + c)] = sum / 9.0;
    }
  }
  return true;
}

// Cell (r, c) of the code turned by k quarter turns.
std::uint8_t Turned(const std::vector<std::uint8_t>& cells, int n, int r, int c, int k) {
  for (int i = 0; i < k; ++i) {
    const int r0 = r;
    r = n - 1 - c;
    c = r0;
  }
  return cells[static_cast<std::size_t>(r * n + c)];
}

struct CellRead {
  double contrast = 0.0;  // white cells' mean minus black cells' [grey levels]
  int errors = 0;         // cells on the wrong side of the midpoint, as printed
  int other = 0;          // the fewest errors of the three other rotations
};

// The mean of the values where the code is white and where it is black; false without both.
bool CodeMeans(const std::vector<double>& v, const std::vector<std::uint8_t>& cells, double* white,
               double* black) {
  double w = 0.0, b = 0.0;
  int nw = 0, nb = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (cells[i]) {
      w += v[i];
      ++nw;
    } else {
      b += v[i];
      ++nb;
    }
  }
  if (nw == 0 || nb == 0) return false;
  *white = w / nw;
  *black = b / nb;
  return true;
}

CellRead CompareCells(const std::vector<double>& v, const std::vector<std::uint8_t>& cells, int n) {
  CellRead out;
  double w = 0.0, b = 0.0;
  if (!CodeMeans(v, cells, &w, &b)) return out;
  out.contrast = w - b;
  const double mid = 0.5 * (w + b);
  out.other = n * n;
  for (int k = 0; k < 4; ++k) {
    int e = 0;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c)
        e += (v[static_cast<std::size_t>(r * n + c)] > mid) != (Turned(cells, n, r, c, k) != 0);
    if (k == 0) {
      out.errors = e;
    } else {
      out.other = std::min(out.other, e);
    }
  }
  return out;
}

}  // namespace

Detections MarkerDetector::DetectClosed(const cv::Mat& image, int max_kernel) const {
  if (image.empty()) throw std::invalid_argument("detector: empty image");
  const cv::Mat grey = Grey(image);
  cv::Mat closed;
  for (int k = 3; k <= max_kernel; k += 2) {
    cv::morphologyEx(grey, closed, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
    Detections d = Detect(closed);
    if (std::none_of(d.markers.begin(), d.markers.end(),
                     [](const MarkerDetection& m) { return m.positioned; }))
      continue;
    // The edges measured again on the frame itself, robustly (the cable's stretch an outlier):
    // the closing clips a square's corners and leaves a wedge where the cable met the border.
    for (MarkerDetection& m : d.markers) {
      const BoardMarker* bm = board_.Find(m.id);
      if (bm == nullptr) continue;
      const auto i = static_cast<std::size_t>(bm - board_.markers.data());
      std::vector<double> v;
      EdgeLevels levels;
      if (i >= cells_.size() || cells_[i].empty() ||
          !ReadCells(grey, CellGrid(m.corners, board_.MarkerCells()), &v) ||
          !CodeMeans(v, cells_[i], &levels.paper, &levels.ink))
        continue;
      RefineEdges(grey, &m, &levels);
    }
    return d;
  }
  return {};
}

std::vector<MarkerDetection> MarkerDetector::Recover(const cv::Mat& image, const Detections& found,
                                                     const Pose& T_G_C,
                                                     const RecoveryConfig& config) const {
  std::vector<MarkerDetection> out;
  if (!camera_ || image.empty()) return out;
  const cv::Mat grey = Grey(image);
  const Pose T_C_G = T_G_C.inverse();
  const int n = board_.MarkerCells();
  for (std::size_t k = 0; k < board_.markers.size(); ++k) {
    const BoardMarker& bm = board_.markers[k];
    if (!bm.p_G || cells_[k].empty()) continue;
    if (std::any_of(found.markers.begin(), found.markers.end(),
                    [&](const MarkerDetection& m) { return m.id == bm.id; }))
      continue;
    // The prediction: fully in view and big enough to read.
    MarkerDetection m;
    m.id = bm.id;
    m.size = bm.size;
    m.positioned = true;
    bool usable = true;
    int i = 0;
    for (const Vec3& p_G : bm.CornersG()) {
      const Vec3 p_C = T_C_G * p_G;
      const Eigen::Vector2d uv = p_C.z() > 1e-3 ? camera_->Project(p_C) : Eigen::Vector2d(-1, -1);
      const double pad = 2.0;
      usable = usable && uv.allFinite() && uv.x() >= pad && uv.y() >= pad &&
               uv.x() <= grey.cols - 1 - pad && uv.y() <= grey.rows - 1 - pad;
      m.corners[i++] = cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    }
    if (!usable) continue;
    double side = 1e18;
    for (int j = 0; j < 4; ++j)
      side = std::min(side, static_cast<double>(cv::norm(m.corners[(j + 1) % 4] - m.corners[j])));
    if (side < config.min_side) continue;
    // The shift whose samples best match the code: the largest white-over-black difference per
    // unit of the samples' spread (their correlation with the code). Coarse: the cell centres,
    // a third of a cell apart, which tolerates the prediction's scale and rotation. Fine: 1 px
    // apart, three by three samples per cell (a third of a cell from its centre), which peaks
    // only where the cells line up, so the edges start within the reach of their search.
    const CellGrid g0(m.corners, n);
    const std::vector<std::uint8_t>& code = cells_[k];
    std::vector<cv::Point2d> centres;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) centres.push_back(g0.At((c + 0.5) / n, (r + 0.5) / n));
    const int reach_px =
        static_cast<int>(std::ceil(std::max(config.search, config.search_rate * side)));
    const int coarse = std::max(1, static_cast<int>(side / n / 3.0));
    double best = -1.0;
    EdgeLevels levels;
    cv::Point2f shift(0, 0);
    std::vector<double> v;
    const auto score_at = [&](const std::vector<cv::Point2d>& pts,
                              const std::vector<std::uint8_t>& bits, int dx, int dy) {
      v.resize(pts.size());
      double sq = 0.0, sum = 0.0;
      for (std::size_t j = 0; j < pts.size(); ++j) {
        if (!Sample(grey, pts[j].x + dx, pts[j].y + dy, &v[j])) return;
        sum += v[j];
        sq += v[j] * v[j];
      }
      double w = 0.0, b = 0.0;
      if (!CodeMeans(v, bits, &w, &b)) return;
      const double cnt = static_cast<double>(pts.size());
      const double var = sq / cnt - (sum / cnt) * (sum / cnt);
      if (var <= 1e-9) return;
      const double score = (w - b) / std::sqrt(var);
      if (score > best) {
        best = score;
        levels.ink = b;
        levels.paper = w;
        shift = cv::Point2f(static_cast<float>(dx), static_cast<float>(dy));
      }
    };
    for (int dy = -reach_px; dy <= reach_px; dy += coarse)
      for (int dx = -reach_px; dx <= reach_px; dx += coarse) score_at(centres, code, dx, dy);
    if (best <= 0.0) continue;
    std::vector<cv::Point2d> spread;
    std::vector<std::uint8_t> spread_code;
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        for (int i = -1; i <= 1; ++i) {
          for (int j = -1; j <= 1; ++j) {
            spread.push_back(g0.At((c + 0.5 + j / 3.0) / n, (r + 0.5 + i / 3.0) / n));
            spread_code.push_back(code[static_cast<std::size_t>(r * n + c)]);
          }
        }
      }
    }
    const int cx = static_cast<int>(shift.x), cy = static_cast<int>(shift.y);
    best = -1.0;
    for (int dy = cy - coarse + 1; dy < cy + coarse; ++dy)
      for (int dx = cx - coarse + 1; dx < cx + coarse; ++dx) score_at(spread, spread_code, dx, dy);
    if (best <= 0.0) continue;
    for (cv::Point2f& c : m.corners) c += shift;
    if (!RefineEdges(grey, &m, &levels)) continue;
    if (!ReadCells(grey, CellGrid(m.corners, n), &v)) continue;
    const CellRead read = CompareCells(v, code, n);
    if (read.contrast < config.min_contrast || read.errors > config.max_cell_errors ||
        read.other < read.errors + config.min_rotation_margin)
      continue;
    out.push_back(m);
  }
  std::sort(out.begin(), out.end(),
            [](const MarkerDetection& a, const MarkerDetection& b) { return a.id < b.id; });
  return out;
}

}  // namespace quadland::estimator
