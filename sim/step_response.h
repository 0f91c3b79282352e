// The autopilot's attitude step response on the Bullet vehicle (thesis 4.4.5 / 5.6,
// Fig. 5.14-5.15; `quadland step-response`). The vehicle of a scene hovers (thrust = m g, rotors
// spun up to the hover speed, level, at rest) in a world without contact or wind; the
// sim::Autopilot flies it on sim::VehicleSim; at t_step the command on one axis steps from 0 to
// `step`. Roll and pitch steps are attitude commands [rad] and the response is the true Euler
// angle; a yaw step is a yaw-rate command [rad/s] (the trpy interface has no yaw angle) and the
// response is the true body yaw rate w_B.z.
//
// Figures (AnalyseStep), all relative to t_step and to the commanded value r = step:
//   rise time: from y = 0.1 r to y = 0.9 r (first crossings, linear interpolation) [s]
//   settling time: after which |y - r| <= 0.02 |r| for good (interpolated entry) [s]
//   overshoot: (max y - r) / r, in percent (sign-aware: max of y / r)
//   peak error after settling: max |y - r| over [t_step + settle_from, end] [rad or rad/s],
//     where settle_from is the noise-free settling time of the same step (the noisy response's
//     own settling time is meaningless: its noise never stays in a ±2 % band of 0.01 rad).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sim/autopilot.h"
#include "sim/scene.h"

namespace quadland::sim {

enum class StepAxis { kRoll, kPitch, kYaw };

struct StepResponseConfig {
  StepAxis axis = StepAxis::kRoll;
  double step = 0.1;       // [rad] (roll, pitch) or [rad/s] (yaw); finite, != 0
  double t_step = 0.5;     // [s] time of the step, >= 0
  double duration = 4.0;   // [s] > t_step
  bool noise = false;      // autopilot noise and pitch drift as the vehicle asset sets them
  std::uint64_t seed = 1;  // trial seed (stream kAutopilot)
};

struct StepSample {
  double t = 0.0;           // [s] time at the end of the physics step
  TrpyCommand cmd;          // the command held during the step
  Euler actual;             // [rad] true attitude of B in G
  Vec3 w_B{0, 0, 0};        // [rad/s] true body rate
  RotorSpeeds omega_cmd{};  // [rad/s] autopilot rotor speed commands
  RotorSpeeds omega{};      // [rad/s] actual rotor speeds (after the motor lag)
  bool saturated = false;   // the mixer clamped a rotor at the last autopilot tick
};

struct StepRun {
  StepResponseConfig config;
  double dt = 0.0;  // [s] physics step
  std::vector<StepSample> samples;
  int saturated_steps = 0;  // physics steps whose autopilot output was saturated
};

struct StepFigures {
  double rise_time = 0.0;         // [s] NaN if y never reaches 0.9 r
  double settling_time = 0.0;     // [s] NaN if y is outside the band at the end
  double overshoot_pct = 0.0;     // [%]
  double peak_error_after = 0.0;  // [rad] or [rad/s]; NaN if the window is empty
  double rms_error_after = 0.0;   // [rad] or [rad/s] over the same window
};

// Runs the step on the scene's vehicle with VehicleSim (Bullet), at the scene's physics rate.
// Throws std::invalid_argument on a bad config (non-finite or zero step, duration <= t_step).
StepRun RunStep(const Scene& scene, const StepResponseConfig& config);

// The response value of the stepped axis in a sample (roll, pitch [rad] or yaw rate [rad/s]).
double StepResponseValue(const StepSample& s, StepAxis axis);
double StepCommandValue(const StepSample& s, StepAxis axis);

// Figures of a run; settle_from [s] (relative to t_step) starts the peak-error window, NaN to
// use the run's own settling time.
StepFigures AnalyseStep(const StepRun& run, double settle_from);

// The CSV of a run: header line, then one row per physics step:
// t,cmd_roll,cmd_pitch,cmd_yaw_rate,roll,pitch,yaw,p,q,r,omega_cmd1..4,omega1..4,saturated
// (SI units, 17 significant digits, so equal runs give byte-identical files).
std::string StepRunCsv(const StepRun& run);

}  // namespace quadland::sim
