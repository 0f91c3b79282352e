#include "estimator/fusion.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <vector>

namespace quadland::estimator {

const config::Schema<FusionConfig>& FusionConfigSchema() {
  using C = FusionConfig;
  static const config::Schema<C> schema = [] {
    config::Schema<C> s("fusion config");
    s.Removed("gate_chi2",
              "replaced by gate_chi2_position (3 dof) and gate_chi2_yaw (1 dof): position and yaw "
              "are gated separately");
    s.Number("gravity", &C::gravity, "m/s^2", "(0, 20]", "gravity of the process model");
    s.Number("accel_noise_density", &C::accel_noise_density, "m/s^2/sqrt(Hz)", "[0, 10]",
             "accelerometer white noise (RotorS default)");
    s.Number("heave_accel_noise_density", &C::heave_accel_noise_density, "m/s^2/sqrt(Hz)",
             "[0, 10]", "the board's vertical acceleration left out of the model (heave)");
    s.Number("tilt_sigma", &C::tilt_sigma, "rad", "[0, 0.5]", "error of the roll/pitch input");
    s.Number("tilt_correlation_time", &C::tilt_correlation_time, "s", "(0, 100]",
             "time over which that error changes");
    s.Number("gyro_noise_density", &C::gyro_noise_density, "rad/s/sqrt(Hz)", "[0, 10]",
             "gyro white noise (RotorS default)");
    s.Number("accel_bias_random_walk", &C::accel_bias_random_walk, "m/s^3/sqrt(Hz)", "[0, 10]",
             "accelerometer bias random walk (RotorS default)");
    s.Number("gyro_bias_random_walk", &C::gyro_bias_random_walk, "rad/s^2/sqrt(Hz)", "[0, 1]",
             "gyro z bias random walk (absorbs the unmodelled x/y biases)");
    s.Number("initial_velocity_sigma", &C::initial_velocity_sigma, "m/s", "(0, 100]",
             "initial velocity sigma");
    s.Number("initial_accel_bias_sigma", &C::initial_accel_bias_sigma, "m/s^2", "(0, 100]",
             "initial accelerometer bias sigma");
    s.Number("initial_gyro_bias_sigma", &C::initial_gyro_bias_sigma, "rad/s", "(0, 10]",
             "initial gyro z bias sigma (> the IMU's turn-on sigma)");
    s.Number("gate_chi2_position", &C::gate_chi2_position, "", "(0, 1e6]",
             "position innovation gate, 3 dof (p = 0.999)");
    s.Number("gate_chi2_yaw", &C::gate_chi2_yaw, "", "(0, 1e6]",
             "yaw innovation gate, 1 dof (p = 0.999)");
    s.Integer("reset_after_rejections", &C::reset_after_rejections, "", "[1, 1000]",
              "consecutive rejections of a part (position, yaw) that reset it");
    s.Number("history", &C::history, "s", "(0, 10]", "longest latency accepted");
    s.Integer("init_fixes", &C::init_fixes, "", "[1, 10]", "consistent fixes the start needs");
    s.Number("init_gate_chi2", &C::init_gate_chi2, "", "(0, 1e6]",
             "start consistency gate, 3 dof (p = 0.95)");
    s.Number("init_max_speed", &C::init_max_speed, "m/s", "(0, 100]",
             "speed bound between the first two fixes");
    return s;
  }();
  return schema;
}

FusionConfig ParseFusionConfig(config::Map& m) { return FusionConfigSchema().Parse(m); }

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
    case UpdateStatus::kPending:
      return "pending";
  }
  return "?";
}

double FusionState::PositionSigma() const {
  return std::sqrt(covariance.block<3, 3>(0, 0).trace());
}

double FusionState::YawSigma() const { return std::sqrt(covariance(6, 6)); }

PoseFusion::PoseFusion(const FusionConfig& config) : config_(config) { Publish(); }

int PoseFusion::consecutive_rejections() const {
  return std::max(rejections_p_.count, rejections_yaw_.count);
}

