#include "sim/renderer.h"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

#include "common/rng.h"
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define QL_AVX2_DISPATCH 1  // AVX2 remap compiled with target("avx2"), chosen at run time
#endif

namespace quadland::sim {
namespace {

// Marker textures: 64 texels per cell, a quarter-cell white quiet zone (16 texels), 5 mipmap
// levels (4 texels per cell and a 1-texel margin at the last), so cell edges stay on texel edges
// at every level. 7 * 64 + 32 = 480 texels square.
constexpr int kTexelsPerCell = 64;
constexpr int kMarginTexels = 16;
constexpr int kMarkerLevels = 5;
constexpr int kGroundSize = 512;       // [texels] ground tile
constexpr double kGroundTile = 2.0;    // [m] ground tile side
constexpr double kGroundHalf = 200.0;  // [m] half side of the ground plane
constexpr int kDotSize = 64;           // [texels] reference dot texture
constexpr int kGlareTexels = 16;       // [texels] the glare's lobe texture, a side
constexpr double kNear = 0.005;        // [m]
constexpr double kFar = 1000.0;        // [m]
// OSMesa's own colour buffer: never drawn into (the scene goes to the R8 framebuffer object),
// so it is kept tiny.
constexpr int kDummySize = 4;  // [px]

void Upload(GLuint tex, const std::vector<cv::Mat>& levels, GLint min_filter, GLint mag_filter,
            bool repeat) {
  glBindTexture(GL_TEXTURE_2D, tex);
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const cv::Mat& m = levels[l];
    glTexImage2D(GL_TEXTURE_2D, static_cast<GLint>(l), GL_LUMINANCE8, m.cols, m.rows, 0,
                 GL_LUMINANCE, GL_UNSIGNED_BYTE, m.data);
  }
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_BASE_LEVEL, 0);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAX_LEVEL, static_cast<GLint>(levels.size() - 1));
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, min_filter);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, mag_filter);
  const GLint wrap = repeat ? GL_REPEAT : GL_CLAMP_TO_EDGE;
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, wrap);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, wrap);
}

// Full chain down to 1x1 for power-of-two textures.
std::vector<cv::Mat> FullChain(const cv::Mat& m) {
  int levels = 1;
  for (int s = std::min(m.cols, m.rows); s > 1; s /= 2) ++levels;
  return MipChain(m, levels);
}

bool SameCamera(const CameraModel& a, const CameraModel& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.skew == b.skew && a.dist == b.dist;
}

bool SamePrint(const PrintAlbedo& a, const PrintAlbedo& b) {
  return a.paper == b.paper && a.ink == b.ink;
}

#if defined(QL_AVX2_DISPATCH)
// Distort's remap for pixels [0, n) of one output row, eight at a time with two 4-byte gathers
// (top and bottom source rows): the same integer steps as the scalar loop. Returns how many
// pixels it did. Every gather must stay inside the canvas (Renderer::gather_safe_).
__attribute__((target("avx2"))) int DistortRowAvx2(const std::uint8_t* s, int stride,
                                                   const std::int32_t* off,
                                                   const std::uint16_t* frac, std::uint8_t* d,
                                                   int n) {
  const __m256i m255 = _mm256_set1_epi32(255), half = _mm256_set1_epi32(32768);
  const int* top_base = reinterpret_cast<const int*>(s);
  const int* bottom_base = reinterpret_cast<const int*>(s + stride);
  int u = 0;
  for (; u + 8 <= n; u += 8) {
    const __m256i o = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(off + u));
    const __m256i f =
        _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(frac + u)));
    const __m256i ax = _mm256_and_si256(f, m255), ay = _mm256_srli_epi32(f, 8);
    const __m256i t = _mm256_i32gather_epi32(top_base, o, 1);
    const __m256i b = _mm256_i32gather_epi32(bottom_base, o, 1);
    const __m256i p0 = _mm256_and_si256(t, m255);
    const __m256i p1 = _mm256_and_si256(_mm256_srli_epi32(t, 8), m255);
    const __m256i q0 = _mm256_and_si256(b, m255);
    const __m256i q1 = _mm256_and_si256(_mm256_srli_epi32(b, 8), m255);
    const __m256i top = _mm256_add_epi32(_mm256_slli_epi32(p0, 8),
                                         _mm256_mullo_epi32(_mm256_sub_epi32(p1, p0), ax));
    const __m256i bottom = _mm256_add_epi32(_mm256_slli_epi32(q0, 8),
                                            _mm256_mullo_epi32(_mm256_sub_epi32(q1, q0), ax));
    const __m256i v = _mm256_srai_epi32(
        _mm256_add_epi32(_mm256_add_epi32(_mm256_slli_epi32(top, 8),
                                          _mm256_mullo_epi32(_mm256_sub_epi32(bottom, top), ay)),
                         half),
        16);
    const __m128i v16 = _mm_packs_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(d + u), _mm_packus_epi16(v16, v16));
  }
  return u;
}
#endif

#if defined(QL_AVX2_DISPATCH)
// Distort's remap for the whole 32-pixel blocks of one output row whose sources lie in two
// adjacent canvas rows and a 63-byte column window (Renderer::perm_base_ >= 0): the source bytes
// come from 64-byte loads of three canvas rows by byte permutes instead of gathers, then the
// same integer steps as the scalar loop (so the same bytes). Blocks without a window (base < 0)
// are left untouched for the caller.
// GCC 12's AVX-512 headers trip -Wmaybe-uninitialized on their own _mm512_undefined_* values.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("avx512f,avx512bw,avx512vbmi"))) void DistortBlocksAvx512(
    const std::uint8_t* s, int stride, const std::int32_t* base, const std::uint8_t* idx,
    const std::uint16_t* frac, std::uint8_t* d, int blocks) {
  const __m512i m255 = _mm512_set1_epi32(255), half = _mm512_set1_epi32(32768);
  const __m512i one = _mm512_set1_epi8(1);
  for (int b = 0; b < blocks; ++b) {
    if (base[b] < 0) continue;
    const int u = 32 * b;
    const std::uint8_t* p = s + base[b];
    const __m512i r0 = _mm512_loadu_si512(p);
    const __m512i r1 = _mm512_loadu_si512(p + stride);
    const __m512i r2 = _mm512_loadu_si512(p + 2 * stride);
    // Index bit 6 picks the lower of the two rows; bits 0-5 the column in the window.
    const __m512i i0 =
        _mm512_zextsi256_si512(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(idx + u)));
    const __m512i i1 = _mm512_add_epi8(i0, one);
    const __m512i t0 = _mm512_permutex2var_epi8(r0, i0, r1);
    const __m512i t1 = _mm512_permutex2var_epi8(r0, i1, r1);
    const __m512i b0 = _mm512_permutex2var_epi8(r1, i0, r2);
    const __m512i b1 = _mm512_permutex2var_epi8(r1, i1, r2);
    for (int h = 0; h < 2; ++h) {
      const int sh = 16 * h;
      const __m512i f = _mm512_cvtepu16_epi32(
          _mm256_loadu_si256(reinterpret_cast<const __m256i*>(frac + u + sh)));
      const __m512i ax = _mm512_and_si512(f, m255), ay = _mm512_srli_epi32(f, 8);
      // Bytes 16 h .. 16 h + 15 of each permute, widened to 32 bits.
      const __m512i p0 = _mm512_cvtepu8_epi32(h == 0 ? _mm512_castsi512_si128(t0)
                                                     : _mm512_extracti32x4_epi32(t0, 1));
      const __m512i p1 = _mm512_cvtepu8_epi32(h == 0 ? _mm512_castsi512_si128(t1)
                                                     : _mm512_extracti32x4_epi32(t1, 1));
      const __m512i q0 = _mm512_cvtepu8_epi32(h == 0 ? _mm512_castsi512_si128(b0)
                                                     : _mm512_extracti32x4_epi32(b0, 1));
      const __m512i q1 = _mm512_cvtepu8_epi32(h == 0 ? _mm512_castsi512_si128(b1)
                                                     : _mm512_extracti32x4_epi32(b1, 1));
      const __m512i top = _mm512_add_epi32(_mm512_slli_epi32(p0, 8),
                                           _mm512_mullo_epi32(_mm512_sub_epi32(p1, p0), ax));
      const __m512i bottom = _mm512_add_epi32(_mm512_slli_epi32(q0, 8),
                                              _mm512_mullo_epi32(_mm512_sub_epi32(q1, q0), ax));
      const __m512i v = _mm512_srai_epi32(
          _mm512_add_epi32(_mm512_add_epi32(_mm512_slli_epi32(top, 8),
                                            _mm512_mullo_epi32(_mm512_sub_epi32(bottom, top), ay)),
                           half),
          16);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(d + u + sh), _mm512_cvtepi32_epi8(v));
    }
  }
}
#pragma GCC diagnostic pop
#endif

