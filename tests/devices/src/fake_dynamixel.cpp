#include "rehab/devices/fake_dynamixel.hpp"

#include <algorithm>
#include <cmath>

namespace rehab::devices {

namespace dx = rehab::dynamixel;

FakeDynamixel::FakeDynamixel(std::vector<std::uint8_t> ids) {
  for (const auto id : ids) {
    Servo s;
    s.id = id;
    s.table[0] = 0x06;  // model number 1030 (XM430-W350), little endian
    s.table[1] = 0x04;
    s.table[dx::kOperatingMode] = 3;  // position control, the factory default
    servos_.push_back(s);
    set(servos_.back(), dx::kPresentPosition, 2048, 4);
    set(servos_.back(), dx::kGoalPosition, 2048, 4);
  }
}

FakeDynamixel::Servo* FakeDynamixel::find(std::uint8_t id) {
  for (auto& s : servos_) {
    if (s.id == id) return &s;
  }
  return nullptr;
}
const FakeDynamixel::Servo* FakeDynamixel::find(std::uint8_t id) const {
  for (const auto& s : servos_) {
    if (s.id == id) return &s;
  }
  return nullptr;
}

std::int64_t FakeDynamixel::get(const Servo& s, std::uint16_t a, int bytes) const {
  return dx::little_endian(s.table.data() + a, bytes, true);
}
void FakeDynamixel::set(Servo& s, std::uint16_t a, std::int64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i)
    s.table[a + i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i));
}

std::int32_t FakeDynamixel::position(std::uint8_t id) const {
  const auto* s = find(id);
  return s ? static_cast<std::int32_t>(std::lround(s->position)) : 0;
}
bool FakeDynamixel::torque_on(std::uint8_t id) const {
  const auto* s = find(id);
  return s && s->table[dx::kTorqueEnable] == 1;
}
bool FakeDynamixel::watchdog_fired(std::uint8_t id) const {
  const auto* s = find(id);
  return s && s->table[dx::kBusWatchdog] == 0xFF;
}

std::vector<std::string> FakeDynamixel::take_events() {
  std::vector<std::string> out;
  out.swap(events_);
  return out;
}

void FakeDynamixel::inject_overload(std::uint8_t id) {
  if (auto* s = find(id)) {
    s->table[dx::kHardwareErrorStatus] |= 0x20;
    s->table[dx::kTorqueEnable] = 0;
    events_.push_back("servo " + std::to_string(id) + ": overload, torque off");
  }
}

void FakeDynamixel::tick(double now_s) {
  const double dt = std::max(0.0, now_s - last_tick_s_);
  last_tick_s_ = now_s;
  for (auto& s : servos_) {
    const int wd = s.table[dx::kBusWatchdog];
    if (s.table[dx::kTorqueEnable] == 1 && wd >= 1 && wd <= 127 &&
        now_s - s.last_instruction_s > wd * 0.020) {
      set(s, dx::kGoalPosition, std::lround(s.position), 4);  // it stops where it is
      s.table[dx::kBusWatchdog] = 0xFF;
      events_.push_back("servo " + std::to_string(s.id) + ": bus watchdog (" +
                        std::to_string(wd * 20) + " ms without an instruction): stopped");
    }
    if (s.table[dx::kTorqueEnable] == 1) {
      const double goal = static_cast<double>(get(s, dx::kGoalPosition, 4));
      const double pv = static_cast<double>(get(s, dx::kProfileVelocity, 4));
      // Profile velocity units of 0.229 rpm, 4096 ticks per turn.
      const double step = pv <= 0 ? 1e12 : pv * 0.229 / 60.0 * 4096.0 * dt;
      const double d = goal - s.position;
      s.position += std::clamp(d, -step, step);
    }
    set(s, dx::kPresentPosition, std::lround(s.position), 4);
  }
}

std::vector<std::uint8_t> FakeDynamixel::on_bytes(const std::uint8_t* bytes, std::size_t n,
                                                  double now_s) {
  std::vector<dx::Packet> packets;
  std::vector<dx::Decoder::Drop> dropped;
  decoder_.feed(bytes, n, packets, &dropped);
  for (const auto d : dropped)
    events_.push_back(std::string("dropped: ") + dx::Decoder::drop_name(d));
  std::vector<std::uint8_t> out;
  for (const auto& p : packets) {
    if (p.instruction == dx::kStatus) continue;
    auto* s = find(p.id);
    if (s == nullptr) continue;  // another id on the bus: silence (and the PC times out)
    s->last_instruction_s = now_s;
    const auto a = answer(*s, p, now_s);
    out.insert(out.end(), a.begin(), a.end());
  }
  return out;
}

std::vector<std::uint8_t> FakeDynamixel::answer(Servo& s, const dx::Packet& p, double) {
  const std::uint8_t alert = s.table[dx::kHardwareErrorStatus] != 0 ? 0x80 : 0;
  const auto status = [&](std::uint8_t error, std::vector<std::uint8_t> params = {}) {
    return dx::encode(
        {s.id, dx::kStatus, static_cast<std::uint8_t>(error | alert), std::move(params)});
  };
  switch (static_cast<dx::Instruction>(p.instruction)) {
    case dx::Instruction::kPing:
      return status(0, {s.table[0], s.table[1], 45});
    case dx::Instruction::kRead: {
      if (p.params.size() != 4) return status(5);
      const int a = p.params[0] | (p.params[1] << 8), len = p.params[2] | (p.params[3] << 8);
      if (a + len > 256) return status(7);
      return status(0, std::vector<std::uint8_t>(s.table.begin() + a, s.table.begin() + a + len));
    }
    case dx::Instruction::kWrite: {
      if (p.params.size() < 3) return status(5);
      const int a = p.params[0] | (p.params[1] << 8);
      const int len = static_cast<int>(p.params.size()) - 2;
      if (a + len > 256) return status(7);
      const bool torque = s.table[dx::kTorqueEnable] == 1;
      if (a < 64 && torque) return status(7);  // EEPROM only with torque off
      const bool goal = a + len > 102 && a <= 119;
      if (goal && s.table[dx::kBusWatchdog] == 0xFF) return status(7);
      if (a == dx::kOperatingMode && !(p.params[2] <= 5 || p.params[2] == 16)) return status(4);
      if (a == dx::kTorqueEnable && p.params[2] == 1 && s.table[dx::kHardwareErrorStatus] != 0)
        return status(1);  // no torque until rebooted
      for (int i = 0; i < len; ++i) s.table[a + i] = p.params[2 + i];
      if (a == dx::kTorqueEnable) {
        events_.push_back("servo " + std::to_string(s.id) + ": torque " +
                          (p.params[2] ? "on" : "off"));
      }
      return status(0);
    }
    default:
      return status(2);
  }
}

}  // namespace rehab::devices
