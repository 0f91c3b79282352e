// The MAVLink bridge around the real flight stack: the staleness policy (no command without the
// autopilot's IMU, none once it stops), the conversion of the stack's command to
// SET_ATTITUDE_TARGET, touchdown from EXTENDED_SYS_STATE as the stack's land detector, and the
// rotor cut as a disarm command repeated until acknowledged; with output landing-target, one
// LANDING_TARGET per frame with a pose, in body FRD or the autopilot's local NED frame.
#include "onboard/mavlink_bridge.h"

#include <gtest/gtest.h>

#include <cmath>

#include "onboard/frames.h"
#include "tests/onboard/onboard_test_util.h"

namespace quadland::onboard {
namespace {

class BridgeTest : public ::testing::Test {
 protected:
  BridgeTest()
      : board_(estimator::LoadBoard(testing::BoardFile())),
        camera_(LoadCameraModel(testing::CalibrationFile())),
        stack_(board_, camera_, flight::FlightConfig{}),
        bridge_(params_, &stack_, 0.0) {}

  // The autopilot's messages at t: level attitude (NED yaw 0.5), at rest (f = -g in FRD).
  void Autopilot(double t, double roll_ned = 0.0, double pitch_ned = 0.0) {
    mavlink::Attitude a;
    a.roll = static_cast<float>(roll_ned);
    a.pitch = static_cast<float>(pitch_ned);
    a.yaw = 0.5f;
    bridge_.OnAttitude(t, a);
    mavlink::HighresImu m;
    m.zacc = -9.81f;
    m.fields_updated = 0x3F;
    bridge_.OnHighresImu(t, m);
  }
  // Ticks every 20 ms over [t0, t1) with the autopilot at 200 Hz; returns the outputs.
  std::vector<BridgeOutput> Fly(double t0, double t1, bool autopilot = true) {
    std::vector<BridgeOutput> out;
    for (double t = t0; t < t1 - 1e-9; t += 0.005) {
      if (autopilot) Autopilot(t);
      if (bridge_.StepDue(t)) out.push_back(bridge_.Tick(t));
    }
    return out;
  }

