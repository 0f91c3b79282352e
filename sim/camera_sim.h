// Simulated camera: OSMesa render (sim/renderer.h), motion blur, lens distortion, exposure/gain,
// vignetting, sensor noise; frame rate, latency and dropped frames (issue 3, SPEC §4).
//
// Frame k (k = 0, 1, ...) is exposed during its window [k / rate, k / rate + exposure +
// readout_time] and delivered at the end of the window plus `latency`; it is dropped (never
// delivered) with probability drop_probability. With readout_time r > 0 the shutter rolls: image
// row v (0..H-1) is exposed during [k / rate + r v / (H - 1), ... + exposure], so the rows see
// the camera at different poses (skew, stretch). Image formation, in this order:
//  0. rolling shutter (r > 0): the camera pose of an instant of the window is interpolated from
//     its start (a) and end (b) as in step 1. Each row's exposure is sampled as in step 1 (n from
//     the image motion over one row's exposure), at window fractions f_vi of its own interval;
//     blur_mode chooses how:
//     - subrender (the reference): per image row, the mean of n true pinhole renders at the
//       row's instants, distorted, of which only that row is kept (H n renders).
//     - image: ONE render at the window's middle, then step 1's board-plane warp with the
//       instants of each 32 x 4 px tile's row (the canvas row minus the margin: the distortion's
//       row shift, < 10 px, moves an instant by < 2 % of r). A still frame takes two identical
//       samples (the warp's arithmetic needs n >= 2).
//     Versus subrender (tests/sim/camera_sim_blur_test.cpp, r = 30 ms, 0.3 m/s at 1 m,
//     1 rad/s yaw at 0.6 m, 0.5 m/s descent): mean |difference| <= 0.5 DN.
//  1. motion blur over the exposure, from the camera poses at its start (a) and end (b). The
//     exposure is sampled at n instants f_i = (i + 0.5) / n, i = 0..n-1 (pose T_i: translation
//     linear, rotation slerp between a and b), n = ceil(L / blur_step) clamped to
//     [1, blur_max_subframes], L the image motion over the exposure (ImageMotion: the largest
//     displacement of five probe pixels, measured on the board plane). n = 1 (still, or L <=
//     blur_step) is one render at mid-exposure T_m (f = 0.5) and nothing else: the unblurred
//     image, bit for bit. For n > 1, blur_mode chooses how the n instants are imaged:
//     - subrender (the reference): the mean of n true pinhole renders at T_i. Rotation,
//       translation and parallax all blur as they would; costs n renders.
//     - image (default): ONE render at T_m, then the blur is synthesised on the pinhole canvas:
//       B(x) = (1/n) sum_i I_m(G_i x), G_i the board-plane (z = 0 in G) homography taking a
//       pixel of the view from T_i to the view from T_m (through the plane point it sees; a
//       pixel whose ray misses the plane, e.g. sky, takes the rotation-only map of the plane at
//       infinity). Every point, also off the board plane (dock sides, the ground 0.3 m lower),
//       moves with the board plane's flow. The parallax this ignores is within the blur
//       only: translational flow scales with 1 / depth, so the ground 0.3 m below the board,
//       seen from 1 m, smears 23 % less than the board does (0.5 px of a 2 px blur; the
//       rotational part is exact at any depth); the board, the part that is measured, gets its
//       own flow. G_i x - x is evaluated exactly at the centre of each 32 x 16 px tile and
//       held constant over the tile (from a tile's centre to its edge the flow of one exposure
//       changes by < 0.1 px at 1 rad/s yaw or 1 m/s descent at 1 m), rounded to 1/16 px; each
//       of the n samples is a bilinear read with 1/16 px weights; samples off the canvas repeat
//       its edge. Integer arithmetic throughout (AVX2, SSE2 and scalar give the same bytes).
//       Versus subrender (tests/sim/camera_sim_blur_test.cpp, 150-300 mm/s at 1 m, 1 rad/s yaw,
//       0.5 m/s descent): mean |difference| 0.22-0.28 DN, where no blur is 0.6-5 DN off; the
//       residual is the renderer's own sub-pixel aliasing, which shifting one render cannot
//       reproduce. Cost: a few tenths of a ms, vs one render (~1.3 ms) per extra sample.
//     Both modes then distort the blurred canvas (step 2), as a real sensor would.
//  2. lens distortion (Eq. 2.32) by the precomputed remap of Renderer::Distort.
//  3. exposure: s = g * V(u, v) * I + offset [DN], g = gain (times the auto-exposure factor m
//     when auto_exposure_tau > 0), V the vignetting factor
//     V = (1 - vignetting) + vignetting * cos^4(theta), theta the angle of the pixel's ray off the
//     optical axis (the natural cos^4 fall-off, blended by `vignetting`). Auto-exposure
//     (auto_exposure_tau = tau > 0): after each exposed frame k, of mean M_k [DN], the factor
//     for the next exposed frame k' is m <- m (target / M_k)^alpha, alpha = 1 - exp(-(k' - k) /
//     (rate tau)), m starting at 1 and g kept in [0.05, 20]: for a linear response log m
//     approaches its goal as exp(-t / tau). It acts on brightness only (the exposure time, and
//     so the blur, stays `exposure`). Off, the gain is fixed: `gain` is the brightness error.
//  4. noise: s + z * sqrt(read_noise^2 + shot_noise * max(s, 0)) (Gaussian read noise and the
//     Gaussian approximation of shot noise: variance proportional to the signal, shot_noise
//     = DN per photo-electron), rounded and clipped to 0..255.
// Randomness: z, the standard deviate of pixel i of frame k, is a pure function of (seed, k, i):
// a counter-based hash (lowbias32, C. Wellons' "hash prospector") of i plus a per-frame key
// drawn from Rng(seed mixed with k, Stream::kCamera); z is the Irwin–Hall sum of the hash's four
// bytes, (b0 + b1 + b2 + b3 - 510) / 147.80: mean 0, variance 1, near Gaussian (excess kurtosis
// -0.3, |z| <= 3.45). The drop decision of frame k comes from (seed mixed with k,
// Stream::kFrameDrop). So frame k's image depends only on (seed, k, poses), not on which other
// frames were rendered or in what order, and no table of deviates is drawn per seed (with
// auto-exposure on, it depends on the frames exposed before it as well).
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"
#include "sim/renderer.h"

