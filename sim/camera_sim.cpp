#include "sim/camera_sim.h"

#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define QL_AVX2_DISPATCH 1  // AVX2 paths compiled with target("avx2"), chosen at run time
#endif

#include "common/rng.h"

namespace quadland::sim {
namespace {

using config::Range;

// Irwin–Hall scale: the sum of four uniform bytes has variance 4 (256^2 - 1) / 12 = 147.80^2.
constexpr float kByteSumScale = 1.0f / 147.80f;

// Per-frame stream seed: the trial seed mixed with the frame index.
std::uint64_t FrameSeed(std::uint64_t seed, std::int64_t k) {
  return TrialSeed(seed, static_cast<std::uint64_t>(k));
}

// lowbias32 (C. Wellons, "hash prospector"): a 32-bit integer hash with low bias.
inline std::uint32_t Hash32(std::uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

// The sum of the four bytes of h minus their mean (510): an integer in [-510, 510].
inline int CentredByteSum(std::uint32_t h) {
  const std::uint32_t y = (h & 0x00ff00ffU) + ((h >> 8) & 0x00ff00ffU);
  return static_cast<int>((y & 0xffffU) + (y >> 16)) - 510;
}

struct Exposure {
  float gain = 1.0f;                // [-] used when gain_map is null
  const float* gain_map = nullptr;  // [-] per pixel of the row (vignetting), or null
  float black = 0.0f;               // [DN]
  bool noise = false;
  float read_var = 0.0f;    // [DN^2]
  float shot = 0.0f;        // [DN] variance per DN of signal
  std::uint32_t first = 0;  // hash counter of the row's first pixel (key + index)
};

// One pixel, scalar. The SSE2 path below does the same IEEE operations in the same order (no
// fused multiply-add), so both give identical bytes.
inline std::uint8_t ExposePixel(std::uint8_t in, float g, const Exposure& e, std::uint32_t ctr) {
  float s = static_cast<float>(in) * g + e.black;
  if (e.noise) {
    const float z = static_cast<float>(CentredByteSum(Hash32(ctr))) * kByteSumScale;
    const float var = e.read_var + e.shot * std::max(s, 0.0f);
    s = s + z * std::sqrt(var);
  }
  s = std::min(std::max(s, 0.0f), 255.0f) + 0.5f;
  return static_cast<std::uint8_t>(static_cast<int>(s));
}

#if defined(__SSE2__)
// Low 32 bits of the lane-wise product (SSE2 has no pmulld).
inline __m128i Mul32(__m128i a, __m128i b) {
  const __m128i even = _mm_mul_epu32(a, b);
  const __m128i odd = _mm_mul_epu32(_mm_srli_epi64(a, 32), _mm_srli_epi64(b, 32));
  return _mm_unpacklo_epi32(_mm_shuffle_epi32(even, _MM_SHUFFLE(0, 0, 2, 0)),
                            _mm_shuffle_epi32(odd, _MM_SHUFFLE(0, 0, 2, 0)));
}
#endif

#if defined(QL_AVX2_DISPATCH)
// ExposeRow's first pixels, eight at a time; returns how many it did.
__attribute__((target("avx2"))) int ExposeRowAvx2(const std::uint8_t* src, std::uint8_t* dst, int n,
                                                  const Exposure& e) {
  const __m256 zero_ps = _mm256_setzero_ps(), full = _mm256_set1_ps(255.0f);
  const __m256 half = _mm256_set1_ps(0.5f);
  const __m256 gain = _mm256_set1_ps(e.gain), black = _mm256_set1_ps(e.black);
  const __m256 read_var = _mm256_set1_ps(e.read_var), shot = _mm256_set1_ps(e.shot);
  const __m256 scale = _mm256_set1_ps(kByteSumScale);
  const __m256i lanes = _mm256_set_epi32(7, 6, 5, 4, 3, 2, 1, 0);
  const __m256i c1 = _mm256_set1_epi32(0x7feb352d);
  const __m256i c2 = _mm256_set1_epi32(static_cast<int>(0x846ca68bU));
  const __m256i m8 = _mm256_set1_epi32(0x00ff00ff), m16 = _mm256_set1_epi32(0xffff);
  const __m256i mean = _mm256_set1_epi32(510);
  int u = 0;
  for (; u + 8 <= n; u += 8) {
    const __m256i px =
        _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(src + u)));
    const __m256 g = e.gain_map ? _mm256_loadu_ps(e.gain_map + u) : gain;
    __m256 s = _mm256_add_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(px), g), black);
    if (e.noise) {
      __m256i x = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(e.first + u)), lanes);
      x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 16));
      x = _mm256_mullo_epi32(x, c1);
      x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 15));
      x = _mm256_mullo_epi32(x, c2);
      x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 16));
      const __m256i y =
          _mm256_add_epi32(_mm256_and_si256(x, m8), _mm256_and_si256(_mm256_srli_epi32(x, 8), m8));
      const __m256i sum = _mm256_sub_epi32(
          _mm256_add_epi32(_mm256_and_si256(y, m16), _mm256_srli_epi32(y, 16)), mean);
      const __m256 z = _mm256_mul_ps(_mm256_cvtepi32_ps(sum), scale);
      const __m256 var = _mm256_add_ps(read_var, _mm256_mul_ps(shot, _mm256_max_ps(s, zero_ps)));
      s = _mm256_add_ps(s, _mm256_mul_ps(z, _mm256_sqrt_ps(var)));
    }
    s = _mm256_add_ps(_mm256_min_ps(_mm256_max_ps(s, zero_ps), full), half);
    const __m256i q = _mm256_cvttps_epi32(s);
    const __m128i q16 = _mm_packs_epi32(_mm256_castsi256_si128(q), _mm256_extracti128_si256(q, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(dst + u), _mm_packus_epi16(q16, q16));
  }
  return u;
}
#endif

