// ScienceMode 2 bytes from the line, as each side reads them: the decoder (every packet it
// returns re-encodes and decodes to itself), the PC side (Rehastim2Master: what it believes the
// device applies stays within the device's range) and the device side (FakeRehastim2: what it
// applies stays within its limits). The first byte splits the input into the pieces a read gives.
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "rehab/devices/fake_rehastim2.hpp"
#include "rehab/sciencemode/rehastim2_master.hpp"

namespace sm2 = rehab::sciencemode::sm2;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t piece = 1 + data[0] % 32;
  ++data;
  --size;
  sm2::Decoder decoder;
  rehab::sciencemode::Rehastim2Master pc{rehab::sciencemode::Rehastim2Config{}};
  rehab::devices::FakeRehastim2Config dc;
  dc.max_current_ma = 60;
  rehab::devices::FakeRehastim2 device(dc);
  pc.on_link_open(0);
  std::vector<rehab::sciencemode::StimOutput> want(8);
  want[1] = {30, 35, 250};
  pc.set_outputs(want);
  double t = 0;
  for (std::size_t i = 0; i < size; i += piece, t += 0.003) {
    const std::size_t n = std::min(piece, size - i);
    std::vector<sm2::Packet> packets;
    decoder.feed(data + i, n, packets);
    for (const auto& p : packets) {
      if (p.data.size() > sm2::kMaxData + 2 * sm2::kMaxData) std::abort();  // bounded by the frame
      if (p.data.size() <= sm2::kMaxData) {
        const auto again = sm2::encode(p);
        sm2::Decoder d2;
        std::vector<sm2::Packet> back;
        d2.feed(again.data(), again.size(), back);
        if (back.size() != 1 || back[0].data != p.data || back[0].command != p.command ||
            back[0].number != p.number)
          std::abort();
      }
    }
    pc.on_bytes(data + i, n, t);
    (void)pc.poll(t);
    for (const auto& a : pc.applied()) {
      if (a.amplitude_ma < 0 || a.amplitude_ma > sm2::kMaxCurrentMa) std::abort();
    }
    (void)device.on_bytes(data + i, n, t);
    (void)device.tick(t);
    for (const auto& o : device.outputs()) {
      if (o.amplitude_ma < 0 || o.amplitude_ma > dc.max_current_ma) std::abort();
      if (o.amplitude_ma > 0 && (o.pulse_width_us > sm2::kMaxPulseWidthUs || o.frequency_hz > 125.1))
        std::abort();
    }
  }
  return 0;
}
