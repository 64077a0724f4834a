// ScienceMode 2 and 4 bytes from the line, as each side reads them: the decoders (every packet
// they return re-encodes and decodes to itself), the PC sides (Rehastim2Master, Rehamove3Master:
// what they believe the device applies stays within its range) and the device sides (the fakes:
// what they apply stays within their limits). The first byte splits the input into the pieces a
// read gives.
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "rehab/devices/fake_rehamove3.hpp"
#include "rehab/devices/fake_rehastim2.hpp"
#include "rehab/sciencemode/rehamove3_master.hpp"
#include "rehab/sciencemode/rehastim2_master.hpp"

namespace sm2 = rehab::sciencemode::sm2;
namespace sm4 = rehab::sciencemode::sm4;

namespace {

constexpr int kFakeLimitMa = 60;

template <class Decoder, class Packet>
void check_round_trip(const std::vector<Packet>& packets, std::size_t max_data) {
  for (const auto& p : packets) {
    if (p.data.size() > max_data) continue;
    const auto again = encode(p);
    Decoder d2;
    std::vector<Packet> back;
    d2.feed(again.data(), again.size(), back);
    if (back.size() != 1 || back[0].data != p.data || back[0].command != p.command ||
        back[0].number != p.number)
      std::abort();
  }
}

// One protocol: its decoder, its PC side (asked for 30 mA on channel 1) and its device side.
template <class Decoder, class Packet, class Master, class Fake>
void sides(const std::uint8_t* data, std::size_t size, std::size_t piece, Master pc, Fake device,
           std::size_t max_data, double device_max_ma) {
  Decoder decoder;
  pc.on_link_open(0);
  std::vector<rehab::sciencemode::StimOutput> want(4);
  want[1] = {30, 35, 250};
  pc.set_outputs(want);
  double t = 0;
  for (std::size_t i = 0; i < size; i += piece, t += 0.003) {
    const std::size_t n = std::min(piece, size - i);
    std::vector<Packet> packets;
    decoder.feed(data + i, n, packets);
    check_round_trip<Decoder>(packets, max_data);
    pc.on_bytes(data + i, n, t);
    (void)pc.poll(t);
    for (const auto& a : pc.applied()) {
      if (a.amplitude_ma < 0 || a.amplitude_ma > device_max_ma) std::abort();
    }
    (void)device.on_bytes(data + i, n, t);
    (void)device.tick(t);
    for (const auto& o : device.outputs()) {
      if (o.amplitude_ma < 0 || o.amplitude_ma > kFakeLimitMa) std::abort();
      if (o.amplitude_ma > 0 && !(o.frequency_hz > 0 && o.pulse_width_us <= 4095)) std::abort();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t piece = 1 + data[0] % 32;
  rehab::devices::FakeRehastim2Config c2;
  c2.max_current_ma = kFakeLimitMa;
  sides<sm2::Decoder, sm2::Packet>(
      data + 1, size - 1, piece, rehab::sciencemode::Rehastim2Master{{}},
      rehab::devices::FakeRehastim2(c2), sm2::kMaxData, sm2::kMaxCurrentMa);
  rehab::devices::FakeRehamove3Config c4;
  c4.max_current_ma = kFakeLimitMa;
  sides<sm4::Decoder, sm4::Packet>(data + 1, size - 1, piece,
                                   rehab::sciencemode::Rehamove3Master{{}},
                                   rehab::devices::FakeRehamove3(c4), sm4::kMaxData, 130);
  return 0;
}
