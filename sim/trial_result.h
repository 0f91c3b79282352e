// The outcome and figures of one closed-loop landing trial (issue 5, build item 2), and their
// JSON form: one line of a sweep's `trials.jsonl` (SPEC §7).
//
// Units are SI: metres, radians, seconds, metres per second. Positions are in the ground frame G
// (origin at the board's reference point, Z up; SPEC §2), the touchdown point in the deck frame
// D (D = G for a static dock). Records of earlier versions name that point touchdown_xy_G_m;
// TrialResultFromJson reads them too.
//
// JSON form (one object; keys exactly these, `null` for an absent optional, `error` only when
// non-empty):
//   {"index": 7, "seed": 123..., "outcome": "landed_on_target",
//    "touchdown_error_m": 0.012, "touchdown_xy_D_m": [0.010, -0.007], "yaw_error_rad": 0.03,
//    "time_to_land_s": 18.2, "v_vertical_contact_mps": 0.31, "v_horizontal_contact_mps": 0.04,
//    "max_tilt_rad": 0.12, "frames_used": 240, "sampled": {...}, "error": "..."}
// Numbers are written with the shortest representation that reads back to the same double
// (nlohmann::json), so ToJson(FromJson(line)) reproduces the record bit for bit. Non-finite
// numbers are rejected (JSON has none).
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>

namespace quadland::sim {

// How a trial ended. Exactly one per trial.
enum class Outcome {
  kLandedOnTarget,    // at rest on the dock, touchdown error within the scene's tolerance
  kLandedOffTarget,   // at rest, contact within limits, but touchdown error over tolerance
  kCrash,             // tilt or speed at contact over limits; also a trial that failed to run
                      // (TrialResult::error non-empty)
  kTimeout,           // still flying when the scene's time limit ran out
  kAbortedBoardLost,  // the failsafe gave up after losing the board (its configured last resort)
};

// "landed_on_target", "landed_off_target", "crash", "timeout", "aborted_board_lost".
const char* OutcomeName(Outcome o);
// Inverse of OutcomeName; throws std::invalid_argument for any other word.
Outcome OutcomeFromName(const std::string& name);
// All outcomes in declaration order (for counting tables).
inline constexpr Outcome kAllOutcomes[] = {Outcome::kLandedOnTarget, Outcome::kLandedOffTarget,
                                           Outcome::kCrash, Outcome::kTimeout,
                                           Outcome::kAbortedBoardLost};

struct TrialResult {
  std::uint64_t index = 0;  // trial index in the sweep, 0-based (the sweep engine sets it)
  std::uint64_t seed = 0;   // the trial's seed, TrialSeed(base, index) (the engine sets it)
  Outcome outcome = Outcome::kCrash;

  // Figures that exist only once the vehicle has touched down and come to rest (empty for a
  // timeout, an abort in the air, or a trial that failed to run):
  // horizontal distance from the reference point to the point under the CM at rest [m]
  std::optional<double> touchdown_error_m;
  // that point itself, (x, y) in the deck frame D [m] (the dock's frame at rest, its origin the
  // reference point; D = G for a static dock); its norm is touchdown_error_m
  std::optional<std::array<double, 2>> touchdown_xy_D_m;
  // wrapped yaw at rest minus the desired yaw, in (−π, π] [rad]
  std::optional<double> yaw_error_rad;
  // simulated time from the trial's start to rest [s]
  std::optional<double> time_to_land_s;
  // speed of the CM at first contact: vertical (downward positive) and horizontal [m/s]
  std::optional<double> v_vertical_contact_mps;
  std::optional<double> v_horizontal_contact_mps;

  // Figures of every trial that ran:
  double max_tilt_rad = 0.0;  // largest angle between Z_B and Z_G during the trial [rad]
  // largest horizontal distance of the CM from where it started [m]
  double max_excursion_m = 0.0;
  std::int64_t frames_used = 0;   // camera frames the estimator took a board pose from
  std::int64_t stale_frames = 0;  // frames the flight stack refused as stale (flight_stack.h)
  int camera_clock_steps = 0;     // steps of the camera clock it corrected
  // the autopilot's offboard failsafe took over (no setpoint for trial.offboard_timeout)
  bool autopilot_failsafe = false;

  // The trial's sampled parameters (initial pose, wind, noise levels, ...), free form, as the
  // trial runner drew them from the trial's seed. An object (possibly empty).
  nlohmann::json sampled = nlohmann::json::object();

  // Non-empty when the trial did not run to an outcome of its own: an exception, or the worker
  // process died (see sim/sweep.h). Such a trial has outcome kCrash and no touchdown figures.
  std::string error;
};

// Throws std::invalid_argument naming the field if a number is not finite.
nlohmann::json ToJson(const TrialResult& r);
// Strict: every key above must be present (error optional) with the right type, no other key;
// throws std::invalid_argument naming the key otherwise.
TrialResult TrialResultFromJson(const nlohmann::json& j);

}  // namespace quadland::sim
