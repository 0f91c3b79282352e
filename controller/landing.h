// Landing state machine (thesis 3.4.3, Fig. 3.11) with board-loss failsafes (beyond the thesis,
// after PX4 `precland` and ArduPilot `AC_PrecLand` PLND_STRICT / PLND_RET_MAX).
//
// Frames: G has its origin at the board's reference point on the board's top surface, Z_G up
// (SPEC §2), so the landing surface is the plane Z_G = 0. The pose estimate is that of the
// centre of mass (CM); the rotor cut-off rule uses the landing gear height
//     h_gear = Z_CM - gear_below_cm,   gear_below_cm = -p_B_C.z + gear_below_camera
// (camera below the CM, gear 8 cm below the camera, thesis 3.5.1), i.e. the height of the
// lowest point of the level vehicle above the surface.
//
// States and transitions (guards in brackets; every state records its entry time):
//   kAcquire ──[board seen: valid pose and a detection younger than lost_timeout]──► kAlign
//   kAcquire ──[acquire_timeout without the board]──► last resort
//   kAlign   ──[mode land and conditions (a)-(d) + yaw hold for align_time]──► kDescend
//              (in kAlign the heading is held until (b) holds: yawing with the board near the
//              image edge would swing it out of view)
//   kDescend : Z_d -= z_step when (a)-(d) + yaw hold, at most once per step_period (Fig. 3.11)
//              and at most at h_gear / descent_time_constant on average
//              (the mean descent rate, low-passed over 2 step_period, is fed forward as the
//              set point's velocity, HoverTarget::v_G_d, so the D term does not brake it)
//   kDescend ──[h_gear <= final_height]──► kFinalDescent   (Z_d := current Z)
//   kFinalDescent : Z_d ramps down at final_descent_speed while the horizontal error is
//                   <= final_max_xy_error, the horizontal speed <= final_max_xy_speed and (d)
//                   holds (what the vehicle does at the cut is where it lands)
//   A moving board (inputs has_board_motion): its acceleration is fed forward to every
//   position hold (HoverTarget::a_G_d), and a cut also needs the predicted contact speed
//   relative to the deck within cut_max_contact_speed (timed on the heave).
//   Cut rule (the 5 cm fall keeps the horizontal position: cutting while off centre or
//   drifting is what puts the vehicle off the point, or with a foot over the pad's edge, where
//   it tips over; below cut_height Z_d holds until a cut or kRealign; over a moving board at
//   the height where the vehicle first is below it). "Footprint on pad": the
//   four feet, at the predicted touchdown point p_td = p_xy + v_xy sqrt(2 h_gear / g) and the
//   current heading, lie inside the pad shrunk by foot_radius + pad_margin (always true
//   without a pad). With below = time spent below cut_height in this attempt:
//   kFinalDescent ──[h_gear <= cut_height, the horizontal guard holds and footprint on pad]──►
//                    kMotorsOff   ("rotors cut at cut_height")
//   kFinalDescent ──[below >= final_cut_wait, |p_td - target| <= cut_max_xy_error and
//                    footprint on pad]──► kMotorsOff   ("rotors cut: predicted touchdown ...")
//   kFinalDescent ──[below >= final_cut_wait + final_relaxed_wait without a cut,
//                    final_retries_used < max_final_retries]──► kRealign (final_retries_used++)
//   kFinalDescent ──[the same, retries exhausted]──► last resort, holding the target point
//                   (no blind cut on a timer: in gusts that cut ~5 cm off centre and tipped
//                   the vehicle over the dock's edge, 16 cm from the reference point)
//   kRealign : Z_d := Z + z_step (back up a step), the position loop re-centres on the target
//   kRealign ──[h_gear > cut_height and the horizontal guard holds, or realign_timeout]──►
//               kFinalDescent   (Z_d := current Z, a new attempt with its own wait)
//   kRealign ──[board lost]──► kHoldLost (resumes kRealign; never a blind cut off centre)
//   kAlign/kDescend/kFinalDescent/kRealign ──[board lost]──► kHoldLost, except
//   kDescend/kFinalDescent ──[board lost, last h_gear <= blind_cut_height and the footprint at
//                             the last usable pose (a moving board: the pose at the latest
//                             detection) on the pad]──► kMotorsOff
//   kHoldLost : holds position at Z_d := max(Z_d, Z) with a usable pose, else flies blind
//   kHoldLost ──[board seen again]──► the state it came from (Z_d kept, no entry actions)
//   kHoldLost ──[hold_timeout, retries_used < max_retries]──► kClimbSearch (retries_used++)
//   kHoldLost ──[hold_timeout, retries exhausted]──► last resort
//   kClimbSearch ──[board seen]──► kAlign (Z_d := current height: a new attempt)
//   kClimbSearch ──[search_timeout]──► last resort
//   last resort = kLandInPlace (last_resort: land) or kAbortHover (last_resort: hover)
//   kLandInPlace : no heading demand; holds the horizontal position of the last step with the
//                  board visible (the last vision-confirmed point; the dead-reckoned position
//                  at entry has drifted by then, ~8 cm in 2 s of kHoldLost), else the entry
//                  point; Z_d ramps down at land_speed (usable pose) or blind descent at
//                  land_speed. Once the board was seen again (a detection since entry; the
//                  propagated pose is then re-anchored), the ramp pauses
//                  (at most final_cut_wait in all) while the horizontal error to that point is
//                  above 2 final_max_xy_error: a cut while displaced can leave the gear over
//                  the dock's edge. (kAbortHover holds the same horizontal point.)
//   kLandInPlace ──[h_gear <= cut_height and footprint on pad (with a usable pose; below
//                   cut_height Z_d holds until then) or touchdown_detected]──►
//                   kMotorsOff   (no cut on a timer: blind, the height is unknown, so the
//                   vehicle coasts down at land_speed until the land detector fires)
//   any airborne state ──[touchdown_detected]──► kMotorsOff
//   kAbortHover, kMotorsOff: final (kAbortHover hovers until the caller stops the flight).
// "Board lost" = no usable pose, or the latest detection older than lost_timeout. A usable pose
// is valid, finite, no older than max_pose_age, and no more than max_dead_reckoning after the
// latest detection (an IMU-propagated pose is trusted that long; after it, flight is blind).
//
// Descent conditions (thesis 3.4.3), evaluated every step:
//  (a) stable: the command variability, Eq. 3.10 applied twice: m = LPF(c; mean_tau) is the
//      slow mean of c = (roll, pitch) command, variability = LPF(|c - m|; variability_tau)
//      [rad]; stable iff variability <= max_variability. (The thesis' "low-pass filtered
//      variability of the roll/pitch command"; the deviation from a slow mean keeps a constant
//      trim, e.g. against the autopilot's pitch drift or wind, from counting as unstable.)
//      Each LPF is y += alpha (x - y), alpha = 1 - exp(-dt / tau) (Eq. 3.10 with alpha from a
//      time constant, so it does not depend on the control rate).
//  (b) centred: the reference point's pixel lies in the central rectangle of the image, of
//      center_region_fraction of the width and height, centred on ((W-1)/2, (H-1)/2). The pixel
//      is the input's ref_pixel when given, else the projection (Eq. 2.31, pinhole, no
//      distortion) of G's origin through the pose estimate (roll, pitch, yaw) and the camera
//      mount (VehicleGeometry::camera, T_B_C).
//  (c) image slow: Eq. 3.11, v = |u_i - u_{i-1}| / (t_i - t_{i-1}) over consecutive detections
//      (gaps > max_frame_gap restart it), applied to the pixel track low-passed with
//      image_speed_tau (so per-frame attitude jitter does not count as motion), the result
//      low-passed again with image_speed_tau; slow iff
//      v <= max_image_speed [px/s]. Unknown (fewer than two frames) counts as not slow.
//  (d) height: Z <= Z_d + z_thresh (thesis: "will not get lower while the quadcopter is above
//      Z_d + Z_thresh").
//  (+) yaw (beyond the thesis): |wrap(yaw_d - yaw)| <= max_yaw_error.
//
// Flying without a usable pose (kAcquire, kHoldLost, kClimbSearch, kLandInPlace) uses
// HoverController::Blind: attitude = learnt trim, thrust = learnt hover thrust plus an
// open-loop vertical acceleration profile (climb in kAcquire and kClimbSearch: a trapezoidal
// speed profile, +a up to climb_speed, coast, -a to rest after `climb` metres, a =
// search_climb_accel (a triangle, +a then -a over sqrt(climb/a) each, when the climb is too
// short to reach climb_speed); land: -a until land_speed, then coast at constant speed).
// kAcquire therefore climbs until the board is seen, at most acquire_climb (its own profile,
// acquire_climb_accel / acquire_climb_speed): from a low start the 45 deg field of view may not
// reach the board (SPEC sweep: up to 0.5 m off at 1 m). Once the board has not been seen for
// lost_timeout, kAcquire also yaws at acquire_yaw_rate: the rotating image sweeps the disc of
// its half-diagonal (27 deg off the axis instead of 17 deg over the short side), and the
// autopilot's body-fixed attitude drift, which no sensor of the blind vehicle observes (the
// accelerometer measures specific force in B, blind to a tilt; the fusion's horizontal
// velocity is the integral of g times that unknown tilt error), then turns with the body
// instead of accelerating the vehicle one way (seen: 0.1 m/s^2, 0.65 m off after 4 s of
// climbing, the board at the image edge all the way up).
//
// Blind flight with a propagated velocity (beyond the thesis). Once the pose is no longer usable
// the blind states close a vertical-velocity loop (HoverController::BlindVertical) instead of
// flying the open-loop profile on the learnt trim:
//   kHoldLost, kAbortHover: v_z_d = 0;
//   kAcquire, kClimbSearch: v_z_d = the speed of the trapezoidal climb profile above, whose
//     acceleration is fed forward;
//   kLandInPlace: v_z_d = -land_speed (blind_land_speed on the autopilot's climb), and while the
//     measured v_z > -v_z_d the vertical acceleration is capped at trim_a_z - blind_land_margin:
//     the thrust stays below the learnt hover thrust until the measurement says the vehicle
//     descends, so a biased trim (seen: +0.11 m/s^2, a climb to 71 m) or a biased velocity
//     cannot hold it up or make it climb.
// The loop's measurement (BaroVertical): the fusion's IMU-propagated velocity (VelocityUsable),
// smooth and right for a while after vision is gone; without a fusion, and for the rest of the
// phase once that velocity and the autopilot's baro-aided climb rate disagree by more than
// max_blind_climb_disagreement, the climb rate (and altitude, for a climb of a given height):
// a propagated velocity can be wrong without bound (seen: an accelerometer spike taught the
// fusion a bias and the blind vehicle climbed at 1.2 m/s believing it descended); the baro's
// error does not grow. Open loop only when neither is there. The horizontal channel stays open
// loop (trim and brake): its propagated velocity drifts with g times the attitude error. With the
// autopilot's GNSS-aided velocity (LandingInputs::has_navigation_A, measured, not propagated) it
// also holds the horizontal velocity of the blind start (blind_velocity_hold_gain): over a
// moving dock the trim's drift and the dock running on carried the blind vehicle out of view.
// Over a still board (LandingInputs::board_still_A) it flies back over the landing target where
// the board was last seen, by the GNSS position (blind_position_hold_gain; before the first
// sight, it holds where blind flight began): in gusts the trim alone carried a vehicle that lost
// the board at 0.3 m off the dock, and the climb-search never saw it again. The GNSS position's
// absolute error (~1 m) cancels; what is left is its drift since the last sight (about
// vel_sigma per second).
//
// Pure: Step(t, dt, inputs) has no clock, no files, no allocation; same inputs => same outputs.
#pragma once

