// Trial observers (see trial_observers.h).
#include "sim/trial_observers.h"

#include <cmath>
#include <functional>
#include <iomanip>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace quadland::sim {
namespace {

struct TraceRow {
  const VehicleState& truth;
  const AutopilotOutput& autopilot;
  const flight::StepRecord& step;
  const estimator::FusionState& fs() const { return *step.fusion; }
  const estimator::FrameEstimate& frame() const { return *step.frame; }
  const controller::DescentConditions& cond() const { return step.landing.conditions; }
};

struct Column {
  const char* name;
  std::function<void(std::ostream&, const TraceRow&)> write;
};

template <typename F>
Column Num(const char* name, F f) {
  return {name, [f](std::ostream& o, const TraceRow& r) { o << f(r); }};
}

Vec3 VbpeaPosition(const estimator::FrameEstimate& e) {
  return e.vbpea.ok ? Vec3(e.vbpea.T_G_B.translation()) : Vec3::Constant(NAN);
}

Vec3 VbheaPosition(const estimator::FrameEstimate& e) {
  return e.vbhea_imu.ok      ? e.vbhea_imu.p_G_B
         : e.vbhea_thesis.ok ? e.vbhea_thesis.p_G_B
                             : Vec3::Constant(NAN);
}

const std::vector<Column>& TraceColumns() {
  using R = const TraceRow&;
  static const std::vector<Column> columns = {
      Num("t", [](R r) { return r.step.t; }),
      Num("x", [](R r) { return r.truth.p_G_B.x(); }),
      Num("y", [](R r) { return r.truth.p_G_B.y(); }),
      Num("z", [](R r) { return r.truth.p_G_B.z(); }),
      Num("roll", [](R r) { return EulerFromRotation(r.truth.R_G_B).roll; }),
      Num("pitch", [](R r) { return EulerFromRotation(r.truth.R_G_B).pitch; }),
      Num("yaw", [](R r) { return EulerFromRotation(r.truth.R_G_B).yaw; }),
      Num("vx", [](R r) { return r.truth.v_G.x(); }),
      Num("vy", [](R r) { return r.truth.v_G.y(); }),
      Num("vz", [](R r) { return r.truth.v_G.z(); }),
      Num("est_valid", [](R r) { return r.fs().initialized ? 1 : 0; }),
      Num("est_x", [](R r) { return r.fs().p_G_B.x(); }),
      Num("est_y", [](R r) { return r.fs().p_G_B.y(); }),
      Num("est_z", [](R r) { return r.fs().p_G_B.z(); }),
      Num("est_yaw", [](R r) { return r.fs().yaw; }),
      Num("est_sigma", [](R r) { return r.fs().PositionSigma(); }),
      Num("vbpea_x", [](R r) { return VbpeaPosition(r.frame()).x(); }),
      Num("vbpea_y", [](R r) { return VbpeaPosition(r.frame()).y(); }),
      Num("vbpea_z", [](R r) { return VbpeaPosition(r.frame()).z(); }),
      Num("vbhea_x", [](R r) { return VbheaPosition(r.frame()).x(); }),
      Num("vbhea_y", [](R r) { return VbheaPosition(r.frame()).y(); }),
      Num("vbhea_z", [](R r) { return VbheaPosition(r.frame()).z(); }),
      Num("cmd_thrust", [](R r) { return r.step.command.trpy.thrust; }),
      Num("cmd_roll", [](R r) { return r.step.command.trpy.roll; }),
      Num("cmd_pitch", [](R r) { return r.step.command.trpy.pitch; }),
      Num("cmd_yaw_rate", [](R r) { return r.step.command.trpy.yaw_rate; }),
      Num("ap_roll_est", [](R r) { return r.autopilot.estimate.roll; }),
      Num("ap_pitch_est", [](R r) { return r.autopilot.estimate.pitch; }),
      {"state", [](std::ostream& o, R r) { o << controller::ToString(r.step.landing.state); }},
      Num("z_d", [](R r) { return r.step.landing.target.p_G_d.z(); }),
      Num("stable", [](R r) { return r.cond().stable; }),
      Num("centered", [](R r) { return r.cond().centered; }),
      Num("image_slow", [](R r) { return r.cond().image_slow; }),
      Num("height_ok", [](R r) { return r.cond().height_ok; }),
      Num("yaw_ok", [](R r) { return r.cond().yaw_ok; }),
      Num("motors_on", [](R r) { return r.step.command.motors_on; }),
      Num("frames_used", [](R r) { return r.step.frames_used; }),
      Num("in_contact", [](R r) { return r.truth.in_contact; }),
      Num("ref_u", [](R r) { return r.step.ref_pixel.x(); }),
      Num("ref_v", [](R r) { return r.step.ref_pixel.y(); }),
      Num("image_speed", [](R r) { return r.cond().image_speed; }),
      Num("est_vx", [](R r) { return r.fs().v_G.x(); }),
      Num("est_vy", [](R r) { return r.fs().v_G.y(); }),
      Num("est_vz", [](R r) { return r.fs().v_G.z(); }),
      Num("prior_bias_roll", [](R r) { return r.step.prior_bias_roll; }),
      Num("prior_bias_pitch", [](R r) { return r.step.prior_bias_pitch; }),
      Num("ap_pitch_bias", [](R r) { return r.autopilot.pitch_bias; }),
  };
  return columns;
}

}  // namespace

TraceWriter::TraceWriter(const std::string& path) {
  if (path.empty()) return;
  out_.open(path);
  if (!out_) throw std::runtime_error("cannot write " + path);
  out_ << std::setprecision(9);
  const auto& columns = TraceColumns();
  for (std::size_t i = 0; i < columns.size(); ++i) out_ << (i ? "," : "") << columns[i].name;
  out_ << '\n';
}

void TraceWriter::Write(const VehicleState& truth, const AutopilotOutput& autopilot,
                        const flight::StepRecord& step) {
  if (!enabled()) return;
  const TraceRow row{truth, autopilot, step};
  const auto& columns = TraceColumns();
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (i) out_ << ',';
    columns[i].write(out_, row);
  }
  out_ << '\n';
}

VideoWriter::VideoWriter(const std::string& path, double fps, int width, int height) {
  if (path.empty()) return;
  video_.open(path, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps, cv::Size(width, height),
              true);
  if (!video_.isOpened()) throw std::runtime_error("cannot write video " + path);
}

void VideoWriter::Write(const flight::FrameEvent& frame, const estimator::FrameEstimate& estimate,
                        const char* state, double z) {
  if (!enabled()) return;
  cv::Mat bgr;
  cv::cvtColor(frame.image, bgr, cv::COLOR_GRAY2BGR);
  for (const auto& m : estimate.detections.markers) {
    for (int i = 0; i < 4; ++i) {
      cv::line(bgr, m.corners[i], m.corners[(i + 1) % 4], cv::Scalar(0, 255, 0), 1, cv::LINE_AA);
    }
    cv::putText(bgr, std::to_string(m.id), m.corners[0], cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 255), 1);
  }
  std::ostringstream label;
  label << std::fixed << std::setprecision(2) << "t " << frame.t_capture << " s  " << state
        << "  z " << z;
  cv::putText(bgr, label.str(), cv::Point(8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5,
              cv::Scalar(0, 255, 255), 1);
  video_.write(bgr);
}

}  // namespace quadland::sim
