#include "sim/camera_sim.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "common/rng.h"

namespace quadland::sim {
namespace {

using config::Range;

constexpr std::size_t kNormalTable = std::size_t{1} << 21;

// Per-frame stream seed: the trial seed mixed with the frame index.
std::uint64_t FrameSeed(std::uint64_t seed, std::int64_t k) {
  return TrialSeed(seed, static_cast<std::uint64_t>(k));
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
  if (p_.read_noise > 0.0 || p_.shot_noise > 0.0) {
    Rng rng(seed, Stream::kCamera);
    normals_.resize(kNormalTable);
    for (float& v : normals_) v = static_cast<float>(rng.Normal());
  }
  sigma_lut_.resize(256);
  for (int s = 0; s < 256; ++s) {
    sigma_lut_[s] =
        static_cast<float>(std::sqrt(p_.read_noise * p_.read_noise + p_.shot_noise * s));
  }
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
  const bool noise = !normals_.empty();
  const bool vignette = !gain_map_.empty();
  if (!noise && !vignette && p_.gain == 1.0 && p_.offset == 0.0) {
    in.copyTo(*out);
    return;
  }
  const std::size_t npix = static_cast<std::size_t>(in.rows) * in.cols;
  std::size_t offset = 0;
  if (noise) {
    Rng rng(FrameSeed(seed_, k), Stream::kCamera);
    offset = static_cast<std::size_t>(rng.Uniform() * static_cast<double>(kNormalTable - npix));
  }
  const float gain = static_cast<float>(p_.gain), black = static_cast<float>(p_.offset);
  const float* table = noise ? normals_.data() + offset : nullptr;
  const float* lut = sigma_lut_.data();
  // The images are continuous (created here and by the renderer), so one flat loop.
  const std::uint8_t* src = in.ptr<std::uint8_t>();
  std::uint8_t* dst = out->ptr<std::uint8_t>();
  const float* gmap = vignette ? gain_map_.ptr<float>() : nullptr;
  for (std::size_t i = 0; i < npix; ++i) {
    float s = src[i] * (gmap ? gmap[i] : gain) + black;
    if (table) {
      const int level = std::clamp(static_cast<int>(s), 0, 255);
      s += table[i] * lut[level];
    }
    dst[i] = cv::saturate_cast<std::uint8_t>(s);
  }
}

}  // namespace quadland::sim
