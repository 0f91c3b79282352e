// The onboard loop: commands only on fresh estimates, conversions to MAVLink's frames, the
// motor cut as a disarm command, the autopilot attitude as the estimator's prior.
#include "onboard/flight_loop.h"

#include <gtest/gtest.h>

#include <cmath>

#include "onboard/frames.h"

namespace quadland::onboard {
namespace {

// Test doubles for the two narrow interfaces: the estimate and the command are scripted, so
// the loop's own rules are what is tested.
class ScriptedPose : public PoseSource {
 public:
  OnboardEstimate next;
  std::optional<Euler> seen_prior;
  Euler offset;  // what CommandOffset() reports
  Euler CommandOffset() const override { return offset; }
  OnboardEstimate Update(double t, const cv::Mat&, const std::optional<Euler>& prior) override {
    seen_prior = prior;
    OnboardEstimate e = next;
    e.pose.t = t;
    e.t_vision = t;
    return e;
  }
};

class ScriptedCommand : public CommandSource {
 public:
  ControlOutput next;
  int steps = 0;
  ControlOutput Step(double, double, const OnboardEstimate&) override {
    ++steps;
    return next;
  }
};

struct Sent {
  std::vector<mavlink::Frame> frames;
  int Count(std::uint32_t id) const {
    int n = 0;
    for (const auto& f : frames) n += f.message_id == id ? 1 : 0;
    return n;
  }
  std::optional<mavlink::SetAttitudeTarget> Target() const {
    for (const auto& f : frames) {
      if (auto m = mavlink::DecodeSetAttitudeTarget(f)) return m;
    }
    return std::nullopt;
  }
};

Sent Parse(const std::vector<std::vector<std::uint8_t>>& bytes) {
  mavlink::Parser p;
  Sent s;
  for (const auto& b : bytes) {
    for (auto& f : p.Push(b)) s.frames.push_back(std::move(f));
  }
  EXPECT_EQ(p.stats().bad_checksum, 0u);
  return s;
}

class FlightLoopTest : public ::testing::Test {
 protected:
  FlightLoopTest() : enc_(1, 191), loop_(params_, &pose_, &cmd_, &enc_, 0.0) {
    pose_.next.pose.valid = true;
    pose_.next.pose.p_G_B = Vec3(0, 0, 1);
    cmd_.next.trpy = controller::Trpy{9.81, 0.1, 0.2, 0.3};
  }
  FlightLoopParams params_;
  ScriptedPose pose_;
  ScriptedCommand cmd_;
  mavlink::Encoder enc_;
  FlightLoop loop_;
  cv::Mat image_ = cv::Mat::zeros(4, 4, CV_8UC1);
};

TEST_F(FlightLoopTest, CommandsOnlyOnFreshValidEstimates) {
  // No frame yet: heartbeat only.
  Sent s = Parse(loop_.Tick(0.0));
  EXPECT_EQ(s.Count(mavlink::Heartbeat::kId), 1);
  EXPECT_EQ(s.Count(mavlink::SetAttitudeTarget::kId), 0);
  loop_.OnFrame(1.0, image_);
  s = Parse(loop_.Tick(1.0));
  EXPECT_EQ(s.Count(mavlink::SetAttitudeTarget::kId), 1);
  EXPECT_EQ(s.Count(mavlink::Heartbeat::kId), 1);  // a second has passed
  s = Parse(loop_.Tick(1.0 + params_.stale_after - 0.01));
  EXPECT_EQ(s.Count(mavlink::SetAttitudeTarget::kId), 1);
  // Stale: nothing, however many ticks.
  for (double t = 1.0 + params_.stale_after + 0.01; t < 3.0; t += 0.02) {
    s = Parse(loop_.Tick(t));
    EXPECT_EQ(s.Count(mavlink::SetAttitudeTarget::kId), 0) << t;
    EXPECT_EQ(s.Count(mavlink::CommandLong::kId), 0) << t;
  }
  EXPECT_EQ(cmd_.steps, 2);  // the controller never ran on the stale estimate
  // An invalid estimate is never commanded on, even when new.
  pose_.next.pose.valid = false;
  loop_.OnFrame(3.0, image_);
  EXPECT_EQ(Parse(loop_.Tick(3.0)).Count(mavlink::SetAttitudeTarget::kId), 0);
  // A non-finite command is not sent either.
  pose_.next.pose.valid = true;
  cmd_.next.trpy.roll = std::nan("");
  loop_.OnFrame(3.1, image_);
  EXPECT_EQ(Parse(loop_.Tick(3.1)).Count(mavlink::SetAttitudeTarget::kId), 0);
  // A tick "before" the estimate (clock went backwards) is not a fresh estimate.
  cmd_.next.trpy.roll = 0.1;
  loop_.OnFrame(4.0, image_);
  EXPECT_EQ(Parse(loop_.Tick(3.5)).Count(mavlink::SetAttitudeTarget::kId), 0);
  EXPECT_GT(loop_.stats().stale_ticks, 50u);
}

TEST_F(FlightLoopTest, ConvertsTrpyToMavlinkFrames) {
  // roll 0.1, pitch 0.2 (quadland: nose down), yaw rate 0.3 (counter-clockwise seen from
  // above), thrust = m g: MAVLink roll 0.1, pitch -0.2, body yaw rate -0.3, hover throttle.
  loop_.OnFrame(1.0, image_);
  const auto m = Parse(loop_.Tick(1.0)).Target();
  ASSERT_TRUE(m);
  const Quat q(m->q[0], m->q[1], m->q[2], m->q[3]);
  const Euler e = EulerFromRotation(q.toRotationMatrix());
  EXPECT_NEAR(e.roll, 0.1, 1e-6);
  EXPECT_NEAR(e.pitch, -0.2, 1e-6);
  EXPECT_NEAR(e.yaw, 0.0, 1e-6);  // no autopilot heading yet
  EXPECT_FLOAT_EQ(m->body_yaw_rate, -0.3f);
  EXPECT_NEAR(m->thrust, params_.hover_thrust, 1e-6);
  EXPECT_EQ(m->type_mask, mavlink::kIgnoreBodyRollRate | mavlink::kIgnoreBodyPitchRate);
  EXPECT_EQ(m->target_system, 1);
  EXPECT_EQ(m->time_boot_ms, 1000u);
  // Thrust is clamped to [0, 1].
  cmd_.next.trpy.thrust = 100.0;
  loop_.OnFrame(1.1, image_);
  EXPECT_FLOAT_EQ(Parse(loop_.Tick(1.1)).Target()->thrust, 1.0f);

  // With the autopilot's attitude, the quaternion carries its current heading.
  mavlink::Encoder ap(1, 1);
  mavlink::Parser p;
  const auto f = p.Push(ap.Encode(mavlink::Attitude{0, 0.0f, 0.0f, 2.0f, 0, 0, 0}));
  loop_.OnMavlink(1.2, f[0]);
  cmd_.next.trpy.thrust = 9.81;
  loop_.OnFrame(1.2, image_);
  const auto m2 = Parse(loop_.Tick(1.2)).Target();
  const Euler e2 =
      EulerFromRotation(Quat(m2->q[0], m2->q[1], m2->q[2], m2->q[3]).toRotationMatrix());
  EXPECT_NEAR(e2.yaw, 2.0, 1e-6);
  EXPECT_NEAR(e2.pitch, -0.2, 1e-6);
}

TEST_F(FlightLoopTest, AutopilotAttitudeBecomesThePrior) {
  mavlink::Encoder ap(1, 1);
  mavlink::Encoder other(2, 1);
  mavlink::Parser p;
  // Another system's attitude is ignored.
  loop_.OnMavlink(0.0, p.Push(other.Encode(mavlink::Attitude{0, 0.3f, 0.3f, 0, 0, 0, 0}))[0]);
  EXPECT_FALSE(loop_.AttitudePrior(0.0));
  // ATTITUDE: roll kept, pitch sign flipped, yaw dropped.
  loop_.OnMavlink(0.0, p.Push(ap.Encode(mavlink::Attitude{0, 0.05f, 0.1f, 1.0f, 0, 0, 0}))[0]);
  loop_.OnFrame(0.1, image_);
  ASSERT_TRUE(pose_.seen_prior);
  EXPECT_NEAR(pose_.seen_prior->roll, 0.05, 1e-7);
  EXPECT_NEAR(pose_.seen_prior->pitch, -0.1, 1e-7);
  EXPECT_EQ(pose_.seen_prior->yaw, 0.0);
  // Stale attitude: no prior.
  loop_.OnFrame(0.1 + params_.attitude_stale_after + 0.1, image_);
  EXPECT_FALSE(pose_.seen_prior);
  // HIGHRES_IMU at rest, tilted: roll 0.1, pitch 0.2 (MAVLink) from the specific force.
  const double g = 9.81, r = 0.1, th = 0.2;
  mavlink::HighresImu imu;
  imu.xacc = static_cast<float>(g * std::sin(th));
  imu.yacc = static_cast<float>(-g * std::cos(th) * std::sin(r));
  imu.zacc = static_cast<float>(-g * std::cos(th) * std::cos(r));
  imu.fields_updated = 0x7;
  loop_.OnMavlink(2.0, p.Push(ap.Encode(imu))[0]);
  loop_.OnFrame(2.0, image_);
  ASSERT_TRUE(pose_.seen_prior);
  EXPECT_NEAR(pose_.seen_prior->roll, r, 1e-5);
  EXPECT_NEAR(pose_.seen_prior->pitch, -th, 1e-5);
  // An accelerating vehicle's accelerometer says nothing about tilt.
  imu.zacc = -20.0f;
  loop_.OnMavlink(3.0, p.Push(ap.Encode(imu))[0]);
  loop_.OnFrame(3.0, image_);
  EXPECT_FALSE(pose_.seen_prior);
}

TEST_F(FlightLoopTest, MotorCutBecomesDisarmUntilAcknowledged) {
  loop_.OnFrame(1.0, image_);
  Parse(loop_.Tick(1.0));
  cmd_.next.motor_cut = true;
  loop_.OnFrame(1.05, image_);
  Sent s = Parse(loop_.Tick(1.05));
  ASSERT_EQ(s.Count(mavlink::CommandLong::kId), 1);
  mavlink::CommandLong cmd;
  for (const auto& f : s.frames) {
    if (auto c = mavlink::DecodeCommandLong(f)) cmd = *c;
  }
  EXPECT_EQ(cmd.command, mavlink::kMavCmdComponentArmDisarm);
  EXPECT_EQ(cmd.param[0], 0.0f);  // disarm
  EXPECT_EQ(cmd.param[1], 0.0f);  // not forced
  EXPECT_EQ(cmd.confirmation, 0);
  EXPECT_EQ(cmd.target_system, 1);
  EXPECT_FLOAT_EQ(s.Target()->thrust, 0.0f);
  EXPECT_TRUE(loop_.motor_cut());
  // Latched: even with the controller saying otherwise and no estimate, zero thrust goes out
  // and the disarm repeats every disarm_period with the confirmation counting up.
  cmd_.next.motor_cut = false;
  int disarms = 0;
  int last_confirmation = 0;
  for (double t = 1.07; t < 1.9; t += 0.02) {
    s = Parse(loop_.Tick(t));
    EXPECT_EQ(s.Count(mavlink::SetAttitudeTarget::kId), 1);
    EXPECT_FLOAT_EQ(s.Target()->thrust, 0.0f);
    for (const auto& f : s.frames) {
      if (auto c = mavlink::DecodeCommandLong(f)) {
        ++disarms;
        EXPECT_EQ(c->confirmation, last_confirmation + 1);
        last_confirmation = c->confirmation;
      }
    }
  }
  EXPECT_GE(disarms, 3);  // 0.2 s apart over 0.85 s (tick times are not exact)
  EXPECT_LE(disarms, 4);
  // COMMAND_ACK accepted: silence (heartbeats aside).
  mavlink::Encoder ap(1, 1);
  mavlink::Parser p;
  mavlink::CommandAck ack;
  ack.command = 400;
  ack.result = mavlink::kMavResultAccepted;
  loop_.OnMavlink(1.9, p.Push(ap.Encode(ack))[0]);
  EXPECT_TRUE(loop_.disarm_acknowledged());
  for (double t = 1.92; t < 3.5; t += 0.02) {
    s = Parse(loop_.Tick(t));
    EXPECT_EQ(s.Count(mavlink::SetAttitudeTarget::kId), 0);
    EXPECT_EQ(s.Count(mavlink::CommandLong::kId), 0);
  }
}

TEST_F(FlightLoopTest, CommandsCarryThePoseSourcesAutopilotOffset) {
  // The source sees the autopilot's estimate 0.01 rad high in roll and 0.02 rad low in pitch
  // (quadland convention): the command goes out shifted by that, so the autopilot, which holds
  // its estimate at the command, holds the true angle at the controller's.
  pose_.offset = Euler{0.01, -0.02, 0.0};
  loop_.OnFrame(1.0, image_);
  const auto m = Parse(loop_.Tick(1.0)).Target();
  ASSERT_TRUE(m);
  const Euler e = EulerFromRotation(Quat(m->q[0], m->q[1], m->q[2], m->q[3]).toRotationMatrix());
  EXPECT_NEAR(e.roll, 0.1 + 0.01, 1e-6);
  EXPECT_NEAR(e.pitch, -(0.2 - 0.02), 1e-6);  // NED pitch is the negative of quadland's
}

TEST(FlightLoopParamsTest, RejectsOutOfRange) {
  FlightLoopParams p;
  p.hover_thrust = 1.5;
  EXPECT_THROW(ValidateFlightLoopParams(p), std::invalid_argument);
  p = FlightLoopParams{};
  p.stale_after = 0.0;
  EXPECT_THROW(ValidateFlightLoopParams(p), std::invalid_argument);
}

TEST(Frames, NedNwuConversionsAreConsistentWithRotations) {
  // F R_G_B F with F = diag(1, -1, -1) is the NED/FRD attitude.
  const Euler e{0.2, -0.3, 1.1};
  Mat3 F = Vec3(1, -1, -1).asDiagonal();
  const Mat3 R_ned = F * RotationFromEuler(e) * F;
  const Euler n = SwapNedNwu(e);
  EXPECT_LT(RotationDistance(R_ned, RotationFromEuler(n)), 1e-12);
  const auto q = QuaternionFromEulerNed(n.roll, n.pitch, n.yaw);
  EXPECT_LT(RotationDistance(Quat(q[0], q[1], q[2], q[3]).toRotationMatrix(), R_ned), 1e-6);
}

}  // namespace
}  // namespace quadland::onboard
