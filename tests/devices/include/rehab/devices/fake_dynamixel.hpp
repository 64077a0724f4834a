// A fake Dynamixel X-series servo bus (the servos' side of Protocol 2.0), for the tests. Pure.
// Each servo keeps a control table and enforces what the e-manual says a servo enforces:
//  - Ping, Read and Write of its control table; a status for each, with its error (an EEPROM
//    address written while torque is on, or a goal register after the bus watchdog fired: access
//    error; a value out of range: data range error);
//  - with torque on, it moves toward Goal Position at Profile Velocity (0: at once);
//  - Bus Watchdog (98, 20 ms units): torque on and no instruction for that long → it stops where it
//    is, 98 becomes -1 and the goal registers are read-only until 98 is written 0;
//  - an injected hardware error (overload): torque off, Hardware Error Status set, and the alert
//    bit in every status.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rehab/dynamixel/protocol2.hpp"

namespace rehab::devices {

class FakeDynamixel {
 public:
  explicit FakeDynamixel(std::vector<std::uint8_t> ids);
  std::vector<std::uint8_t> on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s);
  void tick(double now_s);
  void inject_overload(std::uint8_t id);
  // For the tests: a servo's present position (ticks), torque, and whether its watchdog fired.
  std::int32_t position(std::uint8_t id) const;
  bool torque_on(std::uint8_t id) const;
  bool watchdog_fired(std::uint8_t id) const;
  std::vector<std::string> take_events();

 private:
  struct Servo {
    std::uint8_t id;
    std::array<std::uint8_t, 256> table{};
    double position = 2048;  // ticks, fractional while moving
    double last_instruction_s = 0;
  };
  Servo* find(std::uint8_t id);
  const Servo* find(std::uint8_t id) const;
  std::vector<std::uint8_t> answer(Servo& s, const dynamixel::Packet& p, double now_s);
  std::int64_t get(const Servo& s, std::uint16_t address, int bytes) const;
  void set(Servo& s, std::uint16_t address, std::int64_t value, int bytes);

  std::vector<Servo> servos_;
  dynamixel::Decoder decoder_;
  double last_tick_s_ = 0;
  std::vector<std::string> events_;
};

}  // namespace rehab::devices