bool& Avx2Flag() {
#if defined(QL_AVX2_DISPATCH)
  static bool on = __builtin_cpu_supports("avx2");
#else
  static bool on = false;
#endif
  return on;
}

}  // namespace

bool SetAvx2Enabled(bool on) {
#if defined(QL_AVX2_DISPATCH)
  Avx2Flag() = on && __builtin_cpu_supports("avx2");
#else
  (void)on;
#endif
  return Avx2Flag();
}

bool Avx2Enabled() { return Avx2Flag(); }

namespace {

// The byte-permute remap (AVX-512 F, BW and VBMI), used with the AVX2 paths (SetAvx2Enabled).
bool PermuteRemap() {
#if defined(QL_AVX2_DISPATCH)
  static const bool cpu = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512vbmi");
  return cpu && Avx2Enabled();
#else
  return false;
#endif
}

}  // namespace

double SheetBow::Height(double x, double y) const {
  const double u = std::clamp((x - centre_x) / half_x, -1.0, 1.0);
  const double v = std::clamp((y - centre_y) / half_y, -1.0, 1.0);
  return rise_x * (1.0 - u * u) + rise_y * (1.0 - v * v);
}

Pose CameraPoseInG(const Pose& T_G_B, const CameraMount& mount) { return mount.T_G_C(T_G_B); }

namespace {

// The white border of a look-alike square, as a share of its side on every side.
constexpr double kClutterQuiet = 0.25;

// The sheet's extent in G: x0, x1, y0, y1 [m].
std::array<double, 4> SheetBox(const estimator::BoardSheet& sh) {
  return {sh.centre_G.x() - 0.5 * sh.extent_x, sh.centre_G.x() + 0.5 * sh.extent_x,
          sh.centre_G.y() - 0.5 * sh.extent_y, sh.centre_G.y() + 0.5 * sh.extent_y};
}

// Distance from (x, y) to the rectangle [x0, x1] x [y0, y1] (0 inside).
double DistanceToBox(double x, double y, double x0, double x1, double y0, double y1) {
  const double dx = std::max({x0 - x, 0.0, x - x1}), dy = std::max({y0 - y, 0.0, y - y1});
  return std::hypot(dx, dy);
}

// The dock box's side faces whose outer side the camera at cam is on (convex: they never
// overlap), each with its outward normal.
struct DockFace {
  Vec3 n;
  std::array<Vec3, 4> corners;
};
std::vector<DockFace> VisibleDockSides(const DockParams& dock, const Vec3& cam) {
  const double x0 = dock.centre_x - 0.5 * dock.size_x, x1 = dock.centre_x + 0.5 * dock.size_x;
  const double y0 = dock.centre_y - 0.5 * dock.size_y, y1 = dock.centre_y + 0.5 * dock.size_y;
  const double zg = -dock.height;
  std::vector<DockFace> faces;
  if (cam.x() > x1) {
    faces.push_back(
        {Vec3::UnitX(), {Vec3(x1, y0, zg), Vec3(x1, y1, zg), Vec3(x1, y1, 0), Vec3(x1, y0, 0)}});
  }
  if (cam.x() < x0) {
    faces.push_back(
        {-Vec3::UnitX(), {Vec3(x0, y0, zg), Vec3(x0, y1, zg), Vec3(x0, y1, 0), Vec3(x0, y0, 0)}});
  }
  if (cam.y() > y1) {
    faces.push_back(
        {Vec3::UnitY(), {Vec3(x0, y1, zg), Vec3(x1, y1, zg), Vec3(x1, y1, 0), Vec3(x0, y1, 0)}});
  }
  if (cam.y() < y0) {
    faces.push_back(
        {-Vec3::UnitY(), {Vec3(x0, y0, zg), Vec3(x1, y0, zg), Vec3(x1, y0, 0), Vec3(x0, y0, 0)}});
  }
  return faces;
}

// The part of the convex polygon where n . p >= d (Sutherland-Hodgman against one plane).
std::vector<Vec3> ClipConvex(const std::vector<Vec3>& poly, const Vec3& n, double d) {
  std::vector<Vec3> out;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec3& a = poly[i];
    const Vec3& b = poly[(i + 1) % poly.size()];
    const double da = n.dot(a) - d, db = n.dot(b) - d;
    if (da >= 0.0) out.push_back(a);
    if ((da >= 0.0) != (db >= 0.0)) out.push_back(a + (b - a) * (da / (da - db)));
  }
  return out;
}

// x clamped to [0, n] and then an int (a point near the horizon projects beyond any int).
int PixelIndex(double x, int n) { return static_cast<int>(std::clamp(x, 0.0, 1.0 * n)); }

// Sets to `value` the pixels of `mask` whose centre (u, v) lies in the convex polygon (x, y
// in pixels of the mask) by the half-open rule x_left <= u < x_right, y_top <= v < y_bottom,
// as GL rasterises: polygons sharing an edge share no pixel and leave no gap.
void FillConvex(const std::vector<Vec3>& poly, std::uint8_t value, cv::Mat* mask) {
  if (poly.size() < 3) return;
  double y_lo = 1e300, y_hi = -1e300;
  for (const Vec3& p : poly) y_lo = std::min(y_lo, p.y()), y_hi = std::max(y_hi, p.y());
  const int v0 = PixelIndex(std::ceil(y_lo), mask->rows);
  const int v1 = PixelIndex(std::ceil(y_hi), mask->rows);
  for (int v = v0; v < v1; ++v) {
    double x_lo = 1e300, x_hi = -1e300;
    for (std::size_t i = 0; i < poly.size(); ++i) {
      const Vec3& a = poly[i];
      const Vec3& b = poly[(i + 1) % poly.size()];
      if ((v < a.y()) == (v < b.y())) continue;  // the edge does not cross the row's centre line
      const double x = a.x() + (v - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      x_lo = std::min(x_lo, x), x_hi = std::max(x_hi, x);
    }
    const int u0 = PixelIndex(std::ceil(x_lo), mask->cols);
    const int u1 = PixelIndex(std::ceil(x_hi), mask->cols);
    if (u0 < u1) std::memset(mask->ptr<std::uint8_t>(v) + u0, value, u1 - u0);
  }
}

}  // namespace

