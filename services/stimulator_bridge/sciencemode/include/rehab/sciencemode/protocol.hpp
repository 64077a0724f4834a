// What the stimulator bridge's serial backend asks of a stimulator protocol's PC side: a pure
// state machine (bytes and time in, bytes out, a fault with its reason), so that one I/O thread
// (rehab/stim/serial_stimulator.hpp) runs every protocol and the tests run each in virtual time.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rehab/common/serial_link.hpp"

namespace rehab::sciencemode {

struct StimOutput {
  double amplitude_ma = 0, frequency_hz = 0, pulse_width_us = 0;
};

// What every PC side keeps the same way: a fault held for `hold_s` after its last cause, a link
// fault until the device answers on a new link, and the events worth a log line.
class FaultKeeper {
 public:
  explicit FaultKeeper(double hold_s) : hold_s_(hold_s) {}
  void raise(const std::string& why, double now_s) {
    if (why != why_ || now_s >= until_s_) log("device fault: " + why);
    why_ = why;
    until_s_ = now_s + hold_s_;
  }
  bool fault(double now_s, std::string& why) const {
    if (link_down_) {
      why = link_why_;
      return true;
    }
    if (now_s < until_s_) {
      why = why_;
      return true;
    }
    return false;
  }
  void link_down(const std::string& why) {
    link_down_ = true;
    link_why_ = why;
  }
  void link_up() { link_down_ = false; }
  bool link_is_down() const { return link_down_; }
  void log(std::string line) { log_.push_back(std::move(line)); }
  std::vector<std::string> take_log() {
    std::vector<std::string> out;
    out.swap(log_);
    return out;
  }

 private:
  double hold_s_;
  std::string why_;
  double until_s_ = -1e9;
  bool link_down_ = true;
  std::string link_why_ = "no link to the stimulator yet";
  std::vector<std::string> log_;
};

class StimProtocol : public serial::LinkProtocol {
 public:
  virtual const char* name() const = 0;
  // The outputs wanted from now on (one per channel; missing channels are off).
  virtual void set_outputs(const std::vector<StimOutput>& outputs) = 0;
  // The device's stop.
  virtual std::vector<std::uint8_t> stop_frame(double now_s) = 0;
  // One frame: the stop.
  std::vector<std::uint8_t> next_closing_frame(double now_s) override {
    if (stop_sent_) return {};
    stop_sent_ = true;
    return stop_frame(now_s);
  }
  // True while the device cannot be trusted to apply what the bridge commands, with why.
  virtual bool fault(double now_s, std::string& why) const = 0;
  // The outputs the device applies, as its last acknowledgements say.
  virtual const std::vector<StimOutput>& applied() const = 0;

 private:
  bool stop_sent_ = false;
};

// What every PC side keeps the same way: the outputs wanted and applied, its faults, whether the
// link is to be reopened.
class StimProtocolBase : public StimProtocol {
 public:
  // The derived class checks `channels` against its device (a negative count makes none here).
  StimProtocolBase(int channels, double fault_hold_s)
      : wanted_(static_cast<std::size_t>(channels > 0 ? channels : 0)),
        applied_(wanted_.size()),
        faults_(fault_hold_s) {}
  void set_outputs(const std::vector<StimOutput>& outputs) override {
    for (std::size_t i = 0; i < wanted_.size(); ++i)
      wanted_[i] = i < outputs.size() ? outputs[i] : StimOutput{};
  }
  bool fault(double now_s, std::string& why) const override { return faults_.fault(now_s, why); }
  bool wants_reconnect() const override { return reconnect_; }
  const std::vector<StimOutput>& applied() const override { return applied_; }
  std::vector<std::string> take_log() override { return faults_.take_log(); }

 protected:
  void raise(const std::string& why, double now_s) { faults_.raise(why, now_s); }

  std::vector<StimOutput> wanted_, applied_;
  FaultKeeper faults_;
  bool reconnect_ = false;
};

}  // namespace rehab::sciencemode
