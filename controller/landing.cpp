#include "controller/landing.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace quadland::controller {
namespace {

// Eq. 3.10 with alpha from a time constant: exact for a first-order lag sampled every dt.
double Alpha(double dt, double tau) { return tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0; }

}  // namespace

const char* ToString(LandingState s) {
  switch (s) {
    case LandingState::kAcquire:
      return "acquire";
    case LandingState::kAlign:
      return "align";
    case LandingState::kDescend:
      return "descend";
    case LandingState::kFinalDescent:
      return "final_descent";
    case LandingState::kRealign:
      return "realign";
    case LandingState::kHoldLost:
      return "hold_lost";
    case LandingState::kClimbSearch:
      return "climb_search";
    case LandingState::kLandInPlace:
      return "land_in_place";
    case LandingState::kAbortHover:
      return "abort_hover";
    case LandingState::kMotorsOff:
      return "motors_off";
  }
  return "unknown";
}

const config::Schema<LandingTuning>& LandingTuningSchema() {
  using P = LandingTuning;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("landing params");
    s.Choice("mode", &P::mode, {{"land", Mode::kLand}, {"hover", Mode::kHover}},
             "land, or hover at the target for ever (thesis Case 1)");
    s.Tuple("target", {&P::target_x, &P::target_y}, "m", "[-10, 10]",
            "hover/landing point (x, y) in G");
    s.Number("target_yaw", &P::target_yaw, "rad", "[-pi, pi]", "desired heading");
    s.Number("max_height", &P::max_height, "m", "(0, 20]",
             "upper clamp of Z_d (also of the search climb)");
    s.Number("min_height", &P::min_height, "m", "(0, max_height)",
             "lower clamp of the initial Z_d");
    s.Number("hover_height", &P::hover_height, "m", "[0, max_height]",
             "CM height Z_d at acquisition; 0 = the current height");
    s.Number("z_step", &P::z_step, "m", "(0, 0.5]", "Z_step of the descent (thesis 3.4.3)");
    s.Number("step_period", &P::step_period, "s", "[0, 5]", "at most one Z_step per period");
    s.Number("descent_time_constant", &P::descent_time_constant, "s", "(0, 60]",
             "near the surface the step rate is limited to h_gear / this");
    s.Number("z_thresh", &P::z_thresh, "m", "(0, 1]", "Z_thresh of condition (d)");
    s.Number("mean_tau", &P::mean_tau, "s", "(0, 60]", "slow mean of the roll/pitch command");
    s.Number("variability_tau", &P::variability_tau, "s", "(0, 60]", "Eq. 3.10 on |c - mean|");
    s.Number("max_variability", &P::max_variability, "rad", "(0, 1]", "threshold of (a)");
    s.Number("center_region_fraction", &P::center_region_fraction, "", "(0, 1]",
             "(b): central region, fraction of the image width and height");
    s.Number("max_image_speed", &P::max_image_speed, "px/s", "(0, 1e4]", "threshold of (c)");
    s.Number("image_speed_tau", &P::image_speed_tau, "s", "[0, 10]",
             "low-pass of Eq. 3.11 (0 = raw)");
    s.Number("max_frame_gap", &P::max_frame_gap, "s", "(0, 5]", "(c) restarts across longer gaps");
    s.Number("max_yaw_error", &P::max_yaw_error, "rad", "(0, pi]", "yaw condition (+)");
    s.Number("align_time", &P::align_time, "s", "[0, 60]", "conditions held before leaving align");
    s.Number("cut_height", &P::cut_height, "m", "[0, 0.15]",
             "h_gear at which the rotors are cut (thesis 3.4.3: 15 cm max)");
    s.Number("final_height", &P::final_height, "m", "[cut_height, 2]",
             "h_gear entering the final descent");
    s.Number("final_descent_speed", &P::final_descent_speed, "m/s", "(0, 1]", "final Z_d ramp");
    s.Number("final_max_xy_error", &P::final_max_xy_error, "m", "(0, 1]",
             "ramp/cut pause above this horizontal error");
    s.Number("final_max_xy_speed", &P::final_max_xy_speed, "m/s", "(0, 5]",
             "ramp/cut pause above this horizontal speed");
    s.Number("final_cut_wait", &P::final_cut_wait, "s", "[0, 60]",
             "below cut_height the cut waits for the guard so long");
    s.Number("blind_cut_height", &P::blind_cut_height, "m", "[0, 0.15]",
             "board lost below this h_gear: cut");
    s.Number("cut_max_xy_error", &P::cut_max_xy_error, "m", "(0, 1]",
             "after final_cut_wait: cut when the predicted touchdown is this close");
    s.Number("cut_max_contact_speed", &P::cut_max_contact_speed, "m/s", "(0, 10]",
             "a moving board: the predicted contact speed relative to the deck a cut allows");
    s.Number("final_relaxed_wait", &P::final_relaxed_wait, "s", "[0, 60]",
             "how long that relaxed cut is tried before realign");
    s.Integer("max_final_retries", &P::max_final_retries, "", "[0, 100]",
              "realign -> final descent attempts");
    s.Number("realign_timeout", &P::realign_timeout, "s", "(0, 60]", "longest realign");
    s.Number("pad_margin", &P::pad_margin, "m", "[0, 0.5]",
             "feet at least this inside the pad's edges");
    s.Number("lost_timeout", &P::lost_timeout, "s", "(0, 10]",
             "detection age meaning \"board lost\"");
    s.Number("max_pose_age", &P::max_pose_age, "s", "(0, 10]", "older estimates are not used");
    s.Number("max_dead_reckoning", &P::max_dead_reckoning, "s", "[lost_timeout, 600]",
             "a pose is used at most this long after the latest detection");
    s.Number("acquire_timeout", &P::acquire_timeout, "s", "(0, 600]",
             "board never seen => last resort");
    s.Number("acquire_climb", &P::acquire_climb, "m", "[0, 5]", "longest blind climb in acquire");
    s.Number("acquire_climb_accel", &P::acquire_climb_accel, "m/s^2", "(0, 5]",
             "acquire's blind climb acceleration");
    s.Number("acquire_climb_speed", &P::acquire_climb_speed, "m/s", "(0, 3]",
             "acquire's blind climb top speed");
    s.Number("acquire_yaw_rate", &P::acquire_yaw_rate, "rad/s", "[0, 2]",
             "yaw rate of the blind acquire once the board is lost; 0 = off");
    s.Number("hold_timeout", &P::hold_timeout, "s", "[0, 60]", "hold_lost duration (PLD_BTOUT)");
    s.Number("search_climb", &P::search_climb, "m", "[0, 5]", "climb of climb_search");
    s.Number("search_climb_accel", &P::search_climb_accel, "m/s^2", "(0, 5]",
             "open-loop climb profile");
    s.Number("climb_speed", &P::climb_speed, "m/s", "(0, 3]", "top speed of the open-loop climbs");
    s.Number("search_timeout", &P::search_timeout, "s", "(0, 600]",
             "climb_search duration (PLD_SRCH_TOUT)");
    s.Integer("max_retries", &P::max_retries, "", "[0, 100]",
              "climb-and-search attempts (PLND_RET_MAX)");
    s.Choice("last_resort", &P::last_resort,
             {{"land", LastResort::kLand}, {"hover", LastResort::kHover}},
             "land in place, or hover (PLND_STRICT 0 / 2)");
    s.Number("land_speed", &P::land_speed, "m/s", "(0, 2]", "land_in_place descent speed");
    s.Number("land_accel", &P::land_accel, "m/s^2", "(0, 5]", "blind descent profile");
    s.Number("blind_land_margin", &P::blind_land_margin, "m/s^2", "[0, 2]",
             "blind land on a velocity: a_z <= trim - this until descending at land_speed");
    s.Number("blind_land_speed", &P::blind_land_speed, "m/s", "(0, 2]",
             "land_in_place speed when the board was never seen");
    s.Number("blind_altitude_gain", &P::blind_altitude_gain, "1/s", "(0, 10]",
             "blind flight on the autopilot's altitude: v_z_d per metre of error");
    s.Number("max_blind_excursion", &P::max_blind_excursion, "m", "(0, 100]",
             "dead-reckoned blind excursion beyond which the search gives up");
    s.Number("max_blind_climb_disagreement", &P::max_blind_climb_disagreement, "m/s", "(0, 10]",
             "blind: a propagated climb rate this far from the baro's is not trusted");
    s.Number("blind_velocity_hold_gain", &P::blind_velocity_hold_gain, "1/s", "[0, 5]",
             "blind with the GNSS velocity over a moving board: holds the blind start's "
             "velocity; 0 = off");
    s.Number("blind_position_hold_gain", &P::blind_position_hold_gain, "1/s^2", "[0, 5]",
             "blind with the GNSS position over a still board: back over the last-seen "
             "target; 0 = off");
    const char* vehicle =
        "moved to the vehicle geometry: the vehicle asset in a scene, section "
        "`vehicle` of a flight file";
    for (const char* k : {"camera_position_B", "gear_below_camera", "gear_spread", "foot_radius"}) {
      s.Removed(k, vehicle);
    }
    const char* pad =
        "moved to the pad geometry: the dock in a scene, section `pad` of a flight "
        "file";
    for (const char* k : {"pad_min", "pad_max"}) s.Removed(k, pad);
    const char* camera =
        "moved: the controller projects through the camera calibration the flight "
        "code is given";
    for (const char* k : {"image_width", "image_height", "fx", "fy", "cx", "cy"}) {
      s.Removed(k, camera);
    }
    return s;
  }();
  return schema;
}

