// Step record columns (see step_log.h).
#include "flight/step_log.h"

#include <cmath>

namespace quadland::flight {
namespace {

using R = const StepRecord&;
using Col = CsvColumn<StepRecord>;

Vec3 VbpeaPosition(const estimator::FrameEstimate& e) {
  return e.vbpea.ok ? Vec3(e.vbpea.T_G_B.translation()) : Vec3::Constant(NAN);
}

Vec3 VbheaPosition(const estimator::FrameEstimate& e) {
  return e.vbhea_imu.ok      ? e.vbhea_imu.p_G_B
         : e.vbhea_thesis.ok ? e.vbhea_thesis.p_G_B
                             : Vec3::Constant(NAN);
}

#define QL_COL(name, expr)                          \
  Col {                                             \
    name, [](std::ostream& o, R r) { o << (expr); } \
  }

}  // namespace

const std::vector<CsvColumn<StepRecord>>& StepColumns() {
  static const std::vector<Col> columns = {
      QL_COL("t", r.t),
      QL_COL("est_valid", r.fusion->initialized ? 1 : 0),
      QL_COL("est_x", r.fusion->p_G_B.x()),
      QL_COL("est_y", r.fusion->p_G_B.y()),
      QL_COL("est_z", r.fusion->p_G_B.z()),
      QL_COL("est_yaw", r.fusion->yaw),
      QL_COL("est_sigma", r.fusion->PositionSigma()),
      QL_COL("est_vx", r.fusion->v_G.x()),
      QL_COL("est_vy", r.fusion->v_G.y()),
      QL_COL("est_vz", r.fusion->v_G.z()),
      QL_COL("vbpea_x", VbpeaPosition(*r.frame).x()),
      QL_COL("vbpea_y", VbpeaPosition(*r.frame).y()),
      QL_COL("vbpea_z", VbpeaPosition(*r.frame).z()),
      QL_COL("vbhea_x", VbheaPosition(*r.frame).x()),
      QL_COL("vbhea_y", VbheaPosition(*r.frame).y()),
      QL_COL("vbhea_z", VbheaPosition(*r.frame).z()),
      QL_COL("cmd_valid", r.command.valid),
      QL_COL("cmd_thrust", r.command.trpy.thrust),
      QL_COL("cmd_roll", r.command.trpy.roll),
      QL_COL("cmd_pitch", r.command.trpy.pitch),
      QL_COL("cmd_yaw_rate", r.command.trpy.yaw_rate),
      QL_COL("motors_on", r.command.motors_on),
      QL_COL("state", controller::ToString(r.landing.state)),
      QL_COL("z_d", r.landing.target.p_G_d.z()),
      QL_COL("stable", r.landing.conditions.stable),
      QL_COL("centered", r.landing.conditions.centered),
      QL_COL("image_slow", r.landing.conditions.image_slow),
      QL_COL("height_ok", r.landing.conditions.height_ok),
      QL_COL("yaw_ok", r.landing.conditions.yaw_ok),
      QL_COL("image_speed", r.landing.conditions.image_speed),
      QL_COL("frames_used", r.frames_used),
      QL_COL("ref_u", r.ref_pixel.x()),
      QL_COL("ref_v", r.ref_pixel.y()),
      QL_COL("prior_bias_roll", r.prior_bias_roll),
      QL_COL("prior_bias_pitch", r.prior_bias_pitch),
  };
  return columns;
}

#undef QL_COL

}  // namespace quadland::flight
