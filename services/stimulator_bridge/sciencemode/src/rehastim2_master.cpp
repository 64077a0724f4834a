#include "rehab/sciencemode/rehastim2_master.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace rehab::sciencemode {
namespace {

using sm2::Command;

bool same_list(const sm2::ChannelListConfig& a, const sm2::ChannelListConfig& b) {
  return a.active_mask == b.active_mask && a.low_frequency_mask == b.low_frequency_mask &&
         a.low_frequency_factor == b.low_frequency_factor &&
         a.inter_pulse_interval_ms == b.inter_pulse_interval_ms &&
         a.main_interval_ms == b.main_interval_ms && a.channel_execution == b.channel_execution;
}

bool same_pulses(const std::vector<sm2::ChannelPulse>& a, const std::vector<sm2::ChannelPulse>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].mode != b[i].mode || a[i].pulse_width_us != b[i].pulse_width_us ||
        a[i].current_ma != b[i].current_ma)
      return false;
  }
  return true;
}

// The whole mA the device is sent: never above the commanded amplitude.
int current_of(const StimOutput& o) {
  return std::isfinite(o.amplitude_ma) && o.amplitude_ma > 0
             ? static_cast<int>(std::floor(o.amplitude_ma + 1e-9))
             : 0;
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

const char* Rehastim2Master::state_name(State s) {
  switch (s) {
    case State::kDisconnected:
      return "disconnected";
    case State::kAwaitingInit:
      return "waiting for the device's Init";
    case State::kIdle:
      return "start mode";
    case State::kInitialised:
      return "channel list initialised";
    case State::kRunning:
      return "stimulating";
  }
  return "?";
}

Rehastim2Master::Rehastim2Master(Rehastim2Config config)
    : StimProtocolBase(config.channels, config.fault_hold_s), cfg_(config) {
  if (cfg_.channels < 1 || cfg_.channels > sm2::kChannels) {
    throw std::invalid_argument("RehaStim 2: " + std::to_string(cfg_.channels) +
                                " channels configured (the device has 1 to 8)");
  }
  if (!(cfg_.keepalive_s > 0) || cfg_.keepalive_s > 0.4) {
    throw std::invalid_argument("RehaStim 2: keep-alive " + fmt(cfg_.keepalive_s) +
                                " s (at most 0.4 s, a third of the device's 1.2 s watchdog)");
  }
}

void Rehastim2Master::on_link_open(double) {
  state_ = State::kAwaitingInit;
  decoder_ = sm2::Decoder();
  outstanding_.clear();
  pending_.clear();
  list_.reset();
  reconnect_ = false;
  faults_.link_down("link open, waiting for the device's Init (it greets every 500 ms)");
}

void Rehastim2Master::on_link_closed(const std::string& why, double) {
  if (state_ != State::kDisconnected) faults_.log("link lost: " + why);
  state_ = State::kDisconnected;
  outstanding_.clear();
  pending_.clear();
  list_.reset();
  faults_.link_down(why);
  // What the device does now is its own watchdog's business (it stops within 1.2 s); the bridge
  // reports a fault and every output at 0.
  all_applied_off();
}

void Rehastim2Master::all_applied_off() {
  for (auto& a : applied_) a = {};
  pulses_running_.clear();
}

std::vector<std::uint8_t> Rehastim2Master::send(Command c, std::vector<std::uint8_t> data,
                                                double now_s) {
  sm2::Packet p;
  p.number = next_number_++;
  p.command = static_cast<std::uint8_t>(c);
  p.data = std::move(data);
  ++counters_.sent;
  last_sent_s_ = now_s;
  if (c != Command::kWatchdog && c != Command::kInitAck)
    outstanding_.push_back({c, p.number, now_s});
  return sm2::encode(p);
}

std::vector<std::uint8_t> Rehastim2Master::stop_frame(double now_s) {
  return send(Command::kStopChannelListMode, {}, now_s);
}

std::optional<sm2::ChannelListConfig> Rehastim2Master::channel_list_for(
    const std::vector<StimOutput>& outputs, std::string& why) const {
  why.clear();
  double f_max = 0;
  for (std::size_t i = 0; i < outputs.size() && i < wanted_.size(); ++i) {
    const auto& o = outputs[i];
    if (current_of(o) == 0) continue;
    if (current_of(o) > sm2::kMaxCurrentMa) {
      why = "channel " + std::to_string(i) + ": " + fmt(o.amplitude_ma) +
            " mA is above the RehaStim 2's 130 mA";
      return std::nullopt;
    }
    if (!(o.pulse_width_us >= 0 && o.pulse_width_us <= sm2::kMaxPulseWidthUs)) {
      why = "channel " + std::to_string(i) + ": pulse width " + fmt(o.pulse_width_us) +
            " us outside the RehaStim 2's 0-500 us";
      return std::nullopt;
    }
    if (!(o.frequency_hz > 0) || !std::isfinite(o.frequency_hz)) {
      why = "channel " + std::to_string(i) + ": frequency " + fmt(o.frequency_hz) + " Hz";
      return std::nullopt;
    }
    f_max = std::max(f_max, o.frequency_hz);
  }
  if (f_max == 0) return std::nullopt;  // every output off
  sm2::ChannelListConfig c;
  c.active_mask = static_cast<std::uint8_t>((1u << cfg_.channels) - 1);
  // t1 = 1 + 0.5 k ms, the nearest to the fastest channel's period.
  const long k = std::lround((1000.0 / f_max - 1.0) * 2.0);
  if (k < 14 || k > 2047) {
    why = "frequency " + fmt(f_max) + " Hz outside the RehaStim 2's 0.98-125 Hz";
    return std::nullopt;
  }
  c.main_interval_ms = 1.0 + 0.5 * static_cast<double>(k);
  // Slower channels fire every n-th main interval (the low-frequency channels, one factor for all).
  int factor = 0;
  for (std::size_t i = 0; i < outputs.size() && i < wanted_.size(); ++i) {
    const auto& o = outputs[i];
    if (current_of(o) == 0 || o.frequency_hz >= f_max * 0.98) continue;
    const long n = std::lround(f_max / o.frequency_hz);
    const double got = 1000.0 / (c.main_interval_ms * static_cast<double>(n));
    if (n < 2 || n > 8 || std::fabs(got - o.frequency_hz) > 0.05 * o.frequency_hz ||
        (factor != 0 && factor != n - 1)) {
      why = "channel " + std::to_string(i) + " at " + fmt(o.frequency_hz) +
            " Hz cannot run beside " + fmt(f_max) +
            " Hz: the RehaStim 2's channel list runs every channel at one main interval, or at "
            "one integer fraction of it (2 to 8) on its low-frequency channels";
      return std::nullopt;
    }
    factor = static_cast<int>(n - 1);
    c.low_frequency_mask = static_cast<std::uint8_t>(c.low_frequency_mask | (1u << i));
  }
  c.low_frequency_factor = static_cast<std::uint8_t>(factor);
  return c;
}

std::vector<sm2::ChannelPulse> Rehastim2Master::pulses_for(
    const std::vector<StimOutput>& outputs) const {
  std::vector<sm2::ChannelPulse> p(wanted_.size());
  for (std::size_t i = 0; i < p.size() && i < outputs.size(); ++i) {
    const int ma = current_of(outputs[i]);
    if (ma == 0) continue;
    p[i].current_ma = static_cast<std::uint8_t>(std::min(ma, int{sm2::kMaxCurrentMa}));
    p[i].pulse_width_us = static_cast<std::uint16_t>(
        std::lround(std::clamp(outputs[i].pulse_width_us, 0.0, double{sm2::kMaxPulseWidthUs})));
  }
  return p;
}

bool Rehastim2Master::any_current(const std::vector<sm2::ChannelPulse>& p) const {
  return std::any_of(p.begin(), p.end(), [](const auto& c) { return c.current_ma > 0; });
}

std::vector<std::uint8_t> Rehastim2Master::poll(double now_s) {
  std::vector<std::uint8_t> out;
  out.swap(pending_);
  if (state_ == State::kDisconnected || reconnect_) return out;
  const auto append = [&](std::vector<std::uint8_t> frame) {
    out.insert(out.end(), frame.begin(), frame.end());
  };
  for (const auto& f : outstanding_) {
    if (now_s - f.sent_s > cfg_.ack_timeout_s) {
      raise(std::string("no answer to ") + sm2::command_name(static_cast<std::uint8_t>(f.command)) +
                " (packet " + std::to_string(f.number) + ") within " +
                std::to_string(static_cast<int>(cfg_.ack_timeout_s * 1000)) +
                " ms: the link is stalled",
            now_s);
      outstanding_.clear();
      reconnect_ = true;  // best effort: a stop first; the device's watchdog stops it anyway
      append(stop_frame(now_s));
      outstanding_.clear();
      return out;
    }
  }
  if (state_ == State::kAwaitingInit) return out;
  std::string why;
  auto list = channel_list_for(wanted_, why);
  if (!why.empty()) raise(why, now_s);
  // While a fault lasts nothing is started, whatever is wanted (the bridge switches off too).
  if (fault(now_s, why)) list.reset();
  const bool stopping = std::any_of(outstanding_.begin(), outstanding_.end(), [](const auto& f) {
    return f.command == Command::kStopChannelListMode;
  });
  const bool on_device = state_ == State::kInitialised || state_ == State::kRunning;
  // Off: a stop goes at once, even past a command still in flight.
  if (!list) {
    if (on_device && !stopping) append(send(Command::kStopChannelListMode, {}, now_s));
  } else if (outstanding_.empty()) {
    if (state_ == State::kIdle) {
      list_sent_ = *list;
      append(send(Command::kInitChannelListMode, sm2::init_channel_list_data(*list), now_s));
    } else if (on_device && (!list_ || !same_list(*list_, *list))) {
      append(send(Command::kStopChannelListMode, {}, now_s));  // a new channel list: stop first
    } else if (on_device) {
      auto pulses = pulses_for(wanted_);
      const bool changed = state_ == State::kInitialised || !same_pulses(pulses, pulses_running_);
      if (changed && now_s - last_start_s_ >= list->main_interval_ms / 1000.0) {
        pulses_sent_ = pulses;
        last_start_s_ = now_s;
        ++counters_.updates;
        append(send(Command::kStartChannelListMode, sm2::start_channel_list_data(pulses), now_s));
      }
    }
  }
  if (out.empty() && outstanding_.empty() && now_s - last_sent_s_ >= cfg_.keepalive_s) {
    ++counters_.keepalives;
    append(send(Command::kGetStimulationMode, {}, now_s));
  }
  return out;
}

void Rehastim2Master::on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) {
  std::vector<sm2::Packet> packets;
  std::vector<sm2::Decoder::Rejected> rejected;
  decoder_.feed(bytes, n, packets, &rejected);
  for (const auto& r : rejected) {
    ++counters_.dropped_frames;
    // Before the first greeting the port may have been opened in the middle of a frame.
    if (state_ == State::kIdle || state_ == State::kInitialised || state_ == State::kRunning) {
      raise(std::string("garbage from the device: ") + sm2::Decoder::drop_name(r.why), now_s);
    } else {
      faults_.log(std::string("before the greeting, dropped: ") + sm2::Decoder::drop_name(r.why));
    }
  }
  for (const auto& p : packets) on_packet(p, now_s);
}

