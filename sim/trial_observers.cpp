// Trial observers (see trial_observers.h).
#include "sim/trial_observers.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "flight/step_log.h"

namespace quadland::sim {
namespace {

struct Truth {
  const VehicleState& state;
  const AutopilotOutput& autopilot;
};

#define QL_COL(name, expr)                                     \
  flight::CsvColumn<Truth> {                                   \
    name, [](std::ostream& o, const Truth& r) { o << (expr); } \
  }

const std::vector<flight::CsvColumn<Truth>>& TruthColumns() {
  static const std::vector<flight::CsvColumn<Truth>> columns = {
      QL_COL("x", r.state.p_G_B.x()),
      QL_COL("y", r.state.p_G_B.y()),
      QL_COL("z", r.state.p_G_B.z()),
      QL_COL("roll", EulerFromRotation(r.state.R_G_B).roll),
      QL_COL("pitch", EulerFromRotation(r.state.R_G_B).pitch),
      QL_COL("yaw", EulerFromRotation(r.state.R_G_B).yaw),
      QL_COL("vx", r.state.v_G.x()),
      QL_COL("vy", r.state.v_G.y()),
      QL_COL("vz", r.state.v_G.z()),
      QL_COL("in_contact", r.state.in_contact),
      QL_COL("ap_roll_est", r.autopilot.estimate.roll),
      QL_COL("ap_pitch_est", r.autopilot.estimate.pitch),
      QL_COL("ap_pitch_bias", r.autopilot.pitch_bias),
  };
  return columns;
}

struct DeckRow {
  const DeckState& deck;
  const VehicleState& state;
  const flight::StepRecord& step;
  // [m/s] velocity in G of the deck's point under the CM, in D's axes.
  Vec3 v_D() const { return deck.T_G_D.linear().transpose() * deck.PointVelocity(state.p_G_B); }
};

#define QL_DECK_COL(name, expr)                                  \
  flight::CsvColumn<DeckRow> {                                   \
    name, [](std::ostream& o, const DeckRow& r) { o << (expr); } \
  }

const std::vector<flight::CsvColumn<DeckRow>>& DeckColumns() {
  static const std::vector<flight::CsvColumn<DeckRow>> columns = {
      QL_DECK_COL("deck_x", r.deck.T_G_D.translation().x()),
      QL_DECK_COL("deck_y", r.deck.T_G_D.translation().y()),
      QL_DECK_COL("deck_z", r.deck.T_G_D.translation().z()),
      QL_DECK_COL("deck_roll", EulerFromRotation(r.deck.T_G_D.linear()).roll),
      QL_DECK_COL("deck_pitch", EulerFromRotation(r.deck.T_G_D.linear()).pitch),
      QL_DECK_COL("deck_yaw", EulerFromRotation(r.deck.T_G_D.linear()).yaw),
      QL_DECK_COL("deck_vx", r.v_D().x()),
      QL_DECK_COL("deck_vy", r.v_D().y()),
      QL_DECK_COL("deck_vz", r.v_D().z()),
      QL_DECK_COL("board_motion_valid", r.step.board_motion->valid),
      QL_DECK_COL("board_vx", r.step.board_motion->v_D.x()),
      QL_DECK_COL("board_vy", r.step.board_motion->v_D.y()),
      QL_DECK_COL("board_vz", r.step.board_motion->v_D.z()),
  };
  return columns;
}

#undef QL_DECK_COL
#undef QL_COL

}  // namespace

TraceWriter::TraceWriter(const std::string& path, bool deck_columns)
    : path_(path), deck_columns_(deck_columns) {
  if (path.empty()) return;
  out_.open(path);
  if (!out_) throw std::runtime_error("cannot write " + path);
  out_ << std::setprecision(9);
  flight::WriteCsvHeader(out_, flight::StepColumns(), true);
  flight::WriteCsvHeader(out_, TruthColumns(), false);
  if (deck_columns_) flight::WriteCsvHeader(out_, DeckColumns(), false);
  out_ << '\n';
}

void TraceWriter::Write(const VehicleState& truth, const AutopilotOutput& autopilot,
                        const flight::StepRecord& step, const DeckState& deck) {
  if (!enabled()) return;
  flight::WriteCsvRow(out_, flight::StepColumns(), step, true);
  flight::WriteCsvRow(out_, TruthColumns(), Truth{truth, autopilot}, false);
  if (deck_columns_) flight::WriteCsvRow(out_, DeckColumns(), DeckRow{deck, truth, step}, false);
  out_ << '\n';
  if (!out_) Fail();
}

void TraceWriter::Finish() {
  if (!enabled()) return;
  out_.close();
  if (!out_) Fail();
}

void TraceWriter::Fail() const {
  // errno still holds the failed write's reason (ENOSPC, EIO, EFBIG).
  throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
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
