// The referee of a landing trial: watches the true vehicle after every physics step, decides when
// the trial is over and classifies its outcome (sim/trial_result.h). It reads the flight stack's
// outputs (the controller's state, the rotor cut) but never feeds anything back, except the
// gear's contact switch, which is a sensor of the world.
#pragma once

#include <string>

#include "controller/landing.h"
#include "sim/dynamics.h"
#include "sim/scene.h"
#include "sim/trial.h"

namespace quadland::sim {

class TrialMonitor {
 public:
  explicit TrialMonitor(const Scene& scene);

  // A control step at t ended with these outputs (motors_on false: the rotors are cut).
  void OnControl(double t, const controller::LandingOutputs& landing, bool motors_on);
  // The world after the physics step that started at t (now: the state after it, v_before: the
  // velocity before it, deck: the dock's deck after it). Contact speed, rest and the rest tilt
  // are taken relative to the deck, the touchdown point in its frame D (= G for a static dock).
  void AfterStep(double t, double dt, const VehicleState& now, const Vec3& v_before,
                 const DeckState& deck);

  // The gear's contact switch: in contact for at least 50 ms.
  bool gear_contact() const { return contact_time_ >= 0.05; }
  bool ended() const { return ended_; }

  // The outcome and figures of the trial that ended in state `fin`.
  void Finish(const VehicleState& fin, const DeckState& deck, TrialRun* run) const;

 private:
  const Scene& scene_;
  bool hover_mode_;
  controller::LandingOutputs landing_;
  bool motors_on_ = true;
  TrialResult res_;
  double contact_time_ = 0.0;  // [s] continuous gear contact so far
  bool had_contact_ = false;
  double t_cut_ = -1.0;       // [s] motors cut
  double rest_since_ = -1.0;  // [s] at rest since
  double abort_since_ = -1.0;
  bool crashed_in_flight_ = false;
  bool ended_ = false;
  std::string end_reason_ = "time limit";
  Vec3 hover_max_abs_error_ = Vec3::Zero();
  double hover_time_ = 0.0;
  double simulated_ = 0.0;
  Eigen::Vector2d start_xy_;  // [m] where the CM started
};

}  // namespace quadland::sim