void PoseFusion::Propagate(VecN* xp, MatN* Pp, double dt, const ImuSample& imu) const {
  VecN& x = *xp;
  MatN& P = *Pp;
  const double psi = x(6);
  const Mat3 R = RotationFromEuler({imu.roll, imu.pitch, psi});
  const Vec3 f = imu.accel_B - x.segment<3>(7);
  const Vec3 Rf = R * f;
  const double c_psi = std::cos(psi), s_psi = std::sin(psi);
  const Vec3& u = imu.up_H;
  const Vec3 up_G(c_psi * u.x() - s_psi * u.y(), s_psi * u.x() + c_psi * u.y(), u.z());
  const Vec3 a = Rf - config_.gravity * up_G - imu.frame_accel_G;
  const double c_th = std::cos(imu.pitch);
  const double r = imu.gyro_B.z() - x(10);  // bias-corrected body z rate
  // d psi_dot / d b_gz; near gimbal lock the kinematics degenerate to psi_dot = r.
  const bool regular = std::abs(c_th) > 1e-3;
  const double dpsidot_dbg = regular ? -std::cos(imu.roll) / c_th : -1.0;
  const double yaw_rate =
      regular ? (imu.gyro_B.y() * std::sin(imu.roll) + r * std::cos(imu.roll)) / c_th : r;
  // Jacobian F = d x+ / d x.
  MatN F = MatN::Identity();
  // dR/dpsi = [e_z]x R; the world's vertical turns with psi too.
  const Vec3 dRf_dpsi = Vec3::UnitZ().cross(Rf - config_.gravity * up_G);
  F.block<3, 3>(0, 3) = Mat3::Identity() * dt;
  F.block<3, 1>(0, 6) = 0.5 * dt * dt * dRf_dpsi;
  F.block<3, 3>(0, 7) = -0.5 * dt * dt * R;
  F.block<3, 1>(3, 6) = dt * dRf_dpsi;
  F.block<3, 3>(3, 7) = -dt * R;
  F(6, 10) = dt * dpsidot_dbg;

  x.segment<3>(0) += x.segment<3>(3) * dt + 0.5 * a * dt * dt;
  x.segment<3>(3) += a * dt;
  x(6) = WrapAngle(psi + yaw_rate * dt);

  // Process noise. The roll/pitch input error is a slowly varying horizontal acceleration error
  // of g * tilt_sigma; as white noise its low-frequency density is 2 sigma^2 tau (first-order
  // Gauss–Markov), which keeps the filter honest during a blackout.
  const double s_tilt = config_.gravity * config_.tilt_sigma;
  const double q_acc_h = config_.accel_noise_density * config_.accel_noise_density +
                         2.0 * s_tilt * s_tilt * config_.tilt_correlation_time;
  const double q_acc_v = config_.accel_noise_density * config_.accel_noise_density +
                         config_.heave_accel_noise_density * config_.heave_accel_noise_density;
  MatN Q = MatN::Zero();
  const Vec3 qv(q_acc_h * dt, q_acc_h * dt, q_acc_v * dt);
  for (int i = 0; i < 3; ++i) {
    Q(3 + i, 3 + i) = qv(i);
    Q(i, i) = qv(i) * dt * dt / 3.0;
    Q(i, 3 + i) = Q(3 + i, i) = qv(i) * dt / 2.0;
    Q(7 + i, 7 + i) = config_.accel_bias_random_walk * config_.accel_bias_random_walk * dt;
  }
  Q(6, 6) = config_.gyro_noise_density * config_.gyro_noise_density * dt;
  Q(10, 10) = config_.gyro_bias_random_walk * config_.gyro_bias_random_walk * dt;
  P = F * P * F.transpose() + Q;
  P = 0.5 * (P + P.transpose());
}

void PoseFusion::Initialise(VecN* x, MatN* P, const VisionMeasurement& z) const {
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
  (*P)(10, 10) = config_.initial_gyro_bias_sigma * config_.initial_gyro_bias_sigma;
}

namespace {

// Drops the cross-covariances of the states [i, i + n) with all others.
template <typename Mat>
void Decorrelate(Mat* P, int i, int n) {
  // The n x n block itself (a fixed-size Mat would read past it: ASan found it).
  const Eigen::MatrixXd keep = P->block(i, i, n, n);
  P->block(i, 0, n, P->cols()).setZero();
  P->block(0, i, P->rows(), n).setZero();
  P->block(i, i, n, n) = keep;
}

}  // namespace

void PoseFusion::KeepCredibleBiases(VecN* x, MatN* P) const {
  // A bias outside 3 initial sigmas is not a bias the IMU can have: the filter learnt
  // something wrong while it was losing track. Restart that component.
  for (int i = 0; i < 4; ++i) {
    const int k = 7 + i;
    const double s0 = i < 3 ? config_.initial_accel_bias_sigma : config_.initial_gyro_bias_sigma;
    if (std::isfinite((*x)(k)) && std::isfinite((*P)(k, k)) && std::abs((*x)(k)) <= 3.0 * s0) {
      continue;
    }
    (*x)(k) = 0.0;
    Decorrelate(P, k, 1);
    (*P)(k, k) = s0 * s0;
  }
}

