// OSMesa (software OpenGL, llvmpipe, no display, no GPU) render of the docking station as the
// calibrated camera sees it (issue 3, SPEC §4 "Camera render").
//
// Scene, all in G (SPEC §2): a textured ground plane at z = -dock.height (set_ground:
// procedural blotches by default, grass, concrete, asphalt or an image; tiled every 2 m), the
// dock box (top face at z = 0, centred at dock.centre_x/y, extent size_x x size_y x height), the
// printed sheet on the dock top (white), the reference dot at the origin and every positioned
// board marker (textures from the dictionary, sim/board_texture.h).
// Lighting: each face's grey level = albedo * (ambient + sun * max(0, n . l)) (Lambert with an
// ambient term), n the face normal, l the unit direction towards the sun.
// The vehicle's shadow (lighting.shadow_depth d > 0 and a caster set): each convex polygon of
// the caster (set_shadow_caster, in B; the body pose from the camera pose) is projected along l
// onto the dock's top plane (clipped to the top face: dock, sheet and markers) and onto the
// ground, and there the direct light is cut by d: a shadowed point keeps
// (ambient + (1 - d) sun n.l) / (ambient + sun n.l) of its grey level. Per plane the polygons
// are projected into the read-back canvas (clipped to the near plane) and filled on the CPU,
// at pixel centres as GL rasterises, into one mask over their box, in painter's order with
// what is drawn over them: on the ground, the dock's own sun shadow (not drawn itself), the
// dock's visible faces and the occluders stay lit; on the top, clipped to it, everything on it
// darkens. Overlaps darken once. The masked pixels are scaled as GL's blend would (value * m /
// 255, rounded): a CPU pass over the box costs a fraction of a blended quad's fill on llvmpipe.
// Not modelled: shadows on the dock's sides, the bow of the sheet, and on the ground of a
// moving dock.
// Glare (lighting.gloss g > 0): glossy paper adds a specular highlight to the sheet (paper,
// markers and dot alike) of g * sun * exp(-a^2 / (2 w^2)), w = gloss_width, a the angle between
// the sun direction and the camera ray mirrored in the sheet. Drawn additively (saturating at
// full scale) as one quad around the mirror point (where a = 0), clipped to the sheet, textured
// with the lobe evaluated exactly at 16 x 16 texel centres (bilinear between). Under the
// vehicle's shadow it is scaled as the diffuse light is.
//
// Clutter (set_clutter): look-alike prints lying flat on the ground and on the dock's top around
// the sheet, drawn after the surface under them (so the dock hides them and the vehicle's shadow
// falls on them): ArUco markers of the board's dictionary with ids not on the board, and black
// squares in a white border (quiet zone a quarter of the side), each with a side and a yaw.
// Occluders (set_occluders) lie over the sheet, drawn after it and before the shadow: a leaf
// (albedo 0.3) a few mm above it, a cable (albedo 0.08) higher.
//
// Projection: exactly K of the calibration with OpenCV's pixel-centre convention — pixel (u, v)
// is the point u, v of K [x/z, y/z, 1]; the GL viewport's left edge is at u = -0.5. The pinhole
// image is rendered on a canvas grown by margin() pixels on every side (principal point moved by
// the margin) so that the distortion remap (Eq. 2.32) has every source pixel it needs:
// output pixel p takes the canvas at K * Undistort(p) + margin (bilinear, 1/256 px weights), the
// source offsets and weights precomputed once. With all distortion coefficients zero there is no
// remap and no margin.
//
// Speed (issue 3 d): the scene is drawn into a one-channel GL_R8 framebuffer object (the image
// is grey: R = G = B) and glReadPixels copies it straight into the caller's buffer, rows top
// first (the projection is flipped vertically for that), with no RGBA conversion. Painter's
// order, no depth buffer. Marker and reference-dot textures are mipmapped with
// GL_LINEAR_MIPMAP_NEAREST (cell edges lie on texel edges at every level, so the edge position
// is the same at every level; only its blur differs); the ground, smooth at the scale of a few
// texels, is sampled GL_NEAREST (its texel, ~4 mm, is at or below one pixel's footprint at the
// heights flown, so this is within ~1 DN of bilinear; the grainy grounds alias a little, as a
// sensor without an optical low-pass would) and not drawn under the dock, which always hides
// that part.
//
// Threading: one OSMesa context per Renderer, created once, reused for every frame and made
// current on the calling thread when needed; a Renderer is used by one thread at a time.
// LP_NUM_THREADS is set to 1 unless the environment sets it (deterministic, one core).
// Reset() re-targets the renderer to another scene and keeps the context, its compiled shaders
// and every texture that stays valid (a new Renderer costs tens of ms, see the issue note).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "common/camera_model.h"
#include "common/geometry.h"
#include "estimator/board.h"
#include "sim/board_texture.h"
#include "sim/dynamics.h"