std::vector<Vec3> Occluder::Outline() const {
  const double ca = std::cos(yaw), sa = std::sin(yaw);
  std::vector<Vec3> out;
  const auto at = [&](double u, double v) {
    out.emplace_back(p_G.x() + ca * u - sa * v, p_G.y() + sa * u + ca * v, p_G.z());
  };
  if (cable) {
    const double a = 0.5 * length, b = 0.5 * width;
    at(-a, -b), at(a, -b), at(a, b), at(-a, b);
  } else {
    constexpr int kSides = 32;
    for (int i = 0; i < kSides; ++i) {
      const double t = 2.0 * M_PI * i / kSides;
      at(0.5 * length * std::cos(t), 0.5 * width * std::sin(t));
    }
  }
  return out;
}

std::vector<Occluder> LayOutOccluders(const ClutterParams& params, const estimator::Board& board,
                                      std::uint64_t seed) {
  std::vector<Occluder> out;
  if (params.leaves + params.cables <= 0) return out;
  Rng rng(seed, Stream::kOccluders);
  const auto [sx0, sx1, sy0, sy1] = SheetBox(board.sheet);
  const double z = board.sheet.centre_G.z();
  for (int i = 0; i < params.leaves + params.cables; ++i) {
    Occluder o;
    o.cable = i >= params.leaves;
    o.length = o.cable ? 2.0 : params.leaf_size;
    o.width = o.cable ? params.cable_width : 0.5 * params.leaf_size;
    o.p_G = Vec3(rng.Uniform(sx0, sx1), rng.Uniform(sy0, sy1), z + (o.cable ? 0.006 : 0.002));
    o.yaw = rng.Uniform(-M_PI, M_PI);
    out.push_back(o);
  }
  return out;
}

std::vector<ClutterItem> LayOutClutter(const ClutterParams& params, const estimator::Board& board,
                                       const DockParams& dock, std::uint64_t seed) {
  std::vector<ClutterItem> items;
  const int total = params.markers + params.squares;
  if (total <= 0) return items;
  Rng rng(seed, Stream::kClutter);
  const double x0 = dock.centre_x - 0.5 * dock.size_x, x1 = dock.centre_x + 0.5 * dock.size_x;
  const double y0 = dock.centre_y - 0.5 * dock.size_y, y1 = dock.centre_y + 0.5 * dock.size_y;
  const auto [sx0, sx1, sy0, sy1] = SheetBox(board.sheet);
  const int ids = board.dictionary.size;
  // A board that uses every id of its dictionary leaves no id for a look-alike marker.
  const bool free_id = static_cast<int>(board.markers.size()) < ids;
  constexpr int kTries = 100;
  for (int n = 0; n < total; ++n) {
    ClutterItem it;
    it.side = rng.Uniform(params.size_min, params.size_max);
    it.yaw = rng.Uniform(-M_PI, M_PI);
    if (n < params.markers) {
      if (!free_id) continue;
      do {
        it.id = static_cast<int>(rng.Next() % static_cast<std::uint64_t>(ids));
      } while (board.Find(it.id) != nullptr);
    }
    // Half the diagonal of the print with its white border: clear of what it must not cover.
    const double reach = 0.5 * std::sqrt(2.0) * it.side * (1.0 + 2.0 * kClutterQuiet);
    for (int t = 0; t < kTries; ++t) {
      const double r = params.radius * std::sqrt(rng.Uniform()), a = rng.Uniform(-M_PI, M_PI);
      const double x = dock.centre_x + r * std::cos(a), y = dock.centre_y + r * std::sin(a);
      const bool on_top = x > x0 && x < x1 && y > y0 && y < y1;
      if (on_top) {
        const bool inside = x - reach > x0 && x + reach < x1 && y - reach > y0 && y + reach < y1;
        if (!inside || DistanceToBox(x, y, sx0, sx1, sy0, sy1) <= reach) continue;
        it.p_G = Vec3(x, y, 0.0);
      } else {
        if (DistanceToBox(x, y, x0, x1, y0, y1) <= reach) continue;
        it.p_G = Vec3(x, y, -dock.height);
      }
      items.push_back(it);
      break;
    }
  }
  return items;
}

struct Renderer::Gl {
  OSMesaContext ctx = nullptr;
  std::vector<std::uint8_t> dummy;  // OSMesa colour buffer (unused, kDummySize square RGBA)
  GLuint fbo = 0, colour = 0;       // the R8 framebuffer object and its renderbuffer
  GLuint glare_tex = 0;             // the glare's lobe, made when first needed
  int fbo_w = 0, fbo_h = 0;         // [px] its size
  GLuint ground_tex = 0, dot_tex = 0;
  std::optional<GroundParams> ground;  // what ground_tex holds
  // Marker textures by id (kept across Reset while the print albedo is unchanged).
  std::map<std::pair<int, int>, GLuint> marker_tex;  // (dictionary, id)
  std::vector<GLuint> drawn_tex;  // per positioned marker of the board, in board order
  bool have_print = false;
  PrintAlbedo print;  // albedo of the dot and marker textures
};

Renderer::Renderer(const CameraModel& camera, const estimator::Board& board, const DockParams& dock,
                   const LightingParams& lighting, const SceneAlbedo& albedo, bool distortion) {
  // llvmpipe reads LP_NUM_THREADS when the first context is made: one thread unless told.
  setenv("LP_NUM_THREADS", "1", 0);
  gl_ = std::make_unique<Gl>();
  gl_->ctx = OSMesaCreateContextExt(OSMESA_RGBA, 0, 0, 0, nullptr);
  if (!gl_->ctx) throw std::runtime_error("OSMesa: cannot create a context");
  gl_->dummy.assign(static_cast<std::size_t>(kDummySize) * kDummySize * 4, 0);
  if (!OSMesaMakeCurrent(gl_->ctx, gl_->dummy.data(), GL_UNSIGNED_BYTE, kDummySize, kDummySize)) {
    OSMesaDestroyContext(gl_->ctx);
    throw std::runtime_error("OSMesa: cannot make the context current");
  }
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  // No anisotropic filtering: it costs llvmpipe several times the fill rate, and at tilts up
  // to ~20 deg mipmapping suffices.

  glGenFramebuffers(1, &gl_->fbo);
  glGenRenderbuffers(1, &gl_->colour);

  glGenTextures(1, &gl_->ground_tex);

  glDisable(GL_DEPTH_TEST);  // painter's order (DrawScene) needs no depth buffer
  glDisable(GL_LIGHTING);
  glDisable(GL_CULL_FACE);  // faces are culled on the CPU
  glDisable(GL_DITHER);
  glDisable(GL_BLEND);
  glTexEnvi(GL_TEXTURE_ENV, GL_TEXTURE_ENV_MODE, GL_MODULATE);
  glShadeModel(GL_FLAT);
  glClearColor(0.f, 0.f, 0.f, 1.f);

  Reset(camera, board, dock, lighting, albedo, distortion);
}

