#include "sim/board_texture.h"

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "common/rng.h"

namespace quadland::sim {
namespace {

std::uint8_t Grey(double albedo) {
  return static_cast<std::uint8_t>(std::clamp(albedo, 0.0, 1.0) * 255.0 + 0.5);
}

}  // namespace

cv::Mat MarkerCells(int id, const estimator::MarkerDictionary& dict) {
  const cv::Ptr<cv::aruco::Dictionary> cv_dict = cv::aruco::getPredefinedDictionary(dict.opencv_id);
  if (id < 0 || id >= cv_dict->bytesList.rows) {
    throw std::invalid_argument("MarkerCells: id " + std::to_string(id) + " outside " + dict.name);
  }
  // Rotation 0 of the codeword is the marker as printed upright (what drawMarker draws).
  const cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(
      cv_dict->bytesList.rowRange(id, id + 1), cv_dict->markerSize);
  const int n = cv_dict->markerSize + 2;  // one black border cell on each side
  cv::Mat cells(n, n, CV_8UC1, cv::Scalar(0));
  bits.copyTo(cells(cv::Rect(1, 1, cv_dict->markerSize, cv_dict->markerSize)));
  return cells;
}

cv::Mat MarkerTexture(int id, int texels_per_cell, int margin_texels, const PrintAlbedo& albedo,
                      const estimator::MarkerDictionary& dict) {
  const cv::Mat cells = MarkerCells(id, dict);
  const int n = cells.cols * texels_per_cell + 2 * margin_texels;
  cv::Mat tex(n, n, CV_8UC1, cv::Scalar(Grey(albedo.paper)));
  const std::uint8_t black = Grey(albedo.ink);
  for (int r = 0; r < cells.rows; ++r) {
    for (int c = 0; c < cells.cols; ++c) {
      if (cells.at<std::uint8_t>(r, c)) continue;
      tex(cv::Rect(margin_texels + c * texels_per_cell, margin_texels + r * texels_per_cell,
                   texels_per_cell, texels_per_cell))
          .setTo(black);
    }
  }
  return tex;
}

std::vector<cv::Mat> MipChain(const cv::Mat& level0, int levels) {
  std::vector<cv::Mat> chain{level0};
  for (int l = 1; l < levels; ++l) {
    const cv::Mat& prev = chain.back();
    if (prev.cols % 2 || prev.rows % 2) {
      throw std::invalid_argument("MipChain: size not divisible by 2^(levels-1)");
    }
    cv::Mat next;
    // INTER_AREA at exactly half size is the 2x2 mean (rounded).
    cv::resize(prev, next, cv::Size(prev.cols / 2, prev.rows / 2), 0, 0, cv::INTER_AREA);
    chain.push_back(next);
  }
  return chain;
}

cv::Mat ReferenceDotTexture(int size, const PrintAlbedo& albedo) {
  constexpr int kSuper = 8;
  const double radius = 0.5 * size * (kReferenceDotDiameter / kReferenceDotSquare);
  cv::Mat tex(size, size, CV_8UC1);
  const double paper = albedo.paper * 255.0, ink = albedo.ink * 255.0;
  for (int r = 0; r < size; ++r) {
    for (int c = 0; c < size; ++c) {
      int inside = 0;
      for (int i = 0; i < kSuper; ++i) {
        for (int j = 0; j < kSuper; ++j) {
          const double y = r + (i + 0.5) / kSuper - 0.5 * size;
          const double x = c + (j + 0.5) / kSuper - 0.5 * size;
          inside += (x * x + y * y <= radius * radius);
        }
      }
      const double f = static_cast<double>(inside) / (kSuper * kSuper);
      tex.at<std::uint8_t>(r, c) = cv::saturate_cast<std::uint8_t>(paper + f * (ink - paper));
    }
  }
  return tex;
}

namespace {

// size x size uniform values in [0, 1) (CV_32F), drawn row by row.
cv::Mat WhiteNoise(int size, Rng& rng) {
  cv::Mat m(size, size, CV_32F);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) m.at<float>(r, c) = static_cast<float>(rng.Uniform());
  return m;
}

// Tileable smooth noise: a periodic grid x grid lattice of uniform values, cubic-upsampled to
// size x size (CV_32F, about [0, 1]).
cv::Mat PeriodicNoise(int size, int grid, Rng& rng) {
  const cv::Mat lattice = WhiteNoise(grid, rng);
  const int pad = 2, scale = size / grid;
  cv::Mat padded, up;
  cv::copyMakeBorder(lattice, padded, pad, pad, pad, pad, cv::BORDER_WRAP);
  cv::resize(padded, up, cv::Size(), scale, scale, cv::INTER_CUBIC);
  return up(cv::Rect(pad * scale, pad * scale, size, size)).clone();
}

// Zero mean, unit standard deviation.
cv::Mat Standardised(const cv::Mat& m) {
  cv::Scalar mean, sd;
  cv::meanStdDev(m, mean, sd);
  cv::Mat out = (m - mean[0]) / std::max(sd[0], 1e-9);
  return out;
}

// A weighted sum of standardised layers, standardised, as grey levels of mean and sd.
cv::Mat Grey(const std::vector<std::pair<double, cv::Mat>>& layers, double mean, double sd) {
  cv::Mat acc(layers.front().second.size(), CV_32F, cv::Scalar(0));
  for (const auto& [w, m] : layers) acc += w * Standardised(m);
  cv::Mat out;
  Standardised(acc).convertTo(out, CV_8U, sd, mean);
  return out;
}

}  // namespace

