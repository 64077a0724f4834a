// Dynamixel Protocol 2.0 bytes from the bus, as each side reads them: the decoder (every packet it
// returns re-encodes and decodes to itself), the bridge's servo master (its readings stay finite)
// and the fake servos (any instruction is answered or refused, never a crash). The first byte
// splits the input into the pieces a read gives.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "rehab/devices/fake_dynamixel.hpp"
#include "rehab/dynamixel/servo_master.hpp"

namespace dx = rehab::dynamixel;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t piece = 1 + data[0] % 32;
  ++data;
  --size;
  dx::Decoder decoder;
  dx::ServoConfig c;
  c.ids = {1, 2};
  dx::ServoMaster pc(c);
  rehab::devices::FakeDynamixel servos({1, 2});
  pc.on_link_open(0);
  rehab::robot::DriveSetpoint sp;
  sp.mode = rehab::msg::ROBOT_ASSIST;
  sp.target = {0.5, -0.5};
  sp.max_speed = 1;
  pc.set_setpoint(sp);
  double t = 0;
  for (std::size_t i = 0; i < size; i += piece, t += 0.002) {
    const std::size_t n = std::min(piece, size - i);
    std::vector<dx::Packet> packets;
    decoder.feed(data + i, n, packets);
    for (const auto& p : packets) {
      const auto again = dx::encode(p);
      dx::Decoder d2;
      std::vector<dx::Packet> back;
      d2.feed(again.data(), again.size(), back);
      if (back.size() != 1 || back[0].params != p.params || back[0].id != p.id ||
          back[0].instruction != p.instruction)
        std::abort();
    }
    pc.on_bytes(data + i, n, t);
    (void)pc.poll(t);
    rehab::robot::DeviceReading r;
    if (pc.reading(t, r)) {
      for (const auto v : r.position) {
        if (!std::isfinite(v)) std::abort();
      }
    }
    (void)servos.on_bytes(data + i, n, t);
    servos.tick(t);
  }
  return 0;
}
