// The estimator study (issue 4 must-show a and c): not a timing benchmark, a table generator on
// images rendered by the simulator's OSMesa renderer. Lives under bench/ because it needs the
// simulator and is no ctest (it takes minutes); its small-sample twin with assertions is
// tests/sim/estimator_envelope_test.cpp. Deterministic for a given --seed.
//
//   LP_NUM_THREADS=1 build/sim_estimator_study_bench [--part envelope|effects|fig54|vbhea|all]
//       [--poses N (default 600, split evenly over the three height bands)] [--seed S]
//       [--board FILE (envelope only; default assets/boards/default.board)]
//
// envelope: per height band (0.15-0.5, 0.5-1.5, 1.5-3.5 m) detection rate, Z error (median /
//           p95, % of height) and XY error (median / p95) of VBPEA, VBHEA (thesis) and the
//           IMU-aided estimate (see tests/sim/estimator_study.h for the pose distribution).
// effects:  the same table per harsh-camera effect (sim/camera_sim.h), one at a time, all and none,
//           on the same poses: detection, Z and XY p95 (--effect NAME: one of them).
// fig54:    thesis Fig. 5.4: boards of 1, 4, 8 markers of 6 cm (assets/boards/thesis_fig4_6_*),
//           camera level above the reference point at 0.40, 0.50, ..., 1.40, 1.45 m; mean |Z
//           error| of VBPEA over 10 noisy frames per height. With --budget SCENE (e.g.
//           scenes/sweep_nominal.yaml): over --setups N (20) draws of that scene's error budget
//           (the calibration the estimator is told, the board's print, bow and placement).
// vbhea:    thesis 4.4.3 trials 1-3 (assets/boards/thesis_fig4_8_trial{1,2}.board and the default
//           board), camera level at 1.0 m (the thesis does not state its height), displaced along
//           Y_G in 5 cm steps; mean |error| of VBHEA (thesis), IMU-aided VBHEA and VBPEA.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "sim/camera_sim.h"
#include "sim/error_budget.h"
#include "sim/randomize.h"
#include "sim/trial.h"
#include "sim/vehicle.h"
#include "tests/sim/estimator_study.h"

using namespace quadland;
using namespace quadland::study;