#if defined(QL_AVX2_DISPATCH)
// ExposeRowAvx2 sixteen pixels at a time (AVX-512 F, BW, DQ): the same IEEE operations in the
// same order (no fused multiply-add in this target either), so the same bytes.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // GCC 12's _mm512_undefined_* values
__attribute__((target("avx512f,avx512bw,avx512dq"))) int ExposeRowAvx512(const std::uint8_t* src,
                                                                         std::uint8_t* dst, int n,
                                                                         const Exposure& e) {
  const __m512 zero_ps = _mm512_setzero_ps(), full = _mm512_set1_ps(255.0f);
  const __m512 half = _mm512_set1_ps(0.5f);
  const __m512 gain = _mm512_set1_ps(e.gain), black = _mm512_set1_ps(e.black);
  const __m512 read_var = _mm512_set1_ps(e.read_var), shot = _mm512_set1_ps(e.shot);
  const __m512 scale = _mm512_set1_ps(kByteSumScale);
  const __m512i lanes = _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  const __m512i c1 = _mm512_set1_epi32(0x7feb352d);
  const __m512i c2 = _mm512_set1_epi32(static_cast<int>(0x846ca68bU));
  const __m512i m8 = _mm512_set1_epi32(0x00ff00ff), m16 = _mm512_set1_epi32(0xffff);
  const __m512i mean = _mm512_set1_epi32(510);
  int u = 0;
  for (; u + 16 <= n; u += 16) {
    const __m512i px =
        _mm512_cvtepu8_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(src + u)));
    const __m512 g = e.gain_map ? _mm512_loadu_ps(e.gain_map + u) : gain;
    __m512 s = _mm512_add_ps(_mm512_mul_ps(_mm512_cvtepi32_ps(px), g), black);
    if (e.noise) {
      __m512i x = _mm512_add_epi32(_mm512_set1_epi32(static_cast<int>(e.first + u)), lanes);
      x = _mm512_xor_si512(x, _mm512_srli_epi32(x, 16));
      x = _mm512_mullo_epi32(x, c1);
      x = _mm512_xor_si512(x, _mm512_srli_epi32(x, 15));
      x = _mm512_mullo_epi32(x, c2);
      x = _mm512_xor_si512(x, _mm512_srli_epi32(x, 16));
      const __m512i y =
          _mm512_add_epi32(_mm512_and_si512(x, m8), _mm512_and_si512(_mm512_srli_epi32(x, 8), m8));
      const __m512i sum = _mm512_sub_epi32(
          _mm512_add_epi32(_mm512_and_si512(y, m16), _mm512_srli_epi32(y, 16)), mean);
      const __m512 z = _mm512_mul_ps(_mm512_cvtepi32_ps(sum), scale);
      const __m512 var = _mm512_add_ps(read_var, _mm512_mul_ps(shot, _mm512_max_ps(s, zero_ps)));
      s = _mm512_add_ps(s, _mm512_mul_ps(z, _mm512_sqrt_ps(var)));
    }
    s = _mm512_add_ps(_mm512_min_ps(_mm512_max_ps(s, zero_ps), full), half);
    // 0 <= s < 256: truncation to bytes is the conversion's own value.
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + u),
                     _mm512_cvtepi32_epi8(_mm512_cvttps_epi32(s)));
  }
  return u;
}
#pragma GCC diagnostic pop

bool Avx512Exposure() {
  static const bool cpu = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512dq");
  return cpu && Avx2Enabled();
}
#endif

void ExposeRow(const std::uint8_t* src, std::uint8_t* dst, int n, const Exposure& e) {
  int u = 0;
#if defined(QL_AVX2_DISPATCH)
  if (Avx512Exposure()) u = ExposeRowAvx512(src, dst, n, e);
  if (Avx2Enabled() && u < n) {
    Exposure rest = e;  // the row from pixel u on
    rest.first += static_cast<std::uint32_t>(u);
    if (rest.gain_map) rest.gain_map += u;
    u += ExposeRowAvx2(src + u, dst + u, n - u, rest);
  }
#endif
#if defined(__SSE2__)
  const __m128i zero = _mm_setzero_si128();
  const __m128 zero_ps = _mm_setzero_ps(), full = _mm_set1_ps(255.0f), half = _mm_set1_ps(0.5f);
  const __m128 gain = _mm_set1_ps(e.gain), black = _mm_set1_ps(e.black);
  const __m128 read_var = _mm_set1_ps(e.read_var), shot = _mm_set1_ps(e.shot);
  const __m128 scale = _mm_set1_ps(kByteSumScale);
  const __m128i lanes = _mm_set_epi32(3, 2, 1, 0);
  const __m128i c1 = _mm_set1_epi32(0x7feb352d), c2 = _mm_set1_epi32(static_cast<int>(0x846ca68bU));
  const __m128i m8 = _mm_set1_epi32(0x00ff00ff), m16 = _mm_set1_epi32(0xffff);
  const __m128i mean = _mm_set1_epi32(510);
  for (; u + 4 <= n; u += 4) {
    std::int32_t four;
    std::memcpy(&four, src + u, 4);
    __m128i px = _mm_unpacklo_epi8(_mm_cvtsi32_si128(four), zero);
    px = _mm_unpacklo_epi16(px, zero);
    const __m128 g = e.gain_map ? _mm_loadu_ps(e.gain_map + u) : gain;
    __m128 s = _mm_add_ps(_mm_mul_ps(_mm_cvtepi32_ps(px), g), black);
    if (e.noise) {
      __m128i x = _mm_add_epi32(_mm_set1_epi32(static_cast<int>(e.first + u)), lanes);
      x = _mm_xor_si128(x, _mm_srli_epi32(x, 16));
      x = Mul32(x, c1);
      x = _mm_xor_si128(x, _mm_srli_epi32(x, 15));
      x = Mul32(x, c2);
      x = _mm_xor_si128(x, _mm_srli_epi32(x, 16));
      const __m128i y =
          _mm_add_epi32(_mm_and_si128(x, m8), _mm_and_si128(_mm_srli_epi32(x, 8), m8));
      const __m128i sum =
          _mm_sub_epi32(_mm_add_epi32(_mm_and_si128(y, m16), _mm_srli_epi32(y, 16)), mean);
      const __m128 z = _mm_mul_ps(_mm_cvtepi32_ps(sum), scale);
      const __m128 var = _mm_add_ps(read_var, _mm_mul_ps(shot, _mm_max_ps(s, zero_ps)));
      s = _mm_add_ps(s, _mm_mul_ps(z, _mm_sqrt_ps(var)));
    }
    s = _mm_add_ps(_mm_min_ps(_mm_max_ps(s, zero_ps), full), half);
    __m128i q = _mm_cvttps_epi32(s);
    q = _mm_packs_epi32(q, q);
    q = _mm_packus_epi16(q, q);
    four = _mm_cvtsi128_si32(q);
    std::memcpy(dst + u, &four, 4);
  }
#endif
  for (; u < n; ++u) {
    dst[u] = ExposePixel(src[u], e.gain_map ? e.gain_map[u] : e.gain, e,
                         e.first + static_cast<std::uint32_t>(u));
  }
}

