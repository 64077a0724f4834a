// CAN frames from the bus, as the CiA 402 master and the fake drive read them: every 11 input
// bytes are one frame (2 bytes id, 1 length, 8 data). Neither side may crash, and the master's
// reading stays finite.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "rehab/canopen/cia402_master.hpp"
#include "rehab/devices/fake_cia402.hpp"

namespace co = rehab::canopen;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  co::Cia402Master master{co::DriveConfig{}};
  rehab::devices::FakeCia402Drive drive(1);
  rehab::robot::DriveSetpoint sp;
  sp.mode = rehab::msg::ROBOT_ASSIST;
  sp.target = {0.1};
  sp.max_speed = 0.2;
  master.set_setpoint(sp, 0);
  double t = 0;
  for (std::size_t i = 0; i + 11 <= size; i += 11, t += 0.001) {
    co::CanFrame f;
    f.id = static_cast<std::uint32_t>((data[i] | (data[i + 1] << 8)) & 0x7FF);
    f.len = static_cast<std::uint8_t>(data[i + 2] % 9);
    for (int k = 0; k < 8; ++k) f.data[static_cast<std::size_t>(k)] = data[i + 3 + k];
    master.on_frame(f, t);
    (void)master.poll(t);
    (void)drive.on_frame(f, t);
    (void)drive.tick(t);
    double p = 0, v = 0, c = 0;
    std::string why;
    if (master.reading(t, p, v, c, why) && (!std::isfinite(p) || !std::isfinite(c))) std::abort();
  }
  return 0;
}
