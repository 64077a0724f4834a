// The PC side of the ScienceMode 4 mid level (Hasomed RehaMove 3), as a state machine (pure, as
// Rehastim2Master):
//  - on a new link: Ml_Init (stop every channel on an error) and its answer, within 250 ms (the
//    device switches its high voltage on first, 2 x 40 ms);
//  - outputs with any current: Ml_Update with every channel that has current, each a charge-
//    balanced biphasic pulse (+I for the pulse width, 100 us at 0, -I for the pulse width) at the
//    period nearest 1/f on the 0.5 ms grid; currents in 0.5 mA steps, rounded down; later changes
//    as further Ml_Update, one in flight at a time;
//  - every output at 0: Ml_Stop at once (past a command in flight), then Ml_Init again before the
//    next stimulation;
//  - Ml_Get_Current_Data every 100 ms while stimulating and every 500 ms otherwise (the device
//    stops on its own 2 s after the last one once stimulating): its answer reports each channel's
//    electrode error and whether the device still stimulates;
//  - an answer missing for 100 ms, a result other than ok, an electrode error, a device that
//    stopped on its own, a frame that is not a packet → a fault held 1 s (a broken link: until the
//    device is initialised again); nothing is started while a fault lasts.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rehab/sciencemode/protocol.hpp"
#include "rehab/sciencemode/sm4.hpp"

namespace rehab::sciencemode {

struct Rehamove3Config {
  int channels = 4;             // RehaMove 3: 4 channels
  double max_current_ma = 130;  // RehaMove 3: 0-130 mA
  double poll_running_s = 0.1;  // Ml_Get_Current_Data while stimulating
  double poll_idle_s = 0.5;     // and otherwise; both at most a third of the device's 2 s
  double ack_timeout_s = 0.1;
  double init_timeout_s = 0.25;  // Ml_Init switches the high voltage on first
  double fault_hold_s = 1.0;
  double interphase_us = 100;
};

class Rehamove3Master : public StimProtocolBase {
 public:
  enum class State { kDisconnected, kNeedInit, kReady, kRunning };
  static const char* state_name(State s);

  explicit Rehamove3Master(Rehamove3Config config);
  const char* name() const override { return "RehaMove 3 (ScienceMode 4 mid level)"; }
  void on_link_open(double now_s) override;
  void on_link_closed(const std::string& why, double now_s) override;
  void on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) override;
  std::vector<std::uint8_t> poll(double now_s) override;
  std::vector<std::uint8_t> stop_frame(double now_s) override;
  bool awaiting_answer() const override { return !outstanding_.empty(); }
  State state() const { return state_; }
  std::uint64_t updates() const { return updates_; }
  // The Ml_Update channels for these outputs (public for tests); `why` when not possible.
  std::vector<sm4::ChannelConfig> channels_for(const std::vector<StimOutput>& outputs,
                                               std::string& why) const;

 private:
  struct InFlight {
    sm4::Command command;
    std::uint8_t number;
    double sent_s;
  };
  std::vector<std::uint8_t> send(sm4::Command c, std::vector<std::uint8_t> data, double now_s);
  void on_packet(const sm4::Packet& p, double now_s);
  void all_applied_off();

  Rehamove3Config cfg_;
  State state_ = State::kDisconnected;
  sm4::Decoder decoder_;
  std::vector<sm4::ChannelConfig> sent_, running_;
  std::vector<InFlight> outstanding_;
  std::uint8_t next_number_ = 0;
  double last_poll_s_ = -1e9;
  std::uint64_t updates_ = 0;
};

}  // namespace rehab::sciencemode