// Image-mode motion blur (header, step 1): tiles, fixed point.
constexpr int kTileW = 32;        // [px] tile width (two 16-pixel SSE2 blocks)
constexpr int kTileH = 16;        // [px] tile height
constexpr int kRollingTileH = 4;  // [px] tile height with the rolling shutter (header, step 0)
constexpr int kFlowBits = 4;      // sample offsets in 1/16 px
constexpr int kFlowOne = 1 << kFlowBits;
constexpr double kMaxFlow = 500.0;  // [px] offsets are clamped to this (int16 at 1/16 px)
constexpr int kMaxPad = 64;         // [px] widest replicated border BlurTiles makes

constexpr double kAeMinGain = 0.05, kAeMaxGain = 20.0;  // [-] the auto-exposure's gain limits

// Pose at fraction f of the exposure from a to b (translation linear, rotation slerp).
Pose Interpolate(const Pose& a, const Pose& b, double f) {
  const Quat qa(a.linear()), qb(b.linear());
  return MakePose(qa.slerp(f, qb).toRotationMatrix(),
                  (1.0 - f) * a.translation() + f * b.translation());
}

// One bilinear sample at 1/16 px weights, edge repeated; (value * 256) in [0, 65280]. src: the
// w x h canvas, rows `stride` bytes apart.
inline int Sample(const std::uint8_t* src, std::ptrdiff_t stride, int w, int h, int x, int y,
                  int ox, int oy, int w00, int w01, int w10, int w11) {
  const int xa = std::clamp(x + ox, 0, w - 1), xb = std::clamp(x + ox + 1, 0, w - 1);
  const int ya = std::clamp(y + oy, 0, h - 1), yb = std::clamp(y + oy + 1, 0, h - 1);
  const std::uint8_t* ra = src + ya * stride;
  const std::uint8_t* rb = src + yb * stride;
  return ra[xa] * w00 + ra[xb] * w01 + rb[xa] * w10 + rb[xb] * w11;
}

// One exposure sample of the image-mode blur: integer offset and the 1/16 px bilinear weights.
struct BlurTap {
  int ox, oy, w00, w01, w10, w11;
};

#if defined(QL_AVX2_DISPATCH)
// A whole kTileW-wide tile whose every read is on the source (rows `stride` bytes apart; dst
// rows w bytes apart), 32 pixels per row at once: the same integer steps as BlurTiles' SSE2
// block (unpack/pack stay within 128-bit lanes, so the pixel order is kept).
__attribute__((target("avx2"))) void BlurTileAvx2(const std::uint8_t* src, std::ptrdiff_t stride,
                                                  std::uint8_t* dst, int w, int x0, int y0, int y1,
                                                  const BlurTap* taps, int n, int recip) {
  static_assert(kTileW == 32, "one AVX2 block per tile row");
  const __m256i zero = _mm256_setzero_si256();
  const __m256i r = _mm256_set1_epi16(static_cast<std::int16_t>(recip));
  const __m256i round = _mm256_set1_epi16(128);
  for (int y = y0; y < y1; ++y) {
    const std::uint8_t* row = src + y * stride + x0;
    __m256i acc_lo = zero, acc_hi = zero;
    for (int i = 0; i < n; ++i) {
      const BlurTap& t = taps[i];
      const std::uint8_t* p = row + t.ox + t.oy * stride;
      const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
      const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 1));
      const __m256i c = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + stride));
      const __m256i e = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + stride + 1));
      const __m256i w00 = _mm256_set1_epi16(static_cast<std::int16_t>(t.w00));
      const __m256i w01 = _mm256_set1_epi16(static_cast<std::int16_t>(t.w01));
      const __m256i w10 = _mm256_set1_epi16(static_cast<std::int16_t>(t.w10));
      const __m256i w11 = _mm256_set1_epi16(static_cast<std::int16_t>(t.w11));
      __m256i lo = _mm256_mullo_epi16(_mm256_unpacklo_epi8(a, zero), w00);
      lo = _mm256_add_epi16(lo, _mm256_mullo_epi16(_mm256_unpacklo_epi8(b, zero), w01));
      lo = _mm256_add_epi16(lo, _mm256_mullo_epi16(_mm256_unpacklo_epi8(c, zero), w10));
      lo = _mm256_add_epi16(lo, _mm256_mullo_epi16(_mm256_unpacklo_epi8(e, zero), w11));
      __m256i hi = _mm256_mullo_epi16(_mm256_unpackhi_epi8(a, zero), w00);
      hi = _mm256_add_epi16(hi, _mm256_mullo_epi16(_mm256_unpackhi_epi8(b, zero), w01));
      hi = _mm256_add_epi16(hi, _mm256_mullo_epi16(_mm256_unpackhi_epi8(c, zero), w10));
      hi = _mm256_add_epi16(hi, _mm256_mullo_epi16(_mm256_unpackhi_epi8(e, zero), w11));
      acc_lo = _mm256_add_epi16(acc_lo, _mm256_mulhi_epu16(lo, r));
      acc_hi = _mm256_add_epi16(acc_hi, _mm256_mulhi_epu16(hi, r));
    }
    acc_lo = _mm256_srli_epi16(_mm256_add_epi16(acc_lo, round), 8);
    acc_hi = _mm256_srli_epi16(_mm256_add_epi16(acc_hi, round), 8);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + static_cast<std::ptrdiff_t>(y) * w + x0),
                        _mm256_packus_epi16(acc_lo, acc_hi));
  }
}
#endif