void Renderer::Reset(const CameraModel& camera, const estimator::Board& board,
                     const DockParams& dock, const LightingParams& lighting,
                     const SceneAlbedo& albedo, bool distortion) {
  const bool want_distort = distortion && std::any_of(camera.dist.begin(), camera.dist.end(),
                                                      [](double d) { return d != 0.0; });
  const bool same_geometry =
      !src_offset_.empty() == want_distort && canvas_w_ > 0 && SameCamera(camera, camera_);
  camera_ = camera;
  board_ = board;
  dock_ = dock;
  lighting_ = lighting;
  albedo_ = albedo;
  bow_ = SheetBow{};
  T_D_G_.reset();
  caster_ = ShadowCaster{};
  clutter_.clear();
  clutter_tex_.clear();
  occluders_.clear();
  distort_ = want_distort;
  MakeCurrent();
  set_ground(GroundParams{});

  if (!same_geometry) {
    // Distortion remap and margin: how far outside the image the undistorted sources of the
    // border pixels reach.
    margin_ = 0;
    gather_safe_ = false;
    src_offset_.clear();
    src_frac_.clear();
    perm_base_.clear();
    perm_idx_.clear();
    std::vector<double> sx, sy;
    if (distort_) {
      const std::size_t n = static_cast<std::size_t>(camera.width) * camera.height;
      sx.resize(n);
      sy.resize(n);
      double reach = 0.0;
      for (int v = 0; v < camera.height; ++v) {
        for (int u = 0; u < camera.width; ++u) {
          const Eigen::Vector2d xn = camera.Undistort(Eigen::Vector2d(u, v));
          const double su = camera.fx * xn.x() + camera.skew * xn.y() + camera.cx;
          const double sv = camera.fy * xn.y() + camera.cy;
          const std::size_t i = static_cast<std::size_t>(v) * camera.width + u;
          sx[i] = su;
          sy[i] = sv;
          reach = std::max({reach, -su, -sv, su - (camera.width - 1), sv - (camera.height - 1)});
        }
      }
      margin_ = static_cast<int>(std::ceil(reach)) + 2;  // +2: the bilinear neighbours
    }
    canvas_w_ = camera.width + 2 * margin_;
    canvas_h_ = camera.height + 2 * margin_;
    canvas_.create(canvas_h_, canvas_w_, CV_8UC1);
    if (distort_) {
      // Fixed point: the source position to 1/256 px, then the top-left pixel and the
      // fractions (a fraction that rounds to 256 moves to the next pixel).
      src_offset_.resize(sx.size());
      src_frac_.resize(sx.size());
      for (std::size_t i = 0; i < sx.size(); ++i) {
        const long fx = std::lround((sx[i] + margin_) * 256.0);
        const long fy = std::lround((sy[i] + margin_) * 256.0);
        const long ix = std::clamp<long>(fx >> 8, 0, canvas_w_ - 2);
        const long iy = std::clamp<long>(fy >> 8, 0, canvas_h_ - 2);
        src_offset_[i] = static_cast<std::int32_t>(iy * canvas_w_ + ix);
        src_frac_[i] = static_cast<std::uint16_t>((fx & 255) | ((fy & 255) << 8));
      }
      // The AVX2 remap reads 4 bytes at every offset, in the top and the bottom source row.
      const std::int64_t last = *std::max_element(src_offset_.begin(), src_offset_.end());
      gather_safe_ = last + canvas_w_ + 4 <= static_cast<std::int64_t>(canvas_w_) * canvas_h_;
      MakePermuteBlocks();
    }
    if (gl_->fbo_w != canvas_w_ || gl_->fbo_h != canvas_h_) {
      glBindRenderbuffer(GL_RENDERBUFFER, gl_->colour);
      glRenderbufferStorage(GL_RENDERBUFFER, GL_R8, canvas_w_, canvas_h_);
      glBindFramebuffer(GL_FRAMEBUFFER, gl_->fbo);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, gl_->colour);
      if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
        throw std::runtime_error("OSMesa: the GL_R8 framebuffer object is incomplete");
      }
      gl_->fbo_w = canvas_w_;
      gl_->fbo_h = canvas_h_;
    }
    glViewport(0, 0, canvas_w_, canvas_h_);

    // Projection from K (OpenCV pixel centres). Clip coordinates of a point (X, Y, Z) in C:
    //   x_c = (2 fx / W) X + (2 s / W) Y + (2 (cx + 0.5) / W - 1) Z
    //   y_c = (2 fy / H) Y + (2 (cy + 0.5) / H - 1) Z,   w_c = Z,
    // so window x = u + 0.5 and window y = v + 0.5: GL samples pixel i at window i + 0.5, i.e.
    // exactly at OpenCV's pixel centre u = i, and the viewport edge is u = -0.5. Window row 0
    // is image row 0, which is the first row glReadPixels returns (no flip on read-back).
    const double W = canvas_w_, H = canvas_h_;
    const double cx = camera.cx + margin_, cy = camera.cy + margin_;
    double P[16] = {0};  // column-major
    P[0] = 2.0 * camera.fx / W;
    P[4] = 2.0 * camera.skew / W;
    P[8] = 2.0 * (cx + 0.5) / W - 1.0;
    P[5] = 2.0 * camera.fy / H;
    P[9] = 2.0 * (cy + 0.5) / H - 1.0;
    P[10] = (kFar + kNear) / (kFar - kNear);
    P[14] = -2.0 * kFar * kNear / (kFar - kNear);
    P[11] = 1.0;
    glMatrixMode(GL_PROJECTION);
    glLoadMatrixd(P);
    glMatrixMode(GL_MODELVIEW);
  }

  // Dot and marker textures (dictionary cells, sim/board_texture.h), cached by id.
  if (!gl_->have_print || !SamePrint(gl_->print, albedo_.print)) {
    if (gl_->dot_tex) glDeleteTextures(1, &gl_->dot_tex);
    for (auto& [id, t] : gl_->marker_tex) glDeleteTextures(1, &t);
    gl_->marker_tex.clear();
    glGenTextures(1, &gl_->dot_tex);
    Upload(gl_->dot_tex, FullChain(ReferenceDotTexture(kDotSize, albedo_.print)),
           GL_LINEAR_MIPMAP_NEAREST, GL_LINEAR, false);
    gl_->print = albedo_.print;
    gl_->have_print = true;
  }
  gl_->drawn_tex.clear();
  for (const auto& m : board_.markers) {
    if (m.p_G) gl_->drawn_tex.push_back(MarkerTex(m.id));
  }
  glFinish();
}

unsigned Renderer::MarkerTex(int id) {
  const std::pair<int, int> key(board_.dictionary.opencv_id, id);
  auto it = gl_->marker_tex.find(key);
  if (it == gl_->marker_tex.end()) {
    GLuint t = 0;
    glGenTextures(1, &t);
    Upload(
        t,
        MipChain(MarkerTexture(id, kTexelsPerCell, kMarginTexels, albedo_.print, board_.dictionary),
                 kMarkerLevels),
        GL_LINEAR_MIPMAP_NEAREST, GL_LINEAR, false);
    it = gl_->marker_tex.emplace(key, t).first;
  }
  return it->second;
}

void Renderer::set_ground(const GroundParams& g) {
  // Made again only when it changes (kept across Reset while the same). Sampled nearest without
  // mipmaps (header); magnified, the grainy grounds bilinear, or their texels would show as
  // squares below ~1 m.
  if (gl_->ground == g) return;
  MakeCurrent();
  const GLint mag = g.type == GroundType::kClouds ? GL_NEAREST : GL_LINEAR;
  Upload(gl_->ground_tex, {GroundTexture(g, kGroundSize)}, GL_NEAREST, mag, true);
  gl_->ground = g;
}