  BridgeParams params_;
  estimator::Board board_;
  CameraModel camera_;
  flight::FlightStack stack_;
  MavlinkBridge bridge_;
};

int Targets(const std::vector<BridgeOutput>& v) {
  int n = 0;
  for (const auto& o : v) n += o.attitude_target ? 1 : 0;
  return n;
}

TEST_F(BridgeTest, NoCommandWithoutTheAutopilotsImuAndNoneOnceItStops) {
  auto out = Fly(0.0, 0.5, /*autopilot=*/false);
  ASSERT_FALSE(out.empty());
  EXPECT_TRUE(out.front().heartbeat.has_value());
  EXPECT_EQ(Targets(out), 0) << "no command before the first IMU sample";
  EXPECT_EQ(bridge_.stats().no_command_steps, out.size());
  out = Fly(0.5, 1.5);
  EXPECT_EQ(Targets(out), static_cast<int>(out.size())) << "a command every step with IMU";
  // The IMU stops: commands go on for max_imu_gap, then stop.
  out = Fly(1.5, 2.5, /*autopilot=*/false);
  const int expected = static_cast<int>(std::floor(stack_.config().stack.max_imu_gap / 0.02));
  EXPECT_NEAR(Targets(out), expected, 1);
  // It comes back: the fusion restarts, commands resume.
  out = Fly(2.5, 3.0);
  EXPECT_EQ(Targets(out), static_cast<int>(out.size()));
  EXPECT_GE(stack_.resets(), 1);
}

TEST_F(BridgeTest, TheStacksCommandBecomesSetAttitudeTarget) {
  const auto out = Fly(0.0, 1.0);
  ASSERT_TRUE(out.back().attitude_target);
  const mavlink::SetAttitudeTarget& m = *out.back().attitude_target;
  const flight::Command& c = stack_.last_step().command;
  ASSERT_TRUE(c.valid);
  const Euler ned = EulerNedFromQuaternion(m.q);
  EXPECT_NEAR(ned.roll, c.trpy.roll, 1e-6);
  EXPECT_NEAR(ned.pitch, -c.trpy.pitch, 1e-6);  // NWU -> NED
  EXPECT_NEAR(ned.yaw, 0.5, 1e-6);              // the autopilot's heading
  EXPECT_NEAR(m.body_yaw_rate, -c.trpy.yaw_rate, 1e-6);
  const controller::HoverParams& h = stack_.config().controller.hover;
  EXPECT_NEAR(m.thrust, params_.hover_thrust * c.trpy.thrust / (h.mass * h.gravity), 1e-6);
  EXPECT_EQ(m.type_mask, mavlink::kIgnoreBodyRollRate | mavlink::kIgnoreBodyPitchRate);
  EXPECT_EQ(m.target_system, params_.target_system);
}

TEST_F(BridgeTest, TouchdownCutsTheRotorsAndDisarmsUntilAcknowledged) {
  Fly(0.0, 1.0);
  ASSERT_NE(stack_.last_step().landing.state, controller::LandingState::kMotorsOff);
  mavlink::ExtendedSysState landed;
  landed.landed_state = mavlink::kMavLandedStateOnGround;
  bridge_.OnExtendedSysState(1.0, landed);
  auto out = Fly(1.0, 1.5);
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(stack_.last_step().landing.state, controller::LandingState::kMotorsOff);
  EXPECT_TRUE(bridge_.motor_cut());
  ASSERT_TRUE(out.front().command) << "the first disarm goes out in the cut's tick";
  EXPECT_EQ(out.front().command->command, mavlink::kMavCmdComponentArmDisarm);
  EXPECT_EQ(out.front().command->param[0], 0.0f);
  EXPECT_EQ(out.front().attitude_target->thrust, 0.0f);
  int disarms = 0;
  for (const auto& o : out) disarms += o.command ? 1 : 0;
  EXPECT_NEAR(disarms, 0.5 / params_.disarm_period, 1.0) << "repeated every disarm_period";
  mavlink::CommandAck ack;
  ack.command = mavlink::kMavCmdComponentArmDisarm;
  ack.result = mavlink::kMavResultAccepted;
  bridge_.OnCommandAck(1.5, ack);
  out = Fly(1.5, 2.0);
  for (const auto& o : out) {
    EXPECT_FALSE(o.command);
    EXPECT_FALSE(o.attitude_target);
  }
}

TEST_F(BridgeTest, OtherSystemsAreIgnored) {
  mavlink::Encoder other(7, 1);
  mavlink::Parser p;
  mavlink::HighresImu m;
  m.zacc = -9.81f;
  m.fields_updated = 0x3F;
  for (const auto& f : p.Push(other.Encode(m))) bridge_.OnMavlink(0.0, f);
  EXPECT_EQ(bridge_.stats().imu_messages, 0u);
}

// Output landing-target: the stack flies nothing; each frame's board pose goes out as
// LANDING_TARGET with the next tick.
class TargetBridgeTest : public ::testing::Test {
 protected:
  explicit TargetBridgeTest(TargetFrame frame = TargetFrame::kBodyFrd)
      : board_(estimator::LoadBoard(testing::BoardFile())),
        camera_(LoadCameraModel(testing::CalibrationFile())),
        stack_(board_, camera_, flight::FlightConfig{}),
        bridge_(Params(frame), &stack_, 0.0) {}
  static BridgeParams Params(TargetFrame frame) {
    BridgeParams p;
    p.output = OutputMode::kLandingTarget;
    p.target_frame = frame;
    return p;
  }

  // The body's attitude in G (yaw relative to the board) and its position; the autopilot's own
  // heading (NED) is another, as on a vehicle.
  static constexpr double kYawG = 0.3, kYawNed = 0.5;
  const Vec3 p_G_B_ = Vec3(0.12, -0.07, 0.85);
  Mat3 R_G_B() const { return RotationFromEuler(Euler{0.0, 0.0, kYawG}); }
  // The board's reference point from the body, in FRD: what the message must carry.
  Vec3 TargetFrd() const { return FrdToFlu(R_G_B().transpose() * -p_G_B_); }