const config::Schema<VehicleGeometry>& VehicleGeometrySchema() {
  using V = VehicleGeometry;
  static const config::Schema<V> schema = [] {
    config::Schema<V> s("vehicle geometry");
    s.Vector("p_B_C", &V::camera, &CameraMount::p_B_C, "m", "[-1, 1]",
             "camera centre in B (|.| <= 1 m); R_B_C: the downward camera (SPEC 2)");
    s.Number("gear_below_camera", &V::gear_below_camera, "m", "[0, 1]",
             "gear bottom below the camera");
    s.Number("gear_spread", &V::gear_spread, "m", "(0, 1]", "feet at (+-spread, +-spread) in B");
    s.Number("foot_radius", &V::foot_radius, "m", "[0, 0.1]", "foot sphere radius");
    s.Rule({"p_B_C"},
           [](const V& v) { return v.camera.p_B_C.norm() <= 1 ? "" : "|p_B_C| must be <= 1 m"; });
    s.Rule({"gear_below_camera", "p_B_C"}, [](const V& v) {
      return v.gear_below_cm() >= 0.0 ? "" : "the landing gear must be below the CM";
    });
    return s;
  }();
  return schema;
}

PadGeometry Pad(const Eigen::Vector2d& min_G, const Eigen::Vector2d& max_G) {
  PadGeometry p;
  p.present = true;
  p.min_G = min_G;
  p.max_G = max_G;
  return p;
}

const config::Schema<PadGeometry>& PadGeometrySchema() {
  using P = PadGeometry;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("pad geometry");
    s.Vector("min", &P::min_G, "m", "[-10, 10]",
             "landing pad corner (x, y) in G, with max; absent: no footprint check");
    s.Vector("max", &P::max_G, "m", "[-10, 10]", "landing pad's opposite corner");
    s.Together(&P::present, 2);
    s.Rule({"max"}, [](const P& p) {
      return !p.present || (p.min_G.array() < p.max_G.array()).all() ? ""
                                                                     : "must exceed min in X and Y";
    });
    return s;
  }();
  return schema;
}

std::string GearRule(const LandingTuning& tuning, const VehicleGeometry& vehicle) {
  const double below = vehicle.gear_below_cm();
  return below >= 0.0 && below < tuning.min_height
             ? ""
             : "the landing gear must be below the CM and less than min_height below it: "
               "-p_B_C.z + gear_below_camera = " +
                   config::FormatNumber(below) + " m";
}

std::string PadRule(const LandingTuning& tuning, const PadGeometry& pad) {
  return !pad.present || (tuning.target_x > pad.min_G.x() && tuning.target_x < pad.max_G.x() &&
                          tuning.target_y > pad.min_G.y() && tuning.target_y < pad.max_G.y())
             ? ""
             : "the target must lie inside the pad [min, max]";
}