void Renderer::set_clutter(const std::vector<ClutterItem>& items) {
  MakeCurrent();
  clutter_ = items;
  clutter_tex_.clear();
  for (const ClutterItem& c : clutter_) clutter_tex_.push_back(c.id >= 0 ? MarkerTex(c.id) : 0);
}

bool Renderer::OffCanvas(const Pose& T_C_X, const std::array<Vec3, 4>& quad_X) const {
  const double cx = camera_.cx + margin_, cy = camera_.cy + margin_;
  bool left = true, right = true, above = true, below = true;
  for (const Vec3& q : quad_X) {
    const Vec3 p = T_C_X * q;
    if (!(p.z() > kNear)) return false;  // reaching behind the camera: may be anywhere
    const double u = camera_.fx * p.x() / p.z() + camera_.skew * p.y() / p.z() + cx;
    const double v = camera_.fy * p.y() / p.z() + cy;
    // A pixel of slack beyond the canvas's edges (u, v = -0.5 and size - 0.5).
    left = left && u < -1.5, right = right && u > canvas_w_ + 0.5;
    above = above && v < -1.5, below = below && v > canvas_h_ + 0.5;
  }
  return left || right || above || below;
}

void Renderer::DrawClutter(double z, float light, const Pose& T_C_X) {
  const double cell_quiet = static_cast<double>(kMarginTexels) / kTexelsPerCell;
  for (std::size_t i = 0; i < clutter_.size(); ++i) {
    const ClutterItem& c = clutter_[i];
    if (c.p_G.z() != z) continue;
    const double ca = std::cos(c.yaw), sa = std::sin(c.yaw);
    // Out of view (most of them, near the dock): not drawn, which changes no pixel.
    const double outer = clutter_tex_[i] != 0
                             ? 0.5 * c.side + c.side / board_.MarkerCells() * cell_quiet
                             : 0.5 * c.side * (1.0 + 2.0 * kClutterQuiet);
    std::array<Vec3, 4> corners;
    for (int k = 0; k < 4; ++k) {
      const double x = (k == 0 || k == 1) ? outer : -outer, y = (k == 0 || k == 3) ? outer : -outer;
      corners[k] = Vec3(c.p_G.x() + ca * x - sa * y, c.p_G.y() + sa * x + ca * y, z);
    }
    if (OffCanvas(T_C_X, corners)) continue;
    // Corners of the square of half side h, in the order of the board's textured squares.
    const auto quad = [&](double h, bool textured) {
      const double corner[4][2] = {{h, h}, {h, -h}, {-h, -h}, {-h, h}};
      const double tex[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (int k = 0; k < 4; ++k) {
        if (textured) glTexCoord2d(tex[k][0], tex[k][1]);
        const double x = corner[k][0], y = corner[k][1];
        glVertex3d(c.p_G.x() + ca * x - sa * y, c.p_G.y() + sa * x + ca * y, z);
      }
    };
    if (clutter_tex_[i] != 0) {
      glEnable(GL_TEXTURE_2D);
      glBindTexture(GL_TEXTURE_2D, clutter_tex_[i]);
      glColor3f(light, light, light);
      glBegin(GL_QUADS);
      quad(0.5 * c.side + c.side / board_.MarkerCells() * cell_quiet, true);
      glEnd();
    } else {
      glDisable(GL_TEXTURE_2D);
      glBegin(GL_QUADS);
      const float paper = static_cast<float>(std::min(1.0, albedo_.print.paper * light));
      const float ink = static_cast<float>(std::min(1.0, albedo_.print.ink * light));
      glColor3f(paper, paper, paper);
      quad(0.5 * c.side * (1.0 + 2.0 * kClutterQuiet), false);
      glColor3f(ink, ink, ink);
      quad(0.5 * c.side, false);
      glEnd();
    }
  }
}

Renderer::~Renderer() {
  if (gl_ && gl_->ctx) {
    MakeCurrent();
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glDeleteFramebuffers(1, &gl_->fbo);
    glDeleteRenderbuffers(1, &gl_->colour);
    if (gl_->glare_tex) glDeleteTextures(1, &gl_->glare_tex);
    glDeleteTextures(1, &gl_->ground_tex);
    if (gl_->dot_tex) glDeleteTextures(1, &gl_->dot_tex);
    for (auto& [id, t] : gl_->marker_tex) glDeleteTextures(1, &t);
    OSMesaDestroyContext(gl_->ctx);
  }
}

void Renderer::MakeCurrent() {
  if (OSMesaGetCurrentContext() == gl_->ctx) return;
  OSMesaMakeCurrent(gl_->ctx, gl_->dummy.data(), GL_UNSIGNED_BYTE, kDummySize, kDummySize);
  // Making current may rebind the window-system buffer: draw and read the FBO again.
  if (gl_->fbo_w > 0) glBindFramebuffer(GL_FRAMEBUFFER, gl_->fbo);
  glViewport(0, 0, canvas_w_, canvas_h_);
}

void Renderer::DrawScene(const Pose& T_G_C) {
  const Pose T_C_G = T_G_C.inverse();
  double M[16];
  Eigen::Map<Eigen::Matrix4d> m_map(M);
  m_map = T_C_G.matrix();  // column-major, as GL wants
  glLoadMatrixd(M);

  const Vec3 cam = T_G_C.translation();
  const Vec3 sun = lighting_.sun_direction_G.normalized();
  auto shade = [&](const Vec3& n, double albedo) {
    const float g = static_cast<float>(std::clamp(
        albedo * (lighting_.ambient + lighting_.sun * std::max(0.0, n.dot(sun))), 0.0, 1.0));
    glColor3f(g, g, g);
  };
  const double zg = -dock_.height;
  // Irradiance on an upward face (prints carry their albedo in the texture).
  const float up_light = static_cast<float>(
      std::clamp(lighting_.ambient + lighting_.sun * std::max(0.0, sun.z()), 0.0, 1.0));
  // The camera in G, for the ground (fixed in G).
  const Vec3 cam_G = T_D_G_ ? Vec3(T_D_G_->inverse() * cam) : cam;
  const double x0 = dock_.centre_x - 0.5 * dock_.size_x, x1 = dock_.centre_x + 0.5 * dock_.size_x;
  const double y0 = dock_.centre_y - 0.5 * dock_.size_y, y1 = dock_.centre_y + 0.5 * dock_.size_y;

  // Cheap for llvmpipe (tiles an opaque quad covers entirely are never cleared), and it makes
  // the sky black when the camera tilts above the horizon.
  glClear(GL_COLOR_BUFFER_BIT);

  // Ground (visible from above only), as four quads around the dock's footprint: the box, which
  // stands on it, hides the footprint from every point outside the box.
  glEnable(GL_TEXTURE_2D);
  if (cam_G.z() > zg) {
    glBindTexture(GL_TEXTURE_2D, gl_->ground_tex);
    shade(Vec3::UnitZ(), albedo_.ground);
    const double g = kGroundHalf, s = 1.0 / kGroundTile;  // texture coordinate per metre
    auto quad = [&](double ax, double ay, double bx, double by) {
      glTexCoord2d(ax * s, ay * s);
      glVertex3d(ax, ay, zg);
      glTexCoord2d(bx * s, ay * s);
      glVertex3d(bx, ay, zg);
      glTexCoord2d(bx * s, by * s);
      glVertex3d(bx, by, zg);
      glTexCoord2d(ax * s, by * s);
      glVertex3d(ax, by, zg);
    };
    if (T_D_G_) {
      m_map = (T_C_G * *T_D_G_).matrix();
      glLoadMatrixd(M);
    }
    glBegin(GL_QUADS);
    if (T_D_G_) {
      // Where the dock stands on it moves: the whole plane, the box drawn over it.
      quad(-g, -g, g, g);
    } else {
      quad(-g, -g, g, y0);
      quad(-g, y1, g, g);
      quad(-g, y0, x0, y1);
      quad(x1, y0, g, y1);
    }
    glEnd();
    if (!clutter_.empty()) DrawClutter(zg, up_light, T_D_G_ ? T_C_G * *T_D_G_ : T_C_G);
    if (T_D_G_) {
      m_map = T_C_G.matrix();
      glLoadMatrixd(M);
    }
  }

  // Dock box: the faces whose outer side the camera is on (convex: they never overlap).
  glDisable(GL_TEXTURE_2D);
  glBegin(GL_QUADS);
  for (const DockFace& face : VisibleDockSides(dock_, cam)) {
    shade(face.n, albedo_.dock);
    for (const Vec3& p : face.corners) glVertex3d(p.x(), p.y(), p.z());
  }
  glEnd();
  if (cam.z() <= 0.0) return;  // below the dock top: the board is not visible

  const Vec3 up = Vec3::UnitZ();
  glBegin(GL_QUADS);
  shade(up, albedo_.dock);
  glVertex3d(x0, y0, 0), glVertex3d(x1, y0, 0), glVertex3d(x1, y1, 0), glVertex3d(x0, y1, 0);
  glEnd();
  if (!clutter_.empty()) DrawClutter(0.0, up_light, T_C_G);
  glDisable(GL_TEXTURE_2D);
  glBegin(GL_QUADS);
  // The sheet (white paper).
  const auto [sx0, sx1, sy0, sy1] = SheetBox(board_.sheet);
  const double sz = board_.sheet.centre_G.z();
  shade(up, albedo_.print.paper);
  glVertex3d(sx0, sy0, sz), glVertex3d(sx1, sy0, sz), glVertex3d(sx1, sy1, sz),
      glVertex3d(sx0, sy1, sz);
  glEnd();

  // Textured squares: texture row 0 / column 0 is the printed top (+X_G) / left (+Y_G).
  glEnable(GL_TEXTURE_2D);
  glColor3f(up_light, up_light, up_light);  // the albedo is in the texture
  auto square = [&](const Vec3& c, double h) {
    glBegin(GL_QUADS);
    if (bow_.flat()) {
      glTexCoord2d(0, 0);
      glVertex3d(c.x() + h, c.y() + h, c.z());
      glTexCoord2d(1, 0);
      glVertex3d(c.x() + h, c.y() - h, c.z());
      glTexCoord2d(1, 1);
      glVertex3d(c.x() - h, c.y() - h, c.z());
      glTexCoord2d(0, 1);
      glVertex3d(c.x() - h, c.y() + h, c.z());
    } else {
      // Texture (s, t) runs from the printed top-left, +X_G +Y_G, to -X_G -Y_G.
      constexpr int kFacets = 4;
      const auto vertex = [&](int i, int j) {
        const double s = static_cast<double>(j) / kFacets, t = static_cast<double>(i) / kFacets;
        const double x = c.x() + h * (1.0 - 2.0 * t), y = c.y() + h * (1.0 - 2.0 * s);
        glTexCoord2d(s, t);
        glVertex3d(x, y, c.z() + bow_.Height(x, y));
      };
      for (int i = 0; i < kFacets; ++i) {
        for (int j = 0; j < kFacets; ++j) {
          vertex(i, j), vertex(i, j + 1), vertex(i + 1, j + 1), vertex(i + 1, j);
        }
      }
    }
    glEnd();
  };
  glBindTexture(GL_TEXTURE_2D, gl_->dot_tex);
  square(Vec3(0, 0, sz), 0.5 * kReferenceDotSquare);
  std::size_t k = 0;
  for (const auto& m : board_.markers) {
    if (!m.p_G) continue;
    glBindTexture(GL_TEXTURE_2D, gl_->drawn_tex[k++]);
    const double cell = m.size / board_.MarkerCells();
    square(*m.p_G, 0.5 * m.size + cell * kMarginTexels / kTexelsPerCell);
  }
  if (lighting_.gloss > 0.0) DrawGlare(cam, sz);
  if (!occluders_.empty()) {
    glDisable(GL_TEXTURE_2D);
    for (const Occluder& o : occluders_) {
      shade(up, o.cable ? 0.08 : 0.3);
      glBegin(GL_POLYGON);
      for (const Vec3& p : o.Outline()) glVertex3d(p.x(), p.y(), p.z());
      glEnd();
    }
  }
}

void Renderer::DrawGlare(const Vec3& cam_G, double z) {
  const Vec3 sun = lighting_.sun_direction_G.normalized();
  const double peak = lighting_.gloss * lighting_.sun;
  if (!(peak > 0.0) || !(sun.z() > 0.0) || !(cam_G.z() > z)) return;
  // The mirror point q: the ray from q to the camera is the sun's ray reflected in the sheet.
  const double t = (cam_G.z() - z) / sun.z();
  const Vec3 q(cam_G.x() + sun.x() * t, cam_G.y() + sun.y() * t, z);
  // Radius on the sheet that holds the lobe down to 1 DN: across the plane of incidence an
  // angle a moves the point by ~a D, along it by ~a D / cos(incidence).
  const double w = lighting_.gloss_width;
  const double sigmas = std::sqrt(2.0 * std::log(std::max(2.0, 255.0 * peak)));
  const double reach = sigmas * w * (cam_G - q).norm() / std::max(0.2, sun.z());
  // The lobe over the square of half side `reach` around q: exact at the texel centres,
  // bilinear between (texels of ~0.4 sigma: within ~2 % of the peak).
  const double x_lo = q.x() - reach, y_lo = q.y() - reach, texel = 2.0 * reach / kGlareTexels;
  std::uint8_t lobe[kGlareTexels * kGlareTexels];
  for (int r = 0; r < kGlareTexels; ++r) {
    for (int c = 0; c < kGlareTexels; ++c) {
      const Vec3 view = (cam_G - Vec3(x_lo + (c + 0.5) * texel, y_lo + (r + 0.5) * texel, z));
      const Vec3 mirrored = Vec3(-view.x(), -view.y(), view.z()).normalized();
      const double a = std::acos(std::clamp(mirrored.dot(sun), -1.0, 1.0));
      const double g = std::min(1.0, peak * std::exp(-a * a / (2.0 * w * w)));
      lobe[r * kGlareTexels + c] = static_cast<std::uint8_t>(std::lround(255.0 * g));
    }
  }
  // The square clipped to the sheet, and its texture coordinates.
  const auto [sx0, sx1, sy0, sy1] = SheetBox(board_.sheet);
  const double xa = std::max(x_lo, sx0), xb = std::min(x_lo + 2.0 * reach, sx1);
  const double ya = std::max(y_lo, sy0), yb = std::min(y_lo + 2.0 * reach, sy1);
  if (!(xa < xb && ya < yb)) return;
  if (!gl_->glare_tex) {
    glGenTextures(1, &gl_->glare_tex);
    Upload(gl_->glare_tex, {cv::Mat(kGlareTexels, kGlareTexels, CV_8UC1, cv::Scalar(0))}, GL_LINEAR,
           GL_LINEAR, false);
  }
  glBindTexture(GL_TEXTURE_2D, gl_->glare_tex);
  glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, kGlareTexels, kGlareTexels, GL_LUMINANCE,
                  GL_UNSIGNED_BYTE, lobe);
  const auto s_of = [&](double x) { return (x - x_lo) / (2.0 * reach); };
  const auto t_of = [&](double y) { return (y - y_lo) / (2.0 * reach); };
  glEnable(GL_TEXTURE_2D);
  glEnable(GL_BLEND);
  glBlendFunc(GL_ONE, GL_ONE);  // added light, clamped at full scale
  glColor3f(1.f, 1.f, 1.f);
  glBegin(GL_QUADS);
  glTexCoord2d(s_of(xa), t_of(ya)), glVertex3d(xa, ya, z);
  glTexCoord2d(s_of(xb), t_of(ya)), glVertex3d(xb, ya, z);
  glTexCoord2d(s_of(xb), t_of(yb)), glVertex3d(xb, yb, z);
  glTexCoord2d(s_of(xa), t_of(yb)), glVertex3d(xa, yb, z);
  glEnd();
  glDisable(GL_BLEND);
}

