#include "rehab/robot/dynamixel_robot.hpp"

namespace rehab::robot {

dynamixel::ServoConfig servo_config(const ServoLink& link) {
  dynamixel::ServoConfig c;
  for (const auto id : link.ids) c.ids.push_back(static_cast<std::uint8_t>(id));
  c.zero_ticks = link.zero_ticks;
  c.current_limit_ma = link.current_limit_ma;
  c.resist_current_ma = link.resist_current_ma;
  c.bus_watchdog_ms = link.bus_watchdog_ms;
  return c;
}

DynamixelRobot::DynamixelRobot(const ServoLink& link, std::function<void(const std::string&)> log)
    : master_(servo_config(link)) {
  serial::LinkOptions o;
  o.port = link.port;
  o.line = {link.baud, 'N', 1, false};
  o.poll_period = std::chrono::milliseconds(1);  // half duplex: the next instruction at once
  o.log = std::move(log);
  runner_ = std::make_unique<serial::LinkRunner>(master_, mutex_, std::move(o),
                                                 [this] { master_.set_setpoint(wanted_); });
}

DynamixelRobot::~DynamixelRobot() { runner_.reset(); }

void DynamixelRobot::apply(const DriveSetpoint& setpoint) {
  std::lock_guard<std::mutex> lock(mutex_);
  wanted_ = setpoint;
}

bool DynamixelRobot::read(DeviceReading& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  return master_.reading(runner_->now_s(), out);
}

}  // namespace rehab::robot
