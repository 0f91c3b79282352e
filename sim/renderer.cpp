#include "sim/renderer.h"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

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
constexpr double kNear = 0.005;        // [m]
constexpr double kFar = 1000.0;        // [m]

void Upload(GLuint tex, const std::vector<cv::Mat>& levels, bool repeat) {
  glBindTexture(GL_TEXTURE_2D, tex);
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const cv::Mat& m = levels[l];
    glTexImage2D(GL_TEXTURE_2D, static_cast<GLint>(l), GL_LUMINANCE8, m.cols, m.rows, 0,
                 GL_LUMINANCE, GL_UNSIGNED_BYTE, m.data);
  }
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_BASE_LEVEL, 0);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAX_LEVEL, static_cast<GLint>(levels.size() - 1));
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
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

}  // namespace

Pose CameraPoseInG(const Pose& T_G_B, const Vec3& p_B_C) {
  Pose T_B_C = Pose::Identity();
  T_B_C.linear() = DownwardCameraRotation();
  T_B_C.translation() = p_B_C;
  return T_G_B * T_B_C;
}

struct Renderer::Gl {
  OSMesaContext ctx = nullptr;
  std::vector<std::uint8_t> rgba;  // OSMesa colour buffer, canvas_w x canvas_h x 4, top row first
  GLuint ground_tex = 0, dot_tex = 0;
  std::vector<GLuint> marker_tex;  // one per positioned marker, in board order
  float anisotropy = 1.0f;
};

Renderer::Renderer(const estimator::CameraModel& camera, const estimator::Board& board,
                   const DockParams& dock, const LightingParams& lighting,
                   const SceneAlbedo& albedo, bool distortion)
    : camera_(camera), board_(board), dock_(dock), lighting_(lighting), albedo_(albedo) {
  distort_ = distortion &&
             std::any_of(camera.dist.begin(), camera.dist.end(), [](double d) { return d != 0.0; });
  // Margin: how far outside the image the undistorted sources of the border pixels reach.
  cv::Mat mapx, mapy;
  if (distort_) {
    mapx.create(camera.height, camera.width, CV_32F);
    mapy.create(camera.height, camera.width, CV_32F);
    double reach = 0.0;
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const Eigen::Vector2d xn = camera.Undistort(Eigen::Vector2d(u, v));
        const double su = camera.fx * xn.x() + camera.skew * xn.y() + camera.cx;
        const double sv = camera.fy * xn.y() + camera.cy;
        mapx.at<float>(v, u) = static_cast<float>(su);
        mapy.at<float>(v, u) = static_cast<float>(sv);
        reach = std::max({reach, -su, -sv, su - (camera.width - 1), sv - (camera.height - 1)});
      }
    }
    margin_ = static_cast<int>(std::ceil(reach)) + 2;  // +2: the bilinear neighbours
    mapx += margin_;
    mapy += margin_;
    cv::convertMaps(mapx, mapy, map1_, map2_, CV_16SC2);
  }
  canvas_w_ = camera.width + 2 * margin_;
  canvas_h_ = camera.height + 2 * margin_;
  canvas_.create(canvas_h_, canvas_w_, CV_8UC1);

  // llvmpipe reads LP_NUM_THREADS when the first context is made: one thread unless told.
  setenv("LP_NUM_THREADS", "1", 0);
  gl_ = std::make_unique<Gl>();
  gl_->ctx = OSMesaCreateContextExt(OSMESA_RGBA, 0, 0, 0, nullptr);
  if (!gl_->ctx) throw std::runtime_error("OSMesa: cannot create a context");
  gl_->rgba.assign(static_cast<std::size_t>(canvas_w_) * canvas_h_ * 4, 0);
  if (!OSMesaMakeCurrent(gl_->ctx, gl_->rgba.data(), GL_UNSIGNED_BYTE, canvas_w_, canvas_h_)) {
    OSMesaDestroyContext(gl_->ctx);
    throw std::runtime_error("OSMesa: cannot make the context current");
  }
  OSMesaPixelStore(OSMESA_Y_UP, 0);  // buffer row 0 = top image row
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  const char* ext = reinterpret_cast<const char*>(glGetString(GL_EXTENSIONS));
  // Anisotropic filtering costs llvmpipe several times the fill rate; at tilts up to ~20 deg
  // trilinear filtering suffices, so it is only enabled when QL_ANISOTROPY is set.
  if (ext && std::getenv("QL_ANISOTROPY") &&
      std::strstr(ext, "GL_EXT_texture_filter_anisotropic")) {
    glGetFloatv(GL_MAX_TEXTURE_MAX_ANISOTROPY_EXT, &gl_->anisotropy);
    gl_->anisotropy = std::min(gl_->anisotropy, 8.0f);
  }

  // Textures, made once.
  glGenTextures(1, &gl_->ground_tex);
  Upload(gl_->ground_tex, FullChain(GroundTexture(kGroundSize)), true);
  glGenTextures(1, &gl_->dot_tex);
  Upload(gl_->dot_tex, FullChain(ReferenceDotTexture(kDotSize, albedo_.print)), false);
  for (const auto& m : board_.markers) {
    if (!m.p_G) continue;
    GLuint t = 0;
    glGenTextures(1, &t);
    Upload(
        t,
        MipChain(MarkerTexture(m.id, kTexelsPerCell, kMarginTexels, albedo_.print), kMarkerLevels),
        false);
    if (gl_->anisotropy > 1.0f) {
      glTexParameterf(GL_TEXTURE_2D, GL_TEXTURE_MAX_ANISOTROPY_EXT, gl_->anisotropy);
    }
    gl_->marker_tex.push_back(t);
  }
  glBindTexture(GL_TEXTURE_2D, gl_->ground_tex);
  if (gl_->anisotropy > 1.0f) {
    glTexParameterf(GL_TEXTURE_2D, GL_TEXTURE_MAX_ANISOTROPY_EXT, gl_->anisotropy);
  }

  glDisable(GL_DEPTH_TEST);  // painter's order (DrawScene) needs no depth buffer
  glDisable(GL_LIGHTING);
  glDisable(GL_CULL_FACE);  // faces are culled on the CPU
  glDisable(GL_DITHER);
  glTexEnvi(GL_TEXTURE_ENV, GL_TEXTURE_ENV_MODE, GL_MODULATE);
  glShadeModel(GL_FLAT);
  glViewport(0, 0, canvas_w_, canvas_h_);

  // Projection from K (OpenCV pixel centres). Clip coordinates of a point (X, Y, Z) in C:
  //   x_c = (2 fx / W) X + (2 s / W) Y + (2 (cx + 0.5) / W - 1) Z
  //   y_c = -(2 fy / H) Y + (1 - 2 (cy + 0.5) / H) Z,   w_c = Z,
  // so window x = u + 0.5 and window y (up) = H - (v + 0.5): GL samples pixel i at window
  // i + 0.5, i.e. exactly at OpenCV's pixel centre u = i, and the viewport edge is u = -0.5.
  const double W = canvas_w_, H = canvas_h_;
  const double cx = camera.cx + margin_, cy = camera.cy + margin_;
  double P[16] = {0};  // column-major
  P[0] = 2.0 * camera.fx / W;
  P[4] = 2.0 * camera.skew / W;
  P[8] = 2.0 * (cx + 0.5) / W - 1.0;
  P[5] = -2.0 * camera.fy / H;
  P[9] = 1.0 - 2.0 * (cy + 0.5) / H;
  P[10] = (kFar + kNear) / (kFar - kNear);
  P[14] = -2.0 * kFar * kNear / (kFar - kNear);
  P[11] = 1.0;
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(P);
  glMatrixMode(GL_MODELVIEW);
  glFinish();
}

