// Failsafes on the real closed loop (issue 5, must-show d): Bullet physics, OSMesa camera,
// OpenCV detection, estimator, fusion and the landing state machine of controller/landing.h,
// run by sim::RunTrial with faults injected into the camera path (sim/trial_params.h):
//   (i)   the board hidden for 3 s mid-descent,
//   (ii)  the board never seen (not on the dock),
//   (iii) the camera dead from mid-descent on.
// Each case must end in its configured safe outcome: hold, climb and search, retry (up to
// max_retries), then the configured last resort (land in place, or hover). Every case asserts
// the outcome class, the sequence of landing states read from trace.csv (and when the failsafe
// transitions happened, against the configured timeouts), and safety: no crash, tilt under the
// at-rest crash limit, contact slower than the crash limit, and rotors cut only on contact or
// low over a surface.
//
// "Mid-descent" is found, not assumed: a nominal run of the same scene and seed (identical to
// every fault run until the fault starts) gives the times at which kDescend and kFinalDescent
// begin; the fault starts halfway between them. So the tests keep their meaning while the
// hover and landing tuning changes.
//
// Scenes: tests/sim/scenes/failsafe.yaml (the default landing from 1 m) plus each case's
// `faults:` and `controller:` sections, written to a temporary directory. Failsafe timeouts are
// the defaults of controller/landing.h except where a case shortens one to keep the runtime low
// (stated in the case).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "controller/landing.h"
#include "flight/flight_stack.h"
#include "sim/randomize.h"
#include "sim/trial.h"