void ValidateLandingParams(const LandingParams& p) {
  LandingTuningSchema().Validate(p.tuning);
  VehicleGeometrySchema().Validate(p.vehicle);
  PadGeometrySchema().Validate(p.pad);
  for (const std::string& broken : {GearRule(p.tuning, p.vehicle), PadRule(p.tuning, p.pad)}) {
    if (!broken.empty()) throw std::invalid_argument("landing params: " + broken);
  }
  const CameraModel& c = p.camera;
  if (!(c.width >= 16 && c.height >= 16 && c.fx > 0.0 && c.fy > 0.0 && c.cx > -0.5 &&
        c.cx < c.width - 0.5 && c.cy > -0.5 && c.cy < c.height - 0.5)) {
    throw std::invalid_argument(
        "landing params: camera: size, focal lengths or principal point "
        "out of range");
  }
}

LandingTuning ParseLandingTuning(config::Map& m) { return LandingTuningSchema().Parse(m); }

LandingController::LandingController(const HoverParams& hover, const LandingParams& landing)
    : hover_params_(hover), params_(landing), hover_(hover) {
  ValidateLandingParams(params_);
}

bool LandingController::PoseUsable(double t, const LandingInputs& in) const {
  const PoseEstimate& pose = in.pose;
  // A fusion that propagates with the IMU keeps its pose fresh without vision; trust that dead
  // reckoning for max_dead_reckoning after the last detection only.
  return pose.valid && std::isfinite(pose.t) && pose.p_G_B.allFinite() && std::isfinite(pose.yaw) &&
         std::isfinite(pose.roll) && std::isfinite(pose.pitch) &&
         (!pose.has_velocity || pose.v_G_B.allFinite()) &&
         t - pose.t <= params_.tuning.max_pose_age && std::isfinite(in.t_detection) &&
         t - in.t_detection <= params_.tuning.max_dead_reckoning;
}

bool LandingController::VelocityUsable(double t, const LandingInputs& in) const {
  const PoseEstimate& pose = in.pose;
  return pose.valid && pose.has_velocity && std::isfinite(pose.t) && pose.v_G_B.allFinite() &&
         t - pose.t <= params_.tuning.max_pose_age;
}

bool LandingController::BaroVertical(double t, const LandingInputs& in) {
  if (!in.has_altitude) return false;
  if (!have_seen_p_ || !VelocityUsable(t, in)) return true;
  // A propagated velocity that disagrees with the baro's climb is off (taught a wrong bias): the
  // baro for the rest of this phase.
  if (std::abs(in.pose.v_G_B.z() - in.climb_rate) > params_.tuning.max_blind_climb_disagreement) {
    blind_baro_ = true;
  }
  return blind_baro_;
}

Trpy LandingController::BlindStep(double t, const LandingInputs& in, double climb, double v_max,
                                  double v_z_d, double a_z_ff) {
  Trpy cmd;
  const bool altitude = BaroVertical(t, in);
  if (altitude && climb > 0.0) {
    if (std::isnan(blind_alt_ref_)) blind_alt_ref_ = in.altitude;
    const double error = blind_alt_ref_ + climb - in.altitude;
    cmd = hover_.BlindVertical(
        t, in.climb_rate, std::clamp(params_.tuning.blind_altitude_gain * error, -v_max, v_max));
  } else if (altitude) {
    cmd = hover_.BlindVertical(t, in.climb_rate, 0.0);  // a hold: stop, do not spring back
  } else if (VelocityUsable(t, in)) {
    cmd = hover_.BlindVertical(t, in.pose.v_G_B.z(), v_z_d, a_z_ff);
  } else {
    cmd = hover_.Blind(t, a_z_ff);
  }
  HoldBlindHeading(in, &cmd);
  return cmd;
}

void LandingController::HoldBlindHeading(const LandingInputs& in, Trpy* cmd) {
  blind_step_ = true;
  if (!in.has_attitude) return;
  if (std::isnan(blind_yaw0_)) blind_yaw0_ = in.attitude_yaw;
  // In the heading frame a tilt (pitch, roll) accelerates along (g pitch, -g roll); turned by d
  // since the blind start, the same acceleration in the start's frame needs R(-d) of it.
  const double d = WrapAngle(in.attitude_yaw - blind_yaw0_);
  const double ax = cmd->pitch, ay = -cmd->roll;
  cmd->pitch = std::cos(d) * ax + std::sin(d) * ay;
  cmd->roll = -(-std::sin(d) * ax + std::cos(d) * ay);
  if (!in.has_navigation_A || !in.v_A_B.allFinite()) return;
  Eigen::Vector2d a_A;
  if (in.board_still_A) {
    // Back over the still board's target, and at rest there (critically damped).
    const double k_p = params_.tuning.blind_position_hold_gain;
    if (!(k_p > 0.0) || !in.p_A_B.allFinite()) return;
    if (!blind_p0_A_) blind_p0_A_ = in.p_A_B;
    const Eigen::Vector2d p_d = seen_target_A_ ? *seen_target_A_ : *blind_p0_A_;
    a_A = k_p * (p_d - in.p_A_B) - 2.0 * std::sqrt(k_p) * in.v_A_B;
  } else {
    const double gain = params_.tuning.blind_velocity_hold_gain;
    if (!(gain > 0.0)) return;
    if (!blind_v0_A_) blind_v0_A_ = in.v_A_B;
    a_A = gain * (*blind_v0_A_ - in.v_A_B);  // the velocity of the blind start
  }
  // The acceleration, from A into the heading frame: R_H_A = Rz(-yaw).
  const double c = std::cos(in.attitude_yaw), s = std::sin(in.attitude_yaw);
  const double a_x = c * a_A.x() + s * a_A.y(), a_y = -s * a_A.x() + c * a_A.y();
  const double g = hover_params_.gravity, tilt = hover_params_.max_tilt;
  cmd->pitch = std::clamp(cmd->pitch + a_x / g, -tilt, tilt);
  cmd->roll = std::clamp(cmd->roll - a_y / g, -tilt, tilt);
}

double LandingController::BlindExcursion(double t, const LandingInputs& in) const {
  if (!have_seen_p_ || !in.pose.valid || !in.pose.p_G_B.allFinite()) return 0.0;
  return (PositionNow(t, in.pose).head<2>() - seen_p_G_.head<2>()).norm();
}