std::vector<std::vector<Vec3>> Renderer::ShadowPolygons(const Pose& T_G_C, double z0) const {
  std::vector<std::vector<Vec3>> out;
  const Vec3 sun = lighting_.sun_direction_G.normalized();
  if (!(lighting_.sun * sun.z() > 0.0)) return out;
  const Pose T_G_B = T_G_C * caster_.T_C_B;
  for (const auto& poly : caster_.polygons_B) {
    std::vector<Vec3> q;
    for (const Vec3& p_B : poly) {
      const Vec3 p_G = T_G_B * p_B;
      if (!(p_G.z() > z0)) break;  // a caster below the plane casts nothing on it
      q.push_back(p_G - sun * ((p_G.z() - z0) / sun.z()));
    }
    if (q.size() == poly.size()) out.push_back(std::move(q));
  }
  return out;
}

std::vector<Vec3> Renderer::OnCanvas(const Pose& T_C_G, const std::vector<Vec3>& poly_G) const {
  std::vector<Vec3> poly_C;
  for (const Vec3& p_G : poly_G) poly_C.push_back(T_C_G * p_G);
  poly_C = ClipConvex(poly_C, Vec3::UnitZ(), kNear);
  const double cx = camera_.cx + margin_, cy = camera_.cy + margin_;
  std::vector<Vec3> px;
  for (const Vec3& p : poly_C) {
    px.emplace_back(camera_.fx * p.x() / p.z() + camera_.skew * p.y() / p.z() + cx,
                    camera_.fy * p.y() / p.z() + cy, 0.0);
  }
  // A pixel beyond the canvas on every side: coordinates stay small for the fill.
  px = ClipConvex(px, Vec3::UnitX(), -1.0);
  px = ClipConvex(px, -Vec3::UnitX(), -static_cast<double>(canvas_w_));
  px = ClipConvex(px, Vec3::UnitY(), -1.0);
  return ClipConvex(px, -Vec3::UnitY(), -static_cast<double>(canvas_h_));
}