// The mean of n bilinear samples per pixel, the offsets constant per tile (kTileW x tile_h):
// flow[(tile * n + i) * 2 + {0, 1}] = (x, y) offset of sample i [1/16 px]. Each sample
// (value * 256, <= 65280) is scaled by floor(65536 / n) >> 16 and summed in 16 bits (the sum
// stays <= 65280), then rounded to a byte; the scalar and SSE2 paths do the same integer steps.
// padded: work buffer. A read off the canvas repeats its edge; with a border of replicated
// pixels as wide as the farthest read, every read is a plain load of the same value, so the SIMD
// paths serve the border tiles too (offsets of more than kMaxPad px: the clamped reads).
void BlurTiles(const cv::Mat& src_mat, const std::vector<std::int16_t>& flow, int n, int tile_h,
               cv::Mat* dst_mat, cv::Mat* padded) {
  CV_Assert(src_mat.type() == CV_8UC1 && src_mat.isContinuous());
  const int w = src_mat.cols, h = src_mat.rows;
  const std::uint8_t* src = src_mat.ptr<std::uint8_t>();
  std::ptrdiff_t stride = w;
  dst_mat->create(h, w, CV_8UC1);
  int reach = 0;  // [px] farthest read off a pixel: |floor offset| + the bilinear neighbour
  for (const std::int16_t f : flow) reach = std::max(reach, std::abs(f >> kFlowBits) + 1);
  // With the AVX2 paths only, so that SetAvx2Enabled(false) keeps the clamped reads to test
  // these against.
  const bool pad = Avx2Enabled() && reach <= kMaxPad;
  if (pad) {
    cv::copyMakeBorder(src_mat, *padded, reach, reach, reach, reach, cv::BORDER_REPLICATE);
    stride = padded->cols;
    src = padded->ptr<std::uint8_t>(reach) + reach;
  }
  const int tiles_x = (w + kTileW - 1) / kTileW;
  const int recip = 65536 / n;  // n >= 2
  using Tap = BlurTap;
  std::vector<Tap> taps(static_cast<std::size_t>(n));
  const bool avx2 = Avx2Enabled();
  (void)avx2;
#if defined(__SSE2__)
  struct TapSse {
    std::ptrdiff_t offset;  // ox + oy * w
    __m128i w00, w01, w10, w11;
  };
  std::vector<TapSse> sse(static_cast<std::size_t>(n));
  const __m128i zero = _mm_setzero_si128();
  const __m128i r = _mm_set1_epi16(static_cast<std::int16_t>(recip));
  const __m128i round = _mm_set1_epi16(128);
#endif
  for (int y0 = 0, ty = 0; y0 < h; y0 += tile_h, ++ty) {
    const int y1 = std::min(h, y0 + tile_h);
    for (int x0 = 0, tx = 0; x0 < w; x0 += kTileW, ++tx) {
      const int x1 = std::min(w, x0 + kTileW);
      const std::int16_t* f = flow.data() + static_cast<std::size_t>(ty * tiles_x + tx) * n * 2;
      int ox_min = 0, ox_max = 0, oy_min = 0, oy_max = 0;
      for (int i = 0; i < n; ++i) {
        Tap& t = taps[static_cast<std::size_t>(i)];
        const int dx = f[2 * i], dy = f[2 * i + 1];
        t.ox = dx >> kFlowBits;  // floor (arithmetic shift)
        t.oy = dy >> kFlowBits;
        const int fx = dx & (kFlowOne - 1), fy = dy & (kFlowOne - 1);
        t.w00 = (kFlowOne - fx) * (kFlowOne - fy);
        t.w01 = fx * (kFlowOne - fy);
        t.w10 = (kFlowOne - fx) * fy;
        t.w11 = fx * fy;
        ox_min = i == 0 ? t.ox : std::min(ox_min, t.ox);
        ox_max = i == 0 ? t.ox : std::max(ox_max, t.ox);
        oy_min = i == 0 ? t.oy : std::min(oy_min, t.oy);
        oy_max = i == 0 ? t.oy : std::max(oy_max, t.oy);
#if defined(__SSE2__)
        TapSse& q = sse[static_cast<std::size_t>(i)];
        q.offset = t.ox + t.oy * stride;
        q.w00 = _mm_set1_epi16(static_cast<std::int16_t>(t.w00));
        q.w01 = _mm_set1_epi16(static_cast<std::int16_t>(t.w01));
        q.w10 = _mm_set1_epi16(static_cast<std::int16_t>(t.w10));
        q.w11 = _mm_set1_epi16(static_cast<std::int16_t>(t.w11));
#endif
      }
#if defined(QL_AVX2_DISPATCH)
      if (avx2 && x1 - x0 == kTileW &&
          (pad || (x0 + ox_min >= 0 && x1 + ox_max < w && y0 + oy_min >= 0 && y1 + oy_max < h))) {
        BlurTileAvx2(src, stride, dst_mat->ptr<std::uint8_t>(), w, x0, y0, y1, taps.data(), n,
                     recip);
        continue;
      }
#endif
      for (int y = y0; y < y1; ++y) {
        std::uint8_t* d = dst_mat->ptr<std::uint8_t>(y);
        // A 16-pixel block [x, x + 16) reads columns x + ox .. x + 16 + ox and rows y + oy,
        // y + oy + 1 of every tap: SSE2 where all of them are on the canvas, else the scalar
        // path with the edge repeated (the same integers where both apply).
        const bool row_inside = pad || (y + oy_min >= 0 && y + oy_max + 1 < h);
        for (int x = x0; x < x1;) {
#if defined(__SSE2__)
          if (row_inside && x + 16 <= x1 && (pad || (x + ox_min >= 0 && x + 16 + ox_max < w))) {
            const std::uint8_t* row = src + y * stride + x;
            __m128i acc_lo = zero, acc_hi = zero;
            for (const TapSse& t : sse) {
              const std::uint8_t* p = row + t.offset;
              const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
              const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 1));
              const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + stride));
              const __m128i e = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + stride + 1));
              // Products and sums wrap modulo 2^16 but the true sum is <= 65280: exact.
              __m128i lo = _mm_mullo_epi16(_mm_unpacklo_epi8(a, zero), t.w00);
              lo = _mm_add_epi16(lo, _mm_mullo_epi16(_mm_unpacklo_epi8(b, zero), t.w01));
              lo = _mm_add_epi16(lo, _mm_mullo_epi16(_mm_unpacklo_epi8(c, zero), t.w10));
              lo = _mm_add_epi16(lo, _mm_mullo_epi16(_mm_unpacklo_epi8(e, zero), t.w11));
              __m128i hi = _mm_mullo_epi16(_mm_unpackhi_epi8(a, zero), t.w00);
              hi = _mm_add_epi16(hi, _mm_mullo_epi16(_mm_unpackhi_epi8(b, zero), t.w01));
              hi = _mm_add_epi16(hi, _mm_mullo_epi16(_mm_unpackhi_epi8(c, zero), t.w10));
              hi = _mm_add_epi16(hi, _mm_mullo_epi16(_mm_unpackhi_epi8(e, zero), t.w11));
              acc_lo = _mm_add_epi16(acc_lo, _mm_mulhi_epu16(lo, r));
              acc_hi = _mm_add_epi16(acc_hi, _mm_mulhi_epu16(hi, r));
            }
            acc_lo = _mm_srli_epi16(_mm_add_epi16(acc_lo, round), 8);
            acc_hi = _mm_srli_epi16(_mm_add_epi16(acc_hi, round), 8);
            _mm_storeu_si128(reinterpret_cast<__m128i*>(d + x), _mm_packus_epi16(acc_lo, acc_hi));
            x += 16;
            continue;
          }
