// Each error source of the budget (sim/error_budget.h, trial.calib_*) changes what it should:
// on images from the real renderer at a fixed pose (board and camera errors), and in the trial
// world (IMU misalignment, time offset).
#include <gtest/gtest.h>

#include <cmath>

#include "sim/randomize.h"
#include "sim/trial.h"
#include "sim/trial_world.h"
#include "tests/sim/estimator_study.h"

namespace quadland {
namespace {

using namespace study;

const CameraModel& Camera() {
  static const CameraModel cam =
      LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
  return cam;
}

// A noiseless frame of `truth` seen from T_G_C, estimated with `believed` board and camera.
estimator::FrameEstimate See(const Board& truth, const sim::SheetBow& bow, const Pose& T_G_C,
                             const Board& believed, const CameraModel& camera,
                             const std::optional<Euler>& prior = std::nullopt) {
  sim::Renderer r(Camera(), truth, DockFor(believed));
  r.set_sheet_bow(bow);
  estimator::EstimatorConfig cfg;
  cfg.track_previous_pose = false;
  cfg.prior_bias.enabled = false;
  estimator::FrameEstimator est(believed, camera, estimator::CameraMount{}, cfg);
  const estimator::FrameEstimate e = est.Process(r.Render(T_G_C), prior);
  EXPECT_TRUE(e.ok()) << e.vbpea.reason;
  return e;
}

// The camera position of the gravity-aided pose (a level prior: straight above the board the
// vision-only fit's two IPPE minima lie a few degrees either side of level, and which one wins can
// change).
Vec3 AidedCameraPosition(const estimator::FrameEstimate& e) {
  EXPECT_TRUE(e.vbpea.aided_ok);
  return e.vbpea.T_G_C_aided.translation();
}
const Euler kLevel{0.0, 0.0, 0.0};

const Pose kLevelAt1m = CameraPose(Vec3(0.0, 0.0, 1.0), Mat3::Identity());

TEST(ErrorBudget, PrintScaleScalesTheHeight) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  sim::ErrorBudget e;
  e.print_scale = 0.01;
  const Board printed = sim::TrueBoard(board, e, 1);
  EXPECT_DOUBLE_EQ(printed.markers[0].size, 0.158 * 1.01);
  const double z0 = AidedCameraPosition(See(board, {}, kLevelAt1m, board, Camera(), kLevel)).z();
  const double z1 = AidedCameraPosition(See(printed, {}, kLevelAt1m, board, Camera(), kLevel)).z();
  // A board printed 1 % large looks 1 % nearer: the height reads 1 / 1.01 of the truth.
  EXPECT_NEAR(z1 / z0 - 1.0, 1.0 / 1.01 - 1.0, 0.0005);
}

TEST(ErrorBudget, FocalErrorScalesTheHeightAndPrincipalPointShiftsXY) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  sim::Scene scene;
  scene.trial.calib_focal_error = 0.01;
  const CameraModel long_focal = sim::BelievedCamera(scene, Camera());
  scene.trial.calib_focal_error = 0.0;
  scene.trial.calib_cx_error = 4.0;
  const CameraModel shifted = sim::BelievedCamera(scene, Camera());
  const Vec3 p0 = AidedCameraPosition(See(board, {}, kLevelAt1m, board, Camera(), kLevel));
  const Vec3 pf = AidedCameraPosition(See(board, {}, kLevelAt1m, board, long_focal, kLevel));
  const Vec3 pc = AidedCameraPosition(See(board, {}, kLevelAt1m, board, shifted, kLevel));
  std::printf("focal +1 %%: z %+.2f %%; cx +4 px: xy moved %.2f mm\n", 100 * (pf.z() / p0.z() - 1),
              1e3 * (pc - p0).head<2>().norm());
  EXPECT_NEAR(pf.z() / p0.z() - 1.0, 0.01, 0.0005);
  // 4 px of principal point at fx 772.5 px turn the believed optical axis by 4 / 772.5 rad;
  // with the tilt held by the prior, at 1 m the camera's position moves by 5.2 mm.
  const double expect = p0.z() * 4.0 / Camera().fx;
  EXPECT_NEAR((pc - p0).head<2>().norm(), expect, 0.2 * expect);
}

TEST(ErrorBudget, BowRaisesTheMarkers) {
  const Board one = estimator::LoadBoard(AssetBoard("thesis_fig4_6_one.board"));
  sim::ErrorBudget e;
  e.bow_x = 0.005;
  const sim::SheetBow bow = sim::TrueSheetBow(one, e);
  EXPECT_DOUBLE_EQ(bow.Height(0.0, 0.0), 0.005);
  EXPECT_DOUBLE_EQ(bow.Height(0.1, 0.05), 0.0);  // the sheet's ends stay on the dock
  const double z0 = AidedCameraPosition(See(one, {}, kLevelAt1m, one, Camera(), kLevel)).z();
  const double z1 = AidedCameraPosition(See(one, bow, kLevelAt1m, one, Camera(), kLevel)).z();
  // The marker's corners are 4.55 mm up, its centre 5 mm: the camera reads that much lower.
  EXPECT_NEAR(z0 - z1, 0.0047, 0.0006);
}