namespace quadland::sim {

struct LightingParams {
  double ambient = 0.45;  // [-] ambient irradiance, fraction of full scale, [0, 2]
  double sun = 0.55;      // [-] directional irradiance on a face towards the sun, [0, 2]
  Vec3 sun_direction_G = Vec3(0.3, 0.2, 1.0);  // [-] towards the sun in G (any length), z > 0
  double shadow_depth = 0.0;  // [-] share of the sun's light the vehicle's shadow cuts, [0, 1]
  double gloss = 0.0;  // [-] peak of the sheet's specular highlight per unit of `sun`, [0, 10]
  double gloss_width = 0.05;  // [rad] the highlight's angular spread (Gaussian sigma), (0, 1]
};

// What casts the shadow: convex polygons in B (sim/vehicle.h VehicleSilhouette) and where B is
// relative to the camera.
struct ShadowCaster {
  std::vector<std::vector<Vec3>> polygons_B;  // [m]
  Pose T_C_B = Pose::Identity();
};

struct SceneAlbedo {
  PrintAlbedo print;    // paper and ink
  double dock = 0.70;   // [-] the dock's painted box (light grey)
  double ground = 1.0;  // [-] multiplies the ground texture (grey levels ~60..170)
};

// Scene section `camera_sim.clutter:` (camera_sim.h): how many look-alikes LayOutClutter places.
struct ClutterParams {
  int markers = 0;             // [-] ArUco markers with ids not on the board, [0, 200]
  int squares = 0;             // [-] black squares in a white border, [0, 500]
  double size_min = 0.04;      // [m] smallest side (marker without its quiet zone), (0, 2]
  double size_max = 0.20;      // [m] largest side, [size_min, 2]
  double radius = 2.0;         // [m] placed within this of the dock's centre, (0, 50]
  int leaves = 0;              // [-] leaves (ellipses) lying on the sheet, [0, 20]
  double leaf_size = 0.06;     // [m] a leaf's length (its width half that), (0, 1]
  int cables = 0;              // [-] cables (straight, 2 m long) across the sheet, [0, 5]
  double cable_width = 0.008;  // [m] (0, 0.1]
};

// An occluder over the sheet: a leaf (an ellipse of `length` x `width`) or a cable (a strip of
// `length` x `width`), centred at p_G, its length along yaw about Z_G.
struct Occluder {
  Vec3 p_G = Vec3::Zero();             // [m] (z: the sheet's plus a few mm)
  double length = 0.06, width = 0.03;  // [m]
  double yaw = 0.0;                    // [rad]
  bool cable = false;
  // Its outline in G (a leaf as a 32-gon, a cable as 4 corners), counter-clockwise.
  std::vector<Vec3> Outline() const;
};

// The occluders of `params` placed from `seed`: centres uniformly over the sheet, yaw uniform.
std::vector<Occluder> LayOutOccluders(const ClutterParams& params, const estimator::Board& board,
                                      std::uint64_t seed);

// One look-alike print: its centre (on the ground or the dock's top), side, yaw about Z_G and
// the marker id it shows (-1: a plain square).
struct ClutterItem {
  Vec3 p_G = Vec3::Zero();  // [m]
  double side = 0.1;        // [m]
  double yaw = 0.0;         // [rad]
  int id = -1;
};

// The look-alikes of `params` placed from `seed`: uniformly in the disk of `radius` around the
// dock's centre, off the dock's footprint on the ground, or on the dock's top clear of the
// sheet (each the same chance per unit area); marker ids drawn from the board's dictionary
// minus the board's ids.
std::vector<ClutterItem> LayOutClutter(const ClutterParams& params, const estimator::Board& board,
                                       const DockParams& dock, std::uint64_t seed);

// A printed sheet that is not flat: the markers and the reference dot lie at the height
// Height(x, y) above the sheet's plane, rise_x (1 - u^2) + rise_y (1 - v^2), u and v the
// position across the sheet from its centre (-1 and 1 at its edges, clamped). The white paper
// itself is drawn flat (only its outline would show the bow).
struct SheetBow {
  double rise_x = 0.0;                    // [m] centre line above the ends along X_G
  double rise_y = 0.0;                    // [m] along Y_G
  double centre_x = 0.0, centre_y = 0.0;  // [m] sheet centre in G
  double half_x = 1.0, half_y = 1.0;      // [m] half extents, > 0
  bool flat() const { return rise_x == 0.0 && rise_y == 0.0; }
  double Height(double x, double y) const;  // [m]
};

// The pixel loops of the renderer and CameraSim have AVX2 versions (x86-64, compiled with
// target("avx2"), used when the CPU has AVX2) doing the same integer and IEEE operations (no
// fused multiply-add) as the SSE2/scalar ones, so they give the same bytes. SetAvx2Enabled(false)
// forces SSE2/scalar (tests compare both); it returns whether AVX2 is now used. Process-wide:
// call it while no Renderer or CameraSim is working.
bool SetAvx2Enabled(bool on);
bool Avx2Enabled();

// Camera pose in G from the body pose and the mount (SPEC §2): T_G_C = T_G_B * T_B_C.
Pose CameraPoseInG(const Pose& T_G_B, const CameraMount& mount);

class Renderer {
 public:
  // Throws std::runtime_error when OSMesa cannot create a context. The board's positioned
  // markers, the sheet and the dock are drawn; the camera's intrinsics (and distortion unless
  // `distortion` is false) define the image.
  Renderer(const CameraModel& camera, const estimator::Board& board, const DockParams& dock,
           const LightingParams& lighting = {}, const SceneAlbedo& albedo = {},
           bool distortion = true);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Makes this renderer draw another scene: afterwards it renders exactly what a Renderer
  // constructed with these arguments would (same pixels), without making a new OSMesa context.
  void Reset(const CameraModel& camera, const estimator::Board& board, const DockParams& dock,
             const LightingParams& lighting = {}, const SceneAlbedo& albedo = {},
             bool distortion = true);

