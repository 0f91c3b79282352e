// Noisy autopilot (thesis 5.6-5.7, SPEC §4): the Paparazzi-style inner attitude loop of the
// simulated vehicle. Input is the trpy interface of the thesis, (thrust [N], roll [rad],
// pitch [rad], yaw rate [rad/s]); output is U = (U1, U2, U3, U4) and the rotor speed commands
// through the Eq. 2.11 mixer (sim/mixer.h Mix), with saturation reported. The vehicle's motors
// (first-order lag) sit downstream of this class; they are not modelled here.
//
// Model (what the thesis' Gazebo autopilot looks like from outside, Fig. 5.14):
//   roll/pitch: a PID on the Euler angle error with the derivative on the measured body rate
//   (Paparazzi's "stabilization_attitude_euler" structure), giving an angular-acceleration
//   command, times the airframe's inertia gives the torque:
//     alpha_x = kp (phi_cmd - phi_hat) + ki * Int(phi_cmd - phi_hat) dt - kd p_hat     [rad/s^2]
//     U2 = Ixx alpha_x,   U3 = Iyy alpha_y (same law on pitch with theta and q)        [N m]
//   yaw: a PI on the yaw rate, U4 = Izz (kp_r (r_cmd - r_hat) + ki_r Int(r_cmd - r_hat) dt).
//   thrust: U1 = thrust command (clamped to [0, 4 b omega_max^2]).
// With the 30 ms motor lag this is a fourth-order loop (continuous poles for the defaults):
// a fast pair (wn ~ 32 rad/s, zeta ~ 0.45, from kd and the motor lag) and a slow, well damped
// pair (wn ~ 2.9 rad/s, zeta ~ 0.8) that the integral creates. The PI zero at -ki/kp =
// -1.67 rad/s lies slower than that pair, so it does not cancel it: the slow pair leaves a
// positive tail. The response rises in ~250 ms (10-90 %), peaks ~20 % high at ~0.7 s and then
// creeps down along the slow pair, entering the ±2 % band only after ~1.8 s ("the integral
// term creeps"). A plain second-order loop cannot do that (rise 250 ms with 20 % overshoot
// settles in ~0.6 s); this ordinary PID with an aggressive integral reproduces all three
// figures of thesis Fig. 5.14.
// The default gains (kp 150, ki 250, kd 35) were found by fitting a discrete simulation of this
// loop (500 Hz ZOH, 30 ms motor lag, 1 kHz plant) to 250 ms / 1800 ms / 20 %; the figures
// move by < 8 % for ±10 % gain changes.
//
// Noise (thesis 5.6: "some noise introduced in order to have a simulation more similar to the
// real system"; Fig. 5.15: ~0.006 rad peak error on a 0.01 rad step). All drawn from
// Rng(seed, Stream::kAutopilot), in a fixed order per autopilot tick:
//   - attitude estimate error on roll and pitch: first-order Gauss-Markov, stationary sigma
//     `attitude_sigma`, correlation time `attitude_tau` (what an onboard complementary filter's
//     error looks like); the loop tracks the estimate, so the vehicle's true angle wanders by it.
//   - body-rate noise: white, `rate_sigma` per autopilot sample, on p, q, r.
//   - rotor speed jitter: white, relative `rotor_speed_sigma` per sample on each rotor command.
//   - slow pitch drift (thesis 5.7, Fig. 5.16): a bias on the pitch estimate,
//     b(t) = clamp(b0 + drift_rate t, -drift_limit, drift_limit), b0 ~ N(0, drift_initial_sigma).
//     The autopilot then holds theta_true = theta_cmd - b, so an outer position controller sees
//     a constant push it must keep correcting.
// Calibration of the defaults: rate_sigma 0.0076 rad/s is the RotorS gyro density 3.39e-4
// rad/s/sqrt(Hz) at 500 Hz. The loop's bandwidth (~kp/kd = 4 rad/s) band-limits whatever noise
// enters, so the true-angle error has a ~0.1-0.2 s correlation time whatever the source.
// attitude_sigma 0.005 rad / tau 0.05 s was chosen so that a 0.01 rad step (4 s run, step at
// 0.5 s) has a peak |error| after settling of median 0.0051 rad over seeds 1-100, 98 of them in
// 0.003-0.009 rad (thesis ~0.006).
//
// Timing: Step(t, dt, ...) is called at the vehicle's step (e.g. 1 kHz). The loop runs at
// `rate_hz`: it updates on the first call with t >= k / rate_hz (k = 0, 1, ...) and holds its
// output (zero-order hold) in between. No clock, no file access: a pure function of the call
// sequence and the seed.
#pragma once

#include <cstdint>

#include "common/config.h"
#include "common/geometry.h"
#include "common/rng.h"
#include "common/schema.h"
#include "sim/mixer.h"

