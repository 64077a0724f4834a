// A robot of CiA 402 drives (one per joint, node ids in joint order) on one CAN bus: a CANopen
// master per drive (rehab/canopen/cia402_master.hpp) run by an I/O thread of its own on the bus
// (SocketCAN, or a fake bus in tests), so that the bridge's loop never waits on it. Destruction
// sends a quick stop with its SYNC.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rehab/canopen/cia402_master.hpp"
#include "rehab/robot/robot_device.hpp"

namespace rehab::robot {

class Cia402Robot : public RobotDevice {
 public:
  Cia402Robot(std::unique_ptr<canopen::CanLink> bus, std::vector<canopen::DriveConfig> drives,
              std::function<void(const std::string&)> log);
  ~Cia402Robot() override;
  void apply(const DriveSetpoint& setpoint) override;
  bool read(DeviceReading& out) override;

 private:
  void run();
  double now_s() const;

  std::unique_ptr<canopen::CanLink> bus_;
  std::function<void(const std::string&)> log_;
  std::mutex mutex_;
  std::vector<canopen::Cia402Master> masters_;
  DriveSetpoint wanted_;
  std::string bus_error_;
  const std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace rehab::robot
