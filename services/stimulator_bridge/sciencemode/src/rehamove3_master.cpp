#include "rehab/sciencemode/rehamove3_master.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace rehab::sciencemode {
namespace {

using sm4::Command;

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

bool same(const std::vector<sm4::ChannelConfig>& a, const std::vector<sm4::ChannelConfig>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].enabled != b[i].enabled || a[i].period_ms != b[i].period_ms ||
        a[i].points.size() != b[i].points.size())
      return false;
    for (std::size_t k = 0; k < a[i].points.size(); ++k) {
      if (a[i].points[k].time_us != b[i].points[k].time_us ||
          a[i].points[k].current_ma != b[i].points[k].current_ma)
        return false;
    }
  }
  return true;
}

bool any_enabled(const std::vector<sm4::ChannelConfig>& c) {
  return std::any_of(c.begin(), c.end(), [](const auto& x) { return x.enabled; });
}

}  // namespace

const char* Rehamove3Master::state_name(State s) {
  switch (s) {
    case State::kDisconnected:
      return "disconnected";
    case State::kNeedInit:
      return "not initialised";
    case State::kReady:
      return "initialised";
    case State::kRunning:
      return "stimulating";
  }
  return "?";
}

Rehamove3Master::Rehamove3Master(Rehamove3Config config)
    : StimProtocolBase(config.channels, config.fault_hold_s), cfg_(config) {
  if (cfg_.channels < 1 || cfg_.channels > 4)
    throw std::invalid_argument("RehaMove 3: " + std::to_string(cfg_.channels) +
                                " channels configured (the device has 1 to 4)");
  if (!(cfg_.poll_idle_s > 0) || cfg_.poll_idle_s > 2.0 / 3 || !(cfg_.poll_running_s > 0) ||
      cfg_.poll_running_s > cfg_.poll_idle_s)
    throw std::invalid_argument("RehaMove 3: Ml_Get_Current_Data period " + fmt(cfg_.poll_idle_s) +
                                " s (at most a third of the device's 2 s)");
}

void Rehamove3Master::on_link_open(double) {
  state_ = State::kNeedInit;
  decoder_ = sm4::Decoder();
  outstanding_.clear();
  running_.clear();
  reconnect_ = false;
  faults_.link_down("link open, initialising the device (Ml_Init)");
}

void Rehamove3Master::on_link_closed(const std::string& why, double) {
  if (state_ != State::kDisconnected) faults_.log("link lost: " + why);
  state_ = State::kDisconnected;
  outstanding_.clear();
  faults_.link_down(why);
  all_applied_off();
}

void Rehamove3Master::all_applied_off() {
  for (auto& a : applied_) a = {};
  running_.clear();
}

std::vector<std::uint8_t> Rehamove3Master::send(Command c, std::vector<std::uint8_t> data,
                                                double now_s) {
  sm4::Packet p{next_number_, static_cast<std::uint16_t>(c), std::move(data)};
  next_number_ = static_cast<std::uint8_t>((next_number_ + 1) % sm4::kPacketNumbers);
  outstanding_.push_back({c, p.number, now_s});
  return sm4::encode(p);
}

std::vector<std::uint8_t> Rehamove3Master::stop_frame(double now_s) {
  return send(Command::kMlStop, {}, now_s);
}

std::vector<sm4::ChannelConfig> Rehamove3Master::channels_for(
    const std::vector<StimOutput>& outputs, std::string& why) const {
  why.clear();
  std::vector<sm4::ChannelConfig> c(wanted_.size());
  for (std::size_t i = 0; i < c.size() && i < outputs.size(); ++i) {
    const auto& o = outputs[i];
    if (!std::isfinite(o.amplitude_ma) || o.amplitude_ma <= 0) continue;
    const double ma = std::floor(o.amplitude_ma * 2 + 1e-9) / 2;  // 0.5 mA steps, never above
    if (ma == 0) continue;
    const auto where = "channel " + std::to_string(i) + ": ";
    if (ma > cfg_.max_current_ma) {
      why = where + fmt(o.amplitude_ma) + " mA above the device's " + fmt(cfg_.max_current_ma);
      return {};
    }
    if (!(o.frequency_hz > 0) || !std::isfinite(o.frequency_hz)) {
      why = where + "frequency " + fmt(o.frequency_hz) + " Hz";
      return {};
    }
    const double period = std::round(1000.0 / o.frequency_hz / 0.5) * 0.5;
    const double pw = std::round(o.pulse_width_us);
    if (!(pw >= 10 && pw <= 4095) || period < 0.5 || period > 16383.5 ||
        2 * pw + cfg_.interphase_us > period * 1000) {
      why = where + "pulse " + fmt(o.pulse_width_us) + " us at " + fmt(o.frequency_hz) +
            " Hz cannot be shaped (10-4095 us per phase, both phases within the period)";
      return {};
    }
    c[i].enabled = true;
    c[i].period_ms = period;
    const auto t = static_cast<std::uint16_t>(pw);
    c[i].points = {{t, ma, 0}, {static_cast<std::uint16_t>(cfg_.interphase_us), 0, 0}, {t, -ma, 0}};
  }
  return c;
}

