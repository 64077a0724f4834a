// Robot bridge logic: the device envelope enforced at the edge and the decision to hold on its own.
// Pure (time passed in); the node adapts it to DDS and a RobotDevice backend.
//
// Safety rules, all decided here and never delegated:
//  - starts disarmed and holds; only a valid command with arm=true arms it;
//  - a command outside the envelope (NaN, target beyond the joint limits, fractions outside 0..1,
//    unknown mode) is rejected and counted, and the robot holds and disarms;
//  - no valid command for command_timeout → hold, disarm (a later command must re-arm);
//  - coordinator liveliness lost, emergency stop → hold (estop: SAFE, latched until reset);
//  - estimated joint torque above safe_torque, a device fault or a non-finite reading → SAFE mode,
//    disarm.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"
#include "robot.h"

namespace rehab::robot {

struct JointLimits {
  std::string name;
  double min_position = 0, max_position = 0;  // rad or m
  double max_speed = 0;                       // rad/s or m/s at speed_fraction 1
  double kt_calibration = 1;                  // N·m/A (N/A): T = Kt * I
  double safe_torque = 0;                     // |T| above this → SAFE
};

// A bus of serial servos, one per joint ("link" in the configuration; backend "dynamixel").
struct ServoLink {
  std::string port;  // e.g. /dev/ttyUSB0
  int baud = 57600;
  std::vector<int> ids;            // one servo id per joint, in joint order
  int zero_ticks = 2048;           // the servo position of joint position 0
  double current_limit_ma = 1000;  // goal current while holding or moving
  double resist_current_ma = 150;  // RESIST: follows the limb at this current
  int bus_watchdog_ms = 100;       // the servo stops on its own after this much silence
};

// CiA 402 drives on one CAN bus, one per joint ("link" in the configuration; backend "cia402").
struct CanDriveLink {
  std::string interface;       // SocketCAN interface, e.g. can0
  std::vector<int> nodes;      // one CANopen node id per joint, in joint order
  double counts_per_unit = 0;  // encoder counts per metre (or radian) of the joint
  double rated_current_a = 0;  // the drive's rated current: current actual is per mille of it
};

struct RobotBridgeConfig {
  std::string device;
  std::string backend = "simulated";  // "simulated", "dynamixel" or "cia402"
  ServoLink link;                     // dynamixel
  CanDriveLink can;                   // cia402
  std::vector<JointLimits> joints;
  double path_scale = 1;           // end-effector metres per unit of joint-0 position
  double max_resistance = 0;       // N·s/m (N·m·s/rad) at resistance_fraction 1
  double at_target_tolerance = 0;  // rad or m
  double command_timeout_s = 0.05;
  double joint_state_rate_hz = 100;
};
RobotBridgeConfig load_robot_config(config::JsonObject root);

// What the bridge asks the device to do.
struct DriveSetpoint {
  msg::RobotMode mode = msg::ROBOT_HOLD;
  std::vector<double> target;
  double max_speed = 0;
  double resistance = 0;
};

struct DeviceReading {
  std::vector<double> position, velocity, motor_current_a;
  bool fault = false;
  std::string fault_reason;
};

// 50 Hz end-effector position → differentiated → 10-sample moving average (SPEC §2).
class EndEffectorVelocity {
 public:
  static constexpr int kWindow = 10;
  // Feed one 50 Hz sample; returns the smoothed velocity.
  double push(double position_m, double dt_s);
  double value() const { return value_; }

 private:
  double last_position_ = 0;
  bool have_last_ = false;
  double window_[kWindow] = {0};
  int count_ = 0, head_ = 0;
  double sum_ = 0, value_ = 0;
};

class RobotBridgeCore {
 public:
  explicit RobotBridgeCore(RobotBridgeConfig config);

  // Returns true if accepted; otherwise `why` says what was wrong.
  bool on_command(const msg::RobotCommand& command, double now_s, std::string& why);
  void on_emergency_stop(bool engaged, const std::string& reason);
  // The command stream's writer is gone (liveliness) or its deadline passed.
  // The command stream is gone: a missed deadline (SAFE_COMMAND_TIMEOUT), the bound writer's
  // liveliness lost (SAFE_COMMAND_STREAM_LOST), or the bridge stopping (SAFE_SHUTDOWN).
  void on_command_stream_lost(const std::string& reason,
                              msg::SafeCause cause = msg::SAFE_COMMAND_STREAM_LOST);
  // Computes the setpoint from the latest valid command, the timeout and the device reading.
  DriveSetpoint update(double now_s, const DeviceReading& reading);

  bool armed() const { return armed_; }
  bool estopped() const { return estop_; }
  msg::RobotMode mode() const { return applied_.mode; }
  const std::string& safe_reason() const { return safe_reason_; }
  msg::SafeCause safe_cause() const { return safe_cause_; }
  std::uint32_t rejected() const { return rejected_; }
  std::uint64_t last_command_sequence() const { return last_sequence_; }
  bool at_start(const DeviceReading& r) const;
  bool at_target(const DeviceReading& r) const;
  // T = Kt * I with the calibrated constant of joint i.
  double torque(std::size_t joint, double current_a) const;
  const RobotBridgeConfig& config() const { return cfg_; }

 private:
  void fail_safe(msg::RobotMode mode, msg::SafeCause cause, const std::string& reason);

  RobotBridgeConfig cfg_;
  bool armed_ = false;
  bool estop_ = false;
  bool have_command_ = false;
  double last_command_time_ = -1e9;
  msg::RobotCommand command_;
  DriveSetpoint applied_;
  std::vector<double> hold_target_;
  std::string safe_reason_ = "disarmed at start";
  msg::SafeCause safe_cause_ = msg::SAFE_DISARMED_AT_START;
  std::uint32_t rejected_ = 0;
  std::uint64_t last_sequence_ = 0;
};

}  // namespace rehab::robot
