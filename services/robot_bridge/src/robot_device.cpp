#include "rehab/robot/robot_device.hpp"

#include "rehab/robot/cia402_robot.hpp"
#include "rehab/robot/dynamixel_robot.hpp"

namespace rehab::robot {

SimulatedRobotDevice::SimulatedRobotDevice(dds::Participant& participant) {
  writer_ = participant.make_writer<sim::SimRobotDrive>(topics::kSimRobotDrive);
  reader_ = participant.make_reader<sim::SimRobotSensors>(
      topics::kSimRobotSensors, {[this](const sim::SimRobotSensors& s, const auto&) {
        std::lock_guard<std::mutex> lock(mutex_);
        latest_.position = s.position();
        latest_.velocity = s.velocity();
        latest_.motor_current_a = s.motor_current_a();
        latest_.fault = s.fault();
        latest_.fault_reason = s.fault_reason();
        latest_time_ = SteadyClock::now();
        have_ = true;
      }});
}

void SimulatedRobotDevice::apply(const DriveSetpoint& sp) {
  std::lock_guard<std::mutex> lock(mutex_);
  drive_.source_timestamp_ns(0);
  drive_.mode(sp.mode);
  drive_.target_position(sp.target);
  drive_.max_speed(sp.max_speed);
  drive_.resistance(sp.resistance);
  if (gate_.should_write(drive_, SteadyClock::now())) writer_->write(drive_);
}

SimulatedRobotDevice::~SimulatedRobotDevice() {
  writer_->wait_for_acks(std::chrono::milliseconds(200));
}

bool SimulatedRobotDevice::read(DeviceReading& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!have_) return false;
  out = latest_;
  // A drive whose encoders go quiet is faulted (as a real drive's fieldbus watchdog reports it):
  // without this the bridge would keep commanding on the last, stale reading.
  const auto age = SteadyClock::now() - latest_time_;
  if (age > kSensorTimeout) {
    out.fault = true;
    out.fault_reason =
        "no encoder data for " +
        std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(age).count()) +
        " ms (device link lost)";
  }
  if (fault::device_fault_armed()) {
    out.fault = true;
    out.fault_reason = "drive fault reported by the simulated device (fault hook)";
  }
  return true;
}

std::unique_ptr<RobotDevice> make_robot_device(const RobotBridgeConfig& config,
                                               dds::Participant& participant,
                                               std::function<void(const std::string&)> log) {
  if (config.backend == "simulated") return std::make_unique<SimulatedRobotDevice>(participant);
  if (config.backend == "dynamixel")
    return std::make_unique<DynamixelRobot>(config.link, std::move(log));
  if (config.backend == "cia402") {
    std::vector<canopen::DriveConfig> drives;
    for (const auto node : config.can.nodes) {
      canopen::DriveConfig d;
      d.node = static_cast<std::uint8_t>(node);
      d.counts_per_unit = config.can.counts_per_unit;
      d.rated_current_a = config.can.rated_current_a;
      d.sends_sync = drives.empty();  // one SYNC per cycle for the whole bus
      drives.push_back(d);
    }
    return std::make_unique<Cia402Robot>(std::make_unique<canopen::SocketCan>(config.can.interface),
                                         std::move(drives), std::move(log));
  }
  throw std::invalid_argument("unknown robot backend '" + config.backend + "'");
}

}  // namespace rehab::robot