std::vector<std::uint8_t> Rehamove3Master::poll(double now_s) {
  std::vector<std::uint8_t> out;
  if (state_ == State::kDisconnected || reconnect_) return out;
  const auto append = [&](std::vector<std::uint8_t> f) {
    out.insert(out.end(), f.begin(), f.end());
  };
  for (const auto& f : outstanding_) {
    const double limit = f.command == Command::kMlInit ? cfg_.init_timeout_s : cfg_.ack_timeout_s;
    if (now_s - f.sent_s > limit) {
      raise(std::string("no answer to ") +
                sm4::command_name(static_cast<std::uint16_t>(f.command)) + " (packet " +
                std::to_string(f.number) + ") within " +
                std::to_string(static_cast<int>(limit * 1000)) + " ms: the link is stalled",
            now_s);
      outstanding_.clear();
      reconnect_ = true;
      append(stop_frame(now_s));  // best effort; the device stops 2 s after the last poll anyway
      outstanding_.clear();
      return out;
    }
  }
  std::string why;
  auto channels = channels_for(wanted_, why);
  if (!why.empty()) raise(why, now_s);
  if (fault(now_s, why)) channels.clear();  // nothing starts while a fault lasts
  const bool wanted = any_enabled(channels);
  const bool stopping = std::any_of(outstanding_.begin(), outstanding_.end(),
                                    [](const auto& f) { return f.command == Command::kMlStop; });
  if (!wanted && state_ == State::kRunning) {
    if (!stopping) append(send(Command::kMlStop, {}, now_s));
  } else if (outstanding_.empty() && state_ == State::kNeedInit) {
    append(send(Command::kMlInit, {1}, now_s));  // stop every channel on an error
  } else if (outstanding_.empty() && wanted && !same(channels, running_)) {
    sent_ = channels;
    ++updates_;
    append(send(Command::kMlUpdate, sm4::ml_update_data(channels), now_s));
  }
  const double period = state_ == State::kRunning ? cfg_.poll_running_s : cfg_.poll_idle_s;
  if (out.empty() && outstanding_.empty() && state_ != State::kNeedInit &&
      now_s - last_poll_s_ >= period) {
    last_poll_s_ = now_s;
    append(send(Command::kMlGetCurrentData, {sm4::kDataStimulation}, now_s));
  }
  return out;
}

void Rehamove3Master::on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) {
  std::vector<sm4::Packet> packets;
  std::vector<sm4::Decoder::Rejected> rejected;
  decoder_.feed(bytes, n, packets, &rejected);
  for (const auto& r : rejected)
    raise(std::string("garbage from the device: ") + sm4::Decoder::drop_name(r.why), now_s);
  for (const auto& p : packets) on_packet(p, now_s);
}

void Rehamove3Master::on_packet(const sm4::Packet& ack, double now_s) {
  if (state_ == State::kDisconnected) return;
  const auto it = std::find_if(outstanding_.begin(), outstanding_.end(), [&](const InFlight& f) {
    return static_cast<std::uint16_t>(f.command) + 1 == ack.command && f.number == ack.number;
  });
  if (it == outstanding_.end()) {
    raise(std::string("an answer nothing asked for: ") + sm4::command_name(ack.command) +
              " (packet " + std::to_string(ack.number) + ")",
          now_s);
    return;
  }
  const auto asked = it->command;
  outstanding_.erase(it);
  if (ack.data.empty()) {
    raise(std::string(sm4::command_name(ack.command)) + " without a result", now_s);
    return;
  }
  const auto result = ack.data[0];
  if (result != sm4::kResultOk) {
    raise(std::string("the device refused ") +
              sm4::command_name(static_cast<std::uint16_t>(asked)) + ": " +
              sm4::result_name(result) + " (" + std::to_string(result) + ")",
          now_s);
    if (asked == Command::kMlStop) reconnect_ = true;  // unknown state: let its watchdog stop it
    if (asked == Command::kMlUpdate && state_ == State::kReady) state_ = State::kRunning;
    return;
  }
  switch (asked) {
    case Command::kMlInit:
      state_ = State::kReady;
      if (faults_.link_is_down()) faults_.log("device initialised (Ml_Init)");
      faults_.link_up();
      break;
    case Command::kMlUpdate:
      state_ = State::kRunning;
      running_ = sent_;
      for (std::size_t i = 0; i < applied_.size(); ++i) {
        const auto& c = i < sent_.size() ? sent_[i] : sm4::ChannelConfig{};
        applied_[i] = c.enabled ? StimOutput{c.points[0].current_ma, 1000.0 / c.period_ms,
                                             static_cast<double>(c.points[0].time_us)}
                                : StimOutput{};
      }
      break;
    case Command::kMlStop:
      state_ = State::kNeedInit;
      all_applied_off();
      break;
    case Command::kMlGetCurrentData: {
      std::uint8_t r = 0;
      std::string why;
      const auto data = sm4::parse_current_data_ack(ack.data, r, why);
      if (!data) {
        raise(why, now_s);
        break;
      }
      std::string errors;
      for (int ch = 0; ch < cfg_.channels; ++ch) {
        if ((data->electrode_errors >> ch) & 1)
          errors += (errors.empty() ? "" : ", ") + std::to_string(ch);
      }
      if (!errors.empty()) raise("electrode error on channel " + errors, now_s);
      const bool pending = std::any_of(outstanding_.begin(), outstanding_.end(), [](auto& f) {
        return f.command == Command::kMlUpdate || f.command == Command::kMlStop;
      });
      if (state_ == State::kRunning && !data->running && !pending) {
        if (errors.empty()) raise("the device stopped stimulating on its own", now_s);
        state_ = State::kNeedInit;
        all_applied_off();
      }
      break;
    }
    default:
      break;
  }
}

}  // namespace rehab::sciencemode
