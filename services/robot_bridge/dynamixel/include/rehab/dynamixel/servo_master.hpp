// The robot bridge's side of Dynamixel X-series servos on one Protocol 2.0 bus (half duplex: one
// instruction, then its status), as a state machine: bytes and time in, bytes out, the joints'
// readings and a fault with its reason. Pure; DynamixelRobot runs it on a serial port.
//
//  - start-up, per servo: Ping; Torque Enable 0; Bus Watchdog 0 (clears a watchdog that fired);
//    Operating Mode 5 (current-based position); Goal Current (the configured limit); Present
//    Position, then Goal Position there; Torque Enable 1; Bus Watchdog (default 100 ms): from now
//    on the servo stops on its own when the bridge goes quiet;
//  - every cycle (10 ms), per servo: the setpoint's Goal Position (ASSIST, RETURN_TO_START: the
//    target at the profile velocity of max_speed; HOLD: where it was when it began to hold;
//    RESIST: where it is now, at the configured low current), then Present Current, Velocity
//    and Position in one Read; SAFE is torque off (a bench-top servo: nothing to support);
//  - a status missing for answer_timeout, a status error, the hardware alert (then the Hardware
//    Error Status names it), or a packet that is not one → a fault held 1 s; the link is reopened
//    after a missing status; the servos are initialised again after any fault.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rehab/common/serial_link.hpp"
#include "rehab/dynamixel/protocol2.hpp"
#include "rehab/robot/robot_bridge.hpp"

namespace rehab::dynamixel {

struct ServoConfig {
  std::vector<std::uint8_t> ids;                  // one servo per joint
  int zero_ticks = 2048;                          // position 0 rad
  double radians_per_tick = 0.00153398078788564;  // 2 pi / 4096
  double ma_per_current_unit = 2.69;
  double rpm_per_velocity_unit = 0.229;
  double current_limit_ma = 1000;  // goal current while holding or moving
  double resist_current_ma = 150;  // RESIST: follows the limb at this current
  int bus_watchdog_ms = 100;       // 20 ms units, 20..2540
  double answer_timeout_s = 0.02;
  double cycle_s = 0.01;
  double fault_hold_s = 1.0;
};

class ServoMaster : public serial::LinkProtocol {
 public:
  explicit ServoMaster(ServoConfig config);
  void on_link_open(double now_s) override;
  void on_link_closed(const std::string& why, double now_s) override;
  void set_setpoint(const robot::DriveSetpoint& sp) { setpoint_ = sp; }
  void on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) override;
  std::vector<std::uint8_t> poll(double now_s) override;
  bool awaiting_answer() const override { return waiting_.has_value(); }
  // Shutdown: torque off on every servo, one at a time with its status.
  std::vector<std::uint8_t> next_closing_frame(double now_s) override;
  // The joints as the last reads say; the fault, if any. False before the first read.
  bool reading(double now_s, robot::DeviceReading& out) const;
  bool wants_reconnect() const override { return reconnect_; }
  bool ready() const { return phase_ == Phase::kCycling; }
  std::vector<std::string> take_log() override;

 private:
  enum class Phase { kDisconnected, kStarting, kCycling };
  struct Step {
    std::uint8_t id;
    Instruction instruction;
    std::vector<std::uint8_t> params;
    const char* what;
  };
  void raise(const std::string& why, double now_s);
  void plan_start();
  void plan_cycle();
  void on_status(const Packet& p, double now_s);
  std::int64_t ticks(double rad) const;
  std::size_t index_of(std::uint8_t id) const;

  ServoConfig cfg_;
  Phase phase_ = Phase::kDisconnected;
  Decoder decoder_;
  robot::DriveSetpoint setpoint_;
  std::vector<Step> plan_;
  std::size_t next_ = 0, closing_ = 0;
  std::optional<Step> waiting_;
  double sent_s_ = 0, last_cycle_s_ = -1e9;
  std::vector<double> position_, velocity_, current_a_;
  std::vector<std::int64_t> hold_ticks_, profile_units_, current_units_;
  std::vector<bool> holding_, torque_on_;
  bool have_reading_ = false, reconnect_ = false, alert_ = false;
  std::string fault_;
  double fault_until_s_ = -1e9;
  std::string link_why_ = "no link to the servos yet";
  bool link_down_ = true;
  std::vector<std::string> log_;
};

}  // namespace rehab::dynamixel