void Rehastim2Master::on_packet(const sm2::Packet& p, double now_s) {
  ++counters_.received;
  const auto command = static_cast<Command>(p.command);
  if (state_ == State::kDisconnected) return;
  if (command == Command::kInit) {
    const auto greeting =
        sm2::encode({p.number, static_cast<std::uint8_t>(Command::kInitAck), {0}});
    pending_.insert(pending_.end(), greeting.begin(), greeting.end());
    ++counters_.sent;
    last_sent_s_ = now_s;
    const std::string version = p.data.empty() ? "?" : std::to_string(p.data[0]);
    if (state_ != State::kAwaitingInit) {
      raise("the device restarted (it greeted again): it stopped stimulating and reset its modes",
            now_s);
    }
    faults_.log("device greeted (protocol version " + version + "), answered InitAck");
    state_ = State::kIdle;
    outstanding_.clear();
    list_.reset();
    all_applied_off();
    faults_.link_up();
    greeted_once_ = true;
    return;
  }
  if (state_ == State::kAwaitingInit) return;  // nothing counts before the greeting
  if (command == Command::kStimulationError) {
    const auto code = p.data.empty() ? std::int8_t{0} : static_cast<std::int8_t>(p.data[0]);
    raise(std::string("the device stopped: ") + sm2::stimulation_error_name(code) + " (" +
              std::to_string(code) + ")",
          now_s);
    state_ = State::kIdle;  // "stops, returns to start mode"
    list_.reset();
    all_applied_off();
    return;
  }
  if (command == Command::kUnknownCommand) {
    raise("the device did not know a command of ours (" +
              std::string(p.data.empty() ? "?" : sm2::command_name(p.data[0])) + ")",
          now_s);
    return;
  }
  apply_acknowledged(p, now_s);
}