bool LandingController::BoardVisible(double t, const LandingInputs& in) const {
  return PoseUsable(t, in) && t - in.t_detection <= params_.tuning.lost_timeout;
}

Vec3 LandingController::PositionNow(double t, const PoseEstimate& pose) const {
  const Vec3 v = pose.has_velocity ? pose.v_G_B : hover_.last_velocity_G();
  const double lead = std::clamp(t - pose.t, 0.0, hover_params_.max_prediction);
  return pose.p_G_B + v * lead;
}

double LandingController::ClampZd(double z) const {
  return std::clamp(z, params_.vehicle.gear_below_cm(), params_.tuning.max_height);
}

bool ProjectReferencePoint(const PoseEstimate& pose, const CameraMount& mount,
                           const CameraModel& camera, Eigen::Vector2d* px) {
  const Mat3 R_G_B = RotationFromEuler({pose.roll, pose.pitch, pose.yaw});
  const Vec3 p_G_cam = pose.p_G_B + R_G_B * mount.p_B_C;
  const Mat3 R_G_C = R_G_B * mount.R_B_C;
  const Vec3 p_C = R_G_C.transpose() * (Vec3::Zero() - p_G_cam);
  if (!(p_C.z() > 1e-6)) return false;
  *px = camera.ProjectPinhole(p_C);
  return px->allFinite();
}

bool LandingController::ProjectReference(const PoseEstimate& pose, Eigen::Vector2d* px) const {
  return ProjectReferencePoint(pose, params_.vehicle.camera, params_.camera, px);
}

void LandingController::UpdatePerception(double t, double dt, const LandingInputs& in) {
  const LandingTuning& P = params_.tuning;
  const CameraModel& cam = params_.camera;
  // (a) command variability: deviation of the last command from its slow mean, low-passed.
  const Eigen::Vector2d c(cmd_.roll, cmd_.pitch);
  cmd_mean_ += Alpha(dt, P.mean_tau) * (c - cmd_mean_);
  variability_ += Alpha(dt, P.variability_tau) * ((c - cmd_mean_).norm() - variability_);

  const bool visible = BoardVisible(t, in);
  // (b), (c): once per new detection.
  if (visible && in.t_detection > last_frame_t_) {
    detected_p_G_ = PositionNow(t, in.pose);
    detected_v_G_ = VelocityNow(in);
    have_detected_p_ = true;
    Eigen::Vector2d px;
    bool ok;
    if (in.has_ref_pixel && in.ref_pixel.allFinite()) {
      px = in.ref_pixel;
      ok = true;
    } else {
      ok = ProjectReference(in.pose, &px);
    }
    if (ok) {
      const double gap = in.t_detection - last_frame_t_;
      if (have_frame_ && gap <= P.max_frame_gap) {
        // Eq. 3.11 on the low-passed pixel track: the autopilot's attitude jitter moves the
        // image by a few pixels per frame at random; the mean of |u_i - u_{i-1}| / dt of the raw
        // track would be that noise (~60-90 px/s), not the sustained image motion that blurs
        // and that the condition is about.
        const Eigen::Vector2d prev_f = pixel_f_;
        pixel_f_ += Alpha(gap, P.image_speed_tau) * (px - pixel_f_);
        const double raw = (pixel_f_ - prev_f).norm() / gap;
        image_speed_ =
            have_speed_ ? image_speed_ + Alpha(gap, P.image_speed_tau) * (raw - image_speed_) : raw;
        have_speed_ = true;
      } else {
        pixel_f_ = px;
        have_speed_ = false;
        image_speed_ = std::numeric_limits<double>::infinity();
      }
      last_pixel_ = px;
      have_frame_ = true;
    } else {
      have_frame_ = have_speed_ = false;
      image_speed_ = std::numeric_limits<double>::infinity();
    }
    last_frame_t_ = in.t_detection;
  }
  if (!visible) {
    // A restart of the image-speed estimate is needed after any loss.
    have_speed_ = false;
    image_speed_ = std::numeric_limits<double>::infinity();
  }

  cond_ = DescentConditions{};
  cond_.variability = variability_;
  cond_.stable = variability_ <= P.max_variability;
  cond_.has_pixel = have_frame_;
  cond_.pixel = last_pixel_;
  cond_.image_speed = image_speed_;
  if (visible && have_frame_) {
    const double half_w = 0.5 * P.center_region_fraction * cam.width;
    const double half_h = 0.5 * P.center_region_fraction * cam.height;
    cond_.centered = std::abs(last_pixel_.x() - 0.5 * (cam.width - 1)) <= half_w &&
                     std::abs(last_pixel_.y() - 0.5 * (cam.height - 1)) <= half_h;
  }
  cond_.image_slow = visible && have_speed_ && image_speed_ <= P.max_image_speed;
  if (PoseUsable(t, in)) {
    const Vec3 p = PositionNow(t, in.pose);
    cond_.height_ok = p.z() <= z_d_ + P.z_thresh;
    cond_.yaw_ok = std::abs(WrapAngle(P.target_yaw - in.pose.yaw)) <= P.max_yaw_error;
    last_gear_height_ = GearHeight(p.z());
    last_p_G_ = p;
    last_v_G_ = VelocityNow(in);
    last_yaw_ = in.pose.yaw;
    have_last_p_ = true;
    if (visible) {
      seen_p_G_ = p;
      have_seen_p_ = true;
      if (in.has_navigation_A && in.has_attitude && in.p_A_B.allFinite()) {
        // The target's offset from the vehicle, turned from G into A by the heading difference.
        const Eigen::Vector2d d_G(params_.tuning.target_x - p.x(), params_.tuning.target_y - p.y());
        seen_target_A_ = in.p_A_B + Eigen::Rotation2Dd(in.attitude_yaw - in.pose.yaw) * d_G;
      }
    }
  }
}

