#include "rehab/devices/fake_cyton.hpp"

#include <cmath>

namespace rehab::devices {

namespace cy = rehab::gateway::cyton;

FakeCyton::FakeCyton(int gain) : gain_(gain) {}

std::vector<std::uint8_t> FakeCyton::on_bytes(const std::uint8_t* bytes, std::size_t n,
                                              double now_s) {
  std::vector<std::uint8_t> out;
  for (std::size_t i = 0; i < n; ++i) {
    if (bytes[i] == 'v') {
      streaming_ = false;
      const std::string banner =
          "OpenBCI V3 8-16 channel\nOn Board ADS1299 Device ID: 0x3E\nLIS3DH Device ID: 0x33\n"
          "Firmware: v3.1.2\n$$$";
      out.insert(out.end(), banner.begin(), banner.end());
    } else if (bytes[i] == 'b') {
      streaming_ = true;
      start_s_ = now_s;
      sent_ = 0;
    } else if (bytes[i] == 's') {
      streaming_ = false;
    }
  }
  return out;
}

std::vector<std::uint8_t> FakeCyton::tick(double now_s) {
  std::vector<std::uint8_t> out;
  if (!streaming_) return out;
  const double per_count = cy::uv_per_count(gain_);
  const auto due = static_cast<std::uint64_t>((now_s - start_s_) * cy::kSampleRateHz);
  for (; sent_ < due; ++sent_) {
    if (skip_ > 0) {
      --skip_;
      continue;  // lost: its counter value never arrives
    }
    cy::Packet p;
    p.counter = static_cast<std::uint8_t>(sent_ & 0xFF);
    for (int ch = 0; ch < cy::kChannels; ++ch)
      p.counts[static_cast<std::size_t>(ch)] =
          static_cast<std::int32_t>(std::lround(signal(ch, sent_) / per_count));
    const auto b = cy::encode(p);
    out.insert(out.end(), b.begin(), b.end());
  }
  return out;
}

}  // namespace rehab::devices