#endif
          unsigned acc = 0;
          for (const Tap& t : taps) {
            const unsigned v = static_cast<unsigned>(
                Sample(src, stride, w, h, x, y, t.ox, t.oy, t.w00, t.w01, t.w10, t.w11));
            acc += (v * static_cast<unsigned>(recip)) >> 16;
          }
          d[x] = static_cast<std::uint8_t>((acc + 128) >> 8);
          ++x;
        }
      }
    }
  }
}

}  // namespace

const config::Schema<LightingParams>& LightingParamsSchema() {
  using L = LightingParams;
  static const config::Schema<L> schema = [] {
    config::Schema<L> s("lighting params");
    s.Number("ambient", &L::ambient, "", "[0, 2]", "ambient irradiance, fraction of full scale");
    s.Number("sun", &L::sun, "", "[0, 2]", "directional irradiance on a face towards the sun");
    s.Vector("sun_direction", &L::sun_direction_G, "", "[-1e3, 1e3]",
             "towards the sun in G (any length; the renderer normalises it)");
    s.Number("shadow_depth", &L::shadow_depth, "", "[0, 1]",
             "share of the sun's light the vehicle's shadow cuts (0: no shadow)");
    s.Number("gloss", &L::gloss, "", "[0, 10]",
             "glare: peak of the sheet's specular highlight per unit of sun (0: matte paper)");
    s.Number("gloss_width", &L::gloss_width, "rad", "(0, 1]",
             "glare: the highlight's angular spread (Gaussian sigma)");
    s.Rule({"sun_direction"}, [](const L& l) {
      return l.sun_direction_G.z() > 0.0 ? "" : "must point up (z > 0): the sun is above";
    });
    return s;
  }();
  return schema;
}

const config::Schema<ClutterParams>& ClutterParamsSchema() {
  using C = ClutterParams;
  static const config::Schema<C> schema = [] {
    config::Schema<C> s("clutter params");
    s.Integer("markers", &C::markers, "", "[0, 200]",
              "ArUco markers with ids not on the board, on the ground and the dock's top");
    s.Integer("squares", &C::squares, "", "[0, 500]", "black squares in a white border");
    s.Number("size_min", &C::size_min, "m", "(0, 2]", "smallest side of a look-alike");
    s.Number("size_max", &C::size_max, "m", "[size_min, 2]", "largest side of a look-alike");
    s.Number("radius", &C::radius, "m", "(0, 50]", "look-alikes lie within this of the dock");
    s.Integer("leaves", &C::leaves, "", "[0, 20]", "occluders: leaves (ellipses) on the sheet");
    s.Number("leaf_size", &C::leaf_size, "m", "(0, 1]", "a leaf's length (its width half that)");
    s.Integer("cables", &C::cables, "", "[0, 5]", "occluders: straight cables across the sheet");
    s.Number("cable_width", &C::cable_width, "m", "(0, 0.1]", "a cable's width");
    return s;
  }();
  return schema;
}

const config::Schema<GroundParams>& GroundParamsSchema() {
  using G = GroundParams;
  static const config::Schema<G> schema = [] {
    config::Schema<G> s("ground params");
    s.Choice("type", &G::type,
             {{"clouds", GroundType::kClouds},
              {"grass", GroundType::kGrass},
              {"concrete", GroundType::kConcrete},
              {"asphalt", GroundType::kAsphalt},
              {"image", GroundType::kImage}},
             "the ground's texture (sim/board_texture.h); image: the file `image`");
    s.OptionalPath("image", &G::image, "a grey image for type image, stretched over 2 m tiles");
    s.Rule({"image"}, [](const G& g) -> std::string {
      if (g.type != GroundType::kImage) {
        return g.image.empty() ? "" : "is only used with type: image";
      }
      if (g.image.empty()) return "must name an image file for type: image";
      return cv::haveImageReader(g.image) ? "" : "is not an image file OpenCV can read";
    });
    return s;
  }();
  return schema;
}

