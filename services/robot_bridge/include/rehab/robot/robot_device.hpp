// The robot as the bridge sees it. The simulated backend talks to the plant simulator; a real
// backend (a vendor SDK or fieldbus) implements the same two calls. Nothing above knows which.
#pragma once

#include <functional>
#include <memory>
#include <mutex>

#include "rehab/common/change_gate.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/robot/robot_bridge.hpp"

namespace rehab::robot {

class RobotDevice {
 public:
  virtual ~RobotDevice() = default;
  virtual void apply(const DriveSetpoint& setpoint) = 0;
  // Latest reading; false when none has arrived yet.
  virtual bool read(DeviceReading& out) = 0;
};

class SimulatedRobotDevice : public RobotDevice {
 public:
  // Encoder silence after which the simulated drive reports a fault (the plant sends every 20 ms
  // or faster).
  static constexpr std::chrono::milliseconds kSensorTimeout{100};
  // The drive link carries a setpoint when it changes, else at least every 15 ms: the simulated
  // drive holds on its own after 50 ms without one (plant_simulator), as a real drive's watchdog.
  static constexpr std::chrono::milliseconds kLinkRefresh{15};
  explicit SimulatedRobotDevice(dds::Participant& participant);
  // Waits (at most 200 ms) until the plant has every setpoint written: the last one is "hold".
  ~SimulatedRobotDevice() override;
  void apply(const DriveSetpoint& setpoint) override;
  bool read(DeviceReading& out) override;

 private:
  std::mutex mutex_;
  DeviceReading latest_;
  SteadyClock::time_point latest_time_{};
  bool have_ = false;
  sim::SimRobotDrive drive_;
  dds::ChangeGate<sim::SimRobotDrive> gate_{kLinkRefresh};
  std::unique_ptr<dds::Writer<sim::SimRobotDrive>> writer_;
  std::unique_ptr<dds::Reader<sim::SimRobotSensors>> reader_;
};

// The backend the configuration names; `log` takes the backend's own log lines.
std::unique_ptr<RobotDevice> make_robot_device(const RobotBridgeConfig& config,
                                               dds::Participant& participant,
                                               std::function<void(const std::string&)> log);

}  // namespace rehab::robot
