#include "rehab/devices/fake_rehastim2.hpp"

#include <cstdio>

namespace rehab::devices {
using sm2::Command;

const char* FakeRehastim2::mode_name(Mode m) {
  switch (m) {
    case Mode::kGreeting:
      return "greeting";
    case Mode::kStart:
      return "start mode";
    case Mode::kInitialised:
      return "channel list initialised";
    case Mode::kStimulating:
      return "stimulating";
  }
  return "?";
}

FakeRehastim2::FakeRehastim2(FakeRehastim2Config config) : FakeBase(sm2::kChannels), cfg_(config) {}

std::vector<std::uint8_t> FakeRehastim2::own_packet(Command c, std::vector<std::uint8_t> data) {
  return sm2::encode({own_number_++, static_cast<std::uint8_t>(c), std::move(data)});
}

std::vector<std::uint8_t> FakeRehastim2::ack(const sm2::Packet& p, std::int8_t result,
                                             std::vector<std::uint8_t> more) {
  sm2::Packet a{p.number, static_cast<std::uint8_t>(p.command + 1), {}};
  a.data.push_back(static_cast<std::uint8_t>(result));
  for (const auto b : more) a.data.push_back(b);
  if (result != sm2::kResultOk) {
    events_.push_back(std::string("refused ") + sm2::command_name(p.command) + ": " +
                      sm2::result_name(result));
  }
  return sm2::encode(a);
}

std::vector<std::uint8_t> FakeRehastim2::tick(double now_s) {
  if (mode_ != Mode::kGreeting && now_s - last_valid_s_ > cfg_.watchdog_s) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "watchdog: no valid packet for %.0f ms (timeout %.0f ms)",
                  (now_s - last_valid_s_) * 1000, cfg_.watchdog_s * 1000);
    stop(buf);
    mode_ = Mode::kGreeting;
    last_init_s_ = -1e9;
  }
  if (mode_ == Mode::kGreeting && now_s - last_init_s_ >= cfg_.init_period_s) {
    last_init_s_ = now_s;
    return own_packet(Command::kInit, {cfg_.protocol_version});
  }
  return {};
}

std::vector<std::uint8_t> FakeRehastim2::inject_error(std::int8_t code, double) {
  stop(std::string("stimulation error: ") + sm2::stimulation_error_name(code));
  if (mode_ != Mode::kGreeting) mode_ = Mode::kStart;
  return own_packet(Command::kStimulationError, {static_cast<std::uint8_t>(code)});
}

std::vector<std::uint8_t> FakeRehastim2::inject(const std::string& error, double now_s) {
  return inject_error(error == "switch"      ? sm2::kErrorEmergencySwitch
                      : error == "electrode" ? sm2::kErrorElectrode
                                             : sm2::kErrorModule,
                      now_s);
}

std::vector<std::uint8_t> FakeRehastim2::on_bytes(const std::uint8_t* bytes, std::size_t n,
                                                  double now_s) {
  std::vector<sm2::Packet> packets;
  std::vector<sm2::Decoder::Rejected> rejected;
  decoder_.feed(bytes, n, packets, &rejected);
  std::vector<std::uint8_t> out;
  for (const auto& r : rejected) {
    events_.push_back(std::string("frame dropped: ") + sm2::Decoder::drop_name(r.why));
    // A command it can read but whose checksum or length is wrong: a transfer error.
    if (mode_ != Mode::kGreeting && r.unverified &&
        (r.why == sm2::Decoder::Drop::kChecksum || r.why == sm2::Decoder::Drop::kLength)) {
      const auto c = r.unverified->command;
      if (c == 10 || c == 30 || c == 32 || c == 34 || c == 36) {
        const auto a = ack(*r.unverified, sm2::kResultTransferError);
        out.insert(out.end(), a.begin(), a.end());
      }
    }
  }
  for (const auto& p : packets) {
    const auto a = answer(p, now_s);
    out.insert(out.end(), a.begin(), a.end());
  }
  return out;
}