void Rehastim2Master::apply_acknowledged(const sm2::Packet& ack, double now_s) {
  const auto it = std::find_if(outstanding_.begin(), outstanding_.end(), [&](const InFlight& f) {
    return static_cast<std::uint8_t>(f.command) + 1 == ack.command && f.number == ack.number;
  });
  if (it == outstanding_.end()) {
    raise(std::string("an answer nothing asked for: ") + sm2::command_name(ack.command) +
              " (packet " + std::to_string(ack.number) + ")",
          now_s);
    return;
  }
  const auto asked = it->command;
  outstanding_.erase(it);
  if (ack.data.empty()) {
    raise(std::string(sm2::command_name(ack.command)) + " without a result", now_s);
    return;
  }
  const auto result = static_cast<std::int8_t>(ack.data[0]);
  if (result != sm2::kResultOk) {
    raise(std::string("the device refused ") + sm2::command_name(static_cast<std::uint8_t>(asked)) +
              ": " + sm2::result_name(result) + " (" + std::to_string(result) + ")",
          now_s);
    // A refused stop leaves the device's state unknown: let its watchdog stop it.
    if (asked == Command::kStopChannelListMode) reconnect_ = true;
    // A refused start or update: possibly still stimulating the previous values; stop next.
    if (asked == Command::kStartChannelListMode) state_ = State::kRunning;
    return;
  }
  switch (asked) {
    case Command::kInitChannelListMode:
      state_ = State::kInitialised;
      list_ = list_sent_;
      break;
    case Command::kStartChannelListMode:
      state_ = any_current(pulses_sent_) ? State::kRunning : State::kInitialised;
      pulses_running_ = pulses_sent_;
      for (std::size_t i = 0; i < applied_.size() && i < pulses_sent_.size(); ++i) {
        const auto& p = pulses_sent_[i];
        const bool low = list_ && ((list_->low_frequency_mask >> i) & 1);
        const double period_ms =
            list_ ? list_->main_interval_ms * (low ? list_->low_frequency_factor + 1 : 1) : 0;
        applied_[i] = p.current_ma == 0 || period_ms == 0
                          ? StimOutput{}
                          : StimOutput{static_cast<double>(p.current_ma), 1000.0 / period_ms,
                                       static_cast<double>(p.pulse_width_us)};
      }
      break;
    case Command::kStopChannelListMode:
      state_ = State::kIdle;
      list_.reset();
      all_applied_off();
      break;
    case Command::kGetStimulationMode: {
      if (ack.data.size() < 2) {
        raise("GetStimulationModeAck without a mode", now_s);
        break;
      }
      const auto mode = static_cast<sm2::StimulationMode>(ack.data[1]);
      State seen = State::kIdle;
      if (mode == sm2::StimulationMode::kInitialised) seen = State::kInitialised;
      if (mode == sm2::StimulationMode::kStarted) seen = State::kRunning;
      if (seen != state_ && outstanding_.empty()) {  // nothing under way that changes it
        raise(std::string("the device is in ") + state_name(seen) + ", the bridge believed " +
                  state_name(state_),
              now_s);
        state_ = seen;
        if (seen != State::kRunning) all_applied_off();
        if (seen == State::kIdle) list_.reset();
      }
      break;
    }
    default:
      break;
  }
}

}  // namespace rehab::sciencemode
