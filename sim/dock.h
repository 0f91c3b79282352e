// The docking station: a box carrying the board, and how it moves (scene section `dock:`).
//
// Frames: D is the deck, the dock's frame carrying the board: its origin is the board's
// reference point on the dock's top face. The box and the
// board are fixed in D; T_G_D(t) is the motion. `dock.motion` holds at most one of these
// sections (none: static, T_G_D = I always), each starting at T_G_D = I (the ship: at its
// heave, roll and pitch of t = 0):
//   velocity  translation at `speed` along `heading` (from X_G), the deck's axes kept;
//   circle    a turning rover: speed along heading + turn_rate t, the deck yawing at turn_rate
//             (radius speed / turn_rate);
//   path      translation through the waypoints (x[i], y[i]) in G, from the origin, leg i at
//             speed[i]; stopped after the last;
//   ship      a drift at `speed` along `heading` plus heave (along Z_G), roll and pitch, each a
//             sum of three sinusoids a sin(2 pi t / period + phase); R_G_D = Ry(pitch) Rx(roll).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"

namespace quadland::sim {

enum class DockMotionKind { kStatic, kVelocity, kCircle, kPath, kShip };

// Three sinusoids summed: sum_i amplitude[i] sin(2 pi t / period[i] + phase[i]).
struct Sinusoids {
  Vec3 amplitude = Vec3::Zero();  // [m] or [rad]
  Vec3 period{10.0, 10.0, 10.0};  // [s]
  Vec3 phase = Vec3::Zero();      // [rad]
  double Value(double t) const;
  double Rate(double t) const;  // d/dt
};

struct DockTravel {
  double speed = 0.0;      // [m/s]
  double heading = 0.0;    // [rad] direction of travel at t = 0, from X_G
  double turn_rate = 0.0;  // [rad/s] circle only
};

struct DockPath {
  std::vector<double> x{1.0}, y{0.0};  // [m] waypoints in G
  std::vector<double> speed{0.5};      // [m/s] on the leg to each waypoint
};

struct DockShip {
  double speed = 0.0;    // [m/s] drift
  double heading = 0.0;  // [rad] drift direction, from X_G
  Sinusoids heave;       // [m] along Z_G
  Sinusoids roll;        // [rad] about X_D
  Sinusoids pitch;       // [rad] about Y_D
};

struct DockMotion {
  bool has_velocity = false, has_circle = false, has_path = false, has_ship = false;
  DockTravel velocity, circle;
  DockPath path;
  DockShip ship;
  DockMotionKind kind() const;
  bool moving() const { return kind() != DockMotionKind::kStatic; }  // T_G_D is not I always
};

struct DockParams {
  double size_x = 0.5;     // [m] extent along X_D
  double size_y = 0.5;     // [m] extent along Y_D
  double height = 0.3;     // [m] extent along Z_D; the ground plane is at z = -height in G
  double centre_x = 0.09;  // [m] centre of the top face in D
  double centre_y = 0.05;  // [m]
  double friction = 0.9;   // [-]
  DockMotion motion;
};

const config::Schema<DockParams>& DockParamsSchema();
DockParams ParseDockParams(config::Map& m);

// The deck at time t: its pose, the velocity of its origin and its angular velocity, in G.
struct DeckState {
  Pose T_G_D = Pose::Identity();
  Vec3 v_G = Vec3::Zero();  // [m/s]
  Vec3 w_G = Vec3::Zero();  // [rad/s]
  // [m/s] velocity in G of the deck's material point at p_G.
  Vec3 PointVelocity(const Vec3& p_G) const { return v_G + w_G.cross(p_G - T_G_D.translation()); }
};
DeckState DeckAt(const DockMotion& m, double t);

}  // namespace quadland::sim