TEST(ErrorBudget, MarkerPlacementMovesTheEstimateByTheMeanOffset) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  sim::ErrorBudget e;
  e.marker_placement = 0.002;
  const Board placed = sim::TrueBoard(board, e, 7);
  EXPECT_EQ(sim::TrueBoard(board, e, 7).markers[2].p_G, placed.markers[2].p_G);  // seeded
  Vec3 mean = Vec3::Zero();
  for (std::size_t i = 0; i < board.markers.size(); ++i) {
    const Vec3 d = *placed.markers[i].p_G - *board.markers[i].p_G;
    EXPECT_LT(d.head<2>().norm(), 3 * std::sqrt(2.0) * 0.002);
    EXPECT_EQ(d.z(), 0.0);
    mean += d / static_cast<double>(board.markers.size());
  }
  EXPECT_GT(mean.head<2>().norm(), 5e-4);
  const Vec3 p0 = AidedCameraPosition(See(board, {}, kLevelAt1m, board, Camera(), kLevel));
  const Vec3 p1 = AidedCameraPosition(See(placed, {}, kLevelAt1m, board, Camera(), kLevel));
  std::printf("placement: mean offset (%.2f, %.2f) mm, camera moved (%.2f, %.2f, %.2f) mm\n",
              mean.x() * 1e3, mean.y() * 1e3, (p1 - p0).x() * 1e3, (p1 - p0).y() * 1e3,
              (p1 - p0).z() * 1e3);
  // The camera reads about the markers' mean offset less (the big markers' corners weigh
  // more), and the offsets' differences as a small change of scale.
  EXPECT_NEAR((p1 - p0).x(), -mean.x(), 0.4 * mean.head<2>().norm());
  EXPECT_NEAR((p1 - p0).y(), -mean.y(), 0.4 * mean.head<2>().norm());
}

// Camera mount 1 deg off in pitch, body 1 m above the reference point with a small wander
// (tracked frames, the prior the true attitude). The IMU-aided estimate sees the board through
// the prior's (the body's) tilt, 1 deg off the camera's, so before correction it is off by
// h tan 1 deg; the prior-bias estimate takes the mount error for a prior bias and removes it.
// The gravity-aided pose (what the fusion takes) weighs the prior against the fit's own tilt
// and moves less. Shifts are against the same frames with an exact mount.
struct MountRun {
  Vec3 vbhea_first = Vec3::Zero();  // [m] IMU-aided VBHEA body position error, first frame
  Vec3 best_first = Vec3::Zero();   // [m] BestBodyPosition error, first frame
  Vec3 vbhea_last = Vec3::Zero();   // [m] their means over the last 60 frames
  Vec3 best_last = Vec3::Zero();
  double bias_pitch = 0;  // [rad] prior-bias estimate at the end
};

MountRun Mount(double pitch) {
  const Board board = estimator::LoadBoard(AssetBoard("default.board"));
  sim::ErrorBudget e;
  e.mount_pitch = pitch;
  const estimator::CameraMount believed{};
  const Pose T_B_C = sim::TrueCameraMount(e, believed).T_B_C();
  sim::Renderer r(Camera(), board, DockFor(board));
  estimator::FrameEstimator est(board, Camera(), believed, estimator::EstimatorConfig{});
  Rng rng(3, Stream::kScene), noise(3, Stream::kCamera);
  MountRun out;
  constexpr int kFrames = 200, kLast = 60;
  int n = 0;
  for (int k = 0; k < kFrames; ++k) {
    const Euler att{rng.Uniform(-0.02, 0.02), rng.Uniform(-0.02, 0.02), 0.3};
    const Vec3 p_G_B(rng.Uniform(-0.03, 0.03), rng.Uniform(-0.03, 0.03), 1.0);
    const Pose T_G_B = MakePose(RotationFromEuler(att), p_G_B);
    const cv::Mat img = Capture(r, T_G_B * T_B_C, 2.0, noise);
    const estimator::FrameEstimate f = est.Process(img, Euler{att.roll, att.pitch, 0.0});
    EXPECT_TRUE(f.ok() && f.vbhea_imu.ok) << k;
    if (!f.ok() || !f.vbhea_imu.ok) continue;
    if (k == 0) {
      out.vbhea_first = f.vbhea_imu.p_G_B - p_G_B;
      out.best_first = f.BestBodyPosition() - p_G_B;
    }
    if (k >= kFrames - kLast) {
      out.vbhea_last += (f.vbhea_imu.p_G_B - p_G_B) / kLast;
      out.best_last += (f.BestBodyPosition() - p_G_B) / kLast;
      ++n;
    }
  }
  EXPECT_EQ(n, kLast);
  out.bias_pitch = est.prior_bias_pitch();
  return out;
}