  // Autopilot at 200 Hz, ticks at 50 Hz over [t0, t1); one frame captured at t_frame,
  // arriving 30 ms later. Returns the outputs.
  std::vector<BridgeOutput> Fly(double t0, double t1, double t_frame) {
    std::vector<BridgeOutput> out;
    bool sent = false;
    for (double t = t0; t < t1 - 1e-9; t += 0.005) {
      mavlink::Attitude a;
      a.yaw = static_cast<float>(kYawNed);
      bridge_.OnAttitude(t, a);
      mavlink::HighresImu m;
      m.zacc = -9.81f;
      m.fields_updated = 0x3F;
      bridge_.OnHighresImu(t, m);
      if (local_position_) {
        mavlink::LocalPositionNed l = *local_position_;
        l.x += static_cast<float>(l.vx * t);
        bridge_.OnLocalPositionNed(t, l);
      }
      if (!sent && t >= t_frame + 0.03 - 1e-9) {
        sent = true;
        Pose T_G_C;
        T_G_C.linear() = R_G_B() * DownwardCameraRotation();
        T_G_C.translation() = p_G_B_ + R_G_B() * flight::FlightConfig{}.vehicle.camera.p_B_C;
        estimator::testing::SyntheticViewOptions o;
        o.supersample = 2;
        o.distort = true;
        flight::FrameEvent f;
        f.t_capture = f.t_exposure_end = t_frame;
        f.image = estimator::testing::RenderSyntheticView(board_, camera_, T_G_C, o);
        EXPECT_TRUE(bridge_.OnFrame(f).ok());
      }
      if (bridge_.StepDue(t)) out.push_back(bridge_.Tick(t));
    }
    return out;
  }

