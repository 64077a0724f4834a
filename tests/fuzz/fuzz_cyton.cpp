// OpenBCI Cyton bytes from the dongle, in pieces (the first byte chooses their size): the parser
// returns only packets with a header and a footer and whose channels are 24-bit values, and the
// link turns any bytes into finite samples whose indices only grow.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "rehab/gateway/cyton.hpp"

namespace cy = rehab::gateway::cyton;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t piece = 1 + data[0] % 40;
  ++data;
  --size;
  cy::Parser parser;
  cy::CytonConfig c;
  c.channels = 8;
  cy::CytonLink link(c);
  link.on_link_open(0);
  const std::string banner = "$$$";
  (void)link.poll(0);  // 'v'
  link.on_bytes(reinterpret_cast<const std::uint8_t*>(banner.data()), banner.size(), 0);
  (void)link.poll(0);  // 'b': streaming
  std::uint64_t last = 0;
  bool any = false;
  double t = 0;
  for (std::size_t i = 0; i < size; i += piece, t += 0.001) {
    const std::size_t n = std::min(piece, size - i);
    std::vector<cy::Packet> packets;
    parser.feed(data + i, n, packets);
    for (const auto& p : packets) {
      if ((p.footer & 0xF0) != 0xC0) std::abort();
      for (const auto v : p.counts) {
        if (v < -0x800000 || v > 0x7FFFFF) std::abort();
      }
    }
    link.on_bytes(data + i, n, t);
    for (const auto& s : link.take_samples()) {
      if (any && s.index <= last) std::abort();
      last = s.index;
      any = true;
      for (const auto v : s.uv) {
        if (!std::isfinite(v)) std::abort();
      }
    }
  }
  return 0;
}
