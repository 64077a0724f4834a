// The one mapping of the session's outputs to the bridges' commands (rehab/session/commands.hpp),
// which the coordinator node, the validation rig and the closed-loop test all call.
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "rehab/session/commands.hpp"

namespace rehab::session {
namespace {

SessionOutputs assist_outputs() {
  SessionOutputs out;
  out.repetition = 3;
  out.robot.mode = RobotMode::kAssist;
  out.robot.target_position_m = 0.24;
  out.robot.target_angle_rad = {0.5, -0.25};
  out.robot.joint_enabled = {true, false};
  out.robot.path_speed_m_s = 0.06;
  out.robot.joint_speed_rad_s = 0.3;
  out.robot.resistance_level = 0.4;
  out.stimulation.mode = StimMode::kFes;
  out.stimulation.channels[1] = {true, 22.5, 35.0, 300.0};   // channel 2
  out.stimulation.channels[3] = {false, 40.0, 35.0, 300.0};  // channel 4, not enabled
  return out;
}

TEST(BridgeCommands, APathTargetInMetresBecomesJointZerosPositionThroughThePathScale) {
  const auto out = assist_outputs();
  CommandMapping m;
  m.uses_path = true;
  m.robot_max_speed = 0.15;
  m.path_scale = 0.3;  // an elbow: 0.3 m of hand travel per rad
  msg::RobotCommand rc;
  fill_robot_command(out, m, {0.1, 0.2}, true, rc);
  EXPECT_EQ(rc.mode(), msg::ROBOT_ASSIST);
  ASSERT_EQ(rc.target_position().size(), 1u);
  EXPECT_DOUBLE_EQ(rc.target_position()[0], 0.24 / 0.3);
  EXPECT_DOUBLE_EQ(rc.speed_fraction(), 0.06 / 0.15);
  EXPECT_DOUBLE_EQ(rc.resistance_fraction(), 0.4);
  EXPECT_TRUE(rc.arm());
  EXPECT_EQ(rc.repetition(), 3u);
  m.path_scale = 1.0;
  fill_robot_command(out, m, {0.1, 0.2}, false, rc);
  EXPECT_DOUBLE_EQ(rc.target_position()[0], 0.24);
  EXPECT_FALSE(rc.arm());
}

TEST(BridgeCommands, AJointTheExerciseDoesNotUseIsHeldWhereItIsNeverSentToZero) {
  const auto out = assist_outputs();
  CommandMapping m;
  m.uses_path = false;
  m.uses_joints = true;
  m.robot_max_speed = 0.6;
  m.joint_count = 2;
  msg::RobotCommand rc;
  fill_robot_command(out, m, {0.1, 0.7}, true, rc);
  ASSERT_EQ(rc.target_position().size(), 2u);
  EXPECT_DOUBLE_EQ(rc.target_position()[0], 0.5);  // enabled: the session's target
  EXPECT_DOUBLE_EQ(rc.target_position()[1], 0.7);  // not enabled: its measured angle
  EXPECT_DOUBLE_EQ(rc.speed_fraction(), 0.3 / 0.6);
}

TEST(BridgeCommands, FractionsAreClampedToZeroToOne) {
  auto out = assist_outputs();
  out.robot.path_speed_m_s = 5.0;
  out.robot.resistance_level = -1.0;
  CommandMapping m;
  m.robot_max_speed = 0.15;
  msg::RobotCommand rc;
  fill_robot_command(out, m, {}, true, rc);
  EXPECT_DOUBLE_EQ(rc.speed_fraction(), 1.0);
  EXPECT_DOUBLE_EQ(rc.resistance_fraction(), 0.0);
}

TEST(BridgeCommands, OnlyEnabledChannelsAreCommandedChannelNAtIndexNMinusOne) {
  const auto out = assist_outputs();
  msg::StimulationCommand sc;
  sc.channels().resize(5);  // what an earlier command held is replaced
  fill_stim_command(out, true, sc);
  EXPECT_EQ(sc.mode(), msg::STIM_FES);
  ASSERT_EQ(sc.channels().size(), 1u);
  EXPECT_EQ(sc.channels()[0].channel(), 1u);
  EXPECT_DOUBLE_EQ(sc.channels()[0].amplitude(), 22.5);
  EXPECT_DOUBLE_EQ(sc.channels()[0].frequency_hz(), 35.0);
  EXPECT_DOUBLE_EQ(sc.channels()[0].pulse_width_us(), 300.0);
  EXPECT_EQ(sc.amplitude_unit(), msg::AMPLITUDE_MA);
  EXPECT_TRUE(sc.arm());
  EXPECT_EQ(sc.repetition(), 3u);
}

TEST(BridgeCommands, EveryModeHasItsMessageMode) {
  EXPECT_EQ(to_msg(RobotMode::kHold), msg::ROBOT_HOLD);
  EXPECT_EQ(to_msg(RobotMode::kResist), msg::ROBOT_RESIST);
  EXPECT_EQ(to_msg(RobotMode::kAssist), msg::ROBOT_ASSIST);
  EXPECT_EQ(to_msg(RobotMode::kReturnToStart), msg::ROBOT_RETURN_TO_START);
  EXPECT_EQ(to_msg(RobotMode::kSafe), msg::ROBOT_SAFE);
  EXPECT_EQ(to_msg(StimMode::kOff), msg::STIM_OFF);
  EXPECT_EQ(to_msg(StimMode::kFes), msg::STIM_FES);
  EXPECT_EQ(to_msg(StimMode::kPainRelief), msg::STIM_PAIN_RELIEF);
  EXPECT_EQ(to_msg(StimMode::kMassage), msg::STIM_MASSAGE);
  EXPECT_EQ(to_msg(StimMode::kRelax), msg::STIM_RELAX);
}

TEST(BridgeCommands, TheArmWindowOpensOnStartResumeAndCalibrationOnly) {
  ArmWindow w(0.2);
  EXPECT_FALSE(w.arm(0.0));  // never armed before a therapist's action
  w.on_accepted(CommandKind::kSetPainThreshold, 1.0);
  EXPECT_FALSE(w.arm(1.0));
  w.on_accepted(CommandKind::kStart, 2.0);
  EXPECT_TRUE(w.arm(2.0));
  EXPECT_TRUE(w.arm(2.2));
  EXPECT_FALSE(w.arm(2.21));
  w.on_accepted(CommandKind::kPause, 3.0);
  EXPECT_FALSE(w.arm(3.0));
  w.on_accepted(CommandKind::kResume, 4.0);
  EXPECT_TRUE(w.arm(4.1));
  w.on_accepted(CommandKind::kCalibrate, 5.0);
  EXPECT_TRUE(w.arm(5.1));
  EXPECT_DOUBLE_EQ(w.until_s(), 5.2);
}

}  // namespace
}  // namespace rehab::session
