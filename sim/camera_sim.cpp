#include "sim/camera_sim.h"

#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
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

void ExposeRow(const std::uint8_t* src, std::uint8_t* dst, int n, const Exposure& e) {
  int u = 0;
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

}  // namespace

CameraSimParams ParseCameraSimParams(config::Map& m) {
  CameraSimParams p;
  p.rate = m.Number("rate", p.rate, Range::Positive(1000.0));
  p.exposure = m.Number("exposure", p.exposure, Range::Positive(1.0 / p.rate));
  p.latency = m.Number("latency", p.latency, Range::Closed(0.0, 2.0));
  p.drop_probability =
      m.Number("drop_probability", p.drop_probability, Range{0.0, 1.0, false, true});
  p.gain = m.Number("gain", p.gain, Range::Positive(20.0));
  p.offset = m.Number("offset", p.offset, Range::Closed(-255.0, 255.0));
  p.read_noise = m.Number("read_noise", p.read_noise, Range::Closed(0.0, 100.0));
  p.shot_noise = m.Number("shot_noise", p.shot_noise, Range::Closed(0.0, 10.0));
  p.motion_blur = m.Boolean("motion_blur", p.motion_blur);
  p.blur_max_subframes =
      m.Integer("blur_max_subframes", p.blur_max_subframes, Range::Closed(1, 64));
  p.blur_step = m.Number("blur_step", p.blur_step, Range::Positive(100.0));
  p.vignetting = m.Number("vignetting", p.vignetting, Range::Closed(0.0, 1.0));
  p.distortion = m.Boolean("distortion", p.distortion);
  if (auto l = m.OptionalSubMap("lighting")) {
    p.lighting.ambient = l->Number("ambient", p.lighting.ambient, Range::Closed(0.0, 2.0));
    p.lighting.sun = l->Number("sun", p.lighting.sun, Range::Closed(0.0, 2.0));
    const Vec3 d = l->Vec3("sun_direction", p.lighting.sun_direction_G, Range::Closed(-1e3, 1e3));
    if (!(d.z() > 0.0)) l->Fail("sun_direction", "must point up (z > 0): the sun is above");
    p.lighting.sun_direction_G = d.normalized();
    l->Finish();
  }
  m.Finish();
  return p;
}

CameraSimParams IdealCameraSimParams() {
  CameraSimParams p;
  p.read_noise = 0.0;
  p.shot_noise = 0.0;
  p.motion_blur = false;
  p.vignetting = 0.0;
  return p;
}

CameraSim::CameraSim(const CameraSimParams& params, const estimator::CameraModel& camera,
                     const estimator::Board& board, const DockParams& dock, std::uint64_t seed)
    : p_(params),
      seed_(seed),
      renderer_(camera, board, dock, params.lighting, SceneAlbedo{}, params.distortion) {
  MakeGainMap(camera);
}

void CameraSim::Reset(const CameraSimParams& params, const estimator::CameraModel& camera,
                      const estimator::Board& board, const DockParams& dock, std::uint64_t seed) {
  const bool same_map =
      params.vignetting == p_.vignetting && params.gain == p_.gain &&
      camera.width == renderer_.camera().width && camera.height == renderer_.camera().height &&
      camera.fx == renderer_.camera().fx && camera.fy == renderer_.camera().fy &&
      camera.cx == renderer_.camera().cx && camera.cy == renderer_.camera().cy &&
      camera.skew == renderer_.camera().skew && camera.dist == renderer_.camera().dist;
  p_ = params;
  seed_ = seed;
  renderer_.Reset(camera, board, dock, params.lighting, SceneAlbedo{}, params.distortion);
  if (!same_map) MakeGainMap(camera);
}

void CameraSim::MakeGainMap(const estimator::CameraModel& camera) {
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
  const estimator::CameraModel& cam = renderer_.camera();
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
  } else {
    const Quat qa(T_G_C_start.linear()), qb(T_G_C_end.linear());
    for (int i = 0; i < n; ++i) {
      const double f = (i + 0.5) / n;
      const Pose T = MakePose(qa.slerp(f, qb).toRotationMatrix(),
                              (1.0 - f) * T_G_C_start.translation() + f * T_G_C_end.translation());
      const cv::Mat& sub = renderer_.RenderPinhole(T);
      if (i == 0) {
        sub.convertTo(acc_, CV_16U);
      } else {
        cv::add(acc_, sub, acc_, cv::noArray(), CV_16U);
      }
    }
    acc_.convertTo(sub_, CV_8U, 1.0 / n);
    canvas = &sub_;
  }
  renderer_.Distort(*canvas, &distorted_);
  PostProcess(k, distorted_, image);
  return n;
}

void CameraSim::PostProcess(std::int64_t k, const cv::Mat& in, cv::Mat* out) {
  out->create(in.rows, in.cols, CV_8UC1);
  const bool noise = p_.read_noise > 0.0 || p_.shot_noise > 0.0;
  const bool vignette = !gain_map_.empty();
  if (!noise && !vignette && p_.gain == 1.0 && p_.offset == 0.0) {
    in.copyTo(*out);
    return;
  }
  Exposure e;
  e.gain = static_cast<float>(p_.gain);
  e.black = static_cast<float>(p_.offset);
  e.noise = noise;
  e.read_var = static_cast<float>(p_.read_noise * p_.read_noise);
  e.shot = static_cast<float>(p_.shot_noise);
  std::uint32_t key = 0;
  if (noise) {
    Rng rng(FrameSeed(seed_, k), Stream::kCamera);
    key = static_cast<std::uint32_t>(rng.Next() >> 32);
  }
  for (int v = 0; v < in.rows; ++v) {
    e.gain_map = vignette ? gain_map_.ptr<float>(v) : nullptr;
    e.first = key + static_cast<std::uint32_t>(v) * static_cast<std::uint32_t>(in.cols);
    ExposeRow(in.ptr<std::uint8_t>(v), out->ptr<std::uint8_t>(v), in.cols, e);
  }
}

}  // namespace quadland::sim