void LandingController::Transition(LandingState next, double t, const char* reason,
                                   const LandingInputs& in, bool run_entry) {
  const LandingState prev = state_;
  state_ = next;
  state_entry_t_ = t;
  reason_ = reason;
  changed_ = true;
  blind_alt_ref_ = std::numeric_limits<double>::quiet_NaN();
  blind_baro_ = false;
  if (!run_entry) return;
  const bool usable = PoseUsable(t, in);
  const double z_now = usable ? PositionNow(t, in.pose).z() : (have_last_p_ ? last_p_G_.z() : z_d_);
  switch (next) {
    case LandingState::kAlign:
      z_d_ = params_.tuning.hover_height > 0.0 ? params_.tuning.hover_height : z_now;
      z_d_ = std::clamp(z_d_, std::max(params_.tuning.min_height, params_.vehicle.gear_below_cm()),
                        params_.tuning.max_height);
      conditions_since_ = std::numeric_limits<double>::quiet_NaN();
      // (a) must settle again: start the mean at the current command and the variability high.
      cmd_mean_ = Eigen::Vector2d(cmd_.roll, cmd_.pitch);
      variability_ = hover_params_.max_tilt;
      break;
    case LandingState::kDescend:
      last_step_t_ = -std::numeric_limits<double>::infinity();
      break;
    case LandingState::kFinalDescent:
      // Start the ramp where the vehicle is: a leading Z_d would carry it down faster than
      // final_descent_speed and past the horizontal guard of the ramp.
      z_d_ = ClampZd(z_now);
      below_cut_since_ = std::numeric_limits<double>::quiet_NaN();
      break;
    case LandingState::kRealign:
      ++final_retries_used_;
      // Back up a step: off the surface with margin against a gust pushing the gear into it.
      z_d_ = ClampZd(z_now + params_.tuning.z_step);
      break;
    case LandingState::kHoldLost:
      resume_state_ = prev;
      z_d_ = ClampZd(std::max(z_d_, z_now));  // hold, do not finish the step under way
      break;
    case LandingState::kClimbSearch:
      ++retries_used_;
      climb_target_z_ =
          std::min(std::max(z_d_, z_now) + params_.tuning.search_climb, params_.tuning.max_height);
      blind_climb_ = std::max(0.0, climb_target_z_ - z_now);
      blind_since_ = t;
      break;
    case LandingState::kLandInPlace:
    case LandingState::kAbortHover:
      hold_p_G_ =
          have_last_p_ ? last_p_G_ : Vec3(params_.tuning.target_x, params_.tuning.target_y, z_d_);
      if (usable) hold_p_G_ = PositionNow(t, in.pose);
      // Horizontally, the last vision-confirmed point: the dead-reckoned one has drifted.
      if (have_seen_p_) hold_p_G_.head<2>() = seen_p_G_.head<2>();
      z_d_ = ClampZd(hold_p_G_.z());
      land_pause_since_ = std::numeric_limits<double>::quiet_NaN();
      blind_since_ = t;
      break;
    default:
      break;
  }
}

void LandingController::EnterLastResort(double t, const char* reason, const LandingInputs& in) {
  Transition(params_.tuning.last_resort == LastResort::kLand ? LandingState::kLandInPlace
                                                             : LandingState::kAbortHover,
             t, reason, in);
}

bool LandingController::HandleLoss(double t, const LandingInputs& in) {
  if (BoardVisible(t, in)) return false;
  const bool descending = state_ == LandingState::kDescend || state_ == LandingState::kFinalDescent;
  // The last usable pose says where a cut now would land; off the pad, hold instead. Over a
  // moving board the pose at the last detection says it: a hold beside a moving deck loses it,
  // and the dead reckoning since drifts by centimetres (seen: 2 cm in 0.5 s, the vehicle still
  // over the point), enough to fail the footprint.
  const bool detected = in.has_board_motion && have_detected_p_;
  const Vec3& p_cut = detected ? detected_p_G_ : last_p_G_;
  const Vec3& v_cut = detected ? detected_v_G_ : last_v_G_;
  const bool on_pad = have_last_p_ && FootprintOnPad(PredictedTouchdown(p_cut, v_cut), last_yaw_);
  if (descending && std::isfinite(last_gear_height_) &&
      last_gear_height_ <= params_.tuning.blind_cut_height && on_pad) {
    // Climbing back from a few centimetres is riskier than dropping them (thesis 3.4.3:
    // cutting at up to 15 cm is safe).
    Transition(LandingState::kMotorsOff, t, "board lost below blind_cut_height: rotors cut", in);
  } else {
    Transition(LandingState::kHoldLost, t, "board lost", in);
  }
  return true;
}

HoverTarget LandingController::Target(double z) const {
  HoverTarget target;
  target.p_G_d = Vec3(params_.tuning.target_x, params_.tuning.target_y, z);
  target.yaw_d = params_.tuning.target_yaw;
  target.v_G_d = Vec3(0.0, 0.0, z_d_rate_);
  target.a_G_d = board_accel_G_;
  return target;
}

void LandingController::Lower(double dz) {
  const double before = z_d_;
  z_d_ = ClampZd(z_d_ - dz);
  lowered_ += before - z_d_;
}

void LandingController::StepAcquire(double t, double dt, const LandingInputs& in) {
  if (BoardVisible(t, in)) return Transition(LandingState::kAlign, t, "board acquired", in);
  if (t - state_entry_t_ >= params_.tuning.acquire_timeout) {
    return EnterLastResort(t, "board never seen: acquire_timeout", in);
  }
  const double tau = t - state_entry_t_;
  const double a = params_.tuning.acquire_climb_accel, v_max = params_.tuning.acquire_climb_speed;
  // On the autopilot's altitude the climb starts after lost_timeout, as the turn below does: a
  // start with the board in view sees it first.
  const double climb = tau >= params_.tuning.lost_timeout ? params_.tuning.acquire_climb : 0.0;
  cmd_ = BlindStep(t, in, climb, v_max, ClimbSpeed(tau, params_.tuning.acquire_climb, a, v_max),
                   ClimbProfile(tau, params_.tuning.acquire_climb, a, v_max));
  // Search by turning (header): not in the first lost_timeout, in which the first frames of a
  // start with the board in view arrive (no blur, no turn to undo).
  if (tau >= params_.tuning.lost_timeout) {
    cmd_.yaw_rate = std::min(params_.tuning.acquire_yaw_rate, hover_params_.max_yaw_rate);
  }
}

double LandingController::ClimbSpeed(double tau, double climb, double a, double v_max) {
  const double v = std::min(v_max, std::sqrt(climb * a));
  if (!(v > 0.0) || !(tau > 0.0)) return 0.0;
  const double T1 = v / a;
  const double Tc = std::max(0.0, (climb - v * v / a) / v);
  if (tau < T1) return a * tau;
  if (tau < T1 + Tc) return v;
  if (tau < 2.0 * T1 + Tc) return v - a * (tau - T1 - Tc);
  return 0.0;
}

