#include "sim/trial_result.h"

#include <cmath>
#include <set>

namespace quadland::sim {
namespace {

using nlohmann::json;

constexpr const char* kKeys[] = {"index",
                                 "seed",
                                 "outcome",
                                 "touchdown_error_m",
                                 "touchdown_xy_D_m",
                                 "yaw_error_rad",
                                 "time_to_land_s",
                                 "v_vertical_contact_mps",
                                 "v_horizontal_contact_mps",
                                 "max_tilt_rad",
                                 "max_excursion_m",
                                 "frames_used",
                                 "stale_frames",
                                 "camera_clock_steps",
                                 "autopilot_failsafe",
                                 "sampled",
                                 "error"};

constexpr const char* kLegacyTouchdownKey = "touchdown_xy_G_m";

double Finite(double v, const char* key) {
  if (!std::isfinite(v)) {
    throw std::invalid_argument(std::string("trial result: '") + key + "' is not finite");
  }
  return v;
}

json Opt(const std::optional<double>& v, const char* key) {
  return v ? json(Finite(*v, key)) : json(nullptr);
}

[[noreturn]] void Bad(const std::string& key, const std::string& what) {
  throw std::invalid_argument("trial record: key '" + key + "': " + what);
}

const json& Need(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) Bad(key, "missing");
  return *it;
}

double ReadNumber(const json& v, const char* key) {
  if (!v.is_number()) Bad(key, "not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Bad(key, "not finite");
  return d;
}

std::optional<double> ReadOpt(const json& j, const char* key) {
  const json& v = Need(j, key);
  if (v.is_null()) return std::nullopt;
  return ReadNumber(v, key);
}

std::uint64_t ReadUnsigned(const json& j, const char* key) {
  const json& v = Need(j, key);
  // nlohmann stores non-negative integers as number_unsigned; a negative or fractional value
  // is a different type, so this also rejects those.
  if (!v.is_number_unsigned()) Bad(key, "not a non-negative integer");
  return v.get<std::uint64_t>();
}

}  // namespace

const char* OutcomeName(Outcome o) {
  switch (o) {
    case Outcome::kLandedOnTarget:
      return "landed_on_target";
    case Outcome::kLandedOffTarget:
      return "landed_off_target";
    case Outcome::kCrash:
      return "crash";
    case Outcome::kTimeout:
      return "timeout";
    case Outcome::kAbortedBoardLost:
      return "aborted_board_lost";
  }
  return "?";
}

Outcome OutcomeFromName(const std::string& name) {
  for (Outcome o : kAllOutcomes) {
    if (name == OutcomeName(o)) return o;
  }
  throw std::invalid_argument("unknown outcome '" + name + "'");
}

json ToJson(const TrialResult& r) {
  json j = json::object();
  j["index"] = r.index;
  j["seed"] = r.seed;
  j["outcome"] = OutcomeName(r.outcome);
  j["touchdown_error_m"] = Opt(r.touchdown_error_m, "touchdown_error_m");
  if (r.touchdown_xy_D_m) {
    j["touchdown_xy_D_m"] = json::array({Finite((*r.touchdown_xy_D_m)[0], "touchdown_xy_D_m"),
                                         Finite((*r.touchdown_xy_D_m)[1], "touchdown_xy_D_m")});
  } else {
    j["touchdown_xy_D_m"] = nullptr;
  }
  j["yaw_error_rad"] = Opt(r.yaw_error_rad, "yaw_error_rad");
  j["time_to_land_s"] = Opt(r.time_to_land_s, "time_to_land_s");
  j["v_vertical_contact_mps"] = Opt(r.v_vertical_contact_mps, "v_vertical_contact_mps");
  j["v_horizontal_contact_mps"] = Opt(r.v_horizontal_contact_mps, "v_horizontal_contact_mps");
  j["max_tilt_rad"] = Finite(r.max_tilt_rad, "max_tilt_rad");
  j["max_excursion_m"] = Finite(r.max_excursion_m, "max_excursion_m");
  j["frames_used"] = r.frames_used;
  j["stale_frames"] = r.stale_frames;
  j["camera_clock_steps"] = r.camera_clock_steps;
  j["autopilot_failsafe"] = r.autopilot_failsafe;
  if (!r.sampled.is_object()) {
    throw std::invalid_argument("trial result: 'sampled' must be a JSON object");
  }
  j["sampled"] = r.sampled;
  if (!r.error.empty()) j["error"] = r.error;
  return j;
}

TrialResult TrialResultFromJson(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("trial record: not a JSON object");
  std::set<std::string> known(std::begin(kKeys), std::end(kKeys));
  known.insert(kLegacyTouchdownKey);
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!known.count(it.key())) Bad(it.key(), "unknown key");
  }
  TrialResult r;
  r.index = ReadUnsigned(j, "index");
  r.seed = ReadUnsigned(j, "seed");
  const json& outcome = Need(j, "outcome");
  if (!outcome.is_string()) Bad("outcome", "not a string");
  try {
    r.outcome = OutcomeFromName(outcome.get<std::string>());
  } catch (const std::invalid_argument& e) {
    Bad("outcome", e.what());
  }
  r.touchdown_error_m = ReadOpt(j, "touchdown_error_m");
  // Records written before the key named its frame carry the same point as touchdown_xy_G_m.
  const bool legacy = j.contains(kLegacyTouchdownKey);
  if (legacy && j.contains("touchdown_xy_D_m")) {
    Bad(kLegacyTouchdownKey, "given with touchdown_xy_D_m (the same point, under its old name)");
  }
  const char* xy_key = legacy ? kLegacyTouchdownKey : "touchdown_xy_D_m";
  const json& xy = Need(j, xy_key);
  if (!xy.is_null()) {
    if (!xy.is_array() || xy.size() != 2) Bad(xy_key, "not null or [x, y]");
    r.touchdown_xy_D_m =
        std::array<double, 2>{ReadNumber(xy[0], xy_key), ReadNumber(xy[1], xy_key)};
  }
  r.yaw_error_rad = ReadOpt(j, "yaw_error_rad");
  r.time_to_land_s = ReadOpt(j, "time_to_land_s");
  r.v_vertical_contact_mps = ReadOpt(j, "v_vertical_contact_mps");
  r.v_horizontal_contact_mps = ReadOpt(j, "v_horizontal_contact_mps");
  r.max_tilt_rad = ReadNumber(Need(j, "max_tilt_rad"), "max_tilt_rad");
  // Absent in records of older sweeps (resumed or merged): 0.
  if (auto it = j.find("max_excursion_m"); it != j.end()) {
    r.max_excursion_m = ReadNumber(*it, "max_excursion_m");
  }
  const json& frames = Need(j, "frames_used");
  if (!frames.is_number_integer()) Bad("frames_used", "not an integer");
  r.frames_used = frames.get<std::int64_t>();
  // Absent in records of older sweeps: 0 and false.
  if (auto it = j.find("stale_frames"); it != j.end()) {
    if (!it->is_number_integer()) Bad("stale_frames", "not an integer");
    r.stale_frames = it->get<std::int64_t>();
  }
  if (auto it = j.find("camera_clock_steps"); it != j.end()) {
    if (!it->is_number_integer()) Bad("camera_clock_steps", "not an integer");
    r.camera_clock_steps = it->get<int>();
  }
  if (auto it = j.find("autopilot_failsafe"); it != j.end()) {
    if (!it->is_boolean()) Bad("autopilot_failsafe", "not a boolean");
    r.autopilot_failsafe = it->get<bool>();
  }
  const json& sampled = Need(j, "sampled");
  if (!sampled.is_object()) Bad("sampled", "not an object");
  r.sampled = sampled;
  if (auto it = j.find("error"); it != j.end()) {
    if (!it->is_string() || it->get<std::string>().empty()) Bad("error", "not a non-empty string");
    r.error = it->get<std::string>();
  }
  return r;
}

}  // namespace quadland::sim