#include <limits>
#include <optional>

#include "common/camera_model.h"
#include "common/config.h"
#include "common/schema.h"
#include "controller/hover.h"
#include "controller/types.h"

namespace quadland::controller {

enum class LandingState {
  kAcquire,       // waiting for the first sight of the board (blind climb of acquire_climb)
  kAlign,         // hover above the target at the initial Z_d until conditions hold
  kDescend,       // thesis 3.4.3: step Z_d down while the conditions hold
  kFinalDescent,  // last centimetres: slow ramp, cut at cut_height
  kRealign,       // final descent timed out off the point: back up z_step, re-centre, retry
  kHoldLost,      // board lost: hold position / attitude, wait hold_timeout
  kClimbSearch,   // climb search_climb and wait up to search_timeout for the board
  kLandInPlace,   // last resort "land": descend where we are, cut on touchdown
  kAbortHover,    // last resort "hover": hold, never descend (final)
  kMotorsOff,     // rotors cut (final)
};
const char* ToString(LandingState s);

enum class Mode { kLand, kHover };        // kHover: thesis Case 1, never leaves kAlign
enum class LastResort { kLand, kHover };  // PLND_STRICT 0 (land) / 2 (hover)

// The landing state machine's tuning: the scene's and the flight file's `controller.landing`.
struct LandingTuning {
  Mode mode = Mode::kLand;
  double target_x = 0.0;      // [m] hover/landing point in G
  double target_y = 0.0;      // [m]
  double target_yaw = 0.0;    // [rad] desired heading
  double hover_height = 0.0;  // [m] CM height Z_d at acquisition; 0 = the current height
  double min_height = 0.3;    // [m] lower clamp of the initial Z_d
  double max_height = 3.0;    // [m] upper clamp of Z_d (also of the search climb)
  // Descent (thesis 3.4.3).
  double z_step = 0.05;      // [m] Z_step
  double step_period = 0.2;  // [s] at most one Z_step per period
  // [s] near the surface the step rate is also limited to a descent speed of
  // h_gear / descent_time_constant (but not below final_descent_speed), so the vehicle arrives
  // at final_height slowly enough to stop.
  double descent_time_constant = 2.0;
  double z_thresh = 0.12;               // [m] Z_thresh
  double mean_tau = 2.0;                // [s] slow mean of the roll/pitch command
  double variability_tau = 0.5;         // [s] Eq. 3.10 on |c - mean|
  double max_variability = 0.03;        // [rad] threshold of (a)
  double center_region_fraction = 0.5;  // (b): central region, fraction of W and H
  double max_image_speed = 80.0;        // [px/s] threshold of (c)
  double image_speed_tau = 0.2;         // [s] LPF of Eq. 3.11
  double max_frame_gap = 0.25;          // [s] (c) restarts across longer gaps
  double max_yaw_error = 0.1;           // [rad] (+)
  double align_time = 1.0;              // [s] conditions held before leaving kAlign
  // Final descent and rotor cut-off.
  double final_height = 0.15;        // [m] h_gear entering kFinalDescent
  double final_descent_speed = 0.1;  // [m/s] Z_d ramp
  double final_max_xy_error = 0.01;  // [m] ramp/cut pause above this horizontal error
  double final_max_xy_speed = 0.03;  // [m/s] ramp/cut pause above this horizontal speed
  double final_cut_wait = 3.0;       // [s] below cut_height the cut waits for the guard so long
  // After final_cut_wait the cut is taken once the predicted touchdown point (see "Cut rule") is
  // within cut_max_xy_error of the target and the footprint there is on the pad; that relaxed
  // rule is tried for final_relaxed_wait, then kRealign. [m]
  double cut_max_xy_error = 0.03;
  // [m/s] with the board's motion known (a moving dock): a cut also needs the predicted contact
  // speed relative to the deck, sqrt(v_z^2 + 2 (g + a_deck_z) h_gear) from the relative
  // vertical velocity v_z and the deck's heave acceleration, to be at most this: the cut waits
  // for the part of the heave that does not slam the deck into the falling vehicle.
  double cut_max_contact_speed = 1.0;
  double final_relaxed_wait = 1.0;  // [s]
  int max_final_retries = 3;        // kRealign -> kFinalDescent attempts
  double realign_timeout = 3.0;     // [s] longest kRealign
  double pad_margin = 0.01;         // [m] feet at least this inside the pad's edges
  double cut_height = 0.05;         // [m] h_gear at which the rotors are cut
  double blind_cut_height = 0.10;   // [m] board lost below this h_gear: cut
  // Failsafes.
  double lost_timeout = 0.5;  // [s] detection age meaning "board lost"
  double max_pose_age = 0.4;  // [s] older estimates are not used
  // [s] a pose is used for at most this long after the latest detection (the dead reckoning
  // of an IMU-propagating fusion drifts)
  double max_dead_reckoning = 3.0;
  // [s] board never seen => last resort: long enough for the acquire climb and a turn
  // of the view, short because blind flight drifts with the autopilot's unobserved attitude
  // error (~0.5 g b t^2).
  double acquire_timeout = 6.0;
  // [m] longest blind climb in kAcquire (it stops when the board is seen): from 1 m up, 0.5 m
  // off in X and Y and any yaw, a marker is in view by ~2.4 m.
  double acquire_climb = 1.5;
  // Blind climb profile of kAcquire (acceleration, top speed): faster than kClimbSearch's, so
  // that the view widens faster than the unobserved drift carries the vehicle away.
  double acquire_climb_accel = 1.0;  // [m/s^2]
  double acquire_climb_speed = 1.0;  // [m/s]
  // [rad/s] yaw rate of the blind kAcquire once the board has not been seen for lost_timeout:
  // the rotating image rectangle sweeps the disc of its half-diagonal, and a body-fixed
  // attitude drift (the autopilot's) averages out instead of accelerating one way; 0 = off.
  double acquire_yaw_rate = 0.5;
  double hold_timeout = 2.0;        // [s] kHoldLost duration (PX4 PLD_BTOUT)
  double search_climb = 0.5;        // [m] climb of kClimbSearch
  double search_climb_accel = 0.5;  // [m/s^2] open-loop climb profile
  double climb_speed = 0.5;         // [m/s] top speed of the open-loop climbs
  double search_timeout = 8.0;      // [s] kClimbSearch duration (PX4 PLD_SRCH_TOUT)
  int max_retries = 3;              // climb-and-search attempts (PLND_RET_MAX)
  LastResort last_resort = LastResort::kLand;
  double land_speed = 0.3;  // [m/s] kLandInPlace descent speed
  // [m/s] kLandInPlace descent speed when the board was never seen, on the autopilot's climb
  // rate (turning at acquire_yaw_rate)
  double blind_land_speed = 0.5;
  double land_accel = 0.5;  // [m/s^2] blind descent profile
  // [m/s^2] blind kLandInPlace on a propagated velocity: while that velocity is slower than
  // land_speed downward, a_z <= trim - blind_land_margin (see "Blind flight" above)
  double blind_land_margin = 0.2;
  // [1/s] blind flight with the autopilot's altitude (LandingInputs::has_altitude): the climbs
  // and holds track an altitude, v_z_d = clamp(gain (alt_target - alt), +-climb speed), on its
  // climb rate
  double blind_altitude_gain = 1.0;
  // [m] a blind excursion, dead-reckoned from where the board was last seen, beyond which the
  // search gives up for the last resort. Before the board was ever seen there is no
  // position to reckon from: acquire_timeout bounds that flight (measured: 2.3 m in a 3 m/s wind
  // with gusts, tests/sim/failsafe_test.cpp).
  double max_blind_excursion = 3.0;
  // [m/s] blind flight's propagated climb rate this far from the baro's is not trusted (10 sigma
  // of the autopilot's climb noise).
  double max_blind_climb_disagreement = 0.5;
  // [1/s] blind flight over a moving board with the autopilot's GNSS-aided velocity
  // (LandingInputs::has_navigation_A): tilt [rad] = gain / g times the change of the horizontal
  // velocity since the blind start, so the vehicle keeps flying as it did (along with a moving
  // dock) instead of drifting on the trim; 0 = off.
  double blind_velocity_hold_gain = 1.0;
  // [1/s^2] blind flight over a still board (LandingInputs::board_still_A): acceleration [m/s^2]
  // per metre from the landing target where it was last seen, by the GNSS position in A (else
  // from where blind flight began), critically damped (2 sqrt(gain) [1/s] on the velocity);
  // 0 = off. 1: a 0.1 m/s^2 gust holds it 0.1 m off.
  double blind_position_hold_gain = 1.0;
};

// The vehicle as the controller sees it: the camera mount T_B_C (the one the renderer and the
// estimator use) and the landing gear, four feet at (+-gear_spread, +-gear_spread) in B of
// sphere radius foot_radius, their bottom gear_below_camera below the camera (simulator: the
// vehicle asset; the flight file: its `vehicle` section).
struct VehicleGeometry {
  CameraMount camera = DownwardMount(Vec3(0.0, 0.0, -0.05));
  double gear_below_camera = 0.08;  // [m] gear bottom below the camera
  double gear_spread = 0.12;        // [m]
  double foot_radius = 0.01;        // [m]
  // [m] the gear's bottom below the CM, h_gear = Z_CM - gear_below_cm().
  double gear_below_cm() const { return -camera.p_B_C.z() + gear_below_camera; }
};

// The landing pad (the dock's top face), a rectangle [min_G, max_G] in G's X-Y plane, for the
// footprint check of the cut rule; present = false: the check is skipped (simulator: the dock;
// the flight file: its `pad` section).
struct PadGeometry {
  bool present = false;
  Eigen::Vector2d min_G = Eigen::Vector2d::Zero();  // [m]
  Eigen::Vector2d max_G = Eigen::Vector2d::Zero();  // [m]
};
// The pad [min_G, max_G].
PadGeometry Pad(const Eigen::Vector2d& min_G, const Eigen::Vector2d& max_G);

// Everything the landing controller is configured with. The camera is the calibration the
// flight code is given; condition (b) uses its pinhole (no distortion).
struct LandingParams {
  LandingTuning tuning;
  VehicleGeometry vehicle;
  PadGeometry pad;
  CameraModel camera;
};

// The keys of section `controller.landing` with their units, ranges and rules (landing.cpp).
const config::Schema<LandingTuning>& LandingTuningSchema();
// The keys of the flight file's `vehicle` and `pad` sections.
const config::Schema<VehicleGeometry>& VehicleGeometrySchema();
const config::Schema<PadGeometry>& PadGeometrySchema();
// The rules that tie the parts together ("" when they hold): the gear below the CM and less
// than min_height below it; the target inside the pad.
std::string GearRule(const LandingTuning& tuning, const VehicleGeometry& vehicle);
std::string PadRule(const LandingTuning& tuning, const PadGeometry& pad);
// Throws std::invalid_argument when a value is out of its range or a rule is broken (the
// camera: size and intrinsics as the calibration reader accepts them).
void ValidateLandingParams(const LandingParams& p);

// Condition (b)'s pixel of the reference point (G's origin) for a pose estimate: Eq. 2.31, the
// camera's pinhole without distortion, through the mount. False behind the camera.
bool ProjectReferencePoint(const PoseEstimate& pose, const CameraMount& mount,
                           const CameraModel& camera, Eigen::Vector2d* px);
// Absent keys keep the defaults. Calls Finish().
LandingTuning ParseLandingTuning(config::Map& m);

struct LandingInputs {
  PoseEstimate pose;
  // Capture time [s] of the latest camera frame in which the board was detected; -inf = never.
  double t_detection = -std::numeric_limits<double>::infinity();
  // Pixel [px] of the reference point in that frame, when the estimator provides it.
  bool has_ref_pixel = false;
  Eigen::Vector2d ref_pixel = Eigen::Vector2d::Zero();
  // Land detector (contact with the surface), when available.
  bool touchdown_detected = false;
  // The board's own motion, when estimated (a moving dock; flight/flight_stack.h OnNavigation):
  // the moving-dock rules apply, and its acceleration [m/s^2, G's axes] is fed forward.
  bool has_board_motion = false;
  Vec3 board_accel_G = Vec3::Zero();
  // The autopilot's vertical estimate (barometer): altitude on an unknown datum [m, up] and
  // climb rate [m/s, up], when fresh. Blind flight closes its vertical loops on it.
  bool has_altitude = false;
  double altitude = 0.0;
  double climb_rate = 0.0;
  // The autopilot's GNSS-aided horizontal position [m] and velocity [m/s] in its local frame A
  // (X north, Y west; attitude_yaw is the heading in A), when fresh (flight/flight_stack.h
  // OnNavigation).
  bool has_navigation_A = false;
  Eigen::Vector2d p_A_B = Eigen::Vector2d::Zero();
  Eigen::Vector2d v_A_B = Eigen::Vector2d::Zero();
  // The board stands still in A: blind flight flies back over the landing target where it was
  // last seen, rather than holding the velocity of the blind start.
  bool board_still_A = false;
  // The attitude the autopilot holds [rad] (roll, pitch) and its heading [rad] (its own
  // reference): the blind trim at the start, and the heading blind flight keeps its tilt in.
  bool has_attitude = false;
  double attitude_roll = 0.0, attitude_pitch = 0.0, attitude_yaw = 0.0;
};

struct DescentConditions {
  bool stable = false;       // (a)
  bool centered = false;     // (b)
  bool image_slow = false;   // (c)
  bool height_ok = false;    // (d)
  bool yaw_ok = false;       // (+)
  double variability = 0.0;  // [rad]
  bool has_pixel = false;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // [px] reference point, latest frame
  double image_speed = std::numeric_limits<double>::infinity();  // [px/s] filtered Eq. 3.11
  bool All() const { return stable && centered && image_slow && height_ok && yaw_ok; }
};

struct LandingOutputs {
  Trpy trpy;              // command for the autopilot (zero thrust when motors are off)
  bool motors_on = true;  // false: rotors cut (kMotorsOff)
  LandingState state = LandingState::kAcquire;
  const char* reason = "";     // why the current state was entered (static string)
  bool state_changed = false;  // a transition happened during this step
  double state_entry_t = 0.0;  // [s]
  HoverTarget target;          // set point in use (p_G_d.z = Z_d)
  double gear_height = std::numeric_limits<double>::quiet_NaN();  // [m] h_gear estimate
  bool board_visible = false;
  int retries_used = 0;
  int final_retries_used = 0;  // kRealign entries so far
  DescentConditions conditions;
  bool final = false;  // kMotorsOff or kAbortHover
};

class LandingController {
 public:
  // Throws std::invalid_argument for invalid parameters.
  LandingController(const HoverParams& hover, const LandingParams& landing);