const config::Schema<CameraSimParams>& CameraSimParamsSchema() {
  using P = CameraSimParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("camera_sim params");
    s.Number("rate", &P::rate, "Hz", "(0, 1000]", "frame rate");
    s.Number("exposure", &P::exposure, "s", "(0, 1]", "exposure time, at most 1 / rate");
    s.Number("latency", &P::latency, "s", "[0, 2]", "end of exposure -> image delivered");
    s.Number("drop_probability", &P::drop_probability, "", "[0, 1)", "probability a frame is lost");
    s.Number("gain", &P::gain, "", "(0, 20]", "brightness multiplier");
    s.Number("offset", &P::offset, "DN", "[-255, 255]", "black level added");
    s.Number("read_noise", &P::read_noise, "DN", "[0, 100]", "Gaussian read noise sigma");
    s.Number("shot_noise", &P::shot_noise, "DN/e", "[0, 10]", "shot-noise variance / signal");
    s.Flag("motion_blur", &P::motion_blur, "motion blur on/off");
    s.Choice("blur_mode", &P::blur_mode,
             {{"image", BlurMode::kImage}, {"subrender", BlurMode::kSubrender}},
             "blur from one render and the board-plane flow, or one render per sample");
    s.Integer("blur_max_subframes", &P::blur_max_subframes, "", "[1, 64]",
              "most exposure samples (renders or image samples)");
    s.Number("blur_step", &P::blur_step, "px", "(0, 100]", "image motion per exposure sample");
    s.Number("vignetting", &P::vignetting, "", "[0, 1]", "blend towards the cos^4 fall-off");
    s.Number("readout_time", &P::readout_time, "s", "[0, 1]",
             "rolling shutter: first to last row's exposure start (0: global shutter)");
    s.Number("auto_exposure_tau", &P::auto_exposure_tau, "s", "[0, 100]",
             "auto-exposure time constant (0: off, the gain is fixed)");
    s.Number("auto_exposure_target", &P::auto_exposure_target, "DN", "[1, 254]",
             "mean image brightness the auto-exposure aims for");
    s.Flag("distortion", &P::distortion,
           "apply the calibration's distortion (false: ideal pinhole)");
    s.Section("lighting", &P::lighting, LightingParamsSchema());
    s.Section("clutter", &P::clutter, ClutterParamsSchema());
    s.Section("ground", &P::ground, GroundParamsSchema());
    s.Rule({"exposure"}, [](const P& p) {
      return p.exposure <= 1.0 / p.rate
                 ? ""
                 : "must be at most 1 / rate = " + config::FormatNumber(1.0 / p.rate) + " s";
    });
    s.Rule({"readout_time"}, [](const P& p) {
      return p.exposure + p.readout_time <= 1.0 / p.rate
                 ? ""
                 : "exposure + readout_time must be at most 1 / rate = " +
                       config::FormatNumber(1.0 / p.rate) + " s";
    });
    return s;
  }();
  return schema;
}

CameraSimParams ParseCameraSimParams(config::Map& m) { return CameraSimParamsSchema().Parse(m); }

CameraSimParams IdealCameraSimParams() {
  CameraSimParams p;
  p.read_noise = 0.0;
  p.shot_noise = 0.0;
  p.motion_blur = false;
  p.vignetting = 0.0;
  return p;
}

CameraSim::CameraSim(const CameraSimParams& params, const CameraModel& camera,
                     const estimator::Board& board, const DockParams& dock, std::uint64_t seed)
    : p_(params),
      seed_(seed),
      renderer_(camera, board, dock, params.lighting, SceneAlbedo{}, params.distortion) {
  MakeGainMap(camera);
  DressScene(board, dock);
}

void CameraSim::Reset(const CameraSimParams& params, const CameraModel& camera,
                      const estimator::Board& board, const DockParams& dock, std::uint64_t seed) {
  const bool same_map =
      params.vignetting == p_.vignetting && params.gain == p_.gain &&
      camera.width == renderer_.camera().width && camera.height == renderer_.camera().height &&
      camera.fx == renderer_.camera().fx && camera.fy == renderer_.camera().fy &&
      camera.cx == renderer_.camera().cx && camera.cy == renderer_.camera().cy &&
      camera.skew == renderer_.camera().skew && camera.dist == renderer_.camera().dist;
  p_ = params;
  seed_ = seed;
  ae_factor_ = 1.0;
  ae_frame_ = -1;
  ae_mean_ = 0.0;
  renderer_.Reset(camera, board, dock, params.lighting, SceneAlbedo{}, params.distortion);
  if (!same_map) MakeGainMap(camera);
  DressScene(board, dock);
}

void CameraSim::DressScene(const estimator::Board& board, const DockParams& dock) {
  renderer_.set_ground(p_.ground);
  if (p_.clutter.markers + p_.clutter.squares > 0) {
    renderer_.set_clutter(LayOutClutter(p_.clutter, board, dock, seed_));
  }
  if (p_.clutter.leaves + p_.clutter.cables > 0) {
    renderer_.set_occluders(LayOutOccluders(p_.clutter, board, seed_));
  }
}

void CameraSim::MakeGainMap(const CameraModel& camera) {
  gain_map_.release();
  if (p_.vignetting > 0.0) {
    gain_map_.create(camera.height, camera.width, CV_32F);
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const Eigen::Vector2d x = camera.Undistort(Eigen::Vector2d(u, v));
        const double c2 = 1.0 / (1.0 + x.squaredNorm());  // cos^2 theta
        gain_map_.at<float>(v, u) =
            static_cast<float>(p_.gain * ((1.0 - p_.vignetting) + p_.vignetting * c2 * c2));
      }
    }
  }
}

std::int64_t CameraSim::FirstFrameAtOrAfter(double t) const {
  return static_cast<std::int64_t>(std::ceil(t * p_.rate - 1e-9));
}

bool CameraSim::Dropped(std::int64_t k) const {
  if (p_.drop_probability <= 0.0) return false;
  Rng rng(FrameSeed(seed_, k), Stream::kFrameDrop);
  return rng.Bernoulli(p_.drop_probability);
}

double CameraSim::ImageMotion(const Pose& a, const Pose& b) const {
  const CameraModel& cam = renderer_.camera();
  const Pose b_inv = b.inverse();
  const Eigen::Vector2d probes[5] = {{0, 0},
                                     {cam.width - 1.0, 0},
                                     {0, cam.height - 1.0},
                                     {cam.width - 1.0, cam.height - 1.0},
                                     {cam.cx, cam.cy}};
  double worst = 0.0;
  for (const auto& px : probes) {
    const Vec3 ray_C((px.x() - cam.cx) / cam.fx, (px.y() - cam.cy) / cam.fy, 1.0);
    const Vec3 ray_G = a.linear() * ray_C;
    const Vec3 o = a.translation();
    if (!(ray_G.z() < -1e-9)) continue;   // looking up: nothing there to move
    const double s = -o.z() / ray_G.z();  // hit the board plane z = 0
    if (s <= 0.0) continue;
    const Vec3 p_C = b_inv * (o + s * ray_G);
    if (p_C.z() <= 1e-6) continue;
    const Eigen::Vector2d q(cam.fx * p_C.x() / p_C.z() + cam.cx,
                            cam.fy * p_C.y() / p_C.z() + cam.cy);
    worst = std::max(worst, (q - px).norm());
  }
  return worst;
}