  // Ideal pinhole image (no distortion) for the camera at T_G_C: CV_8UC1 of canvas_size(), a
  // view of the internal buffer valid until the next render. Pixel (u, v) of the camera image
  // is canvas pixel (u + margin(), v + margin()) before distortion.
  const cv::Mat& RenderPinhole(const Pose& T_G_C);

  // The camera image for T_G_C: width x height CV_8UC1, distorted per the calibration. `out`
  // is (re)allocated only if its size or type differ; without distortion the render is read
  // straight into it.
  void Render(const Pose& T_G_C, cv::Mat* out);
  cv::Mat Render(const Pose& T_G_C);

  // The distortion step alone: canvas-sized CV_8UC1 -> width x height (used by CameraSim after
  // averaging motion-blur sub-frames). Without distortion it copies. `out` must not share
  // memory with `canvas`. With AVX2 (Avx2Enabled) the remap runs eight pixels at a time
  // (gathers), and with AVX-512 VBMI as well 32 at a time (byte permutes of three source rows),
  // with the same integer steps, so the same bytes.
  void Distort(const cv::Mat& canvas, cv::Mat* out) const;
  // Row v of Distort's output into d (camera().width bytes); distortion() must be on and canvas
  // continuous and canvas-sized. Lets a caller process each row while it is in the cache.
  void DistortRow(const cv::Mat& canvas, int v, std::uint8_t* d) const;

