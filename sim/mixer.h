// Rotor speeds <-> body inputs U (thesis Eq. 2.11 and its inverse).
//
// Rotor layout implied by Eq. 2.11 in FLU body axes: rotor 1 front (+X_B), 2 right (-Y_B),
// 3 rear (-X_B), 4 left (+Y_B); 1 and 3 spin so that their drag torque is -d*Omega^2 about Z_B,
// 2 and 4 +d*Omega^2. Forward map:
//   U1 = b (W1 + W2 + W3 + W4)       [N]      (W_i = Omega_i^2)
//   U2 = b l (W4 - W2)               [N m]    roll torque about X_B
//   U3 = b l (W3 - W1)               [N m]    pitch torque about Y_B
//   U4 = d (W2 + W4 - W1 - W3)       [N m]    yaw torque about Z_B
#pragma once

#include <array>

namespace quadland::sim {

struct RotorParams {
  double b = 8e-6;                    // [N s^2] thrust coefficient, > 0
  double d = 2e-7;                    // [N m s^2] drag coefficient, > 0
  double l = 0.2;                     // [m] arm length, > 0
  double omega_min = 0.0;             // [rad/s] >= 0
  double omega_max = 900.0;           // [rad/s] > omega_min
  double motor_time_constant = 0.03;  // [s] first-order motor lag (0: none)
};

using Inputs = std::array<double, 4>;       // U1 [N], U2..U4 [N m]
using RotorSpeeds = std::array<double, 4>;  // Omega_1..4 [rad/s]

struct MixResult {
  RotorSpeeds omega{};     // [rad/s], within [omega_min, omega_max]
  bool saturated = false;  // some Omega_i^2 fell outside the limits and was clamped
};

// Eq. 2.11 (inverse mixer): the rotor speeds that produce U, clamped to the speed limits.
MixResult Mix(const RotorParams& p, const Inputs& U);
// Forward map: U produced by the rotor speeds.
Inputs Unmix(const RotorParams& p, const RotorSpeeds& omega);

}  // namespace quadland::sim
