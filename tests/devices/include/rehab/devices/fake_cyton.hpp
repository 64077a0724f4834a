// A fake OpenBCI Cyton on its USB dongle (the board's side), for the tests. Pure. 'v' resets it
// (it answers with its banner ending in "$$$" and stops streaming), 'b' starts streaming 33-byte
// packets at 250 Hz (one per 4 ms of the time passed to tick), 's' stops. Each channel carries
// `signal(channel, sample index)` µV at the gain's scale; skip(n) loses n packets (the counter
// jumps).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rehab/gateway/cyton.hpp"

namespace rehab::devices {

class FakeCyton {
 public:
  explicit FakeCyton(int gain = 24);
  std::vector<std::uint8_t> on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s);
  std::vector<std::uint8_t> tick(double now_s);
  void skip(int packets) { skip_ += packets; }
  bool streaming() const { return streaming_; }
  std::function<double(int, std::uint64_t)> signal = [](int ch, std::uint64_t i) {
    return 100.0 * (ch + 1) * ((i % 50) < 25 ? 1 : -1);  // a 5 Hz square wave per channel
  };

 private:
  int gain_;
  bool streaming_ = false;
  double start_s_ = 0;
  std::uint64_t sent_ = 0, skip_ = 0;
};

}  // namespace rehab::devices
