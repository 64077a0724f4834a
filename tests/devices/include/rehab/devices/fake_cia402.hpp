// A fake CiA 402 servo drive on a CAN bus (the drive's side of CANopen), for the tests. Pure.
// What a drive enforces, as ../shared/devices/README.md (B2) describes it:
//  - NMT: pre-operational after boot (SDO only), operational after a start (PDO too);
//  - expedited SDO on its object dictionary (unknown objects: abort 0x06020000; a PDO mapping it
//    does not support: abort 0x06040041);
//  - the 402 state machine from the controlword, applied on SYNC; in operation enabled (CSP) the
//    position follows the target; statusword and position actual (TPDO1) and current actual
//    (TPDO2) sent on every SYNC;
//  - its heartbeat (0x1017) and its consumer of the master's (0x1016:01): the master silent for
//    longer → the reaction 0x6007 says (3: quick stop) and an EMCY 0x8130;
//  - an injected fault: the fault state and an EMCY with its code.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "rehab/canopen/can.hpp"

namespace rehab::devices {

class FakeCia402Drive {
 public:
  explicit FakeCia402Drive(std::uint8_t node);
  // A drive without cyclic synchronous position: mode 8 refused (abort 0x06090030).
  bool refuse_csp = false;
  std::vector<canopen::CanFrame> on_frame(const canopen::CanFrame& f, double now_s);
  std::vector<canopen::CanFrame> tick(double now_s);
  std::vector<canopen::CanFrame> inject_fault(std::uint16_t emcy_code);
  std::int32_t position() const { return position_; }
  std::uint16_t statusword() const;
  bool operational() const { return nmt_ == 0x05; }
  std::vector<std::string> take_events();

 private:
  enum class State {
    kSwitchOnDisabled,
    kReady,
    kSwitchedOn,
    kOperationEnabled,
    kQuickStop,
    kFault
  };
  std::vector<canopen::CanFrame> sync();
  std::vector<canopen::CanFrame> sdo(const canopen::CanFrame& f);
  void controlword(std::uint16_t cw);
  std::uint32_t get(std::uint16_t index, std::uint8_t sub) const;

  std::uint8_t node_;
  std::uint8_t nmt_ = 0x7F;  // pre-operational
  State state_ = State::kSwitchOnDisabled;
  std::map<std::uint32_t, std::uint32_t> od_;
  std::uint16_t cw_ = 0, last_cw_ = 0;
  std::int32_t target_ = 0, position_ = 12345;
  std::int16_t current_ = 0;
  double last_heartbeat_s_ = -1e9, master_seen_s_ = 0;
  bool master_lost_ = false;
  std::vector<std::string> events_;
};

}  // namespace rehab::devices