  int margin() const { return margin_; }
  cv::Size canvas_size() const { return {canvas_w_, canvas_h_}; }
  const CameraModel& camera() const { return camera_; }
  bool distortion() const { return distort_; }
  void set_lighting(const LightingParams& l) { lighting_ = l; }
  // Bows the board (flat after construction and Reset): markers are drawn as 4 x 4 facets.
  void set_sheet_bow(const SheetBow& b) { bow_ = b; }
  // A moving dock: camera poses are then given in the deck frame D (sim/dock.h), in which the
  // dock and the board are drawn, and the ground, fixed in G, is drawn at T_D_G (G after
  // construction and Reset).
  void set_ground_pose(const Pose& T_D_G) { T_D_G_ = T_D_G; }
  // The vehicle whose shadow is drawn when lighting.shadow_depth > 0 (none after construction
  // and Reset).
  void set_shadow_caster(const ShadowCaster& c) { caster_ = c; }
  // The ground's texture (GroundParams{}, the procedural clouds, after construction and Reset).
  // Throws std::runtime_error when an image ground cannot be read.
  void set_ground(const GroundParams& g);
  // The look-alikes drawn (none after construction and Reset).
  void set_clutter(const std::vector<ClutterItem>& items);
  // The occluders drawn over the sheet (none after construction and Reset).
  void set_occluders(const std::vector<Occluder>& o) { occluders_ = o; }

 private:
  struct Gl;  // OSMesa context, buffers and textures (keeps GL headers out of this header)
  void MakeCurrent();
  void DrawScene(const Pose& T_G_C);
  void ReadPixels(cv::Mat* dst);  // the framebuffer -> dst (canvas-sized CV_8UC1)
  // The caster's polygons in G, projected along the sun onto the plane z = z0 (q_G), or empty
  // when the sun or the caster leave no shadow there.
  std::vector<std::vector<Vec3>> ShadowPolygons(const Pose& T_G_C, double z0) const;
  // A convex polygon in G as canvas pixel coordinates (x, y, 0), clipped to the near plane and
  // to one pixel beyond the canvas; empty when none of it is in view.
  std::vector<Vec3> OnCanvas(const Pose& T_C_G, const std::vector<Vec3>& poly_G) const;
  // Darkens the vehicle's shadow (header) in the read-back canvas of the view from T_G_C.
  void ShadeShadow(const Pose& T_G_C, cv::Mat* canvas);
  // The glare's highlight (header) on the sheet at height z, seen from cam_G.
  void DrawGlare(const Vec3& cam_G, double z);
  // The look-alikes lying on the plane z (the ground or the dock's top), lit by `light`; T_C_X
  // takes their frame (G, or the deck frame D) to the camera.
  void DrawClutter(double z, float light, const Pose& T_C_X);
  // Whether the quad (in a frame X, T_C_X to the camera) lies wholly beyond one canvas edge.
  bool OffCanvas(const Pose& T_C_X, const std::array<Vec3, 4>& quad_X) const;
  unsigned MarkerTex(int id);  // the texture of marker `id` of the board's dictionary (cached)
  bool ShadowOn() const { return lighting_.shadow_depth > 0.0 && !caster_.polygons_B.empty(); }

  CameraModel camera_;
  estimator::Board board_;
  DockParams dock_;
  LightingParams lighting_;
  SceneAlbedo albedo_;
  SheetBow bow_;
  std::optional<Pose> T_D_G_;
  ShadowCaster caster_;
  std::vector<ClutterItem> clutter_;
  std::vector<Occluder> occluders_;
  std::vector<unsigned> clutter_tex_;  // per item: its marker texture (0: a plain square)
  bool distort_ = false;
  int margin_ = 0;
  int canvas_w_ = 0, canvas_h_ = 0;
  cv::Mat canvas_;       // CV_8UC1 canvas (pinhole image)
  cv::Mat shadow_mask_;  // the shadow's mask over its canvas box (ShadeShadow), reused
  // Distortion remap, per output pixel (row-major): canvas offset of the top-left source pixel
  // and the bilinear weights (x fraction | y fraction << 8, in 1/256 px).
  std::vector<std::int32_t> src_offset_;
  std::vector<std::uint16_t> src_frac_;
  bool gather_safe_ = false;  // every offset + 4 bytes, also one row down, is on the canvas
  // The remap by byte permutes (AVX-512 VBMI), per kPermuteBlock output pixels of a row: the
  // canvas offset of the 64-byte window of its source rows (-1: the block has none, gathers do
  // it), and per pixel the source's index in the window (bit 6: the second row).
  static constexpr int kPermuteBlock = 32;
  void MakePermuteBlocks();
  std::vector<std::int32_t> perm_base_;
  std::vector<std::uint8_t> perm_idx_;
  std::unique_ptr<Gl> gl_;
};

}  // namespace quadland::sim
