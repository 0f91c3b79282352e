// The simulated vehicle: a Bullet rigid body integrating thesis Eq. 2.20 at a fixed step.
//
// Model (SPEC §4, issue 2):
//   m dv_G/dt = R_G_B (0, 0, U1) + m g_G - c v_G + f_ext_G          (Eq. 2.20a/c + drag, Eq. 2.19a)
//   I dw_B/dt = (U2, U3, U4) - w_B x (I w_B)                         (Eq. 2.20d, gyroscopic term
//   kept) dR_G_B/dt = R_G_B [w_B]x
// with g_G = (0, 0, -g), c = VehicleParams::linear_drag, and U from the rotor speeds by Eq. 2.11
// (Unmix). Rotor speeds follow their commands through a first-order lag of time constant
// RotorParams::motor_time_constant, discretised exactly (Omega += (1 - e^{-dt/tau})(cmd -
// Omega)), commands being clamped to [omega_min, omega_max] first (clamping is reported as
// saturation). f_ext_G is any other force at the CM, e.g. the wind force of sim/wind.h.
//
// Bullet (single precision in Debian) integrates with semi-implicit Euler; one Step(dt) is one
// btDiscreteDynamicsWorld::stepSimulation(dt, 0): no sub-stepping, no interpolation. Bullet's
// own damping is 0 (drag is the explicit force above), the body never sleeps, and the
// gyroscopic term is Bullet's implicit body-frame one (BT_ENABLE_GYROSCOPIC_FORCE_IMPLICIT_BODY).
//
// World: the dock is a box whose top face is z = 0 of the deck frame D (sim/dock.h), static when
// the dock does not move, else a kinematic body placed at T_G_D(t) for each step [t, t + dt] and
// given the motion's velocity at mid-step (so friction carries what rests on it); the ground a
// static plane at z = -dock.height in G. The vehicle's collision shape is a compound of a thin body
// plate and the four spherical feet of VehicleParams::gear. With WorldParams::contact = false
// nothing collides.
#pragma once

#include <memory>

#include "common/geometry.h"
#include "sim/dock.h"
#include "sim/mixer.h"
#include "sim/vehicle.h"

namespace quadland::sim {

struct WorldParams {
  double gravity = 9.81;  // [m/s^2] magnitude, along -Z_G, [0, 100]
  bool contact = true;    // dock and ground present and colliding
  DockParams dock;
};

// Ground truth of the vehicle after a step.
struct VehicleState {
  double t = 0.0;          // [s] simulated time since construction / SetState
  Vec3 p_G_B{0, 0, 0};     // [m] CM position in G
  Quat q_G_B{1, 0, 0, 0};  // rotation B -> G (unit)
  Mat3 R_G_B = Mat3::Identity();
  Vec3 v_G{0, 0, 0};    // [m/s] CM velocity in G
  Vec3 w_B{0, 0, 0};    // [rad/s] angular velocity of B relative to G, in B
  RotorSpeeds omega{};  // [rad/s] actual rotor speeds (after the lag)
  Inputs U{};           // [N, N m] the inputs applied during the last step
  // [m/s^2] specific force in B, R_B_G (a_G - g_G), with a_G the CM acceleration over the last
  // step (finite difference of v_G, so contact forces are included). An accelerometer at the CM
  // reads this; at rest on the dock it is (0, 0, +g).
  Vec3 f_B{0, 0, 0};
  bool saturated = false;   // the last rotor command (or U via Mix) was clamped to the limits
  bool in_contact = false;  // the vehicle touched the dock or the ground during the last step
};

// Initial conditions for SetState. Rotor speeds default to 0 (motors off).
struct InitialState {
  Vec3 p_G_B{0, 0, 0.5};  // [m]
  Mat3 R_G_B = Mat3::Identity();
  Vec3 v_G{0, 0, 0};    // [m/s]
  Vec3 w_B{0, 0, 0};    // [rad/s]
  RotorSpeeds omega{};  // [rad/s]
};

class VehicleSim {
 public:
  // Builds the Bullet world. Preconditions: params validated (LoadVehicle/LoadScene do it).
  VehicleSim(const VehicleParams& vehicle, const WorldParams& world);
  ~VehicleSim();
  VehicleSim(const VehicleSim&) = delete;
  VehicleSim& operator=(const VehicleSim&) = delete;

  // Places the vehicle (resets time to 0, forces, contacts' history).
  void SetState(const InitialState& s);

  // One fixed step of dt [s] (> 0): motor lag toward omega_cmd [rad/s], U = Unmix(Omega), then
  // the forces above for dt. omega_cmd is clamped to the speed limits (saturated flag).
  void Step(double dt, const RotorSpeeds& omega_cmd, const Vec3& f_ext_G);

  // One fixed step with U imposed directly (no mixer, no lag, no limits): the `quadland dynamics`
  // input. state().omega becomes Mix(U).omega (for logging) and saturated tells whether U lies
  // outside what the rotors can produce.
  void StepInputs(double dt, const Inputs& U, const Vec3& f_ext_G);

  const VehicleState& state() const { return state_; }
  // The deck at state().t.
  const DeckState& deck() const { return deck_; }
  const VehicleParams& vehicle() const { return vehicle_; }
  const WorldParams& world() const { return world_; }

 private:
  void Advance(double dt, const Inputs& U, const Vec3& f_ext_G);
  void ReadBack(double dt, const Vec3& v_before_G);
  // Moves a moving dock for the step [t, t + dt] (dt = 0: a placement at t); deck_ becomes the
  // deck at t + dt.
  void PlaceDock(double t, double dt);

  struct Bullet;  // Bullet objects (kept out of this header)
  VehicleParams vehicle_;
  WorldParams world_;
  std::unique_ptr<Bullet> bt_;
  VehicleState state_;
  DeckState deck_;
};

}  // namespace quadland::sim
