#include "rehab/devices/fake_rehamove3.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace rehab::devices {

using sm4::Command;

const char* FakeRehamove3::mode_name(Mode m) {
  switch (m) {
    case Mode::kUninitialised:
      return "not initialised";
    case Mode::kReady:
      return "initialised";
    case Mode::kStimulating:
      return "stimulating";
  }
  return "?";
}

FakeRehamove3::FakeRehamove3(FakeRehamove3Config config)
    : FakeBase(static_cast<std::size_t>(sm4::kChannels)), cfg_(config) {}

std::vector<std::uint8_t> FakeRehamove3::ack(const sm4::Packet& p, std::uint8_t result,
                                             const std::vector<std::uint8_t>& more) {
  sm4::Packet a{p.number, static_cast<std::uint16_t>(p.command + 1), {}};
  a.data.push_back(result);
  for (const auto b : more) a.data.push_back(b);
  if (result != sm4::kResultOk) {
    events_.push_back(std::string("refused ") + sm4::command_name(p.command) + ": " +
                      sm4::result_name(result));
  }
  return sm4::encode(a);
}

std::vector<std::uint8_t> FakeRehamove3::tick(double now_s) {
  if (mode_ == Mode::kStimulating && now_s - last_poll_s_ > cfg_.watchdog_s) {
    char buf[112];
    std::snprintf(buf, sizeof buf, "watchdog: no Ml_Get_Current_Data for %.0f ms (timeout %.0f ms)",
                  (now_s - last_poll_s_) * 1000, cfg_.watchdog_s * 1000);
    stop(buf);
    mode_ = Mode::kReady;
  }
  return {};  // the mid level sends nothing of its own
}

std::vector<std::uint8_t> FakeRehamove3::inject(const std::string& error, double) {
  // An electrode off the skin on the first stimulating channel: every channel stops.
  for (std::size_t ch = 0; ch < outputs_.size(); ++ch) {
    if (outputs_[ch].amplitude_ma > 0 || ch + 1 == outputs_.size()) {
      electrode_errors_ =
          static_cast<std::uint8_t>(electrode_errors_ | (1u << std::min<std::size_t>(ch, 3)));
      break;
    }
  }
  stop(error + " error (reported at the next Ml_Get_Current_Data)");
  if (mode_ == Mode::kStimulating) mode_ = Mode::kReady;
  return {};
}

std::vector<std::uint8_t> FakeRehamove3::on_bytes(const std::uint8_t* bytes, std::size_t n,
                                                  double now_s) {
  std::vector<sm4::Packet> packets;
  std::vector<sm4::Decoder::Rejected> rejected;
  decoder_.feed(bytes, n, packets, &rejected);
  std::vector<std::uint8_t> out;
  for (const auto& r : rejected) {
    events_.push_back(std::string("frame dropped: ") + sm4::Decoder::drop_name(r.why));
    if (r.unverified &&
        (r.why == sm4::Decoder::Drop::kChecksum || r.why == sm4::Decoder::Drop::kLength)) {
      const auto c = r.unverified->command;
      if (c == 30 || c == 32 || c == 34 || c == 36) {
        const auto a = ack(*r.unverified, sm4::kResultTransferError);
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

std::vector<std::uint8_t> FakeRehamove3::answer(const sm4::Packet& p, double now_s) {
  ++valid_;
  std::string why;
  switch (static_cast<Command>(p.command)) {
    case Command::kMlInit:
      if (mode_ == Mode::kStimulating) stop("Ml_Init");
      mode_ = Mode::kReady;
      electrode_errors_ = 0;
      events_.push_back("initialised");
      return ack(p, sm4::kResultOk);
    case Command::kMlUpdate: {
      if (mode_ == Mode::kUninitialised) return ack(p, sm4::kResultNotInitialised);
      const auto channels = sm4::parse_ml_update_data(p.data, why);
      if (!channels) {
        events_.push_back("Ml_Update: " + why);
        return ack(p, sm4::kResultParameterError);
      }
      std::vector<AppliedChannel> next(outputs_.size());
      for (std::size_t ch = 0; ch < channels->size(); ++ch) {
        const auto& c = (*channels)[ch];
        if (!c.enabled) continue;
        if (static_cast<int>(ch) >= cfg_.channels) {
          events_.push_back("Ml_Update: channel " + std::to_string(ch) + " does not exist");
          return ack(p, sm4::kResultParameterError);
        }
        double peak = 0;
        for (const auto& pt : c.points) peak = std::max(peak, std::fabs(pt.current_ma));
        if (peak > cfg_.max_current_ma) {
          events_.push_back("Ml_Update: " + std::to_string(peak) + " mA above the device's " +
                            std::to_string(cfg_.max_current_ma));
          return ack(p, sm4::kResultParameterError);
        }
        next[ch] = {peak, 1000.0 / c.period_ms,
                    static_cast<double>(std::max<std::uint16_t>(c.points[0].time_us, 10))};
      }
      set_outputs(next);
      if (mode_ != Mode::kStimulating) last_poll_s_ = now_s;  // the watchdog starts with it
      mode_ = Mode::kStimulating;
      return ack(p, sm4::kResultOk);
    }
    case Command::kMlStop:
      stop("Ml_Stop");
      mode_ = Mode::kUninitialised;
      return ack(p, sm4::kResultOk);
    case Command::kMlGetCurrentData: {
      last_poll_s_ = now_s;
      const auto sel = p.data.empty() ? std::uint8_t{0} : p.data[0];
      if (sel != sm4::kDataStimulation && sel != sm4::kDataStimulationEightChannels)
        return ack(p, sm4::kResultParameterError);
      sm4::StimulationData s{mode_ == Mode::kStimulating, electrode_errors_};
      auto a = sm4::current_data_ack_data(sm4::kResultOk, sel, s);
      return sm4::encode({p.number, static_cast<std::uint16_t>(p.command + 1), a});
    }
    default:
      events_.push_back("unknown command " + std::to_string(p.command));
      return ack(p, sm4::kResultInvalidCommand);
  }
}

}  // namespace rehab::devices
