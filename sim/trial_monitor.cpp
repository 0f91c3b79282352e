// The trial's referee (see trial_monitor.h).
#include "sim/trial_monitor.h"

#include <cmath>

namespace quadland::sim {

TrialMonitor::TrialMonitor(const Scene& scene)
    : scene_(scene),
      hover_mode_(scene.flight.controller.landing.mode == controller::Mode::kHover),
      start_xy_(scene.initial.position.head<2>()) {}

void TrialMonitor::OnControl(double t, const controller::LandingOutputs& landing, bool motors_on) {
  if (motors_on_ && !motors_on) t_cut_ = t;
  motors_on_ = motors_on;
  landing_ = landing;
}

void TrialMonitor::AfterStep(double t, double dt, const VehicleState& now, const Vec3& v_before,
                             const DeckState& deck) {
  const TrialParams& p = scene_.trial;
  const double tilt = TiltAngle(now.R_G_B);
  res_.max_tilt_rad = std::max(res_.max_tilt_rad, tilt);
  res_.max_excursion_m = std::max(res_.max_excursion_m, (now.p_G_B.head<2>() - start_xy_).norm());
  if (now.in_contact) {
    contact_time_ += dt;
    if (!had_contact_) {
      had_contact_ = true;
      const Mat3& R_G_D = deck.T_G_D.linear();
      const Vec3 v_D = R_G_D.transpose() * (v_before - deck.PointVelocity(now.p_G_B));
      res_.v_vertical_contact_mps = -v_D.z();
      res_.v_horizontal_contact_mps = v_D.head<2>().norm();
    }
  } else {
    contact_time_ = 0.0;
  }
  if (!had_contact_ && tilt > p.max_flight_tilt) {
    crashed_in_flight_ = true;
    end_reason_ = "tilt over the flight limit";
    ended_ = true;
  }
  if (!motors_on_) {
    const Vec3 v_rel_G = now.v_G - deck.PointVelocity(now.p_G_B);
    const Vec3 w_rel_B = now.w_B - now.R_G_B.transpose() * deck.w_G;
    const bool at_rest = v_rel_G.norm() < p.rest_speed && w_rel_B.norm() < 0.1;
    if (at_rest) {
      if (rest_since_ < 0) rest_since_ = t;
    } else {
      rest_since_ = -1.0;
    }
    if (rest_since_ >= 0 && t - rest_since_ >= p.rest_time) {
      end_reason_ = "at rest after the cut";
      ended_ = true;
    } else if (t - t_cut_ >= p.settle_timeout) {
      end_reason_ = "settle timeout after the cut";
      ended_ = true;
    }
  }
  if (hover_mode_ && landing_.state == controller::LandingState::kAlign &&
      t - landing_.state_entry_t >= p.hover_settle) {
    const Vec3 err = (now.p_G_B - landing_.target.p_G_d).cwiseAbs();
    hover_max_abs_error_ = hover_max_abs_error_.cwiseMax(err);
    hover_time_ += dt;
  }
  if (landing_.state == controller::LandingState::kAbortHover) {
    if (abort_since_ < 0) abort_since_ = t;
    if (t - abort_since_ >= 2.0) {
      end_reason_ = "failsafe: hover (last resort)";
      ended_ = true;
    }
  }
  simulated_ = t + dt;
}

void TrialMonitor::Finish(const VehicleState& fin, const DeckState& deck, TrialRun* run) const {
  const TrialParams& p = scene_.trial;
  TrialResult& res = run->result;
  res.max_tilt_rad = res_.max_tilt_rad;
  res.max_excursion_m = res_.max_excursion_m;
  res.v_vertical_contact_mps = res_.v_vertical_contact_mps;
  res.v_horizontal_contact_mps = res_.v_horizontal_contact_mps;
  const Mat3 R_D_B = deck.T_G_D.linear().transpose() * fin.R_G_B;
  const Vec3 p_D_B = deck.T_G_D.inverse() * fin.p_G_B;
  const double rest_tilt = TiltAngle(R_D_B);
  if (crashed_in_flight_) {
    res.outcome = Outcome::kCrash;
  } else if (landing_.state == controller::LandingState::kAbortHover) {
    res.outcome = Outcome::kAbortedBoardLost;
  } else if (motors_on_) {
    res.outcome = Outcome::kTimeout;
  } else {
    res.touchdown_xy_D_m = std::array<double, 2>{p_D_B.x(), p_D_B.y()};
    res.touchdown_error_m = p_D_B.head<2>().norm();
    res.yaw_error_rad =
        WrapAngle(EulerFromRotation(R_D_B).yaw - scene_.flight.controller.landing.target_yaw);
    res.time_to_land_s = t_cut_;
    const bool fast = res.v_vertical_contact_mps.value_or(0.0) > p.max_contact_speed;
    const DockParams& d = scene_.dock;
    const bool on_dock = std::abs(p_D_B.x() - d.centre_x) <= 0.5 * d.size_x &&
                         std::abs(p_D_B.y() - d.centre_y) <= 0.5 * d.size_y &&
                         p_D_B.z() > -0.5 * d.height;
    if (fast || rest_tilt > p.max_rest_tilt) {
      res.outcome = Outcome::kCrash;
    } else if (on_dock && *res.touchdown_error_m <= p.target_tolerance) {
      res.outcome = Outcome::kLandedOnTarget;
    } else {
      res.outcome = Outcome::kLandedOffTarget;
    }
  }
  run->hover_mode = hover_mode_;
  run->hover_max_abs_error = hover_max_abs_error_;
  run->hover_time = hover_time_;
  run->hover_ok =
      hover_mode_ && hover_time_ > 0 && hover_max_abs_error_.maxCoeff() <= p.hover_tolerance;
  run->final_state = controller::ToString(landing_.state);
  run->end_reason = end_reason_;
  run->timing.simulated = simulated_;
}

}  // namespace quadland::sim
