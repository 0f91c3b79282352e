// The autopilot's precision landing (see precland.h).
#include "sim/precland.h"

#include <algorithm>
#include <cmath>

namespace quadland::sim {
namespace {

using config::Range;
using Vec2 = Eigen::Vector2d;

constexpr double kNavigatorPeriod = 0.05;   // [s] PX4's navigator loop (20 Hz)
constexpr double kPointReachedWait = 2.0;   // [s] precland.cpp: 2000000 us
constexpr double kStateTimeout = 10.0;      // [s] precland.cpp STATE_TIMEOUT
constexpr double kAcquiredSettle = 1.0;     // [s] search: settle after the target is seen
constexpr double kNearGroundTimeout = 0.5;  // [s] descend: target age allowed near the ground
constexpr double kAcceptanceRadius = 10.0;  // [m] NAV_ACC_RAD (the start point is reached)

// PX4 mc_pos_control parameter defaults (mc_pos_control_params.c).
constexpr double kXyP = 0.95, kZP = 1.0;
constexpr double kXyVelP = 1.8, kXyVelI = 0.4, kZVelP = 4.0, kZVelI = 2.0;
constexpr double kXyVelMax = 12.0, kZVelMaxUp = 3.0, kZVelMaxDown = 1.5;
constexpr double kTiltMax = M_PI / 4.0;  // MPC_TILTMAX_AIR 45 deg
constexpr double kYawP = 2.8;            // MC_YAW_P
constexpr double kYawRateMax = 0.785;    // [rad/s] MPC_YAWRAUTO_MAX 45 deg/s

// G <-> NED (onboard/frames.h): (x, -y, -z).
Vec3 Flip(const Vec3& v) { return Vec3(v.x(), -v.y(), -v.z()); }

Vec2 Xy(const Vec3& v) { return v.head<2>(); }

Vec2 LimitNorm(const Vec2& v, double max) {
  const double n = v.norm();
  return n > max ? Vec2(v * (max / n)) : v;
}

// Roll and pitch (Z-Y-X at heading yaw, SPEC §2) whose thrust axis is along thrust_G.
controller::Trpy TiltForThrust(const Vec3& thrust_G, double yaw) {
  const Vec3 z_H = Eigen::AngleAxisd(-yaw, Vec3::UnitZ()) * thrust_G.normalized();
  controller::Trpy u;
  u.roll = std::asin(std::clamp(-z_H.y(), -1.0, 1.0));
  u.pitch = std::atan2(z_H.x(), z_H.z());
  u.thrust = thrust_G.norm();
  return u;
}

}  // namespace

const config::Schema<PrecLandParams>& PrecLandParamsSchema() {
  using P = PrecLandParams;
  static const config::Schema<P> schema = [] {
    config::Schema<P> s("precland params");
    s.Number("pld_btout", &P::pld_btout, "s", "[0, 50]",
             "target lost after this long without a message (PLD_BTOUT)");
    s.Number("pld_hacc_rad", &P::pld_hacc_rad, "m", "[0, 10]",
             "horizontal acceptance radius to descend (PLD_HACC_RAD)");
    s.Number("pld_fappr_alt", &P::pld_fappr_alt, "m", "[0, 10]",
             "final approach below this height above the target (PLD_FAPPR_ALT)");
    s.Number("pld_srch_alt", &P::pld_srch_alt, "m", "[0, 100]",
             "search altitude above home (PLD_SRCH_ALT)");
    s.Number("pld_srch_tout", &P::pld_srch_tout, "s", "[0, 100]",
             "search time before a plain land (PLD_SRCH_TOUT)");
    s.Integer("pld_max_srch", &P::pld_max_srch, "", "[0, 100]",
              "searches allowed after losing the target (PLD_MAX_SRCH)");
    s.Number("mpc_land_speed", &P::mpc_land_speed, "m/s", "(0, 5]",
             "descent speed (MPC_LAND_SPEED)");
    s.Number("mpc_xy_cruise", &P::mpc_xy_cruise, "m/s", "(0, 20]",
             "approach setpoint's slew speed limit (MPC_XY_CRUISE)");
    s.Number("mpc_acc_hor", &P::mpc_acc_hor, "m/s^2", "(0, 15]",
             "approach setpoint's slew acceleration limit (MPC_ACC_HOR)");
    s.Removed("nav_vel_sigma", "the autopilot's horizontal error is the vehicle's gnss.vel_sigma");
    s.Removed("nav_vel_tau", "the autopilot's horizontal error is the vehicle's gnss.vel_tau");
    s.Removed("nav_pos_tau", "the autopilot's horizontal error is the vehicle's gnss.pos_tau");
    s.Choice("land_heading", &P::land_heading_dock, {{"current", false}, {"dock", true}},
             "heading held while landing: the start's (PX4's default) or the dock's");
    return s;
  }();
  return schema;
}

PrecLandParams ParsePrecLandParams(config::Map& m) { return PrecLandParamsSchema().Parse(m); }

std::string ToString(PrecLandState s) {
  switch (s) {
    case PrecLandState::kStart:
      return "precland_start";
    case PrecLandState::kHorizontalApproach:
      return "precland_horizontal_approach";
    case PrecLandState::kDescendAboveTarget:
      return "precland_descend_above_target";
    case PrecLandState::kFinalApproach:
      return "precland_final_approach";
    case PrecLandState::kSearch:
      return "precland_search";
    case PrecLandState::kFallback:
      return "precland_fallback";
    case PrecLandState::kDone:
      return "precland_done";
  }
  return "precland_unknown";
}

PrecLandAutopilot::PrecLandAutopilot(const PrecLandParams& params, double mass, double gravity,
                                     double datum, double dock_yaw, const GnssParams& nav,
                                     std::uint64_t seed)
    : p_(params),
      mass_(mass),
      gravity_(gravity),
      datum_(datum),
      dock_yaw_(dock_yaw),
      rng_(seed, Stream::kNavigation),
      nav_error_(nav, &rng_) {}

void PrecLandAutopilot::OnLandingTarget(const onboard::mavlink::LandingTarget& m) {
  if (m.position_valid == 0 || m.frame != onboard::mavlink::kMavFrameLocalNed) return;
  const Vec3 p(m.x, m.y, m.z);
  if (!p.allFinite()) return;
  target_.t = static_cast<double>(m.time_usec) * 1e-6;
  target_.p_ned = p;
  target_updated_ = true;
}

onboard::mavlink::LocalPositionNed PrecLandAutopilot::LocalPosition() const {
  onboard::mavlink::LocalPositionNed m;
  m.time_boot_ms = static_cast<std::uint32_t>(std::llround(nav_.t * 1e3));
  m.x = static_cast<float>(nav_.p_ned.x());
  m.y = static_cast<float>(nav_.p_ned.y());
  m.z = static_cast<float>(nav_.p_ned.z());
  m.vx = static_cast<float>(nav_.v_ned.x());
  m.vy = static_cast<float>(nav_.v_ned.y());
  m.vz = static_cast<float>(nav_.v_ned.z());
  return m;
}

void PrecLandAutopilot::UpdateNav(double t, const NavTruth& truth, const Euler& attitude_G) {
  if (last_t_) nav_error_.Step(t - *last_t_, &rng_);
  nav_.t = t;
  nav_.attitude_G = attitude_G;
  const Eigen::Vector2d &e_p = nav_error_.position(), &e_v = nav_error_.velocity();
  nav_.p_ned = Flip(truth.p_G_B) + Vec3(e_p.x(), e_p.y(), 0.0);
  nav_.v_ned = Flip(truth.v_G) + Vec3(e_v.x(), e_v.y(), 0.0);
  if (baro_) {  // the vertical channel is the barometer's
    nav_.p_ned.z() = -(baro_->alt - datum_);
    nav_.v_ned.z() = -baro_->climb;
  }
}

void PrecLandAutopilot::Step(double t, const NavTruth& truth, const Euler& attitude_estimate_G) {
  UpdateNav(t, truth, attitude_estimate_G);
  if (!activated_) {
    activated_ = true;
    yaw_hold_ = p_.land_heading_dock ? dock_yaw_ : attitude_estimate_G.yaw;
    HoldHere();
    SwitchToStart(t);
  }
  if (t + 1e-12 >= next_nav_t_) {
    Navigate(t);
    while (next_nav_t_ <= t + 1e-12) next_nav_t_ += kNavigatorPeriod;
  }
  if (landed_ && armed_) {  // the land detector disarms at once
    Enter(PrecLandState::kDone, t);
    armed_ = false;
  }
  const double dt = last_t_ ? t - *last_t_ : 0.0;
  last_t_ = t;
  if (!armed_) {
    command_ = controller::Trpy{};
    return;
  }
  Control(dt);
}

// ---- Navigator --------------------------------------------------------------------------

void PrecLandAutopilot::Navigate(double t) {
  // A new message this cycle makes the target valid; an old one (PLD_BTOUT) invalid.
  if (target_updated_) target_valid_ = true;
  if (target_.t < 0 || t - target_.t > p_.pld_btout) target_valid_ = false;
  if (landed_ && state_ != PrecLandState::kDone) {
    Enter(PrecLandState::kDone, t);
    armed_ = false;  // the land detector disarms
  }
  switch (state_) {
    case PrecLandState::kStart:
      RunStart(t);
      break;
    case PrecLandState::kHorizontalApproach:
      RunHorizontalApproach(t);
      break;
    case PrecLandState::kDescendAboveTarget:
      RunDescend(t);
      break;
    case PrecLandState::kSearch:
      RunSearch(t);
      break;
    case PrecLandState::kFinalApproach:  // land at the last setpoint
    case PrecLandState::kFallback:       // land where it is
    case PrecLandState::kDone:
      break;
  }
  target_updated_ = false;
}

bool PrecLandAutopilot::WithinHaccRad() const {
  const Vec2 d = Xy(target_.p_ned) - Xy(nav_.p_ned);
  return std::abs(d.x()) < p_.pld_hacc_rad && std::abs(d.y()) < p_.pld_hacc_rad;
}

bool PrecLandAutopilot::BelowFinalApproachAlt() const {
  return target_valid_ && target_.p_ned.z() - nav_.p_ned.z() < p_.pld_fappr_alt;
}

bool PrecLandAutopilot::CanEnterHorizontalApproach() const {
  return target_updated_ && target_valid_;
}

bool PrecLandAutopilot::DescendConditionHolds(double t) const {
  if (state_ != PrecLandState::kDescendAboveTarget) return target_updated_ && WithinHaccRad();
  if (BelowFinalApproachAlt()) return t - target_.t < kNearGroundTimeout;
  return target_valid_;
}

void PrecLandAutopilot::Enter(PrecLandState s, double t) {
  state_ = s;
  state_start_t_ = t;
}

void PrecLandAutopilot::HoldHere() {
  sp_.p_ned = nav_.p_ned;
  sp_.land = false;
}

bool PrecLandAutopilot::SwitchToStart(double t) {
  if (search_count_ > p_.pld_max_srch) return false;
  sp_.land = false;
  ++search_count_;
  point_reached_t_.reset();
  Enter(PrecLandState::kStart, t);
  return true;
}

void PrecLandAutopilot::SwitchToHorizontalApproach(double t) {
  approach_alt_ned_ = nav_.p_ned.z();
  point_reached_t_.reset();
  Enter(PrecLandState::kHorizontalApproach, t);
}

void PrecLandAutopilot::SwitchToSearch(double t) {
  sp_.p_ned.z() = -p_.pld_srch_alt;  // home is the local origin
  sp_.land = false;
  target_acquired_t_.reset();
  Enter(PrecLandState::kSearch, t);
}

void PrecLandAutopilot::SwitchToFallback(double t) {
  HoldHere();
  sp_.land = true;
  Enter(PrecLandState::kFallback, t);
}

void PrecLandAutopilot::RunStart(double t) {
  if (CanEnterHorizontalApproach()) {
    SwitchToHorizontalApproach(t);
    return;
  }
  if ((Xy(sp_.p_ned) - Xy(nav_.p_ned)).norm() >= kAcceptanceRadius) return;
  if (!point_reached_t_) point_reached_t_ = t;
  if (p_.pld_srch_tout <= 0) {
    SwitchToFallback(t);
  } else if (t - *point_reached_t_ > kPointReachedWait) {
    SwitchToSearch(t);
  }
}

void PrecLandAutopilot::RunHorizontalApproach(double t) {
  // Keep approaching the last known position while it is not reached; once there, the target
  // must be valid.
  if (WithinHaccRad() && !target_valid_) {
    HoldHere();
    if (!SwitchToStart(t)) SwitchToFallback(t);
    return;
  }
  if (DescendConditionHolds(t)) {
    if (!point_reached_t_) point_reached_t_ = t;
    if (t - *point_reached_t_ > kPointReachedWait) {
      Enter(PrecLandState::kDescendAboveTarget, t);
      return;
    }
  }
  if (t - state_start_t_ > kStateTimeout) {
    SwitchToFallback(t);
    return;
  }
  const Vec3 xy = SlewRate(t, target_.p_ned);
  sp_.p_ned = Vec3(xy.x(), xy.y(), approach_alt_ned_);
  sp_.land = false;
}

void PrecLandAutopilot::RunDescend(double t) {
  if (!DescendConditionHolds(t)) {
    if (BelowFinalApproachAlt()) {
      Enter(PrecLandState::kFinalApproach, t);
      return;
    }
    HoldHere();
    if (!SwitchToStart(t)) SwitchToFallback(t);
    return;
  }
  sp_.p_ned.head<2>() = Xy(target_.p_ned);
  sp_.land = true;
}

void PrecLandAutopilot::RunSearch(double t) {
  if (CanEnterHorizontalApproach() && !target_acquired_t_) {
    // Seen: stop climbing, with 1 m of margin.
    target_acquired_t_ = t;
    sp_.p_ned.z() = std::max(sp_.p_ned.z(), nav_.p_ned.z() - 1.0);
  }
  if (target_acquired_t_ && t - *target_acquired_t_ > kAcquiredSettle &&
      CanEnterHorizontalApproach()) {
    SwitchToHorizontalApproach(t);
    return;
  }
  if (t - state_start_t_ > p_.pld_srch_tout) SwitchToFallback(t);
}

// PX4 PrecLand::slewrate: the horizontal setpoint moves toward the target at most at
// mpc_xy_cruise, accelerating at most mpc_acc_hor, and slow enough to stop at it.
Vec3 PrecLandAutopilot::SlewRate(double t, const Vec3& target) {
  const Vec2 goal = Xy(target);
  double dt = 0.0;
  if (!last_slew_t_) {
    dt = kNavigatorPeriod;
    slew_prev_ = Xy(sp_.p_ned);
    slew_prev2_ = slew_prev_ - Xy(nav_.v_ned) * dt;
  } else {
    dt = t - *last_slew_t_;
    if (dt <= 0) return sp_.p_ned;
  }
  last_slew_t_ = t;
  Vec2 sp = slew_prev_ + LimitNorm(goal - slew_prev_, p_.mpc_xy_cruise * dt);
  const Vec2 acc = (sp - 2.0 * slew_prev_ + slew_prev2_) / (dt * dt);
  if (acc.norm() > p_.mpc_acc_hor) {
    sp = 2.0 * slew_prev_ - slew_prev2_ + acc.normalized() * p_.mpc_acc_hor * dt * dt;
  }
  const double stop_speed = std::sqrt(p_.mpc_acc_hor * (slew_prev_ - goal).norm());
  sp = slew_prev_ + LimitNorm(sp - slew_prev_, stop_speed * dt);
  slew_prev2_ = slew_prev_;
  slew_prev_ = sp;
  return Vec3(sp.x(), sp.y(), 0.0);
}

// ---- Position control -------------------------------------------------------------------

void PrecLandAutopilot::Control(double dt) {
  Vec3 vel_sp;
  vel_sp.head<2>() = LimitNorm(kXyP * (Xy(sp_.p_ned) - Xy(nav_.p_ned)), kXyVelMax);
  vel_sp.z() = sp_.land
                   ? p_.mpc_land_speed
                   : std::clamp(kZP * (sp_.p_ned.z() - nav_.p_ned.z()), -kZVelMaxUp, kZVelMaxDown);
  const Vec3 err = vel_sp - nav_.v_ned;
  vel_integral_ += err * dt;
  // Anti-windup: the integral alone may not ask for more than the tilt limit or half of g.
  const double xy_max = gravity_ * std::tan(kTiltMax) / kXyVelI;
  vel_integral_.head<2>() = LimitNorm(vel_integral_.head<2>(), xy_max);
  vel_integral_.z() =
      std::clamp(vel_integral_.z(), -0.5 * gravity_ / kZVelI, 0.5 * gravity_ / kZVelI);
  Vec3 acc_ned;
  acc_ned.head<2>() = kXyVelP * err.head<2>() + kXyVelI * vel_integral_.head<2>();
  acc_ned.z() = kZVelP * err.z() + kZVelI * vel_integral_.z();

  Vec3 thrust_G = mass_ * (Flip(acc_ned) + Vec3(0.0, 0.0, gravity_));
  thrust_G.z() = std::max(thrust_G.z(), 0.1 * mass_ * gravity_);
  const double xy_limit = thrust_G.z() * std::tan(kTiltMax);
  thrust_G.head<2>() = LimitNorm(thrust_G.head<2>(), xy_limit);
  const double yaw = nav_.attitude_G.yaw;
  command_ = TiltForThrust(thrust_G, yaw);
  command_.yaw_rate = std::clamp(kYawP * WrapAngle(yaw_hold_ - yaw), -kYawRateMax, kYawRateMax);
}

}  // namespace quadland::sim