void PoseFusion::ResetPosition(VecN* x, MatN* P, const VisionMeasurement& z, double window) const {
  const Vec3 y = z.p_G_B - x->segment<3>(0);
  x->segment<3>(0) = z.p_G_B;
  Decorrelate(P, 0, 3);
  P->block<3, 3>(0, 0) = z.covariance.block<3, 3>(0, 0);
  // The velocity keeps its value: its error is at most what explains the jump over the window.
  P->block<3, 3>(3, 3) += y * y.transpose() / (window * window);
  if (!x->segment<3>(3).allFinite()) {
    x->segment<3>(3).setZero();
    Decorrelate(P, 3, 3);
    P->block<3, 3>(3, 3) =
        Mat3::Identity() * config_.initial_velocity_sigma * config_.initial_velocity_sigma;
  }
  KeepCredibleBiases(x, P);
}

void PoseFusion::ResetYaw(VecN* x, MatN* P, const VisionMeasurement& z, double window) const {
  const double y = WrapAngle(z.yaw - (*x)(6));
  (*x)(6) = WrapAngle(z.yaw);
  Decorrelate(P, 6, 1);
  (*P)(6, 6) = z.covariance(3, 3);
  (*P)(10, 10) += (y / window) * (y / window);
  KeepCredibleBiases(x, P);
}