std::vector<std::uint8_t> FakeRehastim2::answer(const sm2::Packet& p, double now_s) {
  const auto c = static_cast<Command>(p.command);
  if (mode_ == Mode::kGreeting) {
    if (c == Command::kInitAck && !p.data.empty() && p.data[0] == 0) {
      mode_ = Mode::kStart;
      ++valid_;
      last_valid_s_ = now_s;
      events_.push_back("greeting answered: start mode");
    }
    return {};  // nothing else counts before the greeting is answered
  }
  ++valid_;
  last_valid_s_ = now_s;  // every valid packet feeds the watchdog
  std::string why;
  switch (c) {
    case Command::kWatchdog:
    case Command::kInitAck:
      return {};
    case Command::kGetStimulationMode: {
      const auto mode = mode_ == Mode::kStimulating   ? sm2::StimulationMode::kStarted
                        : mode_ == Mode::kInitialised ? sm2::StimulationMode::kInitialised
                                                      : sm2::StimulationMode::kStart;
      return ack(p, sm2::kResultOk, {static_cast<std::uint8_t>(mode)});
    }
    case Command::kInitChannelListMode: {
      if (mode_ == Mode::kStimulating) return ack(p, sm2::kResultWrongMode);
      const auto list = sm2::parse_init_channel_list_data(p.data, why);
      if (!list) {
        events_.push_back("InitChannelListMode: " + why);
        return ack(p, sm2::kResultParameterError);
      }
      list_ = *list;
      mode_ = Mode::kInitialised;
      char buf[96];
      std::snprintf(buf, sizeof buf, "channel list: mask 0x%02X, t1 %.1f ms", list_.active_mask,
                    list_.main_interval_ms);
      events_.push_back(buf);
      return ack(p, sm2::kResultOk);
    }
    case Command::kStartChannelListMode: {
      if (mode_ != Mode::kInitialised && mode_ != Mode::kStimulating)
        return ack(p, sm2::kResultWrongMode);
      const auto pulses = sm2::parse_start_channel_list_data(
          p.data, sm2::active_channel_count(list_.active_mask), why);
      if (!pulses) {
        events_.push_back("StartChannelListMode: " + why);
        return ack(p, sm2::kResultParameterError);
      }
      for (const auto& pulse : *pulses) {
        if (pulse.current_ma > cfg_.max_current_ma) {
          events_.push_back("StartChannelListMode: " + std::to_string(pulse.current_ma) +
                            " mA above the device's " + std::to_string(cfg_.max_current_ma));
          return ack(p, sm2::kResultParameterError);
        }
      }
      std::size_t k = 0;
      std::vector<AppliedChannel> next(sm2::kChannels);
      for (int ch = 0; ch < sm2::kChannels; ++ch) {
        if ((list_.active_mask >> ch) & 1) {
          const auto& pulse = (*pulses)[k++];
          const bool low = (list_.low_frequency_mask >> ch) & 1;
          const double period_ms =
              list_.main_interval_ms * (low ? list_.low_frequency_factor + 1 : 1);
          if (pulse.current_ma > 0) {
            // The device makes pulse widths below 20 us into 20 (SM2-PDF §4.3).
            next[static_cast<std::size_t>(ch)] = {
                double(pulse.current_ma), 1000.0 / period_ms,
                double(pulse.pulse_width_us < 20 ? 20 : pulse.pulse_width_us)};
          }
        }
      }
      set_outputs(next);
      mode_ = Mode::kStimulating;
      return ack(p, sm2::kResultOk);
    }
    case Command::kStopChannelListMode:
      stop("StopChannelListMode");
      mode_ = Mode::kStart;
      return ack(p, sm2::kResultOk);
    case Command::kSinglePulse:
      return ack(p, sm2::kResultWrongMode);
    default:
      events_.push_back(std::string("unknown command ") + std::to_string(p.command));
      return own_packet(Command::kUnknownCommand, {p.command});
  }
}

}  // namespace rehab::devices