double LandingController::ClimbProfile(double tau, double climb, double a, double v_max) {
  // Trapezoid: +a for T1 = v/a, coast at v for Tc, -a for T1; climb = v^2/a + v Tc (assuming
  // the trim holds the weight). A climb shorter than v^2/a is a triangle of peak a sqrt(climb/a).
  // The speed cap keeps the vehicle slow when the board comes into view mid-climb (kAlign then
  // brakes from at most v_max).
  const double v = std::min(v_max, std::sqrt(climb * a));
  if (!(v > 0.0)) return 0.0;
  const double T1 = v / a;
  const double Tc = std::max(0.0, (climb - v * v / a) / v);
  if (tau < T1) return a;
  if (tau < T1 + Tc) return 0.0;
  if (tau < 2.0 * T1 + Tc) return -a;
  return 0.0;
}

void LandingController::StepAlign(double t, double dt, const LandingInputs& in) {
  if (HandleLoss(t, in)) return;
  if (params_.tuning.mode == Mode::kLand && cond_.All()) {
    if (std::isnan(conditions_since_)) conditions_since_ = t;
    if (t - conditions_since_ >= params_.tuning.align_time) {
      return Transition(LandingState::kDescend, t, "aligned: descent conditions held", in);
    }
  } else {
    conditions_since_ = std::numeric_limits<double>::quiet_NaN();
  }
  // Turn to the target heading only once the reference point is central: yawing about the
  // camera axis with the board near the image edge would swing it out of view.
  HoverTarget target = Target(z_d_);
  if (!cond_.centered) target.yaw_d = in.pose.yaw;
  cmd_ = hover_.Step(t, dt, target, in.pose);
}

void LandingController::StepDescend(double t, double dt, const LandingInputs& in) {
  if (HandleLoss(t, in)) return;
  if (last_gear_height_ <= params_.tuning.final_height) {
    return Transition(LandingState::kFinalDescent, t, "final_height reached", in);
  }
  // Fig. 3.11: lower Z_d by Z_step only when all conditions hold; near the surface, less often
  // (speed limit h_gear / descent_time_constant, floor final_descent_speed).
  const double v_limit = std::max(params_.tuning.final_descent_speed,
                                  last_gear_height_ / params_.tuning.descent_time_constant);
  const double period = std::max(params_.tuning.step_period, params_.tuning.z_step / v_limit);
  if (cond_.All() && t - last_step_t_ >= period) {
    Lower(params_.tuning.z_step);
    last_step_t_ = t;
  }
  cmd_ = hover_.Step(t, dt, Target(z_d_), in.pose);
}

bool LandingController::HorizontalGuard(double t, const LandingInputs& in) const {
  const Vec3 p = PositionNow(t, in.pose);
  const double xy_error =
      std::hypot(params_.tuning.target_x - p.x(), params_.tuning.target_y - p.y());
  return xy_error <= params_.tuning.final_max_xy_error &&
         VelocityNow(in).head<2>().norm() <= params_.tuning.final_max_xy_speed;
}

Vec3 LandingController::VelocityNow(const LandingInputs& in) const {
  return in.pose.has_velocity ? in.pose.v_G_B : hover_.last_velocity_G();
}

Eigen::Vector2d LandingController::PredictedTouchdown(const Vec3& p, const Vec3& v) const {
  // Free fall from the gear height, the horizontal velocity kept (drag is ~1 % over 0.1 s).
  const double h = std::max(0.0, GearHeight(p.z()));
  const double t_fall = std::sqrt(2.0 * h / hover_params_.gravity);
  return p.head<2>() + v.head<2>() * t_fall;
}

bool LandingController::ContactSoft(const LandingInputs& in) const {
  if (!in.has_board_motion) return true;
  const double v_z = VelocityNow(in).z();
  const double g = hover_params_.gravity + in.board_accel_G.z();
  const double h = std::max(0.0, last_gear_height_);
  return std::sqrt(v_z * v_z + 2.0 * std::max(0.0, g) * h) <= params_.tuning.cut_max_contact_speed;
}

bool LandingController::FootprintOnPad(const Eigen::Vector2d& p_xy, double yaw) const {
  if (!params_.pad.present) return true;
  const double c = std::cos(yaw), s = std::sin(yaw), d = params_.vehicle.gear_spread;
  const double inset = params_.vehicle.foot_radius + params_.tuning.pad_margin;
  for (const double sx : {-1.0, 1.0}) {
    for (const double sy : {-1.0, 1.0}) {
      // Foot (sx d, sy d) of B rotated into G by the heading.
      const Eigen::Vector2d foot =
          p_xy + Eigen::Vector2d(c * sx * d - s * sy * d, s * sx * d + c * sy * d);
      if (!(foot.x() - inset >= params_.pad.min_G.x() &&
            foot.x() + inset <= params_.pad.max_G.x() &&
            foot.y() - inset >= params_.pad.min_G.y() &&
            foot.y() + inset <= params_.pad.max_G.y())) {
        return false;
      }
    }
  }
  return true;
}