namespace quadland::sim {

struct AutopilotNoiseParams {
  double attitude_sigma = 0.005;  // [rad] stationary sigma of roll/pitch estimate error, [0, 0.2]
  double attitude_tau = 0.05;     // [s] its correlation time, (0, 100]
  double rate_sigma = 0.0076;     // [rad/s] white body-rate noise per sample, [0, 1]
  double rotor_speed_sigma = 0.005;    // [-] relative white rotor-speed jitter per sample, [0, 0.1]
  double drift_initial_sigma = 0.005;  // [rad] sigma of the initial pitch bias b0, [0, 0.2]
  double drift_rate = 0.0005;          // [rad/s] pitch bias growth rate (signed), [-0.1, 0.1]
  double drift_limit = 0.03;           // [rad] |pitch bias| bound, [0, 0.5]
};

struct AutopilotParams {
  double rate_hz = 500.0;         // [Hz] inner loop rate, (0, 10000]
  double attitude_kp = 150.0;     // [1/s^2] angle error -> angular acceleration, (0, 1e4]
  double attitude_ki = 250.0;     // [1/s^3] integral of angle error, [0, 1e5]
  double attitude_kd = 35.0;      // [1/s] body rate -> angular acceleration (damping), [0, 1e3]
  double attitude_i_limit = 0.5;  // [rad s] anti-windup bound on each angle integral, (0, 100]
  double yaw_rate_kp = 10.0;      // [1/s] yaw rate error -> yaw acceleration, (0, 1e3]
  double yaw_rate_ki = 5.0;       // [1/s^2] its integral, [0, 1e4]
  double yaw_rate_i_limit = 1.0;  // [rad] anti-windup bound on the yaw rate integral, (0, 100]
  AutopilotNoiseParams noise;     // section `noise:` (optional; all keys optional)

  // The same parameters with every noise source and the drift set to zero.
  AutopilotParams WithoutNoise() const;
};

// The `autopilot:` section of a vehicle asset and its `noise:` (autopilot.cpp): every key
// optional (defaults above; `rate` for rate_hz).
const config::Schema<AutopilotNoiseParams>& AutopilotNoiseParamsSchema();
const config::Schema<AutopilotParams>& AutopilotParamsSchema();
AutopilotParams ParseAutopilotParams(config::Map& m);

// The trpy command (thesis 3.4: the controller's output, Paparazzi's interface).
struct TrpyCommand {
  double thrust = 0.0;    // [N] total thrust along +Z_B
  double roll = 0.0;      // [rad] desired roll (Z-Y-X Euler)
  double pitch = 0.0;     // [rad] desired pitch
  double yaw_rate = 0.0;  // [rad/s] desired body yaw rate
};

// What the autopilot holds between its ticks.
struct AutopilotOutput {
  Inputs U{};               // U1 [N], U2..U4 [N m]: the inputs asked for (before mixer clamping)
  RotorSpeeds omega{};      // [rad/s] rotor speed commands from Mix (clamped to the limits)
  bool saturated = false;   // the mixer clamped some rotor at the last tick
  Euler estimate;           // [rad] the autopilot's own (noisy, biased) attitude estimate
  double pitch_bias = 0.0;  // [rad] the current drift bias on the pitch estimate
};

class Autopilot {
 public:
  // inertia_B: the airframe's principal moments (Ixx, Iyy, Izz) [kg m^2], each > 0.
  // rotor: the mixer's constants and speed limits. seed: the trial seed (stream kAutopilot).
  // Throws std::invalid_argument on a non-positive inertia or rate.
  Autopilot(const AutopilotParams& params, const RotorParams& rotor, const Vec3& inertia_B,
            std::uint64_t seed);

  // One call per vehicle step. t [s] is the time at the start of the step (non-decreasing
  // from call to call), dt [s] > 0 its length (unused by the law, which runs on its own clock,
  // but checked). R_G_B and omega_B [rad/s] are the vehicle's true attitude and body rate; the
  // autopilot adds its own estimate noise. Returns the output held for this step.
  const AutopilotOutput& Step(double t, double dt, const TrpyCommand& cmd, const Mat3& R_G_B,
                              const Vec3& omega_B);

  const AutopilotOutput& output() const { return out_; }
  // The estimate the autopilot has before its first tick, of a vehicle at attitude R_G_B at
  // t = 0 (what it reports before it has flown a step).
  void PrimeEstimate(const Mat3& R_G_B);
  // An error added to the attitude estimate from the next tick on (an estimator that jumped).
  void SetEstimateOffset(const Euler& offset) { estimate_offset_ = offset; }
  const AutopilotParams& params() const { return p_; }
  // Number of loop ticks run so far.
  std::int64_t ticks() const { return ticks_; }

 private:
  void Tick(double t, const TrpyCommand& cmd, const Mat3& R_G_B, const Vec3& omega_B);

  AutopilotParams p_;
  RotorParams rotor_;
  Vec3 inertia_B_;
  Rng rng_;
  double period_;               // [s] 1 / rate_hz
  std::int64_t ticks_ = 0;      // ticks run; the next is due at ticks_ * period_
  double i_roll_ = 0.0;         // [rad s] integral of the roll error
  double i_pitch_ = 0.0;        // [rad s]
  double i_yaw_rate_ = 0.0;     // [rad]
  double att_err_roll_ = 0.0;   // [rad] Gauss-Markov estimate errors
  double att_err_pitch_ = 0.0;  // [rad]
  double pitch_bias0_ = 0.0;    // [rad] b0 of the drift
  Euler estimate_offset_;       // [rad] SetEstimateOffset
  AutopilotOutput out_;
};

}  // namespace quadland::sim