cv::Mat GroundTexture(int size) {
  if (size < 64 || (size & (size - 1))) {
    throw std::invalid_argument("GroundTexture: size must be a power of two >= 64");
  }
  Rng rng(0x67726f756e64ull, Stream::kScene);  // fixed: the ground looks the same in every run
  cv::Mat acc(size, size, CV_32F, cv::Scalar(0));
  double amplitude = 1.0, total = 0.0;
  for (int grid = 4; grid <= size / 8; grid *= 2) {
    acc += amplitude * PeriodicNoise(size, grid, rng);
    total += amplitude;
    amplitude *= 0.6;
  }
  acc /= total;  // about [0.2, 0.8] after averaging the octaves
  double lo = 0, hi = 0;
  cv::minMaxLoc(acc, &lo, &hi);
  cv::Mat out;
  acc.convertTo(out, CV_8U, 110.0 / (hi - lo), 60.0 - 110.0 * lo / (hi - lo));
  return out;
}

cv::Mat GroundTexture(const GroundParams& g, int size) {
  if (size < 64 || (size & (size - 1))) {
    throw std::invalid_argument("GroundTexture: size must be a power of two >= 64");
  }
  Rng rng(0x67726f756e64ull + static_cast<std::uint64_t>(g.type), Stream::kScene);
  switch (g.type) {
    case GroundType::kClouds:
      return GroundTexture(size);
    case GroundType::kGrass:
      return Grey({{0.8, WhiteNoise(size, rng)},
                   {0.5, PeriodicNoise(size, size / 4, rng)},
                   {0.4, PeriodicNoise(size, size / 32, rng)}},
                  90.0, 20.0);
    case GroundType::kConcrete:
      return Grey({{0.6, WhiteNoise(size, rng)},
                   {0.3, PeriodicNoise(size, size / 8, rng)},
                   {0.8, PeriodicNoise(size, 8, rng)}},
                  150.0, 9.0);
    case GroundType::kAsphalt: {
      // Sparse bright stones: 1.5 % of the texels.
      cv::Mat stones = WhiteNoise(size, rng);
      cv::threshold(stones, stones, 0.985, 1.0, cv::THRESH_BINARY);
      return Grey({{1.0, WhiteNoise(size, rng)},
                   {0.25, PeriodicNoise(size, size / 16, rng)},
                   {0.5, stones}},
                  65.0, 13.0);
    }
    case GroundType::kImage: {
      const cv::Mat img = cv::imread(g.image, cv::IMREAD_GRAYSCALE);
      if (img.empty()) throw std::runtime_error(g.image + ": cannot read the ground image");
      cv::Mat out;
      cv::resize(img, out, cv::Size(size, size), 0, 0, cv::INTER_AREA);
      return out;
    }
  }
  return GroundTexture(size);
}

cv::Mat PrintableSheet(const estimator::Board& board, double px_per_m) {
  const estimator::BoardSheet& sh = board.sheet;
  const int cols = static_cast<int>(std::lround(sh.extent_y * px_per_m));
  const int rows = static_cast<int>(std::lround(sh.extent_x * px_per_m));
  cv::Mat img(rows, cols, CV_8UC1, cv::Scalar(255));
  const double top_x = sh.centre_G.x() + 0.5 * sh.extent_x;   // X_G of row 0's top edge
  const double left_y = sh.centre_G.y() + 0.5 * sh.extent_y;  // Y_G of column 0's left edge
  auto row_of = [&](double x) { return static_cast<int>(std::lround((top_x - x) * px_per_m)); };
  auto col_of = [&](double y) { return static_cast<int>(std::lround((left_y - y) * px_per_m)); };
  for (const auto& m : board.markers) {
    if (!m.p_G) continue;
    const cv::Mat cells = MarkerCells(m.id, board.dictionary);
    const double cell = m.size / cells.cols;
    const double x0 = m.p_G->x() + 0.5 * m.size, y0 = m.p_G->y() + 0.5 * m.size;  // TL
    for (int r = 0; r < cells.rows; ++r) {
      for (int c = 0; c < cells.cols; ++c) {
        if (cells.at<std::uint8_t>(r, c)) continue;
        const int r0 = row_of(x0 - r * cell), r1 = row_of(x0 - (r + 1) * cell);
        const int c0 = col_of(y0 - c * cell), c1 = col_of(y0 - (c + 1) * cell);
        cv::Rect rect(c0, r0, c1 - c0, r1 - r0);
        rect &= cv::Rect(0, 0, cols, rows);
        img(rect).setTo(0);
      }
    }
  }
  // Reference dot at the origin of G.
  const double rdot = 0.5 * kReferenceDotDiameter * px_per_m;
  cv::circle(img, cv::Point(col_of(0.0), row_of(0.0)), static_cast<int>(std::lround(rdot)),
             cv::Scalar(0), cv::FILLED, cv::LINE_AA);
  return img;
}

}  // namespace quadland::sim