void LandingController::StepFinalDescent(double t, double dt, const LandingInputs& in) {
  if (HandleLoss(t, in)) return;
  const bool guard = HorizontalGuard(t, in);
  if (last_gear_height_ <= params_.tuning.cut_height) {
    // What the vehicle does at the cut is where it lands: wait (Z_d held) for the guard; after
    // final_cut_wait accept any cut whose predicted touchdown is near the target with the feet
    // on the pad; failing that too, back up and try again (kRealign) rather than cut blind.
    if (std::isnan(below_cut_since_)) {
      below_cut_since_ = t;
      // Over a moving board, hold here, not at the ramp's set point, which leads the vehicle
      // by its lag (~2.5 cm): below cut_height the camera soon sees too little of the board to
      // detect it, and a blind hold beside a moving deck loses it.
      if (in.has_board_motion) z_d_ = ClampZd(PositionNow(t, in.pose).z());
    }
    const double below = t - below_cut_since_;
    const Vec3 p = PositionNow(t, in.pose);
    const Eigen::Vector2d p_td = PredictedTouchdown(p, VelocityNow(in));
    const bool on_pad = FootprintOnPad(p_td, in.pose.yaw) && ContactSoft(in);
    if (guard && on_pad) {
      return Transition(LandingState::kMotorsOff, t, "rotors cut at cut_height", in);
    }
    if (below >= params_.tuning.final_cut_wait && on_pad &&
        (p_td - Eigen::Vector2d(params_.tuning.target_x, params_.tuning.target_y)).norm() <=
            params_.tuning.cut_max_xy_error) {
      return Transition(LandingState::kMotorsOff, t,
                        "rotors cut: predicted touchdown within cut_max_xy_error", in);
    }
    if (below >= params_.tuning.final_cut_wait + params_.tuning.final_relaxed_wait) {
      if (final_retries_used_ < params_.tuning.max_final_retries) {
        return Transition(LandingState::kRealign, t, "cut not safe in time: re-aligning", in);
      }
      EnterLastResort(t, "final descent retries exhausted", in);
      // Hold the target, not the drifted point of the last attempt.
      hold_p_G_.head<2>() = Eigen::Vector2d(params_.tuning.target_x, params_.tuning.target_y);
      return;
    }
  } else if (guard && cond_.height_ok) {
    Lower(params_.tuning.final_descent_speed * dt);
  }
  cmd_ = hover_.Step(t, dt, Target(z_d_), in.pose);
}

void LandingController::StepRealign(double t, double dt, const LandingInputs& in) {
  if (HandleLoss(t, in)) return;
  if (last_gear_height_ > params_.tuning.cut_height && HorizontalGuard(t, in)) {
    return Transition(LandingState::kFinalDescent, t, "re-aligned: retrying the final descent", in);
  }
  if (t - state_entry_t_ >= params_.tuning.realign_timeout) {
    return Transition(LandingState::kFinalDescent, t, "realign_timeout: retrying the final descent",
                      in);
  }
  cmd_ = hover_.Step(t, dt, Target(z_d_), in.pose);
}

void LandingController::StepHoldLost(double t, double dt, const LandingInputs& in) {
  if (BoardVisible(t, in)) {
    return Transition(resume_state_, t, "board reacquired: resuming", in, /*run_entry=*/false);
  }
  if (t - state_entry_t_ >= params_.tuning.hold_timeout) {
    if (retries_used_ < params_.tuning.max_retries) {
      return Transition(LandingState::kClimbSearch, t, "hold_timeout: climbing to search", in);
    }
    return EnterLastResort(t, "board lost: retries exhausted", in);
  }
  if (BlindExcursion(t, in) > params_.tuning.max_blind_excursion) {
    return EnterLastResort(t, "board lost: max_blind_excursion", in);
  }
  cmd_ = PoseUsable(t, in) ? hover_.Step(t, dt, Target(z_d_), in.pose)
                           : BlindStep(t, in, 0.0, params_.tuning.climb_speed, 0.0, 0.0);
}

void LandingController::StepClimbSearch(double t, double dt, const LandingInputs& in) {
  if (BoardVisible(t, in))
    return Transition(LandingState::kAlign, t, "board reacquired: retry", in);
  if (t - state_entry_t_ >= params_.tuning.search_timeout) {
    return EnterLastResort(t, "board not found: search_timeout", in);
  }
  if (BlindExcursion(t, in) > params_.tuning.max_blind_excursion) {
    return EnterLastResort(t, "board not found: max_blind_excursion", in);
  }
  if (PoseUsable(t, in)) {
    // The blind climb, if the pose goes, covers what is left from here.
    blind_since_ = t;
    blind_climb_ = std::max(0.0, climb_target_z_ - PositionNow(t, in.pose).z());
    cmd_ = hover_.Step(t, dt, Target(climb_target_z_), in.pose);
    return;
  }
  const double tau = t - blind_since_;
  const double a = params_.tuning.search_climb_accel, v_max = params_.tuning.climb_speed;
  cmd_ = BlindStep(t, in, blind_climb_, v_max, ClimbSpeed(tau, blind_climb_, a, v_max),
                   ClimbProfile(tau, blind_climb_, a, v_max));
}

void LandingController::StepLandInPlace(double t, double dt, const LandingInputs& in) {
  if (PoseUsable(t, in)) {
    const Vec3 p = PositionNow(t, in.pose);
    // Below cut_height the cut waits (Z_d held, the position loop re-centring on the hold
    // point) while the feet would land off the pad: where it tips over the edge.
    const bool low = last_gear_height_ <= params_.tuning.cut_height;
    if (low && FootprintOnPad(PredictedTouchdown(p, VelocityNow(in)), in.pose.yaw)) {
      return Transition(LandingState::kMotorsOff, t, "rotors cut at cut_height (land in place)",
                        in);
    }
    blind_since_ = t;
    // With the board back in view, do not come down displaced (the dead reckoning drifted).
    const double xy_error = (hold_p_G_.head<2>() - p.head<2>()).norm();
    bool pause = low;
    // (The pose is re-anchored by a detection since entry: the board was seen again.)
    if (in.t_detection > state_entry_t_ && xy_error > 2.0 * params_.tuning.final_max_xy_error) {
      if (std::isnan(land_pause_since_)) land_pause_since_ = t;
      pause = t - land_pause_since_ < params_.tuning.final_cut_wait;
    }
    if (!pause) Lower(params_.tuning.land_speed * dt);
    HoverTarget target;
    target.p_G_d = Vec3(hold_p_G_.x(), hold_p_G_.y(), z_d_);
    target.yaw_d = in.pose.yaw;  // no heading demand: land as we are
    target.v_G_d = Vec3(0.0, 0.0, z_d_rate_);
    target.a_G_d = board_accel_G_;
    cmd_ = hover_.Step(t, dt, target, in.pose);
    return;
  }
  // Never seen: no fusion, the autopilot's climb rate is the vertical reference (also when the
  // fusion is gone, as in BlindStep), nothing is below that the descent could hurt, and the
  // drift grows with time.
  const bool never_seen = !have_seen_p_;
  const bool altitude = BaroVertical(t, in);
  if (altitude || VelocityUsable(t, in)) {
    // Blind on the autopilot's climb rate (else the propagated velocity): descend at
    // land_speed; below the learnt hover thrust (by blind_land_margin) until the estimate says
    // we do, so the descent cannot stall.
    const double v_z = altitude ? in.climb_rate : in.pose.v_G_B.z();
    const double v_d = altitude ? params_.tuning.blind_land_speed : params_.tuning.land_speed;
    const double a_z_max = v_z > -v_d ? hover_.trim().z() - params_.tuning.blind_land_margin
                                      : std::numeric_limits<double>::infinity();
    cmd_ = hover_.BlindVertical(t, v_z, -v_d, 0.0, a_z_max);
    HoldBlindHeading(in, &cmd_);
    // Turning, faster than kAcquire's sweep (no image to blur): the autopilot's body-fixed
    // attitude drift averages out instead of carrying the blind vehicle one way.
    if (never_seen) {
      cmd_.yaw_rate = std::min(2.0 * params_.tuning.acquire_yaw_rate, hover_params_.max_yaw_rate);
    }
    return;
  }
  // Blind open loop: accelerate down to land_speed, then coast at constant speed until
  // touchdown.
  const double tau = t - blind_since_;
  cmd_ = hover_.Blind(t, tau < params_.tuning.land_speed / params_.tuning.land_accel
                             ? -params_.tuning.land_accel
                             : 0.0);
  HoldBlindHeading(in, &cmd_);
}

