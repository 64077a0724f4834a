// A fake stimulator's device side, whatever its protocol: bytes and time in, bytes out, what it
// applies per channel. The fake_stimulator program runs one on a pseudo-terminal.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rehab::devices {

struct AppliedChannel {
  double amplitude_ma = 0, frequency_hz = 0, pulse_width_us = 0;
};

class FakeStimulator {
 public:
  virtual ~FakeStimulator() = default;
  // Bytes from the PC; returns the device's answers.
  virtual std::vector<std::uint8_t> on_bytes(const std::uint8_t* bytes, std::size_t n,
                                             double now_s) = 0;
  // Time passing (greetings, the device's watchdog). Returns what the device sends.
  virtual std::vector<std::uint8_t> tick(double now_s) = 0;
  // A device error: "switch" (emergency switch), "electrode", "module"; what the device sends.
  virtual std::vector<std::uint8_t> inject(const std::string& error, double now_s) = 0;
  virtual const std::vector<AppliedChannel>& outputs() const = 0;
  // True once after every change of the outputs.
  virtual bool take_changed() = 0;
  virtual std::vector<std::string> take_events() = 0;
  virtual std::string state() const = 0;
  virtual std::uint64_t valid_packets() const = 0;
  virtual std::uint64_t rejected_frames() const = 0;
};

// What every fake keeps the same way: its outputs, whether they changed, its events.
class FakeBase : public FakeStimulator {
 public:
  explicit FakeBase(std::size_t channels) : outputs_(channels) {}
  const std::vector<AppliedChannel>& outputs() const override { return outputs_; }
  bool take_changed() override {
    const bool c = changed_;
    changed_ = false;
    return c;
  }
  std::vector<std::string> take_events() override {
    std::vector<std::string> out;
    out.swap(events_);
    return out;
  }
  bool stimulating() const {
    for (const auto& o : outputs_) {
      if (o.amplitude_ma > 0) return true;
    }
    return false;
  }

 protected:
  // Every output off, and why.
  void stop(const std::string& why) {
    if (stimulating()) changed_ = true;
    for (auto& o : outputs_) o = {};
    events_.push_back("stopped: " + why);
  }
  // Applies `next`, noting whether anything changed.
  void set_outputs(const std::vector<AppliedChannel>& next) {
    for (std::size_t i = 0; i < outputs_.size() && i < next.size(); ++i) {
      const auto& o = outputs_[i];
      if (o.amplitude_ma != next[i].amplitude_ma || o.frequency_hz != next[i].frequency_hz ||
          o.pulse_width_us != next[i].pulse_width_us)
        changed_ = true;
      outputs_[i] = next[i];
    }
  }

  std::vector<AppliedChannel> outputs_;
  bool changed_ = false;
  std::vector<std::string> events_;
};

struct FakeLimits {
  double watchdog_s = 0;   // 0: the device's documented watchdog
  int max_current_ma = 0;  // 0: the device's own maximum
};

// "rehastim2" or "rehamove3"; std::invalid_argument for another name.
std::unique_ptr<FakeStimulator> make_fake_stimulator(const std::string& device, FakeLimits limits);

}  // namespace rehab::devices