TEST(ErrorBudget, MountMisalignmentMovesXYAndThePriorBiasRemovesIt) {
  const double deg = M_PI / 180.0, shift = std::tan(deg);  // [m] at 1 m
  const MountRun exact = Mount(0.0), off = Mount(deg);
  const auto mm = [](const Vec3& v) { return 1e3 * v.head<2>().norm(); };
  const double vbhea_before = mm(off.vbhea_first - exact.vbhea_first);
  const double vbhea_after = mm(off.vbhea_last - exact.vbhea_last);
  const double best_before = mm(off.best_first - exact.best_first);
  const double best_after = mm(off.best_last - exact.best_last);
  std::printf(
      "mount 1 deg at 1 m (h tan 1 deg = %.1f mm): IMU-aided VBHEA moved %.1f mm before "
      "correction, %.1f mm after; gravity-aided pose %.1f mm before, %.1f mm after; "
      "prior bias %.1f mrad\n",
      1e3 * shift, vbhea_before, vbhea_after, best_before, best_after, 1e3 * off.bias_pitch);
  EXPECT_NEAR(vbhea_before, 1e3 * shift, 0.05 * 1e3 * shift);
  // The mount error reads as a prior bias of minus itself (prior - vision tilt).
  EXPECT_NEAR(off.bias_pitch, -deg, 0.003);
  EXPECT_LT(vbhea_after, 0.1 * 1e3 * shift);
  EXPECT_LT(best_after, 0.1 * 1e3 * shift);
}

// The trial world of the default scene with `errors` (the board and camera as in the file).
struct World {
  sim::Scene scene;
  CameraModel camera;
  estimator::Board board;
  std::unique_ptr<sim::TrialWorld> world;
  explicit World(const sim::ErrorBudget& e) {
    scene = sim::LoadScene(std::string(QL_SOURCE_DIR) + "/scenes/landing.yaml");
    scene.errors = e;
    camera = LoadCameraModel(scene.camera_path);
    board = estimator::LoadBoard(scene.board_path);
    world = std::make_unique<sim::TrialWorld>(scene, 11, camera, board);
  }
};

TEST(ErrorBudget, ImuMisalignmentTurnsTheImuAndTheAutopilotsAttitude) {
  sim::ErrorBudget e;
  e.imu_roll = 0.01;
  World exact(sim::ErrorBudget{}), turned(e);
  int samples = 0;
  for (int k = 0; k < 100; ++k) {
    const double t = k * exact.world->dt();
    for (World* w : {&exact, &turned}) {
      const auto cmd = [&] {
        controller::Trpy c;
        c.roll = w->world->initial_attitude().roll;
        c.pitch = w->world->initial_attitude().pitch;
        c.thrust = w->world->initial_thrust();
        return c;
      }();
      w->world->Physics(w->world->dt(), w->world->AutopilotStep(t, w->world->dt(), cmd, true));
    }
    const auto a = exact.world->SampleImu(t);
    const auto b = turned.world->SampleImu(t);
    ASSERT_EQ(a.has_value(), b.has_value());
    if (!a || k < 20) continue;
    ++samples;
    // Same noise, same (resting) body: the specific force g up reads g sin(roll) along y.
    EXPECT_NEAR(b->accel_B.y() - a->accel_B.y(), 9.81 * std::sin(0.01), 0.01);
    // The autopilot flies and reports the IMU's attitude, the body at rest under it.
    EXPECT_NEAR(b->attitude.roll - a->attitude.roll, 0.01, 0.002);
  }
  EXPECT_GE(samples, 10);
  EXPECT_NEAR(turned.world->state().R_G_B(2, 2), exact.world->state().R_G_B(2, 2), 1e-5);
}

TEST(ErrorBudget, TimeOffsetShiftsTheFrameStamps) {
  sim::ErrorBudget e;
  e.time_offset = 0.012;
  World exact(sim::ErrorBudget{}), late(e);
  std::vector<double> ta, tb;
  for (int k = 0; k < 200; ++k) {
    const double t = k * exact.world->dt();
    exact.world->Capture(t);
    late.world->Capture(t);
    for (const auto& f : exact.world->Deliver(t)) ta.push_back(f.event.t_capture);
    for (const auto& f : late.world->Deliver(t)) tb.push_back(f.event.t_capture);
  }
  ASSERT_FALSE(ta.empty());
  ASSERT_EQ(ta.size(), tb.size());  // delivered when they were: only the stamps move
  for (std::size_t i = 0; i < ta.size(); ++i) EXPECT_NEAR(tb[i] - ta[i], 0.012, 1e-12);
}

TEST(ErrorBudget, ParsedWithRanges) {
  const std::string dir = std::string(QL_SOURCE_DIR) + "/scenes/";
  YAML::Node root = YAML::LoadFile(dir + "landing.yaml");
  root["errors"]["print_scale"] = 0.5;
  config::Map m(root, dir + "landing.yaml", "");
  try {
    sim::ParseScene(m);
    FAIL() << "out of range accepted";
  } catch (const config::ConfigError& err) {
    EXPECT_EQ(err.key(), "errors.print_scale");
  }
}

}  // namespace
}  // namespace quadland