  // One control step at time t [s] with step dt [s] (> 0). Non-finite t or dt <= 0 repeat the
  // previous outputs without changing the state.
  LandingOutputs Step(double t, double dt, const LandingInputs& in);

  LandingState state() const { return state_; }
  double state_entry_time() const { return state_entry_t_; }
  const LandingParams& params() const { return params_; }
  const HoverController& hover() const { return hover_; }

 private:
  // One function per state; each returns after producing the command or after a transition
  // (the new state's function then runs in the same step).
  void StepAcquire(double t, double dt, const LandingInputs& in);
  void StepAlign(double t, double dt, const LandingInputs& in);
  void StepDescend(double t, double dt, const LandingInputs& in);
  void StepFinalDescent(double t, double dt, const LandingInputs& in);
  void StepRealign(double t, double dt, const LandingInputs& in);
  void StepHoldLost(double t, double dt, const LandingInputs& in);
  void StepClimbSearch(double t, double dt, const LandingInputs& in);
  void StepLandInPlace(double t, double dt, const LandingInputs& in);
  void StepAbortHover(double t, double dt, const LandingInputs& in);
  void StepMotorsOff(double t, double dt, const LandingInputs& in);

  // Enters `next` at t; run_entry = false resumes a state without its entry actions.
  void Transition(LandingState next, double t, const char* reason, const LandingInputs& in,
                  bool run_entry = true);
  void EnterLastResort(double t, const char* reason, const LandingInputs& in);
  // Handles a board loss in a vision-guided state; true if it transitioned.
  bool HandleLoss(double t, const LandingInputs& in);
  void UpdatePerception(double t, double dt, const LandingInputs& in);
  bool PoseUsable(double t, const LandingInputs& in) const;
  bool BoardVisible(double t, const LandingInputs& in) const;
  // CM position brought forward to t with the velocity in use (as the hover controller does).
  Vec3 PositionNow(double t, const PoseEstimate& pose) const;
  double GearHeight(double z_cm) const { return z_cm - params_.vehicle.gear_below_cm(); }
  bool ProjectReference(const PoseEstimate& pose, Eigen::Vector2d* px) const;
  double ClampZd(double z) const;
  // Cut rule helpers (kFinalDescent): where the CM lands after a cut now (p_xy + v_xy t_fall,
  // t_fall = sqrt(2 h_gear / g)), and whether the four feet there (at heading yaw) are on the pad
  // with pad_margin (true without a pad).
  Eigen::Vector2d PredictedTouchdown(const Vec3& p, const Vec3& v) const;
  // Horizontal guard of the final descent: error to the target <= final_max_xy_error and
  // horizontal speed <= final_max_xy_speed (pose usable).
  bool HorizontalGuard(double t, const LandingInputs& in) const;
  Vec3 VelocityNow(const LandingInputs& in) const;  // the pose's velocity, else the hover's
  bool FootprintOnPad(const Eigen::Vector2d& p_xy, double yaw) const;
  // The cut's predicted contact speed relative to the deck within cut_max_contact_speed (always
  // true without the board's motion).
  bool ContactSoft(const LandingInputs& in) const;
  void Lower(double dz);               // Z_d -= dz (clamped), recorded for the feed-forward
  HoverTarget Target(double z) const;  // (target_x, target_y, z), target_yaw
  // Open-loop climb acceleration [m/s^2] tau [s] into a blind climb of `climb` [m] with
  // acceleration a [m/s^2] and top speed v_max [m/s].
  static double ClimbProfile(double tau, double climb, double a, double v_max);
  // Speed [m/s] of that profile (its integral from 0 to tau).
  static double ClimbSpeed(double tau, double climb, double a, double v_max);
  // A fresh, finite velocity for blind flight (see "Blind flight with a propagated velocity").
  bool VelocityUsable(double t, const LandingInputs& in) const;
  // Whether blind flight's vertical reference is the autopilot's altitude and climb (see
  // "Blind flight with a propagated velocity").
  bool BaroVertical(double t, const LandingInputs& in);
  // Blind command: with the autopilot's altitude, a climb of `climb` [m] above the altitude at
  // the start of this blind phase at up to v_max [m/s] (climb 0: a stop on its climb rate);
  // else a vertical-velocity loop when
  // VelocityUsable, else open loop (v_z_d, a_z_ff: the open-loop profile's speed and
  // acceleration). Its tilt is kept in the heading the blind phase started in.
  Trpy BlindStep(double t, const LandingInputs& in, double climb, double v_max, double v_z_d,
                 double a_z_ff);
  // Keeps a blind tilt command fixed in the frame of the heading at the start of the blind
  // phase while the vehicle turns (the trim cancels a wind fixed in G); with the GNSS velocity,
  // adds the tilt that holds the velocity of the blind start.
  void HoldBlindHeading(const LandingInputs& in, Trpy* cmd);
  // The dead-reckoned distance [m] from where the board was last seen (0 without a pose).
  double BlindExcursion(double t, const LandingInputs& in) const;