int CameraSim::Expose(std::int64_t k, const Pose& T_G_C_start, const Pose& T_G_C_end,
                      cv::Mat* image) {
  AutoExposureBefore(k);
  const int n = p_.readout_time > 0.0 ? ExposeRolling(k, T_G_C_start, T_G_C_end, image)
                                      : ExposeGlobal(k, T_G_C_start, T_G_C_end, image);
  AutoExposureAfter(k, *image);
  return n;
}

int CameraSim::ExposeGlobal(std::int64_t k, const Pose& T_G_C_start, const Pose& T_G_C_end,
                            cv::Mat* image) {
  int n = 1;
  if (p_.motion_blur && p_.blur_max_subframes > 1) {
    const double motion = ImageMotion(T_G_C_start, T_G_C_end);
    n = std::clamp(static_cast<int>(std::ceil(motion / p_.blur_step)), 1, p_.blur_max_subframes);
  }
  const cv::Mat* canvas = nullptr;
  if (n == 1) {
    // One render at mid-exposure.
    const Quat qa(T_G_C_start.linear()), qb(T_G_C_end.linear());
    const Pose mid = MakePose(qa.slerp(0.5, qb).toRotationMatrix(),
                              0.5 * (T_G_C_start.translation() + T_G_C_end.translation()));
    canvas = &renderer_.RenderPinhole(mid);
  } else if (p_.blur_mode == BlurMode::kImage) {
    const Pose mid = Interpolate(T_G_C_start, T_G_C_end, 0.5);
    const cv::Mat& rendered = renderer_.RenderPinhole(mid);
    ExposureFlow(T_G_C_start, T_G_C_end, mid, n, n, kTileH, false);
    // Without distortion the canvas is the image: blur straight into the distortion's output.
    cv::Mat* blurred = renderer_.distortion() ? &sub_ : &distorted_;
    BlurTiles(rendered, flow_, n, kTileH, blurred, &padded_);
    if (!renderer_.distortion()) {
      PostProcess(k, distorted_, false, image);
      return n;
    }
    canvas = &sub_;
  } else {
    for (int i = 0; i < n; ++i) {
      const cv::Mat& sub =
          renderer_.RenderPinhole(Interpolate(T_G_C_start, T_G_C_end, (i + 0.5) / n));
      if (i == 0) {
        sub.convertTo(acc_, CV_16U);
      } else {
        cv::add(acc_, sub, acc_, cv::noArray(), CV_16U);
      }
    }
    acc_.convertTo(sub_, CV_8U, 1.0 / n);
    canvas = &sub_;
  }
  PostProcess(k, *canvas, renderer_.distortion(), image);
  return n;
}

int CameraSim::ExposeRolling(std::int64_t k, const Pose& T_G_C_start, const Pose& T_G_C_end,
                             cv::Mat* image) {
  int n = 1;
  if (p_.motion_blur && p_.blur_max_subframes > 1) {
    // The image motion over one row's exposure (the window's poses are interpolated linearly).
    const double motion = ImageMotion(T_G_C_start, Interpolate(T_G_C_start, T_G_C_end, RowSpan()));
    n = std::clamp(static_cast<int>(std::ceil(motion / p_.blur_step)), 1, p_.blur_max_subframes);
  }
  if (p_.blur_mode == BlurMode::kSubrender) {
    RollingReference(T_G_C_start, T_G_C_end, n, &distorted_);
    PostProcess(k, distorted_, false, image);
    return n;
  }
  const Pose mid = Interpolate(T_G_C_start, T_G_C_end, 0.5);
  const cv::Mat& rendered = renderer_.RenderPinhole(mid);
  const int taps = std::max(n, 2);
  ExposureFlow(T_G_C_start, T_G_C_end, mid, n, taps, kRollingTileH, true);
  BlurTiles(rendered, flow_, taps, kRollingTileH, &sub_, &padded_);
  PostProcess(k, sub_, renderer_.distortion(), image);
  return n;
}

void CameraSim::RollingReference(const Pose& T_G_C_start, const Pose& T_G_C_end, int n,
                                 cv::Mat* out) {
  const CameraModel& cam = renderer_.camera();
  out->create(cam.height, cam.width, CV_8UC1);
  for (int v = 0; v < cam.height; ++v) {
    const cv::Mat* canvas = nullptr;
    for (int i = 0; i < n; ++i) {
      const double f = RowStart(v) + RowSpan() * (i + 0.5) / n;
      const cv::Mat& sub = renderer_.RenderPinhole(Interpolate(T_G_C_start, T_G_C_end, f));
      canvas = &sub;
      if (n == 1) break;
      if (i == 0) {
        sub.convertTo(acc_, CV_16U);
      } else {
        cv::add(acc_, sub, acc_, cv::noArray(), CV_16U);
      }
    }
    if (n > 1) {
      acc_.convertTo(sub_, CV_8U, 1.0 / n);
      canvas = &sub_;
    }
    if (renderer_.distortion()) {
      renderer_.DistortRow(*canvas, v, out->ptr<std::uint8_t>(v));
    } else {
      canvas->row(v).copyTo(out->row(v));
    }
  }
}

double CameraSim::RowStart(double v) const {
  const int h = renderer_.camera().height;
  const double row = h > 1 ? std::clamp(v, 0.0, h - 1.0) / (h - 1.0) : 0.0;
  return p_.readout_time * row / (p_.exposure + p_.readout_time);
}