namespace {

const double kNoise = 2.0;  // [grey] sensor noise sigma (see Capture)

void Envelope(int poses, std::uint64_t seed, const std::string& board_file) {
  const Board board = estimator::LoadBoard(board_file);
  const CameraModel cam =
      LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
  sim::Renderer r(cam, board, DockFor(board));
  Rng pose_rng(seed, Stream::kScene), noise_rng(seed, Stream::kCamera), imu_rng(seed, Stream::kImu);
  const double bands[3][2] = {{0.15, 0.5}, {0.5, 1.5}, {1.5, 3.5}};
  std::printf("## Envelope, %d poses (seed %llu), board %s (%s), default camera, noise %.1f grey\n",
              poses, static_cast<unsigned long long>(seed), board_file.c_str(),
              board.dictionary.name.c_str(), kNoise);
  std::printf("| band | n | detection | Z median / p95 | XY median / p95 |\n");
  for (const auto& band : bands) {
    BandStats b;
    b.h_lo = band[0];
    b.h_hi = band[1];
    for (int i = 0; i < poses / 3; ++i) {
      const Sample s = RandomPose(pose_rng, cam, band[0], band[1]);
      const cv::Mat img = Capture(r, s.T_G_C, kNoise, noise_rng);
      const FrameErrors fe = Evaluate(img, s, board, cam, imu_rng);
      if (!fe.detected && std::getenv("QL_STUDY_VERBOSE")) {
        const Eigen::Vector2d ref = cam.Project(s.T_G_C.inverse() * Vec3::Zero());
        std::printf("    miss: h %.3f tilt %.1f deg ref px (%.0f, %.0f) ids", s.h,
                    TiltAngle(RotationFromEuler(s.att)) * 180 / M_PI, ref.x(), ref.y());
        for (int id : fe.ids_seen) std::printf(" %d", id);
        std::printf(" : %s\n", fe.reason.c_str());
        // Which marker is off: each detected marker's worst corner error against the truth.
        estimator::EstimatorConfig cfg;
        cfg.track_previous_pose = false;
        estimator::FrameEstimator est(board, cam, estimator::CameraMount{}, cfg);
        const auto e = est.Process(img, std::nullopt);
        for (const auto& m : e.detections.markers) {
          const auto c = board.Find(m.id)->CornersG();
          double worst = 0.0;
          std::printf("      id %d corners", m.id);
          for (int k = 0; k < 4; ++k) {
            const Eigen::Vector2d uv = cam.Project(s.T_G_C.inverse() * c[k]);
            worst = std::max(worst, std::hypot(m.corners[k].x - uv.x(), m.corners[k].y - uv.y()));
            std::printf(" (%.0f,%.0f)", uv.x(), uv.y());
          }
          std::printf(" worst corner error %.2f px\n", worst);
        }
        if (std::getenv("QL_STUDY_DUMP")) {
          cv::imwrite("/tmp/ql_miss_" + std::to_string(i) + ".png", img);
        }
      }
      b.Add(fe);
    }
    PrintBand(b);
    std::printf("    detection with IMU prior %.1f %%\n", 100.0 * b.rate_imu());
    std::fflush(stdout);
  }
}

// Mean |Z error| [m] of VBPEA over 10 noisy frames, the camera level at height h above the
// reference point; -1 when no frame gave a pose, `missed` the frames without one.
double MeanAbsZ(sim::Renderer& r, const Board& board, const CameraModel& believed, double h,
                Rng& noise_rng, int* missed) {
  const Pose T = CameraPose(Vec3(0, 0, h), Mat3::Identity());
  double sum = 0.0;
  int n = 0;
  for (int f = 0; f < 10; ++f) {
    const cv::Mat img = Capture(r, T, kNoise, noise_rng);
    estimator::EstimatorConfig cfg;
    cfg.track_previous_pose = false;
    estimator::FrameEstimator est(board, believed, estimator::CameraMount{}, cfg);
    const auto e = est.Process(img, std::nullopt);
    if (!e.ok()) continue;
    sum += std::abs(e.vbpea.T_G_C.translation().z() - h);
    ++n;
  }
  *missed += 10 - n;
  return n == 0 ? -1.0 : sum / n;
}

// budget empty: the exact world. Otherwise `setups` draws of that scene's error budget
// (trial i's calibration error and errors: section, i = 0..setups-1 of --seed), each seen with
// 10 frames per height: the mean over the setups and the worst setup.
void Fig54(std::uint64_t seed, const std::string& budget, int setups) {
  const CameraModel cam =
      LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
  const bool exact = budget.empty();
  if (exact) setups = 1;
  if (exact) {
    std::printf("## Thesis Fig. 5.4: VBPEA |Z error| [mm] (%% of height), mean of 10 frames\n");
  } else {
    std::printf(
        "## Thesis Fig. 5.4 with the error budget of %s: VBPEA |Z error| [%% of height], "
        "mean over %d setups (worst setup), 10 frames each\n",
        budget.c_str(), setups);
  }
  std::printf("| h [m] | 1 marker | 4 markers | 8 markers |\n");
  const char* files[3] = {"thesis_fig4_6_one.board", "thesis_fig4_6_four.board",
                          "thesis_fig4_6_eight.board"};
  std::vector<double> hs;
  for (int k = 0; k <= 10; ++k) hs.push_back(0.40 + 0.1 * k);
  hs.push_back(1.45);
  std::vector<std::vector<std::string>> cells(hs.size());
  std::vector<double> mean_pct(3, 0.0), worst_pct(3, 0.0);
  for (int b = 0; b < 3; ++b) {
    const Board board = estimator::LoadBoard(AssetBoard(files[b]));
    sim::Renderer r(cam, board, DockFor(board));
    Rng noise_rng(seed + b, Stream::kCamera);
    std::vector<double> sum(hs.size(), 0.0), worst(hs.size(), 0.0);
    std::vector<int> used(hs.size(), 0), missed(hs.size(), 0);
    for (int k = 0; k < setups; ++k) {
      CameraModel believed = cam;
      if (!exact) {
        const std::uint64_t trial_seed = TrialSeed(seed, static_cast<std::uint64_t>(k));
        const sim::Scene scene = sim::LoadSampledScene(budget, trial_seed).scene;
        const Board truth = sim::TrueBoard(board, scene.errors, trial_seed);
        r.Reset(cam, truth, DockFor(board));
        r.set_sheet_bow(sim::TrueSheetBow(truth, scene.errors));
        believed = sim::BelievedCamera(scene, cam);
      }
      for (std::size_t i = 0; i < hs.size(); ++i) {
        const double z = MeanAbsZ(r, board, believed, hs[i], noise_rng, &missed[i]);
        if (z < 0) continue;
        sum[i] += z;
        worst[i] = std::max(worst[i], z);
        ++used[i];
      }
    }
    for (std::size_t i = 0; i < hs.size(); ++i) {
      char buf[64];
      const char* star = missed[i] > 0 ? "*" : "";
      if (used[i] == 0) {
        std::snprintf(buf, sizeof buf, "not detected");
      } else if (exact) {
        std::snprintf(buf, sizeof buf, "%.2f (%.3f %%)%s", 1000 * sum[i], 100 * sum[i] / hs[i],
                      star);
      } else {
        std::snprintf(buf, sizeof buf, "%.2f %% (%.2f %%)%s", 100 * sum[i] / used[i] / hs[i],
                      100 * worst[i] / hs[i], star);
      }
      if (used[i] > 0) {
        mean_pct[b] += 100 * sum[i] / used[i] / hs[i] / hs.size();
        worst_pct[b] = std::max(worst_pct[b], 100 * worst[i] / hs[i]);
      }
      cells[i].push_back(buf);
    }
  }
  for (std::size_t i = 0; i < hs.size(); ++i) {
    std::printf("| %.2f | %s | %s | %s |\n", hs[i], cells[i][0].c_str(), cells[i][1].c_str(),
                cells[i][2].c_str());
  }
  std::printf("| mean %% | %.3f | %.3f | %.3f |\n", mean_pct[0], mean_pct[1], mean_pct[2]);
  if (!exact) {
    std::printf("| worst %% | %.2f | %.2f | %.2f |\n", worst_pct[0], worst_pct[1], worst_pct[2]);
  }
}

void VbheaTrials(std::uint64_t seed) {
  const CameraModel cam =
      LoadCameraModel(std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml");
  struct Trial {
    const char* name;
    const char* board;
    double from, to;
  };
  const Trial trials[3] = {
      {"trial 1 (2 x 4 cm, along X_G)", "thesis_fig4_8_trial1.board", -0.25, 0.25},
      {"trial 2 (2 x 4 cm, along Y_G)", "thesis_fig4_8_trial2.board", -0.25, 0.25},
      {"trial 3 (default board)", "default.board", -0.15, 0.25}};
  const double h = 1.0;
  for (const Trial& t : trials) {
    const Board board = estimator::LoadBoard(AssetBoard(t.board));
    sim::Renderer r(cam, board, DockFor(board));
    Rng noise_rng(seed, Stream::kCamera), imu_rng(seed, Stream::kImu);
    std::printf(
        "## VBHEA %s, camera level at %.1f m, displaced along Y_G; mean |XY error| [mm] "
        "over 10 frames\n",
        t.name, h);
    std::printf("| Y [m] | VBHEA thesis | VBHEA IMU-aided | VBPEA | thesis rel. %% |\n");
    for (double y = t.from; y <= t.to + 1e-9; y += 0.05) {
      const Sample s{h, Euler{}, CameraPose(Vec3(0, y, h), Mat3::Identity())};
      double th = 0, im = 0, pe = 0;
      int n = 0;
      for (int f = 0; f < 10; ++f) {
        const cv::Mat img = Capture(r, s.T_G_C, kNoise, noise_rng);
        const FrameErrors e = Evaluate(img, s, board, cam, imu_rng);
        if (!e.detected || !e.detected_imu) continue;
        th += e.xy_thesis;
        im += e.xy_imu;
        pe += e.xy_vbpea;
        ++n;
      }
      if (n == 0) {
        std::printf("| %+.2f | not detected | | | |\n", y);
        continue;
      }
      std::printf(
          "| %+.2f | %.2f | %.2f | %.1f | %s |\n", y, 1000 * th / n, 1000 * im / n, 1000 * pe / n,
          std::abs(y) > 1e-9 ? std::to_string(100 * th / n / std::abs(y)).substr(0, 5).c_str()
                             : "-");
    }
  }
}

// The harsh camera world, one effect at a time: the envelope's poses seen through the simulated
// camera (sim/camera_sim.h with its defaults: read and shot noise, motion blur, distortion), with
// the values at the hard end of scenes/sweep_harsh.yaml's ranges. Every setup sees the same
// poses, the same per-pose draws (sun, motion, clutter seed) and the same noise.
enum class Sun {
  kDrawn,     // the pose's draw (sweep_harsh's range)
  kShadowOn,  // behind the camera as seen from the sheet's centre: the shadow falls on it
  kMirrorOn,  // the camera's ray to the sheet's centre mirrored in the sheet: glare on it
};

struct EffectSetup {
  const char* name;
  bool moving;  // the camera moves during the exposure (the draw's v and w)
  void (*apply)(sim::CameraSimParams*);
  Sun sun = Sun::kDrawn;
  bool corrected = false;  // the estimator is told the readout time and the camera's motion
};

void AllEffects(sim::CameraSimParams* p) {
  p->lighting.shadow_depth = 0.8;
  p->lighting.gloss = 1.5;
  p->readout_time = 0.03;
  p->auto_exposure_tau = 0.2;
  p->clutter.markers = 20;
  p->clutter.squares = 20;
  p->clutter.leaves = 3;
  p->clutter.cables = 1;
}

const EffectSetup kEffectSetups[] = {
    {"none", false, [](sim::CameraSimParams*) {}},
    {"shadow", false, [](sim::CameraSimParams* p) { p->lighting.shadow_depth = 0.8; }},
    {"shadow on the sheet", false, [](sim::CameraSimParams* p) { p->lighting.shadow_depth = 0.8; },
     Sun::kShadowOn},
    {"glare", false, [](sim::CameraSimParams* p) { p->lighting.gloss = 1.5; }},
    {"glare on the sheet", false, [](sim::CameraSimParams* p) { p->lighting.gloss = 1.5; },
     Sun::kMirrorOn},
    {"motion blur", true, [](sim::CameraSimParams*) {}},
    {"rolling shutter", true, [](sim::CameraSimParams* p) { p->readout_time = 0.03; }},
    {"rolling shutter, corrected", true, [](sim::CameraSimParams* p) { p->readout_time = 0.03; },
     Sun::kDrawn, true},
    {"auto-exposure", false, [](sim::CameraSimParams* p) { p->auto_exposure_tau = 0.2; }},
    {"look-alikes", false,
     [](sim::CameraSimParams* p) {
       p->clutter.markers = 20;
       p->clutter.squares = 20;
     }},
    {"occluders", false,
     [](sim::CameraSimParams* p) {
       p->clutter.leaves = 3;
       p->clutter.cables = 1;
     }},
    {"all", true, AllEffects},
    {"all, corrected", true, AllEffects, Sun::kDrawn, true},
};

// What one pose draws besides the pose itself.
struct WorldDraw {
  Vec3 sun_direction_G;  // x, y uniform in [-0.6, 0.6], z = 1
  double gloss_width;    // [rad] uniform in [0.02, 0.1]
  Vec3 v_G;              // [m/s] uniform direction, magnitude uniform in [0, 0.5]
  Vec3 w_G;              // [rad/s] uniform direction, magnitude uniform in [0, 1]
  std::uint64_t seed;    // the camera's: noise, look-alikes, occluders
};

Vec3 RandomDirection(Rng& rng) {
  const double z = rng.Uniform(-1.0, 1.0), phi = rng.Uniform(-M_PI, M_PI);
  const double r = std::sqrt(1.0 - z * z);
  return Vec3(r * std::cos(phi), r * std::sin(phi), z);
}

Vec3 SunDirection(Sun sun, const WorldDraw& d, const Pose& T_G_C, const Board& board) {
  const Vec3 c = T_G_C.translation() - board.sheet.centre_G;  // sheet centre -> camera
  switch (sun) {
    case Sun::kShadowOn:
      return c;
    case Sun::kMirrorOn:
      return Vec3(-c.x(), -c.y(), c.z());
    case Sun::kDrawn:
      break;
  }
  return d.sun_direction_G;
}

// The pose of the image's middle row at mid-exposure is the truth: the window runs from
// -W/2 to +W/2 about it. Auto-exposure is seen converged: 12 frames at the pose (tau 0.2 s at
// 15 Hz leaves 2 % of the first frame's error), the last one measured.
cv::Mat ExposeEffect(sim::CameraSim& camera, const sim::CameraSimParams& p, const Sample& s,
                     const WorldDraw& d, bool moving, std::int64_t k0) {
  const double half = moving ? 0.5 * (p.exposure + p.readout_time) : 0.0;
  const Pose a = MovedBy(s.T_G_C, d.v_G, d.w_G, -half), b = MovedBy(s.T_G_C, d.v_G, d.w_G, half);
  const int frames = p.auto_exposure_tau > 0 ? 12 : 1;
  cv::Mat img;
  for (int f = 0; f < frames; ++f) camera.Expose(k0 + f, a, b, &img);
  return img;
}

void Effects(int poses, std::uint64_t seed, const std::string& only) {
  const std::string dir = std::string(QL_SOURCE_DIR) + "/assets/";
  const Board board = estimator::LoadBoard(dir + "boards/default.board");
  const CameraModel cam = LoadCameraModel(dir + "cameras/quickcam_messenger.yaml");
  const sim::VehicleParams vehicle = sim::LoadVehicle(dir + "vehicles/ux4001.yaml");
  const sim::ShadowCaster caster{sim::VehicleSilhouette(vehicle),
                                 vehicle.camera_mount().T_B_C().inverse()};
  const double bands[3][2] = {{0.15, 0.5}, {0.5, 1.5}, {1.5, 3.5}};
  const int per_band = poses / 3;
  std::vector<Sample> samples;
  std::vector<WorldDraw> draws;
  Rng pose_rng(seed, Stream::kScene), world_rng(Mix64(seed), Stream::kScene);
  for (const auto& band : bands) {
    for (int i = 0; i < per_band; ++i) {
      samples.push_back(RandomPose(pose_rng, cam, band[0], band[1]));
      WorldDraw d;
      d.sun_direction_G = Vec3(world_rng.Uniform(-0.6, 0.6), world_rng.Uniform(-0.6, 0.6), 1.0);
      d.gloss_width = world_rng.Uniform(0.02, 0.1);
      d.v_G = RandomDirection(world_rng) * world_rng.Uniform(0.0, 0.5);
      d.w_G = RandomDirection(world_rng) * world_rng.Uniform(0.0, 1.0);
      d.seed = Mix64(seed ^ Mix64(samples.size()));
      draws.push_back(d);
    }
  }
  std::printf(
      "## Envelope with each camera effect, %d poses (seed %llu), default board and camera, "
      "sim/camera_sim.h noise\n",
      3 * per_band, static_cast<unsigned long long>(seed));
  std::printf(
      "| effect | band | detection | VBPEA Z p95 | VBPEA XY p95 | gravity-aided Z p95 | "
      "gravity-aided XY p95 |\n| --- | --- | --- | --- | --- | --- | --- |\n");
  sim::CameraSim camera(sim::CameraSimParams{}, cam, board, DockFor(board), seed);
  for (const EffectSetup& setup : kEffectSetups) {
    if (!only.empty() && only != setup.name) continue;
    Rng imu_rng(seed, Stream::kImu);
    for (int b = 0; b < 3; ++b) {
      BandStats st;
      st.h_lo = bands[b][0];
      st.h_hi = bands[b][1];
      for (int i = 0; i < per_band; ++i) {
        const std::size_t j = static_cast<std::size_t>(b * per_band + i);
        const WorldDraw& d = draws[j];
        sim::CameraSimParams p;
        p.lighting.sun_direction_G = SunDirection(setup.sun, d, samples[j].T_G_C, board);
        p.lighting.gloss_width = d.gloss_width;
        setup.apply(&p);
        camera.Reset(p, cam, board, DockFor(board), d.seed);
        camera.renderer().set_shadow_caster(caster);
        const cv::Mat img = ExposeEffect(camera, p, samples[j], d, setup.moving, 0);
        CameraModel believed = cam;
        std::optional<estimator::FrameMotion> motion;
        if (setup.corrected) {
          believed.readout_time = p.readout_time;
          const Mat3 R_G_B = samples[j].T_G_C.linear() * DownwardCameraRotation().transpose();
          motion = estimator::FrameMotion{R_G_B.transpose() * d.w_G, d.v_G};
        }
        const FrameErrors fe = Evaluate(img, samples[j], board, believed, imu_rng, 0.005, motion);
        if (std::getenv("QL_STUDY_VERBOSE") && (!fe.detected || fe.xy_vbpea > 0.1)) {
          std::printf("    %s pose %zu h %.2f: %s, xy %.3f m, ids", setup.name, j, samples[j].h,
                      fe.detected ? "detected" : fe.reason.c_str(), fe.xy_vbpea);
          for (int id : fe.ids_seen) std::printf(" %d", id);
          std::printf("\n");
          if (std::getenv("QL_STUDY_DUMP")) {
            cv::imwrite("/tmp/ql_effect_" + std::to_string(j) + ".png", img);
          }
        }
        st.Add(fe);
      }
      std::printf("| %s | %.2f-%.2f m | %.1f %% | %.2f %% | %.2f cm | %.3f %% | %.2f cm |\n",
                  setup.name, st.h_lo, st.h_hi, 100.0 * st.rate(), Quantile(st.z_pct, 0.95),
                  100 * Quantile(st.xy_vbpea, 0.95), Quantile(st.z_pct_aided, 0.95),
                  100 * Quantile(st.xy_aided, 0.95));
      std::fflush(stdout);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string part = "all";
  int poses = 600;
  std::uint64_t seed = 1;
  std::string board = AssetBoard("default.board");
  std::string budget;
  int setups = 20;
  std::string effect;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--part"))
      part = argv[i + 1];
    else if (!std::strcmp(argv[i], "--poses"))
      poses = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--seed"))
      seed = std::strtoull(argv[i + 1], nullptr, 10);
    else if (!std::strcmp(argv[i], "--board"))
      board = argv[i + 1];
    else if (!std::strcmp(argv[i], "--budget"))
      budget = argv[i + 1];
    else if (!std::strcmp(argv[i], "--setups"))
      setups = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--effect"))
      effect = argv[i + 1];
    else {
      std::fprintf(stderr,
                   "usage: %s [--part envelope|effects|fig54|vbhea|all] [--poses N] [--seed S] "
                   "[--board FILE] [--effect NAME] [--budget SCENE [--setups N]]\n",
                   argv[0]);
      return 2;
    }
  }
  const bool known_part = part == "envelope" || part == "effects" || part == "fig54" ||
                          part == "vbhea" || part == "all";
  bool known_effect = effect.empty();
  for (const EffectSetup& e : kEffectSetups) known_effect = known_effect || effect == e.name;
  if (!known_part || !known_effect) {
    std::fprintf(stderr,
                 "%s: unknown %s '%s' (effects: none, shadow, shadow on the sheet, "
                 "glare, glare on the sheet, motion blur, rolling shutter, rolling shutter, "
                 "corrected, auto-exposure, look-alikes, occluders, all, all, corrected)\n",
                 argv[0], known_part ? "--effect" : "--part",
                 known_part ? effect.c_str() : part.c_str());
    return 2;
  }
  if (part == "envelope" || part == "all") Envelope(poses, seed, board);
  if (part == "effects" || part == "all") Effects(poses, seed, effect);
  if (part == "fig54" || part == "all") Fig54(seed, budget, setups);
  if (part == "vbhea" || part == "all") VbheaTrials(seed);
  return 0;
}
