// A robot of Dynamixel X-series servos (one per joint) on one Protocol 2.0 bus: the servo master
// (rehab/dynamixel/servo_master.hpp) run by an I/O thread of its own on the serial port (8N1),
// so that the bridge's loop never waits on the bus. A bench-top device: its SAFE is torque off.
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "rehab/common/serial_link.hpp"
#include "rehab/dynamixel/servo_master.hpp"
#include "rehab/robot/robot_device.hpp"

namespace rehab::robot {

class DynamixelRobot : public RobotDevice {
 public:
  DynamixelRobot(const ServoLink& link, std::function<void(const std::string&)> log);
  // Torque off on every servo, each confirmed (or 100 ms), before the port closes.
  ~DynamixelRobot() override;
  void apply(const DriveSetpoint& setpoint) override;
  bool read(DeviceReading& out) override;

 private:
  std::mutex mutex_;
  dynamixel::ServoMaster master_;
  DriveSetpoint wanted_;
  std::unique_ptr<serial::LinkRunner> runner_;
};

dynamixel::ServoConfig servo_config(const ServoLink& link);

}  // namespace rehab::robot
