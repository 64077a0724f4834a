#include "rehab/session/commands.hpp"

#include <algorithm>

namespace rehab::session {

msg::RobotMode to_msg(RobotMode m) {
  switch (m) {
    case RobotMode::kHold:
      return msg::ROBOT_HOLD;
    case RobotMode::kResist:
      return msg::ROBOT_RESIST;
    case RobotMode::kAssist:
      return msg::ROBOT_ASSIST;
    case RobotMode::kReturnToStart:
      return msg::ROBOT_RETURN_TO_START;
    case RobotMode::kSafe:
      return msg::ROBOT_SAFE;
  }
  return msg::ROBOT_SAFE;  // not a mode of the session: the safe one
}

msg::StimMode to_msg(StimMode m) {
  switch (m) {
    case StimMode::kOff:
      return msg::STIM_OFF;
    case StimMode::kFes:
      return msg::STIM_FES;
    case StimMode::kPainRelief:
      return msg::STIM_PAIN_RELIEF;
    case StimMode::kMassage:
      return msg::STIM_MASSAGE;
    case StimMode::kRelax:
      return msg::STIM_RELAX;
  }
  return msg::STIM_OFF;
}

void fill_robot_command(const SessionOutputs& out, const CommandMapping& m,
                        const std::array<double, kJointCount>& measured_angle_rad, bool arm,
                        msg::RobotCommand& rc) {
  rc.mode(to_msg(out.robot.mode));
  std::vector<double> targets;
  if (m.uses_joints) {
    targets.resize(m.joint_count, 0.0);
    for (std::size_t j = 0; j < m.joint_count && j < kJointCount; ++j) {
      targets[j] =
          out.robot.joint_enabled[j] ? out.robot.target_angle_rad[j] : measured_angle_rad[j];
    }
  } else if (m.uses_path) {
    targets.push_back(out.robot.target_position_m / m.path_scale);
  } else {
    targets.push_back(out.robot.target_angle_rad[0]);
  }
  rc.target_position(std::move(targets));
  const double speed = m.uses_path ? out.robot.path_speed_m_s : out.robot.joint_speed_rad_s;
  rc.speed_fraction(std::clamp(speed / m.robot_max_speed, 0.0, 1.0));
  rc.resistance_fraction(std::clamp(out.robot.resistance_level, 0.0, 1.0));
  rc.arm(arm);
  rc.repetition(static_cast<std::uint32_t>(out.repetition));
}

void fill_stim_command(const SessionOutputs& out, bool arm, msg::StimulationCommand& sc) {
  sc.mode(to_msg(out.stimulation.mode));
  sc.channels().clear();
  for (std::size_t i = 0; i < out.stimulation.channels.size(); ++i) {
    const auto& ch = out.stimulation.channels[i];
    if (!ch.enabled) continue;
    msg::StimChannel c;
    c.channel(static_cast<std::uint16_t>(i));
    c.amplitude(ch.amplitude_ma);
    c.frequency_hz(ch.frequency_hz);
    c.pulse_width_us(ch.pulse_width_us);
    sc.channels().push_back(c);
  }
  sc.arm(arm);
  sc.repetition(static_cast<std::uint32_t>(out.repetition));
  sc.amplitude_unit(msg::AMPLITUDE_MA);  // the session's amplitudes are in mA
}

void ArmWindow::on_accepted(CommandKind kind, double t_s) {
  if (kind == CommandKind::kStart || kind == CommandKind::kResume ||
      kind == CommandKind::kCalibrate) {
    until_s_ = t_s + window_s_;
  }
}

}  // namespace rehab::session