void Renderer::ShadeShadow(const Pose& T_G_C, cv::Mat* canvas) {
  if (!ShadowOn()) return;
  const Vec3 cam = T_G_C.translation();
  const Vec3 cam_G = T_D_G_ ? Vec3(T_D_G_->inverse() * cam) : cam;
  const double zg = -dock_.height;
  const double x0 = dock_.centre_x - 0.5 * dock_.size_x, x1 = dock_.centre_x + 0.5 * dock_.size_x;
  const double y0 = dock_.centre_y - 0.5 * dock_.size_y, y1 = dock_.centre_y + 0.5 * dock_.size_y;
  // In painter's order: a polygon in shadow (true) or drawn over the shadow before it (false).
  std::vector<std::pair<std::vector<Vec3>, bool>> layers;
  const Vec3 sun = lighting_.sun_direction_G.normalized();
  if (!T_D_G_ && cam_G.z() > zg) {
    // On the ground (fixed in G: not for a moving dock), then what lies over it: the dock's own
    // sun shadow (its footprint swept along the sun), its visible faces and the occluders.
    for (auto& q : ShadowPolygons(T_G_C, zg)) layers.emplace_back(std::move(q), true);
    if (!layers.empty()) {
      const double dx = -sun.x() / sun.z() * dock_.height, dy = -sun.y() / sun.z() * dock_.height;
      const double cx[4] = {x0, x1, x1, x0}, cy[4] = {y0, y0, y1, y1};
      for (int i = 0; i < 4; ++i) {
        const int j = (i + 1) % 4;
        layers.push_back({{Vec3(cx[i], cy[i], zg), Vec3(cx[j], cy[j], zg),
                           Vec3(cx[j] + dx, cy[j] + dy, zg), Vec3(cx[i] + dx, cy[i] + dy, zg)},
                          false});
      }
      for (const double d : {0.0, 1.0}) {
        layers.push_back({{Vec3(x0 + d * dx, y0 + d * dy, zg), Vec3(x1 + d * dx, y0 + d * dy, zg),
                           Vec3(x1 + d * dx, y1 + d * dy, zg), Vec3(x0 + d * dx, y1 + d * dy, zg)},
                          false});
      }
      for (const DockFace& face : VisibleDockSides(dock_, cam)) {
        layers.push_back({{face.corners.begin(), face.corners.end()}, false});
      }
      if (cam.z() > 0.0) {
        layers.push_back(
            {{Vec3(x0, y0, 0), Vec3(x1, y0, 0), Vec3(x1, y1, 0), Vec3(x0, y1, 0)}, false});
      }
      for (const Occluder& o : occluders_) layers.emplace_back(o.Outline(), false);
    }
  }
  if (cam.z() > 0.0) {
    // On the dock's top face (dock, sheet, markers, the prints and occluders on it): clipped to it.
    for (std::vector<Vec3> q : ShadowPolygons(T_G_C, 0.0)) {
      q = ClipConvex(q, Vec3::UnitX(), x0);
      q = ClipConvex(q, -Vec3::UnitX(), -x1);
      q = ClipConvex(q, Vec3::UnitY(), y0);
      q = ClipConvex(q, -Vec3::UnitY(), -y1);
      if (q.size() >= 3) layers.emplace_back(std::move(q), true);
    }
  }
  // Into the canvas, and the box (x0, y0)-(x1, y1) [px] of the shadowed ones.
  const Pose T_C_G = T_G_C.inverse();
  double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
  for (auto& [poly, shadowed] : layers) {
    poly = OnCanvas(T_C_G, poly);
    if (!shadowed) continue;
    for (const Vec3& p : poly) {
      u0 = std::min(u0, p.x()), u1 = std::max(u1, p.x());
      v0 = std::min(v0, p.y()), v1 = std::max(v1, p.y());
    }
  }
  if (!(u0 <= u1 && v0 <= v1)) return;  // nothing shadowed
  const int bx0 = std::max(0, PixelIndex(std::floor(u0), canvas_w_) - 1);
  const int by0 = std::max(0, PixelIndex(std::floor(v0), canvas_h_) - 1);
  const int bx1 = std::min(canvas_w_, PixelIndex(std::ceil(u1), canvas_w_) + 2);
  const int by1 = std::min(canvas_h_, PixelIndex(std::ceil(v1), canvas_h_) + 2);
  if (bx0 >= bx1 || by0 >= by1) return;
  // A shadowed point keeps (ambient + (1 - d) sun n.l) / (ambient + sun n.l) of its level (an
  // upward face): the mask over the box holds that share in 1/255 (255 where unshadowed).
  const double direct = lighting_.sun * sun.z();  // > 0 (ShadowPolygons)
  const double lit_level = lighting_.ambient + direct;
  const auto shade = static_cast<std::uint8_t>(
      std::lround(255.0 * (lit_level - lighting_.shadow_depth * direct) / lit_level));
  shadow_mask_.create(by1 - by0, bx1 - bx0, CV_8UC1);
  shadow_mask_.setTo(255);
  const Vec3 origin(bx0, by0, 0.0);
  for (auto& [poly, shadowed] : layers) {
    for (Vec3& p : poly) p -= origin;
    FillConvex(poly, shadowed ? shade : 255, &shadow_mask_);
  }
  // value * mask / 255, rounded as GL's unorm blend; exact for 255 (16-bit lanes suffice).
  for (int v = by0; v < by1; ++v) {
    std::uint8_t* d = canvas->ptr<std::uint8_t>(v) + bx0;
    const std::uint8_t* k = shadow_mask_.ptr<std::uint8_t>(v - by0);
    for (int u = 0; u < bx1 - bx0; ++u) {
      const auto x = static_cast<std::uint16_t>(d[u] * k[u] + 128);
      d[u] = static_cast<std::uint8_t>((x + (x >> 8)) >> 8);
    }
  }
}

