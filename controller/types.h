// Types shared by the hover controller and the landing state machine.
#pragma once

#include <limits>

#include "common/geometry.h"

namespace quadland::controller {

// The autopilot command (thesis 3.4.1: "trpy"). Sign conventions of SPEC §2: positive pitch
// tilts the thrust toward +X_G at yaw 0, positive roll tilts it toward -Y_G; Euler Z-Y-X.
struct Trpy {
  double thrust = 0.0;    // [N] total collective thrust along +Z_B, >= 0
  double roll = 0.0;      // [rad] commanded roll angle
  double pitch = 0.0;     // [rad] commanded pitch angle
  double yaw_rate = 0.0;  // [rad/s] commanded yaw rate about Z_G (positive = counter-clockwise)
};

// The vehicle state estimate the controller acts on (from the estimator's fusion).
// p/v/attitude are those of the body frame B (origin at the centre of mass) in G; the estimate
// holds at time t (the capture time of the latest camera frame if the fusion does not
// propagate, or "now" if it does). roll/pitch are 0 when unknown (VBHEA convention, thesis
// 3.3.2); they are used only to project the reference point into the image.
struct PoseEstimate {
  bool valid = false;                                   // false: nothing below may be used
  double t = -std::numeric_limits<double>::infinity();  // [s] time the estimate refers to
  Vec3 p_G_B = Vec3::Zero();                            // [m] centre of mass in G
  bool has_velocity = false;                            // v_G_B is meaningful
  Vec3 v_G_B = Vec3::Zero();                            // [m/s] velocity of the CM in G
  double roll = 0.0;                                    // [rad]
  double pitch = 0.0;                                   // [rad]
  double yaw = 0.0;                                     // [rad]
};

}  // namespace quadland::controller