void LandingController::StepAbortHover(double t, double dt, const LandingInputs& in) {
  if (PoseUsable(t, in)) {
    HoverTarget target;
    target.p_G_d = hold_p_G_;
    target.yaw_d = in.pose.yaw;
    target.a_G_d = board_accel_G_;
    cmd_ = hover_.Step(t, dt, target, in.pose);
  } else {
    cmd_ = BlindStep(t, in, 0.0, params_.tuning.climb_speed, 0.0, 0.0);
  }
}

void LandingController::StepMotorsOff(double t, double dt, const LandingInputs& in) {
  cmd_ = Trpy{};
}

LandingOutputs LandingController::Step(double t, double dt, const LandingInputs& in) {
  if (!std::isfinite(t) || !std::isfinite(dt) || !(dt > 0.0)) return out_;
  if (!started_) {
    started_ = true;
    state_entry_t_ = t;
    reason_ = "start";
    // At the start the vehicle holds still: the attitude it holds is the trim of blind flight.
    if (in.has_attitude) hover_.SeedTrim(in.attitude_roll, in.attitude_pitch);
  }
  changed_ = false;
  blind_step_ = false;
  lowered_ = 0.0;
  board_accel_G_ = in.has_board_motion ? in.board_accel_G : Vec3::Zero();
  UpdatePerception(t, dt, in);
  if (in.touchdown_detected && state_ != LandingState::kMotorsOff) {
    Transition(LandingState::kMotorsOff, t, "touchdown detected", in);
  }
  // A transition hands the step to the new state's function (guards run before any command is
  // computed, so no PID is updated twice in one step). Chains are short; 8 bounds them.
  for (int i = 0; i < 8; ++i) {
    const LandingState s = state_;
    switch (s) {
      case LandingState::kAcquire:
        StepAcquire(t, dt, in);
        break;
      case LandingState::kAlign:
        StepAlign(t, dt, in);
        break;
      case LandingState::kDescend:
        StepDescend(t, dt, in);
        break;
      case LandingState::kFinalDescent:
        StepFinalDescent(t, dt, in);
        break;
      case LandingState::kRealign:
        StepRealign(t, dt, in);
        break;
      case LandingState::kHoldLost:
        StepHoldLost(t, dt, in);
        break;
      case LandingState::kClimbSearch:
        StepClimbSearch(t, dt, in);
        break;
      case LandingState::kLandInPlace:
        StepLandInPlace(t, dt, in);
        break;
      case LandingState::kAbortHover:
        StepAbortHover(t, dt, in);
        break;
      case LandingState::kMotorsOff:
        StepMotorsOff(t, dt, in);
        break;
    }
    if (state_ == s) break;
  }
  // Feed-forward of the descent rate for the next step: steps of Z_d averaged over
  // 2 step_period (ramps are exact after the filter settles); any other state stops it.
  const bool descending = state_ == LandingState::kDescend ||
                          state_ == LandingState::kFinalDescent ||
                          state_ == LandingState::kLandInPlace;
  if (!descending) {
    z_d_rate_ = 0.0;
  } else if (state_ != LandingState::kDescend) {
    // Continuous ramps: the exact rate of this step. A filtered rate would keep feeding a
    // descent forward for ~0.4 s after the ramp pauses and carry the vehicle below Z_d.
    z_d_rate_ = -lowered_ / dt;
  } else {
    const double tau = std::max(2.0 * params_.tuning.step_period, 0.2);
    z_d_rate_ += Alpha(dt, tau) * (-lowered_ / dt - z_d_rate_);
  }

  if (!blind_step_) {
    blind_alt_ref_ = std::numeric_limits<double>::quiet_NaN();
    blind_yaw0_ = std::numeric_limits<double>::quiet_NaN();
    blind_v0_A_.reset();
    blind_p0_A_.reset();
  }

  LandingOutputs out;
  out.trpy = cmd_;
  out.motors_on = state_ != LandingState::kMotorsOff;
  out.state = state_;
  out.reason = reason_;
  out.state_changed = changed_;
  out.state_entry_t = state_entry_t_;
  switch (state_) {
    case LandingState::kLandInPlace:
    case LandingState::kAbortHover:
      out.target.p_G_d = Vec3(hold_p_G_.x(), hold_p_G_.y(),
                              state_ == LandingState::kAbortHover ? hold_p_G_.z() : z_d_);
      out.target.yaw_d = in.pose.yaw;
      break;
    case LandingState::kClimbSearch:
      out.target = Target(climb_target_z_);
      break;
    default:
      out.target = Target(z_d_);
  }
  out.gear_height = last_gear_height_;
  out.board_visible = BoardVisible(t, in);
  out.retries_used = retries_used_;
  out.final_retries_used = final_retries_used_;
  out.conditions = cond_;
  out.final = state_ == LandingState::kMotorsOff || state_ == LandingState::kAbortHover;
  out_ = out;
  return out;
}

}  // namespace quadland::controller
