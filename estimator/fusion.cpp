#include "estimator/fusion.h"

#include <Eigen/Cholesky>
#include <cmath>

namespace quadland::estimator {

FusionConfig ParseFusionConfig(config::Map& m) {
  using config::Range;
  FusionConfig c;
  c.gravity = m.Number("gravity", c.gravity, Range{0.0, 20.0, true, false});
  c.accel_noise_density =
      m.Number("accel_noise_density", c.accel_noise_density, Range::Closed(0, 10));
  c.tilt_sigma = m.Number("tilt_sigma", c.tilt_sigma, Range::Closed(0, 0.5));
  c.tilt_correlation_time =
      m.Number("tilt_correlation_time", c.tilt_correlation_time, Range{0.0, 100.0, true, false});
  c.gyro_noise_density = m.Number("gyro_noise_density", c.gyro_noise_density, Range::Closed(0, 10));
  c.accel_bias_random_walk =
      m.Number("accel_bias_random_walk", c.accel_bias_random_walk, Range::Closed(0, 10));
  c.initial_velocity_sigma =
      m.Number("initial_velocity_sigma", c.initial_velocity_sigma, Range::Positive(100));
  c.initial_accel_bias_sigma =
      m.Number("initial_accel_bias_sigma", c.initial_accel_bias_sigma, Range::Positive(100));
  c.gate_chi2 = m.Number("gate_chi2", c.gate_chi2, Range::Positive(1e6));
  c.reset_after_rejections =
      m.Integer("reset_after_rejections", c.reset_after_rejections, Range::Closed(1, 1000));
  c.history = m.Number("history", c.history, Range{0.0, 10.0, true, false});
  m.Finish();
  return c;
}

const char* ToString(UpdateStatus s) {
  switch (s) {
    case UpdateStatus::kAccepted:
      return "accepted";
    case UpdateStatus::kInitialized:
      return "initialized";
    case UpdateStatus::kRejected:
      return "rejected";
    case UpdateStatus::kReset:
      return "reset";
    case UpdateStatus::kTooOld:
      return "too_old";
    case UpdateStatus::kInvalid:
      return "invalid";
  }
  return "?";
}

double FusionState::PositionSigma() const {
  return std::sqrt(covariance.block<3, 3>(0, 0).trace());
}

PoseFusion::PoseFusion(const FusionConfig& config) : config_(config) { Publish(); }

void PoseFusion::Propagate(Vec10* xp, Mat10* Pp, double dt, const ImuSample& imu) const {
  Vec10& x = *xp;
  Mat10& P = *Pp;
  const double psi = x(6);
  const Mat3 R = RotationFromEuler({imu.roll, imu.pitch, psi});
  const Vec3 f = imu.accel_B - x.segment<3>(7);
  const Vec3 Rf = R * f;
  const Vec3 a = Rf - Vec3(0, 0, config_.gravity);
  const double c_th = std::cos(imu.pitch);
  const double yaw_rate =
      std::abs(c_th) > 1e-3
          ? (imu.gyro_B.y() * std::sin(imu.roll) + imu.gyro_B.z() * std::cos(imu.roll)) / c_th
          : imu.gyro_B.z();
  // Jacobian F = d x+ / d x.
  Mat10 F = Mat10::Identity();
  const Vec3 dRf_dpsi = Vec3::UnitZ().cross(Rf);  // dR/dpsi = [e_z]x R
  F.block<3, 3>(0, 3) = Mat3::Identity() * dt;
  F.block<3, 1>(0, 6) = 0.5 * dt * dt * dRf_dpsi;
  F.block<3, 3>(0, 7) = -0.5 * dt * dt * R;
  F.block<3, 1>(3, 6) = dt * dRf_dpsi;
  F.block<3, 3>(3, 7) = -dt * R;

  x.segment<3>(0) += x.segment<3>(3) * dt + 0.5 * a * dt * dt;
  x.segment<3>(3) += a * dt;
  x(6) = WrapAngle(psi + yaw_rate * dt);

  // Process noise. The roll/pitch input error is a slowly varying horizontal acceleration error
  // of g * tilt_sigma; as white noise its low-frequency density is 2 sigma^2 tau (first-order
  // Gauss–Markov), which keeps the filter honest during a blackout.
  const double s_tilt = config_.gravity * config_.tilt_sigma;
  const double q_acc_h = config_.accel_noise_density * config_.accel_noise_density +
                         2.0 * s_tilt * s_tilt * config_.tilt_correlation_time;
  const double q_acc_v = config_.accel_noise_density * config_.accel_noise_density;
  Mat10 Q = Mat10::Zero();
  const Vec3 qv(q_acc_h * dt, q_acc_h * dt, q_acc_v * dt);
  for (int i = 0; i < 3; ++i) {
    Q(3 + i, 3 + i) = qv(i);
    Q(i, i) = qv(i) * dt * dt / 3.0;
    Q(i, 3 + i) = Q(3 + i, i) = qv(i) * dt / 2.0;
    Q(7 + i, 7 + i) = config_.accel_bias_random_walk * config_.accel_bias_random_walk * dt;
  }
  Q(6, 6) = config_.gyro_noise_density * config_.gyro_noise_density * dt;
  P = F * P * F.transpose() + Q;
  P = 0.5 * (P + P.transpose());
}

void PoseFusion::Initialise(Vec10* x, Mat10* P, const VisionMeasurement& z) const {
  x->setZero();
  x->segment<3>(0) = z.p_G_B;
  (*x)(6) = WrapAngle(z.yaw);
  P->setZero();
  P->block<3, 3>(0, 0) = z.covariance.block<3, 3>(0, 0);
  (*P)(6, 6) = z.covariance(3, 3);
  P->block<3, 3>(3, 3) =
      Mat3::Identity() * config_.initial_velocity_sigma * config_.initial_velocity_sigma;
  P->block<3, 3>(7, 7) =
      Mat3::Identity() * config_.initial_accel_bias_sigma * config_.initial_accel_bias_sigma;
}

UpdateStatus PoseFusion::Correct(Vec10* x, Mat10* P, bool* initialized, const VisionMeasurement& z,
                                 bool force_reset) {
  if (!*initialized || force_reset) {
    Initialise(x, P, z);
    *initialized = true;
    return force_reset ? UpdateStatus::kReset : UpdateStatus::kInitialized;
  }
  Eigen::Matrix<double, 4, 10> H = Eigen::Matrix<double, 4, 10>::Zero();
  H.block<3, 3>(0, 0) = Mat3::Identity();
  H(3, 6) = 1.0;
  Eigen::Vector4d y;
  y.head<3>() = z.p_G_B - x->segment<3>(0);
  y(3) = WrapAngle(z.yaw - (*x)(6));
  const Eigen::Matrix4d S = H * (*P) * H.transpose() + z.covariance;
  const Eigen::LDLT<Eigen::Matrix4d> ldlt(S);
  if (ldlt.info() != Eigen::Success) return UpdateStatus::kInvalid;
  const double d2 = y.dot(ldlt.solve(y));
  if (!std::isfinite(d2) || d2 > config_.gate_chi2) return UpdateStatus::kRejected;
  const Eigen::Matrix<double, 10, 4> K =
      (*P) * H.transpose() * ldlt.solve(Eigen::Matrix4d::Identity());
  *x += K * y;
  (*x)(6) = WrapAngle((*x)(6));
  // Joseph form keeps P symmetric positive definite.
  const Mat10 IKH = Mat10::Identity() - K * H;
  *P = IKH * (*P) * IKH.transpose() + K * z.covariance * K.transpose();
  *P = 0.5 * (*P + P->transpose());
  return UpdateStatus::kAccepted;
}

void PoseFusion::Predict(double t, double dt, const ImuSample& imu) {
  if (!(dt > 0.0) || !std::isfinite(dt) || !std::isfinite(t)) return;
  history_.push_back(Step{t, dt, imu, initialized_, x_, P_});
  if (initialized_) Propagate(&x_, &P_, dt, imu);
  now_ = t + dt;
  has_time_ = true;
  last_imu_ = imu;
  while (!history_.empty() && history_.front().t < now_ - config_.history) history_.pop_front();
  Publish();
}

UpdateStatus PoseFusion::UpdateVision(const VisionMeasurement& z) {
  if (!z.p_G_B.allFinite() || !std::isfinite(z.yaw) || !z.covariance.allFinite() ||
      !std::isfinite(z.t_capture)) {
    return UpdateStatus::kInvalid;
  }
  if (has_time_ && z.t_capture < now_ - config_.history) return UpdateStatus::kTooOld;

  // The stored step whose start is nearest the capture time (or "now" when none is later).
  std::size_t k = history_.size();  // index of the step to restart from; size() = now
  double best = has_time_ ? std::abs(now_ - z.t_capture) : 0.0;
  for (std::size_t i = history_.size(); i-- > 0;) {
    const double d = std::abs(history_[i].t - z.t_capture);
    if (d < best) {
      best = d;
      k = i;
    }
    if (history_[i].t < z.t_capture) break;
  }
  Vec10 x = k < history_.size() ? history_[k].x : x_;
  Mat10 P = k < history_.size() ? history_[k].P : P_;
  bool init = k < history_.size() ? history_[k].initialized : initialized_;

  UpdateStatus st = Correct(&x, &P, &init, z, false);
  if (st == UpdateStatus::kRejected) {
    ++rejections_;
    if (rejections_ < config_.reset_after_rejections) return st;
    st = Correct(&x, &P, &init, z, true);
  }
  if (st == UpdateStatus::kInvalid) return st;
  rejections_ = 0;
  // Re-apply the IMU steps after the measurement, rewriting their stored states.
  for (std::size_t i = k; i < history_.size(); ++i) {
    history_[i].x = x;
    history_[i].P = P;
    history_[i].initialized = init;
    if (init) Propagate(&x, &P, history_[i].dt, history_[i].imu);
  }
  x_ = x;
  P_ = P;
  initialized_ = init;
  Publish();
  return st;
}

void PoseFusion::Publish() {
  state_.initialized = initialized_;
  state_.t = now_;
  state_.p_G_B = x_.segment<3>(0);
  state_.v_G = x_.segment<3>(3);
  state_.yaw = x_(6);
  state_.accel_bias_B = x_.segment<3>(7);
  state_.covariance = P_;
  state_.roll = last_imu_.roll;
  state_.pitch = last_imu_.pitch;
}

}  // namespace quadland::estimator
