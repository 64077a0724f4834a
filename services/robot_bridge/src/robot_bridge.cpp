#include "rehab/robot/robot_bridge.hpp"

#include <cmath>

namespace rehab::robot {

RobotBridgeConfig load_robot_config(config::JsonObject root) {
  RobotBridgeConfig c;
  c.device = root.choice("device", {"lower_limb_end_effector", "upper_limb_exoskeleton"});
  c.backend = root.choice("backend", {"simulated", "dynamixel", "cia402"});
  if (c.backend == "simulated" && root.has("link")) {
    root.fail("link", "a servo link is for a real backend, not \"simulated\"");
  }
  for (auto j : root.objects("joints", 1, 8)) {
    JointLimits l;
    l.name = j.string("name");
    l.min_position = j.number("min_position", -10, 10);
    l.max_position = j.number("max_position", -10, 10);
    if (l.max_position <= l.min_position)
      j.fail("max_position", "must be greater than min_position");
    l.max_speed = j.number("max_speed", 1e-6, 10);
    l.kt_calibration = j.number("kt_calibration", 1e-6, 1000);
    l.safe_torque = j.number("safe_torque", 1e-6, 10000);
    j.finish();
    c.joints.push_back(l);
  }
  c.path_scale = root.number("path_scale", 1e-6, 10);
  c.max_resistance = root.number("max_resistance", 0, 1e5);
  c.at_target_tolerance = root.number("at_target_tolerance", 1e-6, 1);
  c.command_timeout_s = root.number("command_timeout_ms", 5, 1000) / 1000.0;
  c.joint_state_rate_hz = root.number("joint_state_rate_hz", 100, 1000);
  if (c.backend == "dynamixel") {
    auto l = root.object("link");
    c.link.port = l.string("port");
    if (c.link.port.empty()) l.fail("port", "empty");
    c.link.baud = static_cast<int>(l.optional_integer("baud", 9600, 4000000).value_or(57600));
    for (const double id : l.numbers("ids", c.joints.size(), c.joints.size(), 0, 252)) {
      if (id != static_cast<int>(id)) l.fail("ids", "a servo id is a whole number 0-252");
      c.link.ids.push_back(static_cast<int>(id));
    }
    c.link.zero_ticks = static_cast<int>(l.optional_integer("zero_ticks", 0, 4095).value_or(2048));
    c.link.current_limit_ma = l.optional_number("current_limit_ma", 1, 10000).value_or(1000);
    c.link.resist_current_ma = l.optional_number("resist_current_ma", 1, 10000).value_or(150);
    c.link.bus_watchdog_ms =
        static_cast<int>(l.optional_integer("bus_watchdog_ms", 20, 2540).value_or(100));
    if (c.link.bus_watchdog_ms % 20 != 0) l.fail("bus_watchdog_ms", "a multiple of 20 ms");
    l.finish();
  }
  if (c.backend == "cia402") {
    auto l = root.object("link");
    c.can.interface = l.string("interface");
    if (c.can.interface.empty()) l.fail("interface", "empty");
    for (const double n : l.numbers("nodes", c.joints.size(), c.joints.size(), 1, 127)) {
      if (n != static_cast<int>(n)) l.fail("nodes", "a node id is a whole number 1-127");
      c.can.nodes.push_back(static_cast<int>(n));
    }
    c.can.counts_per_unit = l.number("counts_per_unit", 1, 1e9);
    c.can.rated_current_a = l.number("rated_current_a", 0.01, 1000);
    l.finish();
  }
  root.finish();
  return c;
}

double EndEffectorVelocity::push(double position_m, double dt_s) {
  if (!have_last_ || dt_s <= 0) {
    last_position_ = position_m;
    have_last_ = true;
    return value_;
  }
  const double v = (position_m - last_position_) / dt_s;
  last_position_ = position_m;
  if (count_ == kWindow)
    sum_ -= window_[head_];
  else
    ++count_;
  window_[head_] = v;
  sum_ += v;
  head_ = (head_ + 1) % kWindow;
  value_ = sum_ / count_;
  return value_;
}

RobotBridgeCore::RobotBridgeCore(RobotBridgeConfig config) : cfg_(std::move(config)) {
  applied_.mode = msg::ROBOT_HOLD;
}

double RobotBridgeCore::torque(std::size_t joint, double current_a) const {
  return cfg_.joints.at(joint).kt_calibration * current_a;
}

bool RobotBridgeCore::on_command(const msg::RobotCommand& c, double now_s, std::string& why) {
  // An out-of-envelope command means the commander cannot be trusted: hold, not just ignore.
  const auto reject = [&](const std::string& w) {
    why = w;
    ++rejected_;
    fail_safe(estop_ ? msg::ROBOT_SAFE : msg::ROBOT_HOLD, msg::SAFE_ENVELOPE_VIOLATION,
              "command " + std::to_string(c.sequence_number()) + " out of envelope: " + w);
    return false;
  };
  if (c.mode() < msg::ROBOT_HOLD || c.mode() > msg::ROBOT_SAFE) return reject("unknown mode");
  if (!std::isfinite(c.speed_fraction()) || c.speed_fraction() < 0 || c.speed_fraction() > 1) {
    return reject("speed_fraction outside [0, 1]");
  }
  if (!std::isfinite(c.resistance_fraction()) || c.resistance_fraction() < 0 ||
      c.resistance_fraction() > 1) {
    return reject("resistance_fraction outside [0, 1]");
  }
  const bool needs_target = c.mode() == msg::ROBOT_ASSIST;
  if (needs_target && c.target_position().size() != cfg_.joints.size()) {
    return reject("target_position has " + std::to_string(c.target_position().size()) +
                  " values for " + std::to_string(cfg_.joints.size()) + " joints");
  }
  for (std::size_t i = 0; i < c.target_position().size(); ++i) {
    const double t = c.target_position()[i];
    if (i >= cfg_.joints.size()) {
      // Not used by this robot, but a NaN anywhere means the commander is broken.
      if (!std::isfinite(t)) {
        return reject("target_position[" + std::to_string(i) + "] is not finite");
      }
      continue;
    }
    const auto& j = cfg_.joints[i];
    if (!std::isfinite(t) || t < j.min_position || t > j.max_position) {
      return reject("target of " + j.name + " outside [" + std::to_string(j.min_position) + ", " +
                    std::to_string(j.max_position) + "]");
    }
  }
  if (estop_) {
    why = "emergency stop engaged";
    return false;
  }
  if (!armed_) {
    if (!c.arm()) {
      why = "disarmed: command without arm request";
      return false;
    }
    armed_ = true;
    safe_reason_.clear();
    safe_cause_ = msg::SAFE_NONE;
  }
  command_ = c;
  have_command_ = true;
  last_command_time_ = now_s;
  last_sequence_ = c.sequence_number();
  return true;
}

void RobotBridgeCore::fail_safe(msg::RobotMode mode, msg::SafeCause cause,
                                const std::string& reason) {
  if (armed_ || applied_.mode != mode) {
    safe_reason_ = reason;
    safe_cause_ = cause;
  }
  armed_ = false;
  have_command_ = false;
  applied_.mode = mode;
}

void RobotBridgeCore::on_emergency_stop(bool engaged, const std::string& reason) {
  if (engaged) {
    estop_ = true;
    fail_safe(msg::ROBOT_SAFE, msg::SAFE_EMERGENCY_STOP, "emergency stop: " + reason);
  } else if (estop_) {
    estop_ = false;
    safe_reason_ = "emergency stop reset; disarmed until armed";
    safe_cause_ = msg::SAFE_EMERGENCY_STOP_RESET;
  }
}

void RobotBridgeCore::on_command_stream_lost(const std::string& reason, msg::SafeCause cause) {
  if (armed_) fail_safe(estop_ ? msg::ROBOT_SAFE : msg::ROBOT_HOLD, cause, reason);
}

bool RobotBridgeCore::at_start(const DeviceReading& r) const {
  return !r.position.empty() && std::abs(r.position[0] - 0.0) <= cfg_.at_target_tolerance;
}

bool RobotBridgeCore::at_target(const DeviceReading& r) const {
  if (applied_.target.empty() || r.position.size() < applied_.target.size()) return false;
  for (std::size_t i = 0; i < applied_.target.size(); ++i) {
    if (std::abs(r.position[i] - applied_.target[i]) > cfg_.at_target_tolerance) return false;
  }
  return true;
}

DriveSetpoint RobotBridgeCore::update(double now_s, const DeviceReading& r) {
  if (r.fault)
    fail_safe(msg::ROBOT_SAFE, msg::SAFE_DEVICE_FAULT, "device fault: " + r.fault_reason);
  // A non-finite reading is a broken sensor, and a NaN current would slip past the torque limit.
  const auto check_finite = [&](const std::vector<double>& values, const char* what) {
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (!std::isfinite(values[i])) {
        const std::string joint = i < cfg_.joints.size() ? cfg_.joints[i].name : std::to_string(i);
        fail_safe(msg::ROBOT_SAFE, msg::SAFE_DEVICE_FAULT,
                  std::string("device fault: ") + what + " of " + joint + " is not finite");
      }
    }
  };
  check_finite(r.position, "position");
  check_finite(r.velocity, "velocity");
  check_finite(r.motor_current_a, "motor current");
  for (std::size_t i = 0; i < r.motor_current_a.size() && i < cfg_.joints.size(); ++i) {
    const double t = torque(i, r.motor_current_a[i]);
    if (std::abs(t) > cfg_.joints[i].safe_torque) {
      fail_safe(msg::ROBOT_SAFE, msg::SAFE_DEVICE_FAULT,
                cfg_.joints[i].name + " torque " + std::to_string(t) + " above safe limit " +
                    std::to_string(cfg_.joints[i].safe_torque));
    }
  }
  if (armed_ && have_command_ && now_s - last_command_time_ > cfg_.command_timeout_s) {
    fail_safe(msg::ROBOT_HOLD, msg::SAFE_COMMAND_TIMEOUT,
              "no valid command for " +
                  std::to_string(static_cast<int>((now_s - last_command_time_) * 1000)) +
                  " ms (timeout " +
                  std::to_string(static_cast<int>(cfg_.command_timeout_s * 1000)) + " ms)");
  }
  DriveSetpoint sp;
  if (armed_ && have_command_) {
    sp.mode = command_.mode();
    const auto& j0 = cfg_.joints.front();
    sp.max_speed = command_.speed_fraction() * j0.max_speed;
    sp.resistance = command_.resistance_fraction() * cfg_.max_resistance;
    sp.target = command_.target_position();
    if (sp.mode == msg::ROBOT_RETURN_TO_START) sp.target.assign(cfg_.joints.size(), 0.0);
    sp.target.resize(cfg_.joints.size(), 0.0);
  } else {
    sp.mode = applied_.mode == msg::ROBOT_SAFE ? msg::ROBOT_SAFE : msg::ROBOT_HOLD;
  }
  applied_ = sp;
  return sp;
}

}  // namespace rehab::robot
