// Between quadland's frames (SPEC §2: G = X north of the board, Y west, Z up; B = FLU) and
// MAVLink's aeronautical frames (local NED, body FRD).
//
// Both pairs differ by the same half turn about X: F = diag(1, -1, -1) maps NWU <-> NED and
// FLU <-> FRD, so R_NED_FRD = F R_G_B F. Conjugating the Z-Y-X Euler factors by F keeps the
// rotation about X and reverses those about Y and Z:
//   roll_NED = roll,  pitch_NED = -pitch,  yaw_NED = -yaw,  and body rates p, -q, -r.
// (Positive quadland pitch tilts thrust toward +X, nose down; positive MAVLink pitch is nose
// up.) The autopilot's yaw is relative to geographic north and quadland's to the board's
// printed top, an unknown offset apart: only roll and pitch (gravity-referenced) are shared.
#pragma once

#include <array>
#include <cmath>

#include "common/geometry.h"

namespace quadland::onboard {

// Euler angles (roll, pitch, yaw) of the same attitude in the other convention; the map is its
// own inverse.
inline Euler SwapNedNwu(const Euler& e) { return Euler{e.roll, -e.pitch, -e.yaw}; }

// A vector in body FRD as body FLU (and back): (x, -y, -z).
inline Vec3 FrdToFlu(const Vec3& v) { return Vec3(v.x(), -v.y(), -v.z()); }

// Quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll), angles in MAVLink's convention:
// SET_ATTITUDE_TARGET.q, the rotation from local NED to body FRD as MAVLink words it (the
// body's attitude in NED).
inline std::array<float, 4> QuaternionFromEulerNed(double roll, double pitch, double yaw) {
  const Quat q(RotationFromEuler(Euler{roll, pitch, yaw}));
  return {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
          static_cast<float>(q.z())};
}

// The Euler angles (MAVLink convention) of such a quaternion, normalised first.
inline Euler EulerNedFromQuaternion(const std::array<float, 4>& q) {
  const Quat r = Quat(q[0], q[1], q[2], q[3]).normalized();
  return EulerFromRotation(r.toRotationMatrix());
}

// Roll and pitch (MAVLink convention, yaw 0) from an accelerometer's specific force in body
// FRD [m/s^2], valid when the vehicle is not accelerating: at rest f = R^T (0, 0, -g), so
// f = g (sin(pitch), -cos(pitch) sin(roll), -cos(pitch) cos(roll)).
inline Euler TiltFromSpecificForceFrd(const Vec3& f) {
  Euler e;
  e.roll = std::atan2(-f.y(), -f.z());
  e.pitch = std::atan2(f.x(), std::hypot(f.y(), f.z()));
  return e;
}

}  // namespace quadland::onboard