void Renderer::ReadPixels(cv::Mat* dst) {
  // glReadPixels waits for the render (no glFinish needed) and, R8 into GL_RED bytes, is a
  // plain copy of the rows.
  if (dst->isContinuous()) {
    glReadPixels(0, 0, canvas_w_, canvas_h_, GL_RED, GL_UNSIGNED_BYTE, dst->data);
  } else {
    glReadPixels(0, 0, canvas_w_, canvas_h_, GL_RED, GL_UNSIGNED_BYTE, canvas_.data);
    if (dst->data != canvas_.data) canvas_.copyTo(*dst);
  }
}

const cv::Mat& Renderer::RenderPinhole(const Pose& T_G_C) {
  MakeCurrent();
  DrawScene(T_G_C);
  ReadPixels(&canvas_);
  ShadeShadow(T_G_C, &canvas_);
  return canvas_;
}

void Renderer::MakePermuteBlocks() {
  // Per 32-pixel block of an output row: the canvas rows r, r + 1 its top-left sources lie in
  // and the first column c0 of their window, when every source (and its right neighbour) is in
  // columns c0 .. c0 + 63 and three 64-byte loads from (r, c0) stay inside the canvas.
  const int blocks = camera_.width / kPermuteBlock;
  perm_base_.assign(static_cast<std::size_t>(blocks) * camera_.height, -1);
  perm_idx_.assign(src_offset_.size(), 0);
  const std::int64_t size = static_cast<std::int64_t>(canvas_w_) * canvas_h_;
  for (int v = 0; v < camera_.height; ++v) {
    for (int b = 0; b < blocks; ++b) {
      const std::size_t first = static_cast<std::size_t>(v) * camera_.width + kPermuteBlock * b;
      int r = canvas_h_, r_max = 0, c0 = canvas_w_, c_max = 0;
      for (int j = 0; j < kPermuteBlock; ++j) {
        const int off = src_offset_[first + j];
        r = std::min(r, off / canvas_w_);
        r_max = std::max(r_max, off / canvas_w_);
        c0 = std::min(c0, off % canvas_w_);
        c_max = std::max(c_max, off % canvas_w_);
      }
      const std::int64_t base = static_cast<std::int64_t>(r) * canvas_w_ + c0;
      if (r_max - r > 1 || c_max - c0 > 62 || base + 2 * canvas_w_ + 64 > size) continue;
      perm_base_[static_cast<std::size_t>(v) * blocks + b] = static_cast<std::int32_t>(base);
      for (int j = 0; j < kPermuteBlock; ++j) {
        const int off = src_offset_[first + j];
        perm_idx_[first + j] =
            static_cast<std::uint8_t>(((off / canvas_w_ - r) << 6) | (off % canvas_w_ - c0));
      }
    }
  }
}

void Renderer::Distort(const cv::Mat& canvas, cv::Mat* out) const {
  if (!distort_) {
    canvas.copyTo(*out);
    return;
  }
  CV_Assert(canvas.type() == CV_8UC1 && canvas.cols == canvas_w_ && canvas.rows == canvas_h_);
  const cv::Mat src = canvas.isContinuous() ? canvas : canvas.clone();
  out->create(camera_.height, camera_.width, CV_8UC1);
  for (int v = 0; v < camera_.height; ++v) DistortRow(src, v, out->ptr<std::uint8_t>(v));
}

void Renderer::DistortRow(const cv::Mat& canvas, int v, std::uint8_t* d) const {
  // Bilinear interpolation in fixed point (exact integers, so the same on every platform):
  // top/bottom row blends in 1/256, then the vertical blend, rounded.
  const std::uint8_t* s = canvas.ptr<std::uint8_t>();
  const int stride = canvas_w_;
  const std::size_t row = static_cast<std::size_t>(v) * camera_.width;
  const std::int32_t* off = src_offset_.data() + row;
  const std::uint16_t* frac = src_frac_.data() + row;
  // The pixels [u0, u1) by gathers (AVX2) and the scalar loop.
  const auto span = [&](int u0, int u1) {
    int u = u0;
#if defined(QL_AVX2_DISPATCH)
    if (Avx2Enabled() && gather_safe_) {
      u += DistortRowAvx2(s, stride, off + u0, frac + u0, d + u0, u1 - u0);
    }
#endif
    for (; u < u1; ++u) {
      const std::uint8_t* p = s + off[u];
      const int ax = frac[u] & 255, ay = frac[u] >> 8;
      const int top = p[0] * 256 + (p[1] - p[0]) * ax;
      const int bottom = p[stride] * 256 + (p[stride + 1] - p[stride]) * ax;
      d[u] = static_cast<std::uint8_t>((top * 256 + (bottom - top) * ay + 32768) >> 16);
    }
  };
  int u = 0;
#if defined(QL_AVX2_DISPATCH)
  if (PermuteRemap()) {
    const int blocks = camera_.width / kPermuteBlock;
    const std::int32_t* base = perm_base_.data() + static_cast<std::size_t>(v) * blocks;
    DistortBlocksAvx512(s, stride, base, perm_idx_.data() + row, frac, d, blocks);
    for (int b = 0; b < blocks; ++b) {
      if (base[b] < 0) span(kPermuteBlock * b, kPermuteBlock * (b + 1));
    }
    u = kPermuteBlock * blocks;
  }
#endif
  span(u, camera_.width);
}

void Renderer::Render(const Pose& T_G_C, cv::Mat* out) {
  if (distort_) {
    Distort(RenderPinhole(T_G_C), out);
    return;
  }
  out->create(camera_.height, camera_.width, CV_8UC1);
  MakeCurrent();
  DrawScene(T_G_C);
  ReadPixels(out);
  ShadeShadow(T_G_C, out);
}

cv::Mat Renderer::Render(const Pose& T_G_C) {
  cv::Mat out;
  Render(T_G_C, &out);
  return out;
}

}  // namespace quadland::sim