Renderer::~Renderer() {
  if (gl_ && gl_->ctx) {
    if (OSMesaGetCurrentContext() != gl_->ctx) {
      OSMesaMakeCurrent(gl_->ctx, gl_->rgba.data(), GL_UNSIGNED_BYTE, canvas_w_, canvas_h_);
    }
    glDeleteTextures(1, &gl_->ground_tex);
    glDeleteTextures(1, &gl_->dot_tex);
    if (!gl_->marker_tex.empty()) {
      glDeleteTextures(static_cast<GLsizei>(gl_->marker_tex.size()), gl_->marker_tex.data());
    }
    OSMesaDestroyContext(gl_->ctx);
  }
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

  glClearColor(0.f, 0.f, 0.f, 1.f);
  glClear(GL_COLOR_BUFFER_BIT);

  // Ground (visible from above only).
  glEnable(GL_TEXTURE_2D);
  if (cam.z() > zg) {
    glBindTexture(GL_TEXTURE_2D, gl_->ground_tex);
    shade(Vec3::UnitZ(), albedo_.ground);
    const double g = kGroundHalf, s = kGroundHalf / kGroundTile;
    glBegin(GL_QUADS);
    glTexCoord2d(-s, -s);
    glVertex3d(-g, -g, zg);
    glTexCoord2d(s, -s);
    glVertex3d(g, -g, zg);
    glTexCoord2d(s, s);
    glVertex3d(g, g, zg);
    glTexCoord2d(-s, s);
    glVertex3d(-g, g, zg);
    glEnd();
  }

  // Dock box: the faces whose outer side the camera is on (convex: they never overlap).
  glDisable(GL_TEXTURE_2D);
  const double x0 = dock_.centre_x - 0.5 * dock_.size_x, x1 = dock_.centre_x + 0.5 * dock_.size_x;
  const double y0 = dock_.centre_y - 0.5 * dock_.size_y, y1 = dock_.centre_y + 0.5 * dock_.size_y;
  glBegin(GL_QUADS);
  if (cam.x() > x1) {
    shade(Vec3::UnitX(), albedo_.dock);
    glVertex3d(x1, y0, zg), glVertex3d(x1, y1, zg), glVertex3d(x1, y1, 0), glVertex3d(x1, y0, 0);
  }
  if (cam.x() < x0) {
    shade(-Vec3::UnitX(), albedo_.dock);
    glVertex3d(x0, y0, zg), glVertex3d(x0, y1, zg), glVertex3d(x0, y1, 0), glVertex3d(x0, y0, 0);
  }
  if (cam.y() > y1) {
    shade(Vec3::UnitY(), albedo_.dock);
    glVertex3d(x0, y1, zg), glVertex3d(x1, y1, zg), glVertex3d(x1, y1, 0), glVertex3d(x0, y1, 0);
  }
  if (cam.y() < y0) {
    shade(-Vec3::UnitY(), albedo_.dock);
    glVertex3d(x0, y0, zg), glVertex3d(x1, y0, zg), glVertex3d(x1, y0, 0), glVertex3d(x0, y0, 0);
  }
  glEnd();
  if (cam.z() <= 0.0) return;  // below the dock top: the board is not visible

  const Vec3 up = Vec3::UnitZ();
  glBegin(GL_QUADS);
  shade(up, albedo_.dock);
  glVertex3d(x0, y0, 0), glVertex3d(x1, y0, 0), glVertex3d(x1, y1, 0), glVertex3d(x0, y1, 0);
  // The sheet (white paper).
  const estimator::BoardSheet& sh = board_.sheet;
  const double sx0 = sh.centre_G.x() - 0.5 * sh.extent_x, sx1 = sh.centre_G.x() + 0.5 * sh.extent_x;
  const double sy0 = sh.centre_G.y() - 0.5 * sh.extent_y, sy1 = sh.centre_G.y() + 0.5 * sh.extent_y;
  const double sz = sh.centre_G.z();
  shade(up, albedo_.print.paper);
  glVertex3d(sx0, sy0, sz), glVertex3d(sx1, sy0, sz), glVertex3d(sx1, sy1, sz),
      glVertex3d(sx0, sy1, sz);
  glEnd();

  // Textured squares: texture row 0 / column 0 is the printed top (+X_G) / left (+Y_G).
  glEnable(GL_TEXTURE_2D);
  const float light = static_cast<float>(
      std::clamp(lighting_.ambient + lighting_.sun * std::max(0.0, up.dot(sun)), 0.0, 1.0));
  glColor3f(light, light, light);  // the albedo is in the texture
  auto square = [](const Vec3& c, double h) {
    glBegin(GL_QUADS);
    glTexCoord2d(0, 0);
    glVertex3d(c.x() + h, c.y() + h, c.z());
    glTexCoord2d(1, 0);
    glVertex3d(c.x() + h, c.y() - h, c.z());
    glTexCoord2d(1, 1);
    glVertex3d(c.x() - h, c.y() - h, c.z());
    glTexCoord2d(0, 1);
    glVertex3d(c.x() - h, c.y() + h, c.z());
    glEnd();
  };
  glBindTexture(GL_TEXTURE_2D, gl_->dot_tex);
  square(Vec3(0, 0, sz), 0.5 * kReferenceDotSquare);
  std::size_t k = 0;
  for (const auto& m : board_.markers) {
    if (!m.p_G) continue;
    glBindTexture(GL_TEXTURE_2D, gl_->marker_tex[k++]);
    const double cell = m.size / estimator::kMarkerCells;
    square(*m.p_G, 0.5 * m.size + cell * kMarginTexels / kTexelsPerCell);
  }
}

const cv::Mat& Renderer::RenderPinhole(const Pose& T_G_C) {
  if (OSMesaGetCurrentContext() != gl_->ctx) {
    OSMesaMakeCurrent(gl_->ctx, gl_->rgba.data(), GL_UNSIGNED_BYTE, canvas_w_, canvas_h_);
    OSMesaPixelStore(OSMESA_Y_UP, 0);
  }
  DrawScene(T_G_C);
  glFinish();
  const cv::Mat rgba(canvas_h_, canvas_w_, CV_8UC4, gl_->rgba.data());
  cv::extractChannel(rgba, canvas_, 0);  // grey scene: R = G = B
  return canvas_;
}

void Renderer::Distort(const cv::Mat& canvas, cv::Mat* out) const {
  if (!distort_) {
    canvas.copyTo(*out);
    return;
  }
  out->create(camera_.height, camera_.width, CV_8UC1);
  cv::remap(canvas, *out, map1_, map2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
}

void Renderer::Render(const Pose& T_G_C, cv::Mat* out) { Distort(RenderPinhole(T_G_C), out); }

cv::Mat Renderer::Render(const Pose& T_G_C) {
  cv::Mat out;
  Render(T_G_C, &out);
  return out;
}

}  // namespace quadland::sim
