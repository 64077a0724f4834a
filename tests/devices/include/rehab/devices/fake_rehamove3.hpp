// The device side of the ScienceMode 4 mid level (RehaMove 3), for the fake device. Pure. It
// enforces what the device enforces:
//  - Ml_Init before anything else (an Ml_Update before it is answered "not initialised");
//  - every command answered with its result: a transfer error for a frame whose checksum or
//    length is wrong, a parameter error for values outside its range or above its current limit;
//  - once stimulating, its watchdog: no Ml_Get_Current_Data for 2 s → stimulation stops;
//  - an electrode error (injected) stops every channel (Ml_Init's "stop all on error") and is
//    reported in the next Ml_Get_Current_Data answer.
#pragma once

#include "rehab/devices/fake_stimulator.hpp"
#include "rehab/sciencemode/sm4.hpp"

namespace rehab::devices {

namespace sm4 = rehab::sciencemode::sm4;

struct FakeRehamove3Config {
  double watchdog_s = 2.0;  // smpt_ml_client.h: Ml_Get_Current_Data at least every 2 s
  int channels = 4;
  int max_current_ma = 130;
};

class FakeRehamove3 : public FakeBase {
 public:
  enum class Mode { kUninitialised, kReady, kStimulating };
  static const char* mode_name(Mode m);
  explicit FakeRehamove3(FakeRehamove3Config config = {});

  std::vector<std::uint8_t> on_bytes(const std::uint8_t* bytes, std::size_t n,
                                     double now_s) override;
  std::vector<std::uint8_t> tick(double now_s) override;
  std::vector<std::uint8_t> inject(const std::string& error, double now_s) override;
  std::string state() const override { return mode_name(mode_); }
  std::uint64_t valid_packets() const override { return valid_; }
  std::uint64_t rejected_frames() const override { return decoder_.dropped(); }
  Mode mode() const { return mode_; }

 private:
  std::vector<std::uint8_t> answer(const sm4::Packet& p, double now_s);
  std::vector<std::uint8_t> ack(const sm4::Packet& p, std::uint8_t result,
                                const std::vector<std::uint8_t>& more = {});

  FakeRehamove3Config cfg_;
  sm4::Decoder decoder_;
  Mode mode_ = Mode::kUninitialised;
  double last_poll_s_ = 0;
  std::uint8_t electrode_errors_ = 0;
  std::uint64_t valid_ = 0;
};

}  // namespace rehab::devices