  estimator::Board board_;
  CameraModel camera_;
  flight::FlightStack stack_;
  MavlinkBridge bridge_;
  std::optional<mavlink::LocalPositionNed> local_position_;
};

std::vector<mavlink::LandingTarget> LandingTargets(const std::vector<BridgeOutput>& v) {
  std::vector<mavlink::LandingTarget> t;
  for (const auto& o : v) {
    EXPECT_FALSE(o.attitude_target) << "the autopilot flies: no setpoint";
    EXPECT_FALSE(o.command) << "the autopilot disarms itself";
    if (o.landing_target) t.push_back(*o.landing_target);
  }
  return t;
}

TEST_F(TargetBridgeTest, BodyFrdTargetIsTheBoardSeenFromTheCm) {
  const auto targets = LandingTargets(Fly(0.0, 1.0, 0.5));
  ASSERT_EQ(targets.size(), 1u);
  const mavlink::LandingTarget& m = targets[0];
  EXPECT_EQ(m.time_usec, 500000u);  // the capture time
  EXPECT_EQ(m.frame, mavlink::kMavFrameBodyFrd);
  EXPECT_EQ(m.type, mavlink::kLandingTargetTypeVisionFiducial);
  EXPECT_EQ(m.position_valid, 1);
  const Vec3 want = TargetFrd();
  EXPECT_NEAR(m.x, want.x(), 0.01);
  EXPECT_NEAR(m.y, want.y(), 0.01);
  EXPECT_NEAR(m.z, want.z(), 0.01);
  EXPECT_GT(m.z, 0.8);  // the board is below: +z down
  EXPECT_NEAR(m.distance, want.norm(), 0.01);
  // ArduPilot's line of sight from the angles, (-tan(angle_y), tan(angle_x), 1) in body FRD
  // (AC_PrecLand_Companion::handle_msg), points at the target seen from the camera.
  const Vec3 p_C = FrdToFlu(want) - flight::FlightConfig{}.vehicle.camera.p_B_C;
  const Vec3 los(-std::tan(m.angle_y), std::tan(m.angle_x), 1.0);
  EXPECT_NEAR((los.normalized() - FrdToFlu(p_C).normalized()).norm(), 0.0, 0.01);
  // q: the board's orientation in FRD: its top lies kYawG to the right of the nose.
  const Quat q(m.q[0], m.q[1], m.q[2], m.q[3]);
  EXPECT_NEAR(q.angularDistance(Quat(Eigen::AngleAxisd(kYawG, Vec3::UnitZ()))), 0.0, 0.02);
  EXPECT_EQ(bridge_.stats().landing_targets, 1u);
  EXPECT_EQ(bridge_.stats().attitude_targets, 0u);
}

class LocalNedBridgeTest : public TargetBridgeTest {
 protected:
  LocalNedBridgeTest() : TargetBridgeTest(TargetFrame::kLocalNed) {}
};

TEST_F(LocalNedBridgeTest, NoTargetWithoutTheAutopilotsLocalPosition) {
  EXPECT_TRUE(LandingTargets(Fly(0.0, 1.0, 0.5)).empty());
  EXPECT_EQ(bridge_.stats().targets_without_position, 1u);
}

TEST_F(LocalNedBridgeTest, LocalNedTargetIsTheAutopilotsPositionPlusTheRotatedOffset) {
  mavlink::LocalPositionNed l;
  l.x = 10.0f;
  l.y = -3.0f;
  l.z = -0.9f;
  l.vx = 1.0f;  // moving north: the position is taken at the capture time
  local_position_ = l;
  const auto targets = LandingTargets(Fly(0.0, 1.0, 0.5));
  ASSERT_EQ(targets.size(), 1u);
  const mavlink::LandingTarget& m = targets[0];
  EXPECT_EQ(m.frame, mavlink::kMavFrameLocalNed);
  EXPECT_EQ(m.position_valid, 1);
  const Vec3 want =
      Vec3(10.0 + 0.5, -3.0, -0.9) + RotationFromEuler(Euler{0.0, 0.0, kYawNed}) * TargetFrd();
  EXPECT_NEAR(m.x, want.x(), 0.01);
  EXPECT_NEAR(m.y, want.y(), 0.01);
  EXPECT_NEAR(m.z, want.z(), 0.01);
  // The board's orientation in NED: its top toward heading kYawNed + kYawG.
  const Quat q(m.q[0], m.q[1], m.q[2], m.q[3]);
  EXPECT_NEAR(q.angularDistance(Quat(Eigen::AngleAxisd(kYawNed + kYawG, Vec3::UnitZ()))), 0.0,
              0.02);
}

TEST(BridgeParamsTest, OutputModesAndFramesByName) {
  EXPECT_EQ(ParseOutputMode("attitude"), OutputMode::kAttitude);
  EXPECT_EQ(ParseOutputMode("landing-target"), OutputMode::kLandingTarget);
  EXPECT_EQ(ParseTargetFrame("local-ned"), TargetFrame::kLocalNed);
  EXPECT_EQ(ParseTargetFrame("body-frd"), TargetFrame::kBodyFrd);
  try {
    ParseOutputMode("landing_target");
    ADD_FAILURE() << "accepted an unknown mode";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown --output mode 'landing_target'"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ParseTargetFrame("ned"), std::invalid_argument);
}

TEST(BridgeParamsTest, RejectsOutOfRange) {
  BridgeParams p;
  p.hover_thrust = 1.0;
  EXPECT_THROW(ValidateBridgeParams(p), std::invalid_argument);
  p = BridgeParams{};
  p.disarm_attempts = 0;
  EXPECT_THROW(ValidateBridgeParams(p), std::invalid_argument);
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
  const Euler back = EulerNedFromQuaternion(q);
  EXPECT_NEAR(back.roll, n.roll, 1e-6);
  EXPECT_NEAR(back.pitch, n.pitch, 1e-6);
  EXPECT_NEAR(back.yaw, n.yaw, 1e-6);
}

}  // namespace
}  // namespace quadland::onboard
