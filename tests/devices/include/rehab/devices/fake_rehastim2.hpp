// The device side of ScienceMode 2 (RehaStim 2), as the maker's sheet describes the device, for
// the fake device the tests put on the other end of a pseudo-terminal. Pure: bytes and time in,
// bytes out. It enforces what the device enforces:
//  - greets with Init every 500 ms until an InitAck; nothing else counts before it;
//  - acknowledges every command with its result: a transfer error (-1) for a frame whose checksum
//    or length is wrong, a parameter error (-2) for values outside the device's range, wrong mode
//    (-3) for a start before an init or an init while stimulating;
//  - its watchdog: no valid packet for 1.2 s → stimulation stops, every mode is reset and it
//    greets again;
//  - an injected stimulation error (emergency switch, electrode, module) stops it, returns it to
//    the start mode and is reported with StimulationError.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rehab/devices/fake_stimulator.hpp"
#include "rehab/sciencemode/sm2.hpp"

namespace rehab::devices {

namespace sm2 = rehab::sciencemode::sm2;

struct FakeRehastim2Config {
  double watchdog_s = 1.2;     // SM2-PDF §2.3 Table 7, WatchdogTimeout
  double init_period_s = 0.5;  // SM2-PDF §2.3: Init every 500 ms
  int max_current_ma = 130;
  std::uint8_t protocol_version = 1;
};

class FakeRehastim2 : public FakeBase {
 public:
  enum class Mode { kGreeting, kStart, kInitialised, kStimulating };
  static const char* mode_name(Mode m);

  explicit FakeRehastim2(FakeRehastim2Config config = {});

  // Bytes from the PC; returns the device's answers.
  std::vector<std::uint8_t> on_bytes(const std::uint8_t* bytes, std::size_t n,
                                     double now_s) override;
  // Time passing: the greeting and the watchdog. Returns what the device sends.
  std::vector<std::uint8_t> tick(double now_s) override;
  // An emergency switch, electrode or module error (sm2::kError*): stops and reports it.
  std::vector<std::uint8_t> inject_error(std::int8_t code, double now_s);
  std::vector<std::uint8_t> inject(const std::string& error, double now_s) override;

  Mode mode() const { return mode_; }
  // One line per event (greeting answered, commands refused, the watchdog, an applied output).
  std::string state() const override { return mode_name(mode_); }
  std::uint64_t valid_packets() const override { return valid_; }
  std::uint64_t rejected_frames() const override { return decoder_.dropped(); }

 private:
  std::vector<std::uint8_t> answer(const sm2::Packet& p, double now_s);
  std::vector<std::uint8_t> ack(const sm2::Packet& p, std::int8_t result,
                                std::vector<std::uint8_t> more = {});
  std::vector<std::uint8_t> own_packet(sm2::Command c, std::vector<std::uint8_t> data);

  FakeRehastim2Config cfg_;
  sm2::Decoder decoder_;
  Mode mode_ = Mode::kGreeting;
  double last_init_s_ = -1e9, last_valid_s_ = 0;
  std::uint8_t own_number_ = 0;
  sm2::ChannelListConfig list_;
  std::uint64_t valid_ = 0;
};

}  // namespace rehab::devices
