// The PC side of ScienceMode 2 (RehaStim 2) in the channel list mode, as a state machine: bytes
// and time in, bytes to write out, and the device's state as its acknowledgements say it is. Pure
// (no I/O, no clock): the stimulator bridge's backend runs it on a serial port, the tests run it
// against the fake device in virtual time.
//
// What it does, and why:
//  - waits for the device's Init (sent every 500 ms until answered) and answers InitAck;
//  - one command in flight at a time; an answer missing for ack_timeout (the sheet's
//    MaxResponseTime, 100 ms) means the link cannot be trusted: a fault, and the port is to be
//    closed and opened again (wants_reconnect);
//  - outputs with any current: InitChannelListMode (the channel list and the main interval t1
//    from the channels' frequencies), then StartChannelListMode with every active channel's pulse
//    width and current; later changes as further StartChannelListMode, at most one per t1 (the
//    sheet: updates faster than t1 "might be skipped"); every output at 0 is a
//    StopChannelListMode, sent at once;
//  - a keep-alive within keepalive (default 400 ms, a third of the device's 1.2 s watchdog), as
//    GetStimulationMode: its answer proves the device is there and says its mode, so a device that
//    left stimulation on its own is noticed;
//  - a StimulationError, a refused command, a restart of the device (an Init while connected), a
//    frame that is not a packet, or an unknown command → a fault with its reason, held for
//    fault_hold (default 1 s) after the last such event; a closed link is a fault until the device
//    has been greeted again.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rehab/sciencemode/protocol.hpp"
#include "rehab/sciencemode/sm2.hpp"

namespace rehab::sciencemode {

struct Rehastim2Config {
  int channels = 8;          // the bridge's channels, 1..8 (channel i = the device's i + 1)
  double keepalive_s = 0.4;  // at most a third of the device's 1.2 s watchdog
  double ack_timeout_s = 0.1;
  double fault_hold_s = 1.0;
};

class Rehastim2Master : public StimProtocolBase {
 public:
  enum class State {
    kDisconnected,  // no link
    kAwaitingInit,  // link open, the device has not greeted yet
    kIdle,          // greeted; no channel list (the device's start mode)
    kInitialised,   // channel list initialised, not stimulating
    kRunning,       // stimulating with the last acknowledged StartChannelListMode
  };
  static const char* state_name(State s);

  explicit Rehastim2Master(Rehastim2Config config);
  const char* name() const override { return "RehaStim 2 (ScienceMode 2)"; }

  void on_link_open(double now_s) override;
  void on_link_closed(const std::string& why, double now_s) override;
  // The outputs wanted from now on (one per channel; missing channels are off).
  void on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) override;
  // The bytes to write now (empty: nothing to send).
  std::vector<std::uint8_t> poll(double now_s) override;
  // A StopChannelListMode to write before the port is closed (shutdown, reconnect).
  std::vector<std::uint8_t> stop_frame(double now_s) override;

  // True while the device cannot be trusted to apply what the bridge commands, with why.
  // The link stalled or broke (no answer in time): close the port and open it again.
  bool greeted_once() const { return greeted_once_; }
  State state() const { return state_; }
  bool awaiting_answer() const override { return !outstanding_.empty(); }
  // The outputs the device applies, as its last acknowledgements say.
  // Every event worth a log line since the last call (faults, the device's greeting, refusals).

  struct Counters {
    std::uint64_t sent = 0, received = 0, updates = 0, keepalives = 0, dropped_frames = 0;
  };
  const Counters& counters() const { return counters_; }
  // The sheet's main interval t1 for these outputs and the low-frequency channels; nullopt and
  // `why` when the device cannot run them together (public for tests).
  std::optional<sm2::ChannelListConfig> channel_list_for(const std::vector<StimOutput>& outputs,
                                                         std::string& why) const;
  std::vector<sm2::ChannelPulse> pulses_for(const std::vector<StimOutput>& outputs) const;

 private:
  struct InFlight {
    sm2::Command command;
    std::uint8_t number;
    double sent_s;
  };
  std::vector<std::uint8_t> send(sm2::Command c, std::vector<std::uint8_t> data, double now_s);
  void on_packet(const sm2::Packet& p, double now_s);
  void apply_acknowledged(const sm2::Packet& ack, double now_s);
  void all_applied_off();
  bool any_current(const std::vector<sm2::ChannelPulse>& p) const;

  Rehastim2Config cfg_;
  State state_ = State::kDisconnected;
  sm2::Decoder decoder_;
  std::vector<InFlight> outstanding_;  // sent, not yet answered (a stop may pass another)
  // What the in-flight (or last acknowledged) channel list and pulses are.
  std::optional<sm2::ChannelListConfig> list_, list_sent_;
  std::vector<sm2::ChannelPulse> pulses_sent_, pulses_running_;
  std::uint8_t next_number_ = 0;
  double last_sent_s_ = -1e9, last_start_s_ = -1e9;
  std::vector<std::uint8_t> pending_;  // bytes decided in on_bytes (InitAck), sent by poll
  bool greeted_once_ = false;          // the device greeted since the bridge started
  Counters counters_;
};

}  // namespace rehab::sciencemode