  HoverParams hover_params_;
  LandingParams params_;
  HoverController hover_;

  bool started_ = false;
  LandingState state_ = LandingState::kAcquire;
  LandingState resume_state_ = LandingState::kAlign;  // kHoldLost returns here
  double state_entry_t_ = 0.0;
  const char* reason_ = "start";
  bool changed_ = false;

  double z_d_ = 0.0;                   // [m] CM height set point
  double lowered_ = 0.0;               // [m] Z_d lowered during this step
  double z_d_rate_ = 0.0;              // [m/s] low-passed rate of the descent (feed-forward)
  Vec3 board_accel_G_ = Vec3::Zero();  // [m/s^2] the board's, fed forward (0: not known)
  Vec3 hold_p_G_ = Vec3::Zero();       // [m] where kLandInPlace / kAbortHover hold
  double climb_target_z_ = 0.0;        // [m]
  double last_step_t_ = -std::numeric_limits<double>::infinity();
  double below_cut_since_ = std::numeric_limits<double>::quiet_NaN();  // [s] kFinalDescent
  int final_retries_used_ = 0;
  double conditions_since_ = std::numeric_limits<double>::quiet_NaN();
  double last_gear_height_ = std::numeric_limits<double>::quiet_NaN();
  Vec3 last_p_G_ = Vec3::Zero();  // [m] last usable CM position (brought to its step's t)
  Vec3 last_v_G_ = Vec3::Zero();  // [m/s] velocity with it
  double last_yaw_ = 0.0;         // [rad] heading with it
  bool have_last_p_ = false;
  Vec3 seen_p_G_ = Vec3::Zero();  // [m] CM position at the last step with the board visible
  bool have_seen_p_ = false;
  Vec3 detected_p_G_ = Vec3::Zero();  // [m] CM position at the step of the latest detection
  Vec3 detected_v_G_ = Vec3::Zero();  // [m/s] velocity with it
  bool have_detected_p_ = false;
  double land_pause_since_ = std::numeric_limits<double>::quiet_NaN();  // [s] kLandInPlace
  double blind_climb_ = 0.0;  // [m] open-loop climb still to do in kClimbSearch
  double blind_since_ = 0.0;  // [s] start of the blind part of kClimbSearch / kLandInPlace
  int retries_used_ = 0;
  double blind_alt_ref_ = std::numeric_limits<double>::quiet_NaN();  // [m] altitude, blind start
  bool blind_baro_ = false;  // this phase's propagated velocity disagreed with the baro
  double blind_yaw0_ = std::numeric_limits<double>::quiet_NaN();  // [rad] heading, blind start
  std::optional<Eigen::Vector2d> blind_v0_A_;  // [m/s] GNSS velocity in A, blind start
  std::optional<Eigen::Vector2d> blind_p0_A_;  // [m] GNSS position in A, blind start
  // [m] the landing target in A by the GNSS position at the last step with the board visible
  std::optional<Eigen::Vector2d> seen_target_A_;
  bool blind_step_ = false;  // this step's command was a blind one

  // Perception filters.
  Eigen::Vector2d cmd_mean_ = Eigen::Vector2d::Zero();
  double variability_ = 0.0;
  double last_frame_t_ = -std::numeric_limits<double>::infinity();
  bool have_frame_ = false;
  Eigen::Vector2d last_pixel_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d pixel_f_ = Eigen::Vector2d::Zero();  // [px] low-passed pixel track (c)
  bool have_speed_ = false;
  double image_speed_ = std::numeric_limits<double>::infinity();
  DescentConditions cond_;

  Trpy cmd_;
  LandingOutputs out_;
};

}  // namespace quadland::controller
