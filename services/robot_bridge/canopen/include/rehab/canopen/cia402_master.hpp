// A minimal CANopen master for one CiA 402 drive per joint, in cyclic synchronous position mode.
// Pure: frames and time in, frames out, the joint's reading and a fault with its reason. The
// project's own (Debian has no CANopen stack); the object numbers and state machine are CiA 301
// and 402 as ../shared/devices/README.md (B2) collects them.
//
//  - start-up: NMT pre-operational; by expedited SDO: mode 8 (CSP), interpolation period = the
//    cycle, the drive's heartbeat 0x1017, its consumer of our heartbeat 0x1016:01, its reaction to
//    a lost master 0x6007 (3: quick stop) and its quick-stop option 0x605A, RPDO1 = controlword +
//    target position, TPDO1 = statusword + position actual, TPDO2 = current actual, both sent on
//    SYNC; then position actual, and NMT start;
//  - every cycle: RPDO1 and SYNC; our heartbeat every 100 ms; the 402 state machine walked to
//    operation enabled (shutdown, switch on, enable operation), quick stop for SAFE;
//  - the target: HOLD keeps where the drive was when it began to hold, ASSIST and RETURN_TO_START
//    step toward the setpoint at max_speed (CSP: the master makes the trajectory), RESIST follows
//    the actual position (no torque mode here);
//  - faults: an SDO abort or timeout, the drive's heartbeat missing for 300 ms or not operational,
//    an EMCY, the fault bit, TPDOs missing for 3 cycles → a fault held 1 s; after it the drive is
//    started again (a fault reset first).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rehab/canopen/can.hpp"
#include "rehab/robot/robot_bridge.hpp"

namespace rehab::canopen {

// Statusword states (mask 0x6F), CiA 402.
enum class DriveState {
  kNotReady,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReaction,
  kFault
};
DriveState decode_statusword(std::uint16_t sw);
const char* state_name(DriveState s);

struct DriveConfig {
  std::uint8_t node = 1;
  std::uint8_t master_node = 0x7F;  // the id our heartbeat carries (0x700 + it)
  double counts_per_unit = 100000;  // encoder counts per metre (or radian)
  double rated_current_a = 5;       // current actual is per mille of it
  double cycle_s = 0.01;
  int drive_heartbeat_ms = 100;
  int master_heartbeat_ms = 100;
  int consumer_timeout_ms = 300;          // ours for the drive, and the drive's for us
  std::int16_t lost_master_reaction = 3;  // 0x6007: 3 = quick stop
  double sdo_timeout_s = 0.05;
  double fault_hold_s = 1.0;
  bool sends_sync = true;  // one drive of a bus sends the SYNC every drive's PDOs wait for
};

class Cia402Master {
 public:
  explicit Cia402Master(DriveConfig config);
  void set_setpoint(const robot::DriveSetpoint& sp, std::size_t joint);
  void on_frame(const CanFrame& f, double now_s);
  std::vector<CanFrame> poll(double now_s);
  // Shutdown: a quick stop, applied at the next SYNC sent with it.
  std::vector<CanFrame> quick_stop_frames();
  bool ready() const { return phase_ == Phase::kCycling; }
  DriveState drive_state() const { return state_; }
  // Position (units), velocity (units/s), current (A); false before the first TPDO.
  bool reading(double now_s, double& position, double& velocity, double& current_a,
               std::string& fault) const;
  std::vector<std::string> take_log();

 private:
  enum class Phase { kStarting, kCycling };
  struct Sdo {
    std::uint16_t index;
    std::uint8_t sub;
    std::uint32_t value;
    int bytes;  // 1, 2, 4; 0 = an upload (read)
    const char* what;
  };
  void raise(const std::string& why, double now_s);
  void plan_start();
  CanFrame sdo_frame(const Sdo& s) const;

  DriveConfig cfg_;
  std::size_t joint_ = 0;
  robot::DriveSetpoint setpoint_;
  Phase phase_ = Phase::kStarting;
  std::vector<Sdo> plan_;
  std::size_t next_ = 0;
  std::optional<Sdo> waiting_;
  double sent_s_ = 0, last_cycle_s_ = -1e9, last_heartbeat_s_ = -1e9, drive_heartbeat_s_ = -1e9;
  double last_pdo_s_ = -1e9, started_s_ = 0;
  bool started_ = false, have_pdo_ = false, nmt_sent_ = false, fault_reset_ = false;
  DriveState state_ = DriveState::kNotReady;
  std::uint16_t statusword_ = 0;
  std::int32_t actual_ = 0;
  double target_ = 0;  // counts
  double hold_ = 0;
  bool holding_ = false;
  double velocity_ = 0, current_a_ = 0, prev_position_ = 0, prev_s_ = -1;
  std::string fault_;
  double fault_until_s_ = -1e9;
  std::vector<std::string> log_;
};

}  // namespace rehab::canopen