bool PoseFusion::Correct(VecN* x, MatN* P, const VisionMeasurement& z, bool* reject_p,
                         bool* reject_yaw) const {
  Eigen::Matrix<double, 4, N> H = Eigen::Matrix<double, 4, N>::Zero();
  H.block<3, 3>(0, 0) = Mat3::Identity();
  H(3, 6) = 1.0;
  Eigen::Vector4d y;
  y.head<3>() = z.p_G_B - x->segment<3>(0);
  y(3) = WrapAngle(z.yaw - (*x)(6));
  const Eigen::Matrix4d S = H * (*P) * H.transpose() + z.covariance;
  // Separate gates: each part's marginal innovation covariance.
  const Eigen::Matrix3d S_p = S.topLeftCorner<3, 3>();
  const Eigen::LDLT<Eigen::Matrix3d> ldlt_p(S_p);
  if (ldlt_p.info() != Eigen::Success || !(S(3, 3) > 0.0)) return false;
  const double d2_p = y.head<3>().dot(ldlt_p.solve(y.head<3>()));
  const double d2_yaw = y(3) * y(3) / S(3, 3);
  *reject_p = !std::isfinite(d2_p) || d2_p > config_.gate_chi2_position;
  *reject_yaw = !std::isfinite(d2_yaw) || d2_yaw > config_.gate_chi2_yaw;
  std::vector<int> rows;
  if (!*reject_p) rows.insert(rows.end(), {0, 1, 2});
  if (!*reject_yaw) rows.push_back(3);
  if (rows.empty()) return true;
  const int m = static_cast<int>(rows.size());
  Eigen::MatrixXd Hs(m, N), Rs(m, m);
  Eigen::VectorXd ys(m);
  for (int i = 0; i < m; ++i) {
    Hs.row(i) = H.row(rows[i]);
    ys(i) = y(rows[i]);
    for (int j = 0; j < m; ++j) Rs(i, j) = z.covariance(rows[i], rows[j]);
  }
  const Eigen::MatrixXd Ss = Hs * (*P) * Hs.transpose() + Rs;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(Ss);
  if (ldlt.info() != Eigen::Success) return false;
  const Eigen::MatrixXd K = (*P) * Hs.transpose() * ldlt.solve(Eigen::MatrixXd::Identity(m, m));
  *x += K * ys;
  (*x)(6) = WrapAngle((*x)(6));
  // Joseph form keeps P symmetric positive definite.
  const MatN IKH = MatN::Identity() - K * Hs;
  *P = IKH * (*P) * IKH.transpose() + K * Rs * K.transpose();
  *P = 0.5 * (*P + P->transpose());
  return true;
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

bool PoseFusion::ContinuesStartRun(const VisionMeasurement& z) const {
  const std::size_t n = start_run_.size();
  if (n == 0) return true;
  const VisionMeasurement& b = start_run_[n - 1];
  const double dt = z.t_capture - b.t_capture;
  if (!(dt > 0.0) || dt > config_.history) return false;
  Vec3 e = z.p_G_B - b.p_G_B;
  double e_yaw = WrapAngle(z.yaw - b.yaw);
  Eigen::Matrix4d S = z.covariance + b.covariance;
  if (n >= 2) {
    // The constant-velocity line through the last two fixes, extrapolated to z.
    const VisionMeasurement& a = start_run_[n - 2];
    const double r = dt / (b.t_capture - a.t_capture);
    e -= r * (b.p_G_B - a.p_G_B);
    e_yaw -= r * WrapAngle(b.yaw - a.yaw);
    S = z.covariance + (1.0 + r) * (1.0 + r) * b.covariance + r * r * a.covariance;
  } else {
    // Motion up to init_max_speed is not an inconsistency.
    const double allowed = config_.init_max_speed * dt;
    const double norm = e.norm();
    e *= norm > allowed ? 1.0 - allowed / norm : 0.0;
  }
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(S.topLeftCorner<3, 3>());
  if (ldlt.info() != Eigen::Success || !(S(3, 3) > 0.0)) return false;
  const double d2_p = e.dot(ldlt.solve(e));
  const double d2_yaw = e_yaw * e_yaw / S(3, 3);
  return std::isfinite(d2_p) && d2_p <= config_.init_gate_chi2 && std::isfinite(d2_yaw) &&
         d2_yaw <= config_.gate_chi2_yaw;
}

UpdateStatus PoseFusion::UpdateVision(const VisionMeasurement& z) {
  if (!z.p_G_B.allFinite() || !std::isfinite(z.yaw) || !z.covariance.allFinite() ||
      !std::isfinite(z.t_capture)) {
    last_parts_ = {UpdateStatus::kInvalid, UpdateStatus::kInvalid};
    return UpdateStatus::kInvalid;
  }
  if (has_time_ && z.t_capture < now_ - config_.history) {
    last_parts_ = {UpdateStatus::kTooOld, UpdateStatus::kTooOld};
    return UpdateStatus::kTooOld;
  }
  if (initialized_) return Apply(z);
  if (!ContinuesStartRun(z)) start_run_.clear();
  start_run_.push_back(z);
  if (static_cast<int>(start_run_.size()) < config_.init_fixes) {
    last_parts_ = {UpdateStatus::kPending, UpdateStatus::kPending};
    return UpdateStatus::kPending;
  }
  // Start at the run's first fix still in the history; the rest are updates.
  const std::vector<VisionMeasurement> run = std::move(start_run_);
  start_run_.clear();
  UpdateStatus st = UpdateStatus::kPending;
  for (const VisionMeasurement& m : run) {
    if (has_time_ && m.t_capture < now_ - config_.history) continue;
    const UpdateStatus s = Apply(m);
    if (s == UpdateStatus::kInitialized || st == UpdateStatus::kPending) st = s;
  }
  last_parts_ = {st, st};
  return st;
}

UpdateStatus PoseFusion::Apply(const VisionMeasurement& z) {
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
  VecN x = k < history_.size() ? history_[k].x : x_;
  MatN P = k < history_.size() ? history_[k].P : P_;
  bool init = k < history_.size() ? history_[k].initialized : initialized_;

  UpdateParts parts;
  if (!init) {
    Initialise(&x, &P, z);
    init = true;
    parts = {UpdateStatus::kInitialized, UpdateStatus::kInitialized};
    rejections_p_ = rejections_yaw_ = Rejections{};
  } else {
    bool reject_p = false, reject_yaw = false;
    if (!Correct(&x, &P, z, &reject_p, &reject_yaw)) {
      last_parts_ = {UpdateStatus::kInvalid, UpdateStatus::kInvalid};
      return UpdateStatus::kInvalid;
    }
    // Per part: count the run of rejections; at the limit re-initialise that part alone.
    const auto account = [&](bool rejected, Rejections* run, bool is_position) {
      if (!rejected) {
        *run = Rejections{};
        return UpdateStatus::kAccepted;
      }
      if (run->count == 0) run->first_t = z.t_capture;
      if (++run->count < config_.reset_after_rejections) return UpdateStatus::kRejected;
      constexpr double kMinWindow = 0.05;  // [s]
      const double window = std::max(kMinWindow, z.t_capture - run->first_t);
      if (is_position) {
        ResetPosition(&x, &P, z, window);
      } else {
        ResetYaw(&x, &P, z, window);
      }
      *run = Rejections{};
      return UpdateStatus::kReset;
    };
    parts.position = account(reject_p, &rejections_p_, true);
    parts.yaw = account(reject_yaw, &rejections_yaw_, false);
  }
  last_parts_ = parts;
  UpdateStatus st = parts.position;
  if (parts.position == UpdateStatus::kInitialized) {
    st = UpdateStatus::kInitialized;
  } else if (parts.position == UpdateStatus::kReset || parts.yaw == UpdateStatus::kReset) {
    st = UpdateStatus::kReset;
  }
  // Nothing used: the state is unchanged.
  if (parts.position == UpdateStatus::kRejected && parts.yaw == UpdateStatus::kRejected) {
    return st;
  }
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
  state_.gyro_bias_z = x_(10);
  state_.covariance = P_;
  state_.roll = last_imu_.roll;
  state_.pitch = last_imu_.pitch;
}

}  // namespace quadland::estimator