namespace quadland::sim {

// How the motion blur images the exposure (header, step 1).
enum class BlurMode {
  kImage,      // one render at mid-exposure, blur synthesised from the board-plane flow
  kSubrender,  // one true render per exposure sample (the reference)
};

// Scene section `camera_sim:` (all keys optional; defaults below).
struct CameraSimParams {
  double rate = 15.0;                     // [Hz] frame rate, (0, 1000]
  double exposure = 0.01;                 // [s] exposure time, (0, 1 / rate]
  double latency = 0.03;                  // [s] end of exposure -> image delivered, [0, 2]
  double drop_probability = 0.0;          // [-] probability a frame is lost, [0, 1)
  double gain = 1.0;                      // [-] brightness multiplier, (0, 20]
  double offset = 0.0;                    // [DN] black level added, [-255, 255]
  double read_noise = 1.5;                // [DN] Gaussian read noise sigma, [0, 100]
  double shot_noise = 0.02;               // [DN per electron] shot-noise variance / signal, [0, 10]
  bool motion_blur = true;                // motion blur on/off
  BlurMode blur_mode = BlurMode::kImage;  // `blur_mode: image | subrender` (header, step 1)
  int blur_max_subframes = 8;      // [-] most exposure samples (renders or image samples), [1, 64]
  double blur_step = 1.0;          // [px] image motion per exposure sample, (0, 100]
  double vignetting = 0.0;         // [-] blend towards the cos^4 fall-off, [0, 1]
  double readout_time = 0.0;       // [s] first to last row's exposure start (0: global), [0, 1]
  double auto_exposure_tau = 0.0;  // [s] auto-exposure time constant (0: off), [0, 100]
  double auto_exposure_target = 110.0;  // [DN] mean brightness it aims for, [1, 254]
  bool distortion = true;               // apply the calibration's distortion (false: ideal pinhole)
  LightingParams lighting;              // `lighting: {ambient, sun, sun_direction}` (renderer.h)
  ClutterParams clutter;                // `clutter:` look-alikes, laid out from the seed
  GroundParams ground;                  // `ground: {type, image}` (sim/board_texture.h)
};

// The section and its `lighting:` (camera_sim.cpp); Parse rejects unknown keys and values out
// of range.
const config::Schema<LightingParams>& LightingParamsSchema();
const config::Schema<ClutterParams>& ClutterParamsSchema();
const config::Schema<GroundParams>& GroundParamsSchema();
const config::Schema<CameraSimParams>& CameraSimParamsSchema();
CameraSimParams ParseCameraSimParams(config::Map& m);

// No noise, no blur, no vignetting, gain 1, offset 0 (the geometry reference).
CameraSimParams IdealCameraSimParams();

class CameraSim {
 public:
  CameraSim(const CameraSimParams& params, const CameraModel& camera, const estimator::Board& board,
            const DockParams& dock, std::uint64_t seed);

