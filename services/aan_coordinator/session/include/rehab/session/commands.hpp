// The one mapping from the session's outputs to the two bridges' commands. The coordinator node,
// the validation rig and the closed-loop test all call it, so what the validation shows is what
// the running node commands (test_commands.cpp checks the mapping itself).
#pragma once

#include <array>
#include <cstddef>

#include "rehab/session/session.hpp"
#include "robot.h"  // generated from the IDL files (idl/)
#include "stimulation.h"

namespace rehab::session {

struct CommandMapping {
  bool uses_path = true;         // the session's exercise moves along a path (SessionConfig)
  bool uses_joints = false;      // the session's exercise moves joints (SessionConfig)
  double robot_max_speed = 1.0;  // at speed_fraction 1: m/s along the path, rad/s of a joint
  double path_scale = 1.0;       // end-effector metres per unit of joint 0 (the robot bridge's)
  std::size_t joint_count = kJointCount;  // the robot's joints: one target each
};

msg::RobotMode to_msg(RobotMode m);
msg::StimMode to_msg(StimMode m);

// Fills mode, targets, speed, resistance, arm and repetition of `rc` (the writer stamps it).
// A path target in metres becomes joint 0's position (÷ path_scale). In a joint exercise, a joint
// the exercise does not use is held where it is (its measured angle), never sent to 0.
void fill_robot_command(const SessionOutputs& out, const CommandMapping& m,
                        const std::array<double, kJointCount>& measured_angle_rad, bool arm,
                        msg::RobotCommand& rc);

// Fills mode, the enabled channels (channel n of the session at index n-1 → channel n-1 of the
// command), arm, repetition and the amplitude unit (mA) of `sc`. A channel not listed is off.
void fill_stim_command(const SessionOutputs& out, bool arm, msg::StimulationCommand& sc);

// When the commands carry arm = true: for `window_s` after an accepted therapist start, resume or
// calibration, and never otherwise; a bridge that disarmed itself is re-armed only by those.
class ArmWindow {
 public:
  explicit ArmWindow(double window_s) : window_s_(window_s) {}
  void on_accepted(CommandKind kind, double t_s);
  bool arm(double t_s) const { return t_s <= until_s_; }
  double until_s() const { return until_s_; }

 private:
  double window_s_;
  double until_s_ = -1.0;
};

}  // namespace rehab::session