void CameraSim::ExposureFlow(const Pose& T_G_C_start, const Pose& T_G_C_end, const Pose& T_G_C_mid,
                             int n, int taps, int tile_h, bool rolling) {
  const CameraModel& cam = renderer_.camera();
  const cv::Size size = renderer_.canvas_size();
  const double cx = cam.cx + renderer_.margin(), cy = cam.cy + renderer_.margin();
  const int tiles_x = (size.width + kTileW - 1) / kTileW;
  const int tiles_y = (size.height + tile_h - 1) / tile_h;
  flow_.resize(static_cast<std::size_t>(tiles_x) * tiles_y * taps * 2);
  const Mat3 R_C_G_mid = T_G_C_mid.linear().transpose();
  const Vec3 p_G_mid = T_G_C_mid.translation();
  for (int ty = 0; ty < tiles_y; ++ty) {
    const int y0 = ty * tile_h, y1 = std::min(size.height, y0 + tile_h);
    const double v = 0.5 * (y0 + y1 - 1);
    // The window fractions of this tile row's exposure: all of it, or its image row's part.
    const double f0 = rolling ? RowStart(v - renderer_.margin()) : 0.0;
    const double span = rolling ? RowSpan() : 1.0;
    for (int i = 0; i < taps; ++i) {
      const Pose T =
          Interpolate(T_G_C_start, T_G_C_end, f0 + span * (std::min(i, n - 1) + 0.5) / n);
      const Mat3& R_G_C = T.linear();
      const Vec3 o_G = T.translation();
      for (int tx = 0; tx < tiles_x; ++tx) {
        const int x0 = tx * kTileW, x1 = std::min(size.width, x0 + kTileW);
        const double u = 0.5 * (x0 + x1 - 1);
        // The tile centre's ray in the view from T, to the board plane z = 0 (or, missing it,
        // as a direction: the plane at infinity), into the view from the mid-exposure pose.
        const double yn = (v - cy) / cam.fy;
        const Vec3 ray_G = R_G_C * Vec3((u - cx - cam.skew * yn) / cam.fx, yn, 1.0);
        Vec3 p_C;
        const double s = ray_G.z() != 0.0 ? -o_G.z() / ray_G.z() : -1.0;
        if (s > 0.0) {
          p_C = R_C_G_mid * (o_G + s * ray_G - p_G_mid);
        } else {
          p_C = R_C_G_mid * ray_G;
        }
        double du = 0.0, dv = 0.0;
        if (p_C.z() > 1e-9) {
          const double xn = p_C.x() / p_C.z(), ym = p_C.y() / p_C.z();
          du = std::clamp(cam.fx * xn + cam.skew * ym + cx - u, -kMaxFlow, kMaxFlow);
          dv = std::clamp(cam.fy * ym + cy - v, -kMaxFlow, kMaxFlow);
        }
        std::int16_t* f =
            flow_.data() + (static_cast<std::size_t>(ty * tiles_x + tx) * taps + i) * 2;
        f[0] = static_cast<std::int16_t>(std::lround(du * kFlowOne));
        f[1] = static_cast<std::int16_t>(std::lround(dv * kFlowOne));
      }
    }
  }
}

void CameraSim::AutoExposureBefore(std::int64_t k) {
  if (p_.auto_exposure_tau <= 0.0 || ae_frame_ < 0) return;
  const double dt = static_cast<double>(k - ae_frame_) / p_.rate;  // [s] since its measurement
  const double alpha = 1.0 - std::exp(-dt / p_.auto_exposure_tau);
  const double m = ae_factor_ * std::pow(p_.auto_exposure_target / std::max(ae_mean_, 1.0), alpha);
  ae_factor_ = std::clamp(m * p_.gain, kAeMinGain, kAeMaxGain) / p_.gain;
}

void CameraSim::AutoExposureAfter(std::int64_t k, const cv::Mat& image) {
  if (p_.auto_exposure_tau <= 0.0) return;
  ae_frame_ = k;
  ae_mean_ = cv::mean(image)[0];
}

void CameraSim::PostProcess(std::int64_t k, const cv::Mat& in, bool distort, cv::Mat* out) {
  const bool noise = p_.read_noise > 0.0 || p_.shot_noise > 0.0;
  const bool vignette = !gain_map_.empty();
  const double gain = p_.gain * ae_factor_;
  if (!noise && !vignette && gain == 1.0 && p_.offset == 0.0) {
    if (distort) {
      renderer_.Distort(in, out);
    } else {
      in.copyTo(*out);
    }
    return;
  }
  const CameraModel& cam = renderer_.camera();
  out->create(cam.height, cam.width, CV_8UC1);
  const cv::Mat src = in.isContinuous() ? in : in.clone();
  row_.resize(static_cast<std::size_t>(cam.width));
  Exposure e;
  e.gain = static_cast<float>(gain);
  e.black = static_cast<float>(p_.offset);
  e.noise = noise;
  e.read_var = static_cast<float>(p_.read_noise * p_.read_noise);
  e.shot = static_cast<float>(p_.shot_noise);
  std::uint32_t key = 0;
  if (noise) {
    Rng rng(FrameSeed(seed_, k), Stream::kCamera);
    key = static_cast<std::uint32_t>(rng.Next() >> 32);
  }
  // One pass per row: the distortion remap into a row buffer (still in the L1 cache), then
  // exposure, noise and quantisation from it.
  for (int v = 0; v < cam.height; ++v) {
    e.gain_map = vignette ? gain_map_.ptr<float>(v) : nullptr;
    if (vignette && ae_factor_ != 1.0) {
      // Auto-exposure scales the vignetting map's gains (they hold `gain`).
      row_gain_.resize(static_cast<std::size_t>(cam.width));
      for (int u = 0; u < cam.width; ++u) {
        row_gain_[static_cast<std::size_t>(u)] = e.gain_map[u] * static_cast<float>(ae_factor_);
      }
      e.gain_map = row_gain_.data();
    }
    e.first = key + static_cast<std::uint32_t>(v) * static_cast<std::uint32_t>(cam.width);
    const std::uint8_t* row = src.ptr<std::uint8_t>(v);
    if (distort) {
      renderer_.DistortRow(src, v, row_.data());
      row = row_.data();
    }
    ExposeRow(row, out->ptr<std::uint8_t>(v), cam.width, e);
  }
}

}  // namespace quadland::sim
