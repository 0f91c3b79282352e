// The noisy autopilot (sim/autopilot.h) and its step response on the Bullet vehicle
// (sim/step_response.h). Issue 2 must-show c: roll steps of 0.1 and 0.5 rad, noise off, rise
// 250 ms ± 25 %, settling (±2 %) 1800 ms ± 25 %, overshoot 20 % ± 5 points; noise on, a 0.01 rad
// step's peak |error| after settling in 0.003-0.009 rad.
#include "sim/autopilot.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sim/dynamics.h"
#include "sim/scene.h"
#include "sim/step_response.h"

namespace quadland::sim {
namespace {

const std::string kScene = std::string(QL_SOURCE_DIR) + "/scenes/hover.yaml";

config::Map FromText(const std::string& text) {
  return config::Map(YAML::Load(text), "vehicle.yaml", "autopilot");
}

const Vec3 kInertia(0.0105, 0.0105, 0.019);

AutopilotParams Quiet() { return AutopilotParams{}.WithoutNoise(); }

TEST(AutopilotParams, EmptySectionGivesDocumentedDefaults) {
  config::Map m = FromText("{}");
  const AutopilotParams p = ParseAutopilotParams(m);
  EXPECT_EQ(p.rate_hz, 500.0);
  EXPECT_EQ(p.attitude_kp, 150.0);
  EXPECT_EQ(p.attitude_ki, 250.0);
  EXPECT_EQ(p.attitude_kd, 35.0);
  EXPECT_EQ(p.noise.attitude_sigma, 0.005);
}

TEST(AutopilotParams, ReadsValues) {
  config::Map m = FromText("rate: 250\nattitude_kp: 80\nnoise:\n  drift_rate: -0.001\n");
  const AutopilotParams p = ParseAutopilotParams(m);
  EXPECT_EQ(p.rate_hz, 250.0);
  EXPECT_EQ(p.attitude_kp, 80.0);
  EXPECT_EQ(p.noise.drift_rate, -0.001);
}

TEST(AutopilotParams, RejectsBadInput) {
  const std::vector<std::string> bad = {"rate: 0",
                                        "rate: -500",
                                        "attitude_kp: .nan",
                                        "attitude_kd: -1",
                                        "attitude_ki: abc",
                                        "typo_kp: 3",
                                        "noise:\n  attitude_tau: 0",
                                        "noise:\n  sigma: 1",
                                        "noise:\n  drift_rate: 1",
                                        "noise: 3",
                                        "rate: [1, 2]"};
  for (const std::string& text : bad) {
    config::Map m = FromText(text);
    try {
      ParseAutopilotParams(m);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("vehicle.yaml:"), std::string::npos) << e.what();
      EXPECT_NE(e.key().find("autopilot."), std::string::npos) << e.what();
    }
  }
}

TEST(Autopilot, LevelHoverCommandGivesHoverSpeeds) {
  const RotorParams rotor;
  Autopilot ap(Quiet(), rotor, kInertia, 1);
  TrpyCommand cmd;
  cmd.thrust = 9.81;
  const AutopilotOutput& out = ap.Step(0.0, 0.001, cmd, Mat3::Identity(), Vec3::Zero());
  EXPECT_FALSE(out.saturated);
  EXPECT_DOUBLE_EQ(out.U[0], 9.81);
  for (int i = 1; i < 4; ++i) EXPECT_EQ(out.U[i], 0.0);
  const double hover = std::sqrt(9.81 / (4.0 * rotor.b));
  for (double w : out.omega) EXPECT_NEAR(w, hover, 1e-9);
}

TEST(Autopilot, TorqueSignsFollowTheErrors) {
  const RotorParams rotor;
  TrpyCommand cmd;
  cmd.thrust = 9.81;
  cmd.roll = 0.1;
  cmd.pitch = -0.05;
  cmd.yaw_rate = 0.2;
  Autopilot ap(Quiet(), rotor, kInertia, 1);
  const AutopilotOutput& out = ap.Step(0.0, 0.001, cmd, Mat3::Identity(), Vec3::Zero());
  // First tick: alpha = kp e + ki e Ts (integral of one period), times the inertia.
  const double Ts = 1.0 / 500.0;
  EXPECT_NEAR(out.U[1], kInertia.x() * (150.0 * 0.1 + 250.0 * 0.1 * Ts), 1e-12);
  EXPECT_NEAR(out.U[2], kInertia.y() * (150.0 * -0.05 + 250.0 * -0.05 * Ts), 1e-12);
  EXPECT_NEAR(out.U[3], kInertia.z() * (10.0 * 0.2 + 5.0 * 0.2 * Ts), 1e-12);
  // Positive roll torque speeds up rotor 4 (left) and slows rotor 2 (right): Eq. 2.11.
  EXPECT_GT(out.omega[3], out.omega[1]);
  // Damping: a positive body roll rate alone gives a negative roll torque.
  Autopilot ap2(Quiet(), rotor, kInertia, 1);
  TrpyCommand level;
  level.thrust = 9.81;
  EXPECT_LT(ap2.Step(0.0, 0.001, level, Mat3::Identity(), Vec3(0.5, 0, 0)).U[1], 0.0);
}

TEST(Autopilot, RunsAtItsOwnRateWithZeroOrderHold) {
  const RotorParams rotor;
  Autopilot ap(Quiet(), rotor, kInertia, 1);
  TrpyCommand cmd;
  cmd.thrust = 9.81;
  cmd.roll = 0.1;
  std::vector<double> u2;
  for (int k = 0; k < 1000; ++k) {  // 1 s at 1 kHz
    // A varying roll rate: the output must still only change at the 500 Hz ticks.
    const Vec3 w(0.01 * k, 0, 0);
    u2.push_back(ap.Step(k * 0.001, 0.001, cmd, Mat3::Identity(), w).U[1]);
  }
  EXPECT_EQ(ap.ticks(), 500);
  for (int k = 0; k + 1 < 1000; k += 2) {
    EXPECT_EQ(u2[k], u2[k + 1]) << k;  // held between ticks
    if (k >= 2) {
      EXPECT_NE(u2[k], u2[k - 1]) << k;  // updated at each tick
    }
  }
  // A caller slower than the loop runs every tick that fell due.
  Autopilot slow(Quiet(), rotor, kInertia, 1);
  for (int k = 0; k < 100; ++k) slow.Step(k * 0.01, 0.01, cmd, Mat3::Identity(), Vec3::Zero());
  EXPECT_EQ(slow.ticks(), 1 + 99 * 5);
}

TEST(Autopilot, ReportsSaturation) {
  Autopilot ap(Quiet(), RotorParams{}, kInertia, 1);
  TrpyCommand cmd;
  cmd.thrust = 9.81;
  cmd.roll = 1.5;  // alpha = 225 rad/s^2 -> 2.4 N m: more than the rotors give at hover thrust
  const AutopilotOutput& out = ap.Step(0.0, 0.001, cmd, Mat3::Identity(), Vec3::Zero());
  EXPECT_TRUE(out.saturated);
  for (double w : out.omega) {
    EXPECT_GE(w, 0.0);
    EXPECT_LE(w, 900.0);
  }
}

TEST(Autopilot, RejectsBadArguments) {
  EXPECT_THROW(Autopilot(Quiet(), RotorParams{}, Vec3(0.01, 0.0, 0.02), 1), std::invalid_argument);
  Autopilot ap(Quiet(), RotorParams{}, kInertia, 1);
  TrpyCommand cmd;
  cmd.roll = std::nan("");
  EXPECT_THROW(ap.Step(0.0, 0.001, cmd, Mat3::Identity(), Vec3::Zero()), std::invalid_argument);
  EXPECT_THROW(ap.Step(0.0, 0.0, TrpyCommand{}, Mat3::Identity(), Vec3::Zero()),
               std::invalid_argument);
}

// Runs the autopilot with the vehicle held level and still (truth = identity) and returns the
// estimate errors of roll and the pitch biases per tick.
struct NoiseTrace {
  std::vector<double> roll_err, pitch_bias, u2;
};
NoiseTrace LevelTrace(const AutopilotParams& p, std::uint64_t seed, int ticks) {
  Autopilot ap(p, RotorParams{}, kInertia, seed);
  TrpyCommand cmd;
  cmd.thrust = 9.81;
  NoiseTrace tr;
  for (int k = 0; k < ticks; ++k) {
    const AutopilotOutput& o = ap.Step(k * 0.002, 0.002, cmd, Mat3::Identity(), Vec3::Zero());
    tr.roll_err.push_back(o.estimate.roll);
    tr.pitch_bias.push_back(o.pitch_bias);
    tr.u2.push_back(o.U[1]);
  }
  return tr;
}

TEST(Autopilot, NoiseIsSeededAndHasTheConfiguredSigma) {
  AutopilotParams p;
  const NoiseTrace a = LevelTrace(p, 7, 50000);  // 100 s at 500 Hz
  const NoiseTrace b = LevelTrace(p, 7, 50000);
  const NoiseTrace c = LevelTrace(p, 8, 50000);
  EXPECT_EQ(a.u2, b.u2);
  EXPECT_NE(a.u2, c.u2);
  double s2 = 0.0;
  for (double e : a.roll_err) s2 += e * e;
  const double sigma = std::sqrt(s2 / a.roll_err.size());
  // 100 s holds ~1000 correlation times (0.05 s): the estimate is good to a few per cent.
  EXPECT_NEAR(sigma, p.noise.attitude_sigma, 0.1 * p.noise.attitude_sigma);
  // Without noise the output is exactly the noise-free law.
  const NoiseTrace q = LevelTrace(p.WithoutNoise(), 7, 100);
  for (double u : q.u2) EXPECT_EQ(u, 0.0);
}

TEST(Autopilot, PitchDriftGrowsAtItsRateAndIsBounded) {
  AutopilotParams p;
  p.noise.drift_initial_sigma = 0.0;
  p.noise.drift_rate = 0.002;                            // [rad/s]
  p.noise.drift_limit = 0.03;                            // reached after 15 s
  const NoiseTrace tr = LevelTrace(p, 3, 10000);         // 20 s
  EXPECT_NEAR(tr.pitch_bias[2500], 0.002 * 5.0, 1e-12);  // t = 5 s
  EXPECT_NEAR(tr.pitch_bias[9999], 0.03, 1e-12);
  // The initial bias is a per-seed draw.
  AutopilotParams q;
  EXPECT_NE(LevelTrace(q, 1, 1).pitch_bias[0], LevelTrace(q, 2, 1).pitch_bias[0]);
}

// The pitch drift on the Bullet vehicle: commanded level, the autopilot holds the true pitch at
// minus its estimate bias, a constant push that an outer controller has to keep correcting.
TEST(AutopilotOnBullet, PitchDriftTiltsTheVehicle) {
  const Scene scene = LoadScene(kScene);
  AutopilotParams p = scene.vehicle.autopilot;
  p.noise.drift_initial_sigma = 0.0;
  p.noise.drift_rate = 0.002;
  WorldParams world = scene.World();
  world.contact = false;
  VehicleSim sim(scene.vehicle, world);
  InitialState init = scene.Initial();
  const double hover = scene.vehicle.mass * world.gravity;
  init.omega = Mix(scene.vehicle.rotors, {hover, 0, 0, 0}).omega;
  sim.SetState(init);
  Autopilot ap(p, scene.vehicle.rotors, scene.vehicle.inertia, 11);
  TrpyCommand cmd;
  cmd.thrust = hover;
  const double dt = scene.dt();
  double pitch_sum = 0.0, bias_sum = 0.0;
  int n = 0;
  for (int k = 0; k < 10000; ++k) {  // 10 s
    const AutopilotOutput& o = ap.Step(k * dt, dt, cmd, sim.state().R_G_B, sim.state().w_B);
    sim.Step(dt, o.omega, Vec3::Zero());
    if (k >= 8000) {  // t in [8, 10] s: bias 0.016-0.02 rad
      pitch_sum += EulerFromRotation(sim.state().R_G_B).pitch;
      bias_sum += o.pitch_bias;
      ++n;
    }
  }
  const double pitch = pitch_sum / n, bias = bias_sum / n;
  EXPECT_NEAR(bias, 0.018, 1e-3);
  EXPECT_NEAR(pitch, -bias, 0.004);  // the estimate noise averages out over 2 s to ~1e-3
  // Tilted nose-down (negative pitch tilts thrust toward -X_G): the vehicle has drifted in -X.
  EXPECT_LT(sim.state().v_G.x(), -0.3);
}

StepFigures Figures(const Scene& scene, double step, bool noise, std::uint64_t seed,
                    double settle_from) {
  StepResponseConfig c;
  c.axis = StepAxis::kRoll;
  c.step = step;
  c.noise = noise;
  c.seed = seed;
  return AnalyseStep(RunStep(scene, c), settle_from);
}

// Must-show c, noise off.
TEST(AutopilotOnBullet, RollStepResponseMatchesThesisFigure514) {
  const Scene scene = LoadScene(kScene);
  for (double step : {0.1, 0.5}) {
    SCOPED_TRACE(step);
    const StepFigures f = Figures(scene, step, false, 1, std::nan(""));
    EXPECT_GE(f.rise_time, 0.25 * 0.75);
    EXPECT_LE(f.rise_time, 0.25 * 1.25);
    EXPECT_GE(f.settling_time, 1.8 * 0.75);
    EXPECT_LE(f.settling_time, 1.8 * 1.25);
    EXPECT_GE(f.overshoot_pct, 15.0);
    EXPECT_LE(f.overshoot_pct, 25.0);
  }
  // The run is really the vehicle: no mixer saturation, and the rotors carry the step.
  StepResponseConfig c;
  c.step = 0.5;
  const StepRun run = RunStep(scene, c);
  EXPECT_EQ(run.saturated_steps, 0);
  const StepSample& peak_torque = run.samples[static_cast<std::size_t>(0.51 / run.dt)];
  EXPECT_GT(peak_torque.omega[3], peak_torque.omega[1] + 50.0);  // left rotor faster: roll +
}

// Must-show c, noise on: the peak |error| after settling of a 0.01 rad step. The figure is a
// random variable (a 1.7 s window of band-limited noise); over 100 seeds its median is
// ~0.005 rad and 98 % fall in 0.003-0.009 (quadland step-response --noise, see the report).
// Here: nine seeds, median and spread.
TEST(AutopilotOnBullet, NoisyRollStepErrorMatchesThesisFigure515) {
  const Scene scene = LoadScene(kScene);
  const StepFigures quiet = Figures(scene, 0.01, false, 1, std::nan(""));
  ASSERT_TRUE(std::isfinite(quiet.settling_time));
  std::vector<double> peaks;
  for (std::uint64_t seed = 1; seed <= 9; ++seed) {
    peaks.push_back(Figures(scene, 0.01, true, seed, quiet.settling_time).peak_error_after);
  }
  std::vector<double> sorted = peaks;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_GE(sorted[4], 0.004);
  EXPECT_LE(sorted[4], 0.008);
  const auto in_range =
      std::count_if(peaks.begin(), peaks.end(), [](double e) { return e >= 0.003 && e <= 0.009; });
  EXPECT_GE(in_range, 8);
  // Noise is noise: every seed's error differs.
  EXPECT_EQ(std::unique(sorted.begin(), sorted.end()), sorted.end());
}

TEST(StepResponse, SameSeedSameCsvOtherSeedOtherNoise) {
  const Scene scene = LoadScene(kScene);
  StepResponseConfig c;
  c.step = 0.01;
  c.noise = true;
  c.duration = 1.5;
  c.seed = 5;
  const std::string a = StepRunCsv(RunStep(scene, c));
  const std::string b = StepRunCsv(RunStep(scene, c));
  c.seed = 6;
  const std::string d = StepRunCsv(RunStep(scene, c));
  EXPECT_EQ(a, b);
  EXPECT_NE(a, d);
  EXPECT_EQ(a.substr(0, a.find('\n')), d.substr(0, d.find('\n')));  // same header
}

TEST(StepResponse, RejectsBadConfig) {
  const Scene scene = LoadScene(kScene);
  StepResponseConfig c;
  c.step = 0.0;
  EXPECT_THROW(RunStep(scene, c), std::invalid_argument);
  c.step = 0.1;
  c.duration = 0.4;  // before the step
  EXPECT_THROW(RunStep(scene, c), std::invalid_argument);
}

}  // namespace
}  // namespace quadland::sim