namespace quadland::sim {
namespace {

namespace fs = std::filesystem;

constexpr std::uint64_t kSeed = 7;
const std::string kRoot = QL_SOURCE_DIR;

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string TempDir(const std::string& name) {
  const fs::path d =
      fs::path(::testing::TempDir()) / ("ql_failsafe_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

// The base scene with absolute asset paths plus `extra` (YAML sections), written to a
// temporary directory; returns its path.
std::string WriteScene(const std::string& name, const std::string& extra) {
  std::string text = Slurp(kRoot + "/tests/sim/scenes/failsafe.yaml");
  const std::string rel = "../../../assets/";
  for (size_t p; (p = text.find(rel)) != std::string::npos;) {
    text.replace(p, rel.size(), kRoot + "/assets/");
  }
  const std::string path = TempDir(name) + "/scene.yaml";
  std::ofstream(path) << text << "\n" << extra << "\n";
  return path;
}

// One control step of trace.csv (the columns the tests use).
struct Row {
  double t, x, y, z, vz, roll, pitch;
  bool est_valid;
  double est_vz;
  std::string state;
  bool motors_on, in_contact;
};

struct Segment {  // a run of equal states in the trace
  std::string state;
  double t_enter, t_leave;
};

struct Case {
  TrialRun run;
  std::vector<Row> rows;
  std::vector<Segment> segments;
  Scene scene;

  std::vector<std::string> States() const {
    std::vector<std::string> s;
    for (const auto& g : segments) s.push_back(g.state);
    return s;
  }
  // First entry into `state` at or after t_from; nullopt if never.
  std::optional<double> Entry(const std::string& state, double t_from = -1.0) const {
    for (const auto& g : segments) {
      if (g.state == state && g.t_enter >= t_from) return g.t_enter;
    }
    return std::nullopt;
  }
  // Human-readable account for failure messages.
  std::string Describe() const {
    std::ostringstream o;
    const TrialResult& r = run.result;
    o << "outcome " << OutcomeName(r.outcome) << ", final state " << run.final_state
      << ", end: " << run.end_reason << ", simulated " << run.timing.simulated << " s, max tilt "
      << r.max_tilt_rad << " rad, frames used " << r.frames_used;
    if (r.touchdown_error_m) o << ", touchdown error " << *r.touchdown_error_m << " m";
    if (r.v_vertical_contact_mps) o << ", contact " << *r.v_vertical_contact_mps << " m/s down";
    o << "\nstates:";
    for (const auto& g : segments) {
      o << "\n  " << g.state << " [" << g.t_enter << ", " << g.t_leave << "] s";
    }
    return o.str();
  }
};

std::vector<Row> ReadTrace(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::map<std::string, int> col;
  {
    std::stringstream ss(line);
    std::string name;
    for (int i = 0; std::getline(ss, name, ','); ++i) col[name] = i;
  }
  for (const char* c : {"t", "z", "vz", "roll", "pitch", "state", "motors_on", "in_contact",
                        "est_valid", "est_vz"}) {
    if (!col.count(c)) ADD_FAILURE() << path << ": no column " << c;
  }
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) f.push_back(cell);
    if (f.size() < col.size()) continue;
    Row r;
    r.t = std::stod(f[col["t"]]);
    r.x = std::stod(f[col["x"]]);
    r.y = std::stod(f[col["y"]]);
    r.z = std::stod(f[col["z"]]);
    r.vz = std::stod(f[col["vz"]]);
    r.est_valid = f[col["est_valid"]] == "1";
    r.est_vz = r.est_valid ? std::stod(f[col["est_vz"]]) : NAN;
    r.roll = std::stod(f[col["roll"]]);
    r.pitch = std::stod(f[col["pitch"]]);
    r.state = f[col["state"]];
    r.motors_on = f[col["motors_on"]] == "1";
    r.in_contact = f[col["in_contact"]] == "1";
    rows.push_back(r);
  }
  return rows;
}

// The scene file with `trial.flight_link: mavlink` set.
std::string MavlinkScene(const std::string& path) {
  std::string text = Slurp(path);
  const std::size_t at = text.find("\ntrial:\n");
  if (at != std::string::npos) {
    text.insert(at + 8, "  flight_link: mavlink\n");
  } else {
    text += "\ntrial:\n  flight_link: mavlink\n";
  }
  const std::string out = fs::path(path).parent_path() / "scene_mavlink.yaml";
  std::ofstream(out) << text;
  return out;
}

// Runs the case twice, with trial.flight_link direct and mavlink: the simulated autopilot and the
// flight stack's bridge exchange the same messages in memory or as MAVLink 2 bytes, so the two
// runs must be the same trial, trace byte for byte.
Case RunCase(const std::string& name, const std::string& extra, bool both_links = true) {
  const std::string scene_path = WriteScene(name, extra);
  const SampledScene sampled = LoadSampledScene(scene_path, kSeed);
  TrialOptions opt;
  opt.trace_csv = fs::path(scene_path).parent_path() / "trace.csv";
  Case c;
  c.scene = sampled.scene;
  c.run = RunTrial(sampled, kSeed, opt);
  c.rows = ReadTrace(opt.trace_csv);
  if (both_links) {
    const std::string mav_path = MavlinkScene(scene_path);
    const SampledScene mav = LoadSampledScene(mav_path, kSeed);
    EXPECT_EQ(mav.scene.trial.flight_link, FlightLink::kMavlink);
    TrialOptions mopt;
    mopt.trace_csv = fs::path(scene_path).parent_path() / "trace_mavlink.csv";
    const TrialRun m = RunTrial(mav, kSeed, mopt);
    EXPECT_EQ(m.result.outcome, c.run.result.outcome) << name << ": mavlink vs direct";
    EXPECT_EQ(m.final_state, c.run.final_state) << name;
    EXPECT_EQ(Slurp(mopt.trace_csv), Slurp(opt.trace_csv))
        << name << ": the mavlink run's trace differs from the direct run's";
  }
  for (const Row& r : c.rows) {
    if (c.segments.empty() || c.segments.back().state != r.state) {
      c.segments.push_back({r.state, r.t, r.t});
    }
    c.segments.back().t_leave = r.t;
  }
  return c;
}

// True if `want` occurs in `seq` in order (not necessarily adjacent).
bool HasSubsequence(const std::vector<std::string>& seq, const std::vector<std::string>& want) {
  size_t k = 0;
  for (const auto& s : seq) {
    if (k < want.size() && s == want[k]) ++k;
  }
  return k == want.size();
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : " -> ") + x;
  return s;
}

// Safety of every case: the trial ran, did not crash or time out, stayed under the at-rest tilt
// limit the whole time (a controlled failsafe never banks anywhere near it), did not climb away
// above max_height, and cut the rotors only with the gear on or just above a surface (thesis
// 3.4.3: a cut at up to 15 cm is safe).
void ExpectSafe(const Case& c) {
  const TrialResult& r = c.run.result;
  EXPECT_TRUE(r.error.empty()) << r.error;
  EXPECT_NE(r.outcome, Outcome::kCrash) << c.Describe();
  EXPECT_NE(r.outcome, Outcome::kTimeout) << c.Describe();
  EXPECT_LT(r.max_tilt_rad, c.scene.trial.max_rest_tilt) << c.Describe();
  if (r.v_vertical_contact_mps) {
    EXPECT_LT(*r.v_vertical_contact_mps, c.scene.trial.max_contact_speed) << c.Describe();
  }
  // Never above the configured ceiling of the set point (controller.landing.max_height) by
  // more than a climb's overshoot: no fly-away.
  const double z_ceiling = c.scene.flight.controller.landing.max_height + 0.5;
  double z_max = -1e9, t_z_max = 0.0;
  for (const Row& row : c.rows) {
    if (row.z > z_max) z_max = row.z, t_z_max = row.t;
  }
  EXPECT_LE(z_max, z_ceiling) << "fly-away: z = " << z_max << " m at t = " << t_z_max << " s\n"
                              << c.Describe();
  const double gear_below_cm = -GearBottomZ(c.scene.vehicle);
  for (size_t i = 1; i < c.rows.size(); ++i) {
    if (c.rows[i - 1].motors_on && !c.rows[i].motors_on) {
      const Row& cut = c.rows[i];
      // The surface under the vehicle: the dock's top (z = 0) or the ground (z = -height).
      const double h_dock = cut.z - gear_below_cm;
      const double h_ground = h_dock + c.scene.dock.height;
      EXPECT_TRUE(cut.in_contact || h_dock <= 0.15 || (h_dock < 0 && h_ground <= 0.15))
          << "rotors cut at t = " << cut.t << " s with the gear " << h_dock
          << " m above the dock's top\n"
          << c.Describe();
    }
  }
}

// Outcome of a vehicle that came down and is at rest on a surface (land in place: where it
// lands is not the point, that it lands intact is).
void ExpectLandedIntact(const Case& c) {
  const TrialResult& r = c.run.result;
  EXPECT_TRUE(r.outcome == Outcome::kLandedOnTarget || r.outcome == Outcome::kLandedOffTarget)
      << c.Describe();
  EXPECT_EQ(c.run.final_state, "motors_off") << c.Describe();
  EXPECT_EQ(c.run.end_reason, "at rest after the cut") << c.Describe();
}

// Last resort "hover": the controller holds in the air and never cuts the rotors; the trial
// records aborted_board_lost (the trial monitor ends the trial 2 s into kAbortHover). From t_abort
// on, the CM stays above `z_min` [m] (no descent into anything) and holds its height: within
// kHoldBand of its height at t_abort, vertical speed under kHoldSpeed (a hover, not a climb
// away or a sink).
constexpr double kHoldBand = 0.3;   // [m]
constexpr double kHoldSpeed = 0.3;  // [m/s]
void ExpectAbortHover(const Case& c, double t_abort, double z_min) {
  const TrialResult& r = c.run.result;
  EXPECT_EQ(r.outcome, Outcome::kAbortedBoardLost) << c.Describe();
  EXPECT_EQ(c.run.final_state, "abort_hover") << c.Describe();
  EXPECT_FALSE(r.touchdown_error_m.has_value()) << c.Describe();
  EXPECT_FALSE(r.v_vertical_contact_mps.has_value()) << "touched something\n" << c.Describe();
  double z_abort = NAN;
  for (const Row& row : c.rows) {
    EXPECT_TRUE(row.motors_on) << "rotors cut at t = " << row.t << "\n" << c.Describe();
    if (row.t < t_abort) continue;
    if (std::isnan(z_abort)) z_abort = row.z;
    ASSERT_GT(row.z, z_min) << "at t = " << row.t << "\n" << c.Describe();
    ASSERT_LE(std::abs(row.z - z_abort), kHoldBand)
        << "abort_hover does not hold its height: z = " << row.z << " m at t = " << row.t << " s, "
        << z_abort << " m at its entry (t = " << t_abort << " s)\n"
        << c.Describe();
    ASSERT_LE(std::abs(row.vz), kHoldSpeed)
        << "abort_hover does not hold its height: vz = " << row.vz << " m/s at t = " << row.t
        << " s\n"
        << c.Describe();
  }
}

// The nominal landing of the base scene: when kDescend and kFinalDescent begin. Computed once
// per process (ctest runs each test in its own process; running the binary directly shares it).
struct Nominal {
  double t_descend, t_final, t_mid;
};
const Nominal& NominalTimes() {
  static const Nominal n = [] {
    const Case c = RunCase("nominal", "");
    EXPECT_EQ(c.run.result.outcome, Outcome::kLandedOnTarget) << c.Describe();
    const auto d = c.Entry("descend");
    const auto f = c.Entry("final_descent");
    EXPECT_TRUE(d && f) << c.Describe();
    Nominal out{d.value_or(0.0), f.value_or(0.0), 0.0};
    out.t_mid = 0.5 * (out.t_descend + out.t_final);
    return out;
  }();
  return n;
}

std::string Num(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

// Default failsafe timing (controller/landing.h), used in the expectations below.
const controller::LandingTuning kDefaults;
// Board loss is noticed lost_timeout after the capture of the last frame with the board; that
// capture lies within one frame period (15 fps) plus the control period before the fault.
constexpr double kLossSlack = 1.0 / 15 + 0.02 + 0.03;  // [s]

// (i) Board hidden for 3 s mid-descent, default failsafe (hold 2 s, then climb and search,
// up to 3 retries): the vehicle holds, climbs, sees the board again when the occlusion ends,
// aligns anew and lands on the target.
TEST(FailsafeClosedLoop, BoardHidden3sMidDescentHoldsClimbsRetriesAndLandsOnTarget) {
  const Nominal& n = NominalTimes();
  const double t0 = n.t_mid, t1 = n.t_mid + 3.0;
  const Case c =
      RunCase("hidden_retry", "faults:\n  board_hidden: [[" + Num(t0) + ", " + Num(t1) + "]]\n");
  SCOPED_TRACE("board hidden [" + Num(t0) + ", " + Num(t1) + "] s");
  ExpectSafe(c);
  EXPECT_EQ(c.run.result.outcome, Outcome::kLandedOnTarget) << c.Describe();
  EXPECT_TRUE(HasSubsequence(c.States(), {"align", "descend", "hold_lost", "climb_search", "align",
                                          "descend", "final_descent", "motors_off"}))
      << Join(c.States()) << "\n"
      << c.Describe();
  const auto hold = c.Entry("hold_lost", t0);
  ASSERT_TRUE(hold) << c.Describe();
  EXPECT_NEAR(*hold, t0 + kDefaults.lost_timeout - 0.5 * kLossSlack, 0.5 * kLossSlack + 0.02)
      << c.Describe();
  const auto climb = c.Entry("climb_search", *hold);
  ASSERT_TRUE(climb) << c.Describe();
  EXPECT_NEAR(*climb, *hold + kDefaults.hold_timeout, 0.03) << c.Describe();
  const auto retry = c.Entry("align", *climb);
  ASSERT_TRUE(retry) << c.Describe();
  EXPECT_GE(*retry, t1) << "reacquired while the board was hidden\n" << c.Describe();
  EXPECT_LT(*retry, t1 + 1.0) << "not reacquired within 1 s of the board showing\n" << c.Describe();
  // While the board is out of sight: kHoldLost brakes the descent that was under way (sinks at
  // most 15 cm below its entry height) and kClimbSearch climbs (search_climb).
  double z_hold = NAN, z_min_hold = 1e9, z_climb = NAN, z_retry = NAN;
  for (const Row& r : c.rows) {
    if (std::isnan(z_hold) && r.t >= *hold) z_hold = r.z;
    if (r.t >= *hold && r.t < *climb) z_min_hold = std::min(z_min_hold, r.z);
    if (std::isnan(z_climb) && r.t >= *climb) z_climb = r.z;
    if (std::isnan(z_retry) && r.t >= *retry) z_retry = r.z;
  }
  EXPECT_GE(z_min_hold, z_hold - 0.15)
      << "hold_lost sank from " << z_hold << " m to " << z_min_hold << " m\n"
      << c.Describe();
  EXPECT_GE(z_retry, z_climb + 0.05)
      << "climb_search did not climb: " << z_climb << " m -> " << z_retry << " m\n"
      << c.Describe();
}

// (i) with no retries and the last resort "hover" (ArduPilot PLND_STRICT 2): after the hold
// times out the vehicle hovers where it is and never descends, although the board shows again.
TEST(FailsafeClosedLoop, BoardHidden3sNoRetriesLastResortHoverHolds) {
  const Nominal& n = NominalTimes();
  const double t0 = n.t_mid, t1 = n.t_mid + 3.0;
  const Case c = RunCase("hidden_hover",
                         "faults:\n  board_hidden: [[" + Num(t0) + ", " + Num(t1) +
                             "]]\ncontroller:\n  landing: {max_retries: 0, last_resort: hover}\n");
  SCOPED_TRACE("board hidden [" + Num(t0) + ", " + Num(t1) + "] s");
  ExpectSafe(c);
  EXPECT_EQ(Join(c.States()), "acquire -> align -> descend -> hold_lost -> abort_hover")
      << c.Describe();
  const auto hold = c.Entry("hold_lost");
  const auto abort = c.Entry("abort_hover");
  ASSERT_TRUE(hold && abort) << c.Describe();
  EXPECT_NEAR(*abort, *hold + kDefaults.hold_timeout, 0.03) << c.Describe();
  double z_at_abort = NAN;
  for (const Row& r : c.rows) {
    if (r.t >= *abort) {
      z_at_abort = r.z;
      break;
    }
  }
  ExpectAbortHover(c, *abort, z_at_abort - 0.1);
}

// (i) with no retries and the last resort "land" (PLND_STRICT 0): after the hold times out the
// vehicle lands where it is.
TEST(FailsafeClosedLoop, BoardHidden3sNoRetriesLastResortLandsInPlace) {
  const Nominal& n = NominalTimes();
  const double t0 = n.t_mid, t1 = n.t_mid + 3.0;
  const Case c = RunCase("hidden_land",
                         "faults:\n  board_hidden: [[" + Num(t0) + ", " + Num(t1) +
                             "]]\ncontroller:\n  landing: {max_retries: 0, last_resort: land}\n");
  SCOPED_TRACE("board hidden [" + Num(t0) + ", " + Num(t1) + "] s");
  ExpectSafe(c);
  ExpectLandedIntact(c);
  EXPECT_EQ(Join(c.States()),
            "acquire -> align -> descend -> hold_lost -> land_in_place -> motors_off")
      << c.Describe();
  const auto hold = c.Entry("hold_lost");
  const auto land = c.Entry("land_in_place");
  ASSERT_TRUE(hold && land) << c.Describe();
  EXPECT_NEAR(*land, *hold + kDefaults.hold_timeout, 0.03) << c.Describe();
}

// (ii) Board never seen (not on the dock): after acquire_timeout (shortened to 4 s, blind climb
// 0.3 m) the last resort. "land": a blind descent at land_speed until the gear touches.
TEST(FailsafeClosedLoop, BoardNeverSeenLandsInPlaceBlind) {
  const Case c =
      RunCase("absent_land",
              "faults: {board_absent: true}\ncontroller:\n  landing: {acquire_timeout: 4.0, "
              "acquire_climb: 0.3, last_resort: land}\n");
  ExpectSafe(c);
  ExpectLandedIntact(c);
  EXPECT_EQ(c.run.result.frames_used, 0) << c.Describe();
  EXPECT_EQ(Join(c.States()), "acquire -> land_in_place -> motors_off") << c.Describe();
  const auto land = c.Entry("land_in_place");
  ASSERT_TRUE(land) << c.Describe();
  EXPECT_NEAR(*land, 4.0, 0.03) << c.Describe();
  // The blind descent is gentle: about land_speed at contact (the cut comes on contact).
  ASSERT_TRUE(c.run.result.v_vertical_contact_mps) << c.Describe();
  EXPECT_LT(*c.run.result.v_vertical_contact_mps, 2.0 * kDefaults.land_speed) << c.Describe();
}

// (ii) with the last resort "hover": the vehicle stays up, at about its height at the timeout.
TEST(FailsafeClosedLoop, BoardNeverSeenLastResortHoverStaysUp) {
  const Case c =
      RunCase("absent_hover",
              "faults: {board_absent: true}\ncontroller:\n  landing: {acquire_timeout: 4.0, "
              "acquire_climb: 0.3, last_resort: hover}\n");
  ExpectSafe(c);
  EXPECT_EQ(c.run.result.frames_used, 0) << c.Describe();
  EXPECT_EQ(Join(c.States()), "acquire -> abort_hover") << c.Describe();
  const auto abort = c.Entry("abort_hover");
  ASSERT_TRUE(abort) << c.Describe();
  EXPECT_NEAR(*abort, 4.0, 0.03) << c.Describe();
  ExpectAbortHover(c, *abort, 0.5);
}

// (iii) Camera dead from mid-descent on (no frame at all; the fusion coasts on the IMU for
// max_dead_reckoning): hold (2 s), climb and search (search_timeout shortened to 3 s), then the
// last resort. "land": a descent, blind once the dead reckoning expires, until the gear touches.
TEST(FailsafeClosedLoop, CameraDeadMidDescentSearchesThenLandsInPlace) {
  const Nominal& n = NominalTimes();
  const double t0 = n.t_mid;
  const Case c = RunCase("dead_land", "faults: {camera_dead_after: " + Num(t0) +
                                          "}\ncontroller:\n  landing: {search_timeout: 3.0, "
                                          "last_resort: land}\n");
  SCOPED_TRACE("camera dead after " + Num(t0) + " s");
  ExpectSafe(c);
  ExpectLandedIntact(c);
  EXPECT_EQ(Join(c.States()),
            "acquire -> align -> descend -> hold_lost -> climb_search -> land_in_place -> "
            "motors_off")
      << c.Describe();
  const auto hold = c.Entry("hold_lost");
  const auto climb = c.Entry("climb_search");
  const auto land = c.Entry("land_in_place");
  ASSERT_TRUE(hold && climb && land) << c.Describe();
  EXPECT_NEAR(*hold, t0 + kDefaults.lost_timeout - 0.5 * kLossSlack, 0.5 * kLossSlack + 0.02)
      << c.Describe();
  EXPECT_NEAR(*climb, *hold + kDefaults.hold_timeout, 0.03) << c.Describe();
  EXPECT_NEAR(*land, *climb + 3.0, 0.03) << c.Describe();
}

// (iii) with the last resort "hover": after the search the vehicle holds (blind) in the air.
TEST(FailsafeClosedLoop, CameraDeadMidDescentSearchesThenHovers) {
  const Nominal& n = NominalTimes();
  const double t0 = n.t_mid;
  const Case c = RunCase("dead_hover", "faults: {camera_dead_after: " + Num(t0) +
                                           "}\ncontroller:\n  landing: {search_timeout: 3.0, "
                                           "last_resort: hover}\n");
  SCOPED_TRACE("camera dead after " + Num(t0) + " s");
  ExpectSafe(c);
  EXPECT_EQ(Join(c.States()),
            "acquire -> align -> descend -> hold_lost -> climb_search -> abort_hover")
      << c.Describe();
  const auto climb = c.Entry("climb_search");
  const auto abort = c.Entry("abort_hover");
  ASSERT_TRUE(climb && abort) << c.Describe();
  EXPECT_NEAR(*abort, *climb + 3.0, 0.03) << c.Describe();
  double z_at_loss = NAN;
  for (const Row& r : c.rows) {
    if (r.t >= t0) {
      z_at_loss = r.z;
      break;
    }
  }
  ExpectAbortHover(c, *abort, z_at_loss - 0.15);
}

// Blind flight from the start (the board is not there at all) in a steady 3 m/s wind with
// gusts: the acquire climb closes on the autopilot's altitude and climb rate (VFR_HUD) and
// climbs at least 1 m in 3 s; the trim it starts from is the attitude that held the vehicle
// still, so it does not drift off downwind; after acquire_timeout it lands in place, descending
// at blind_land_speed, within max_blind_excursion of where it started.
TEST(FailsafeClosedLoop, NoVisionFromTheStartClimbsAndStaysWithinTheExcursionBoundInWind) {
  const Case c = RunCase("blind_wind",
                         "faults: {board_absent: true}\n"
                         "wind: {mean: [3.0, 0.0, 0.0], w20: 1.0}\n");
  ExpectSafe(c);
  EXPECT_EQ(Join(c.States()), "acquire -> land_in_place -> motors_off") << c.Describe();
  const double z0 = c.rows.front().z;
  double z_at_3s = NAN, max_excursion = 0.0, x0 = c.rows.front().x, y0 = c.rows.front().y;
  for (const Row& r : c.rows) {
    if (std::isnan(z_at_3s) && r.t >= 3.0) z_at_3s = r.z;
    max_excursion = std::max(max_excursion, std::hypot(r.x - x0, r.y - y0));
  }
  EXPECT_GE(z_at_3s - z0, 1.0) << "the blind climb must climb: " << c.Describe();
  EXPECT_LT(max_excursion, kDefaults.max_blind_excursion) << c.Describe();
  EXPECT_NEAR(c.run.result.max_excursion_m, max_excursion, 0.05);
  // The last resort is quick: from ~2.5 m at land_speed, not a crawl.
  const auto land = c.Entry("land_in_place");
  ASSERT_TRUE(land && c.run.result.time_to_land_s) << c.Describe();
  EXPECT_NEAR(*land, kDefaults.acquire_timeout, 0.05);
  EXPECT_LT(*c.run.result.time_to_land_s - *land, 2.6 / kDefaults.blind_land_speed + 2.0)
      << c.Describe();
}

// Blind flight over a still board on the autopilot's GNSS (flight.stack.blind_gnss): the board
// hidden for good mid-descent in a 2 m/s wind with gusts, no retries, last resort hover, the
// fused pose trusted for 0.6 s only, so that 6 s of the hold and the hover are blind (and the
// fusion's velocity check on, as in sweep_harsh). On the GNSS
// position the vehicle stays over the target where it last saw the board; on the learnt trim
// alone it drifts off with the gusts.
TEST(FailsafeClosedLoop, BoardLostInWindBlindGnssHoldsOverTheTarget) {
  const Nominal& n = NominalTimes();
  const auto run = [&](const char* name, bool gnss) {
    return RunCase(name, "faults:\n  board_hidden: [[" + Num(n.t_mid) + ", 100.0]]\n" +
                             "wind: {mean: [2.0, 1.0, 0.0], w20: 3.0}\n" +
                             "flight:\n  stack: {max_velocity_disagreement: 0.5, blind_gnss: " +
                             (gnss ? "true" : "false") +
                             "}\n  controller:\n    landing: {max_retries: 0, last_resort: hover, "
                             "hold_timeout: 4.0, max_dead_reckoning: 0.6}\n");
  };
  const Case with = run("lost_gnss", true), without = run("lost_trim", false);
  const double x_d = with.scene.dock.centre_x, y_d = with.scene.dock.centre_y;
  double worst[2] = {0.0, 0.0};
  int k = 0;
  for (const Case* c : {&with, &without}) {
    ExpectSafe(*c);
    EXPECT_EQ(Join(c->States()), "acquire -> align -> descend -> hold_lost -> abort_hover")
        << c->Describe();
    const auto hold = c->Entry("hold_lost");
    ASSERT_TRUE(hold) << c->Describe();
    for (const Row& r : c->rows) {
      if (r.t >= *hold) worst[k] = std::max(worst[k], std::hypot(r.x - x_d, r.y - y_d));
    }
    ++k;
  }
  EXPECT_LT(worst[0], 0.15) << with.Describe();  // within the 0.5 m dock, feet and all
  EXPECT_GT(worst[1], 2.0 * worst[0]) << without.Describe();
  std::printf("blind hold: %.3f m from the target at most on GNSS, %.3f m on the trim alone\n",
              worst[0], worst[1]);
}

// The windy-sweep trial that flew away (started 1.05 m high and 0.5 m off, the board out of
// view; the blind climb did not climb and land_in_place drifted 26.8 m downwind): it climbs
// until the board is in view and lands on target.
TEST(FailsafeClosedLoop, TheWindyTrialThatFlewAwayLandsOnTarget) {
  const std::uint64_t seed = 2771008807169010850ull;
  const SampledScene s = LoadSampledScene(kRoot + "/scenes/sweep_windy.yaml", seed);
  const TrialRun run = RunTrial(s, seed, {});
  EXPECT_EQ(run.result.outcome, Outcome::kLandedOnTarget)
      << OutcomeName(run.result.outcome) << ", " << run.end_reason;
  EXPECT_LT(run.result.max_excursion_m, 1.0);
}

// The windy-sweep trial whose fusion started on one single-marker fix read 12 cm high (a 1.7 m/s
// climb that was not there; it landed off target). The start waits for three fixes on one line
// (estimator/fusion.h): in flight the fused climb rate stays within 0.3 m/s of the truth
// (0.53 m/s with the one-fix start), and it lands on target.
TEST(FailsafeClosedLoop, TheWindyTrialThatStartedOnOneBadFixLandsOnTarget) {
  const std::uint64_t seed = 3706707922729527692ull;
  const SampledScene s = LoadSampledScene(kRoot + "/scenes/sweep_windy.yaml", seed);
  TrialOptions opt;
  opt.trace_csv = TempDir("trial108") + "/trace.csv";
  const TrialRun run = RunTrial(s, seed, opt);
  EXPECT_EQ(run.result.outcome, Outcome::kLandedOnTarget)
      << OutcomeName(run.result.outcome) << ", " << run.end_reason;
  double worst = 0.0;
  for (const Row& r : ReadTrace(opt.trace_csv)) {
    if (r.est_valid && r.motors_on && !r.in_contact)
      worst = std::max(worst, std::abs(r.est_vz - r.vz));
  }
  EXPECT_LT(worst, 0.3) << "fused climb rate error in flight [m/s]";
}

// The harsh-sweep trial whose fusion started on three fixes from 3.7 m under a cable (trial 341
// of `sweep_harsh --seed 1`): it believed the vehicle descended at 2.5 m/s, and braking that
// descent climbed it to 13 m. sweep_harsh's stack.max_velocity_disagreement (0.5 m/s for 0.3 s
// against the baro's climb and the GNSS velocity) resets that fusion: it starts again on new
// fixes and lands on target, never above 6 m; with the check off it climbs past 10 m.
TEST(FailsafeClosedLoop, TheHarshTrialWhoseFusionStartedOnWrongFixesIsResetAndLands) {
  const std::uint64_t seed = 10436071773668028501ull;
  const SampledScene harsh = LoadSampledScene(kRoot + "/scenes/sweep_harsh.yaml", seed);
  ASSERT_EQ(harsh.scene.flight.stack.max_velocity_disagreement, 0.5);
  const auto run = [&](const char* name, double max_disagreement, double* z_max) {
    SampledScene s = harsh;
    s.scene.flight.stack.max_velocity_disagreement = max_disagreement;
    TrialOptions opt;
    opt.trace_csv = TempDir(name) + "/trace.csv";
    const TrialRun r = RunTrial(s, seed, opt);
    *z_max = 0.0;
    for (const Row& row : ReadTrace(opt.trace_csv)) *z_max = std::max(*z_max, row.z);
    return r;
  };
  double z_checked = 0.0, z_unchecked = 0.0;
  const TrialRun checked = run("harsh341", 0.5, &z_checked);
  const TrialRun unchecked = run("harsh341_off", 0.0, &z_unchecked);
  EXPECT_EQ(checked.result.outcome, Outcome::kLandedOnTarget)
      << OutcomeName(checked.result.outcome) << ", " << checked.end_reason;
  EXPECT_LT(z_checked, 6.0);
  EXPECT_GT(z_unchecked, 10.0);
  EXPECT_NE(unchecked.result.outcome, Outcome::kLandedOnTarget);
}

// Faults beyond the camera (sim/trial_params.h FaultParams), each from t = 3 s (the vehicle is
// aligning over the board, 1 m up) against its configured safe outcome (README, "Faults").
constexpr const char* kFaultAt = "3.0";

Case RunFault(const std::string& name, const std::string& fault, bool both_links = false) {
  return RunCase(name, std::string("faults: {") + fault + "}\n", both_links);
}

void ExpectOnTarget(const Case& c) {
  ExpectSafe(c);
  EXPECT_EQ(c.run.result.outcome, Outcome::kLandedOnTarget) << c.Describe();
  EXPECT_FALSE(c.run.result.autopilot_failsafe) << c.Describe();
}

// The fusion learns a gyro bias step (yaw-rate bias state) and the attitude filter rides it.
TEST(FaultsClosedLoop, GyroBiasStepLandsOnTarget) {
  ExpectOnTarget(RunFault("gyro_step", std::string("gyro_bias_step: {at: ") + kFaultAt +
                                           ", rate_B: [0.01, -0.01, 0.02]}"));
}

// A 0.1 s specific-force spike of 2 g: the fusion's gates and resets absorb it.
TEST(FaultsClosedLoop, AccelerometerSpikeLandsOnTarget) {
  ExpectOnTarget(RunFault("accel_spike", std::string("accel_spike: {at: ") + kFaultAt +
                                             ", duration: 0.1, accel_B: [5.0, 0.0, 20.0]}"));
}

// IMU samples stop for 0.6 s: the stack stops commanding after max_imu_gap, the autopilot holds
// the last setpoint (shorter than its offboard timeout), the fusion restarts on the returning
// samples and the landing goes on.
TEST(FaultsClosedLoop, ImuStopShorterThanTheOffboardTimeoutRecoversAndLandsOnTarget) {
  ExpectOnTarget(
      RunFault("imu_stop_short", std::string("imu_stop: {at: ") + kFaultAt + ", duration: 0.6}"));
}

// IMU samples stop for good (the autopilot, on its own IMU, flies on): the stack has no pose, so
// the board is lost to the controller, and with the autopilot's altitude it flies the blind
// chain on the baro's climb rate - hold, climb and search, land in place - and comes down intact
// without the autopilot's failsafe.
TEST(FaultsClosedLoop, ImuStopForGoodFliesTheBlindChainOnTheBaro) {
  const Case c =
      RunFault("imu_stop_long", std::string("imu_stop: {at: ") + kFaultAt + ", duration: 100}");
  ExpectSafe(c);
  ExpectLandedIntact(c);
  EXPECT_FALSE(c.run.result.autopilot_failsafe) << c.Describe();
  EXPECT_EQ(c.run.end_reason, "at rest after the cut") << c.Describe();
  // Blind, the horizontal drifts on the trim for the chain's duration (about 15 s).
  EXPECT_LT(c.run.result.max_excursion_m, 5.0) << c.Describe();
}

// The autopilot's attitude estimate jumps by 1.7 degrees in roll and pitch and 0.2 rad in yaw and
// stays off: the prior-bias estimate absorbs the tilt, the board gives the yaw.
TEST(FaultsClosedLoop, AutopilotAttitudeJumpLandsOnTarget) {
  ExpectOnTarget(RunFault("attitude_jump", std::string("attitude_jump: {at: ") + kFaultAt +
                                               ", roll: 0.03, pitch: -0.03, yaw: 0.2}"));
}

// One rotor gives 80 % of its thrust: the autopilot's integrators and the controller's height
// loop take up the torque and the thrust.
TEST(FaultsClosedLoop, RotorThrustLossLandsOnTarget) {
  ExpectOnTarget(RunFault(
      "rotor_loss", std::string("rotor_loss: {at: ") + kFaultAt + ", rotor: 0, fraction: 0.2}"));
}

// The camera repeats one image for 1 s: every repeat is refused as stale (never a pose from it),
// the controller sees the board lost, and the landing goes on when live frames return.
TEST(FaultsClosedLoop, FrozenCameraFramesAreNeverUsed) {
  const Case c =
      RunFault("frozen", std::string("camera_frozen: {at: ") + kFaultAt + ", duration: 1.0}");
  ExpectOnTarget(c);
  EXPECT_GE(c.run.result.stale_frames, 13) << c.Describe();  // 15 fps over 1 s, less a drop
  const Case nominal = RunCase("frozen_nominal", "", false);
  EXPECT_EQ(nominal.run.result.stale_frames, 0);
}

// Frame timestamps jump: 10 ms forward is within clock_step_tolerance of the established delay
// (a latency error the fusion's history absorbs); a step of 30 ms, 0.3 s or 1 s either way holds
// clock_step_frames frames stale, is then taken out of the capture times, and the landing goes
// on to the target.
TEST(FaultsClosedLoop, FrameTimestampJumps) {
  const Case small =
      RunFault("time_small", std::string("frame_time_jump: {at: ") + kFaultAt + ", offset: 0.01}");
  ExpectOnTarget(small);
  EXPECT_EQ(small.run.result.camera_clock_steps, 0) << small.Describe();
  EXPECT_EQ(small.run.result.stale_frames, 0) << small.Describe();
  const int hold = flight::StackParams{}.clock_step_frames;
  for (const char* offset : {"-1.0", "-0.3", "0.03", "0.3", "1.0"}) {
    const Case c =
        RunFault(std::string("time_") + offset,
                 std::string("frame_time_jump: {at: ") + kFaultAt + ", offset: " + offset + "}");
    ExpectOnTarget(c);
    EXPECT_EQ(c.run.result.camera_clock_steps, 1) << offset << ": " << c.Describe();
    EXPECT_GE(c.run.result.stale_frames, hold - 1) << offset << ": " << c.Describe();
    EXPECT_LE(c.run.result.stale_frames, hold + 3) << offset << ": " << c.Describe();
  }
}

// Link loss (both directions, direct and MAVLink links alike): 0.5 s is ridden through; 3 s (over
// the offboard timeout) makes the autopilot hold level until setpoints return; the level hold
// drifts the vehicle out of the board's view, and the stack (its fusion reset by the IMU gap)
// flies the board-lost failsafe to its last resort and comes down intact.
TEST(FaultsClosedLoop, LinkLoss) {
  ExpectOnTarget(RunFault("link_short",
                          std::string("link_loss: {at: ") + kFaultAt + ", duration: 0.5}", true));
  const Case c =
      RunFault("link_long", std::string("link_loss: {at: ") + kFaultAt + ", duration: 3.0}", true);
  ExpectSafe(c);
  ExpectLandedIntact(c);
  EXPECT_TRUE(c.run.result.autopilot_failsafe) << c.Describe();
}

}  // namespace
}  // namespace quadland::sim