  // Re-targets this camera to another trial: afterwards it behaves exactly like a CameraSim
  // constructed with these arguments (same images), but keeps the renderer's OSMesa context,
  // compiled shaders, textures and distortion tables (Renderer::Reset).
  void Reset(const CameraSimParams& params, const CameraModel& camera,
             const estimator::Board& board, const DockParams& dock, std::uint64_t seed);

  double ExposureStart(std::int64_t k) const { return static_cast<double>(k) / p_.rate; }  // [s]
  double ExposureEnd(std::int64_t k) const {  // [s] the end of the last row's exposure
    return ExposureStart(k) + p_.exposure + p_.readout_time;
  }
  double DeliveryTime(std::int64_t k) const { return ExposureEnd(k) + p_.latency; }  // [s]
  // Index of the first frame whose exposure starts at or after t [s].
  std::int64_t FirstFrameAtOrAfter(double t) const;
  bool Dropped(std::int64_t k) const;

  // The image of frame k (width x height CV_8UC1) from the camera poses at the start and end of
  // its exposure window (ExposureStart, ExposureEnd). `image` is reused when already of the right
  // size. Returns n, the number of exposure samples of the motion blur (renders in subrender mode,
  // image-space samples in image mode; 1: one render at mid-exposure, unblurred).
  int Expose(std::int64_t k, const Pose& T_G_C_start, const Pose& T_G_C_end, cv::Mat* image);

  // Image motion [px] of the scene between two camera poses (the largest of five probe pixels).
  double ImageMotion(const Pose& T_G_C_start, const Pose& T_G_C_end) const;

  const CameraSimParams& params() const { return p_; }
  double auto_exposure_factor() const { return ae_factor_; }  // m (header, step 3)
  Renderer& renderer() { return renderer_; }

 private:
  // Steps 2-4 of the header in one pass per row: the distortion remap of the canvas `in`
  // (when `distort`; else `in` is already the image), exposure, noise and quantisation.
  void PostProcess(std::int64_t k, const cv::Mat& in, bool distort, cv::Mat* out);
  void MakeGainMap(const CameraModel& camera);
  // The ground of p_.ground, and the look-alikes and occluders of p_.clutter laid out from seed_.
  void DressScene(const estimator::Board& board, const DockParams& dock);
  // Image mode: flow_ for the n exposure samples (header, step 1).
  // taps >= n samples per tile (sample i at instant min(i, n - 1)), tiles tile_h rows high;
  // with `rolling` each tile row's instants are those of its image row (header, step 0).
  void ExposureFlow(const Pose& T_G_C_start, const Pose& T_G_C_end, const Pose& T_G_C_mid, int n,
                    int taps, int tile_h, bool rolling);
  // Steps 1-4 with a global shutter; returns n.
  int ExposeGlobal(std::int64_t k, const Pose& T_G_C_start, const Pose& T_G_C_end, cv::Mat* image);
  // Step 0: the rolling-shutter frame, then steps 2-4; returns n.
  int ExposeRolling(std::int64_t k, const Pose& T_G_C_start, const Pose& T_G_C_end, cv::Mat* image);
  // Step 0's reference: row v of `out` from n renders at that row's instants.
  void RollingReference(const Pose& T_G_C_start, const Pose& T_G_C_end, int n, cv::Mat* out);
  // Window fraction at which image row v (fractional) starts its exposure, and the length of
  // one row's exposure as a fraction of the window.
  double RowStart(double v) const;
  double RowSpan() const { return p_.exposure / (p_.exposure + p_.readout_time); }
  // Auto-exposure (header, step 3): the factor m for frame k, then the mean of its image.
  void AutoExposureBefore(std::int64_t k);
  void AutoExposureAfter(std::int64_t k, const cv::Mat& image);

  CameraSimParams p_;
  std::uint64_t seed_;
  Renderer renderer_;
  cv::Mat gain_map_;                // CV_32F gain * vignetting (empty when vignetting is off)
  cv::Mat acc_, sub_, distorted_;   // per-frame work buffers, reused
  std::vector<std::uint8_t> row_;   // one distorted row before exposure
  cv::Mat padded_;                  // image mode: the canvas with a replicated border
  std::vector<std::int16_t> flow_;  // image mode: per tile and sample, the offset [1/16 px]
  std::vector<float> row_gain_;     // auto-exposure with vignetting: one row's gains
  double ae_factor_ = 1.0;          // auto-exposure: m (1 when off)
  std::int64_t ae_frame_ = -1;      // the last exposed frame (-1: none yet)
  double ae_mean_ = 0.0;            // [DN] its mean brightness
};

}  // namespace quadland::sim
