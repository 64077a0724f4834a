#include "rehab/sciencemode/sm2.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "rehab/sciencemode/framing.hpp"

namespace rehab::sciencemode::sm2 {
namespace {

// Header: 81 checksum^55 81 length^55, read by position (the stuffed checksum may be F0 or 0F).
constexpr std::size_t kHeader = 4;

std::string field_error(const char* field, double value, const char* range) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s %g outside %s", field, value, range);
  return buf;
}

// k of t = base + 0.5 k ms, or -1 when t is off the 0.5 ms grid.
int half_ms_code(double t_ms, double base_ms) {
  const double k = (t_ms - base_ms) / 0.5;
  const double r = std::round(k);
  return std::fabs(k - r) < 1e-6 ? static_cast<int>(r) : -1;
}

}  // namespace

const char* command_name(std::uint8_t c) {
  switch (static_cast<Command>(c)) {
    case Command::kInit:
      return "Init";
    case Command::kInitAck:
      return "InitAck";
    case Command::kUnknownCommand:
      return "UnknownCommand";
    case Command::kWatchdog:
      return "Watchdog";
    case Command::kGetStimulationMode:
      return "GetStimulationMode";
    case Command::kGetStimulationModeAck:
      return "GetStimulationModeAck";
    case Command::kInitChannelListMode:
      return "InitChannelListMode";
    case Command::kInitChannelListModeAck:
      return "InitChannelListModeAck";
    case Command::kStartChannelListMode:
      return "StartChannelListMode";
    case Command::kStartChannelListModeAck:
      return "StartChannelListModeAck";
    case Command::kStopChannelListMode:
      return "StopChannelListMode";
    case Command::kStopChannelListModeAck:
      return "StopChannelListModeAck";
    case Command::kSinglePulse:
      return "SinglePulse";
    case Command::kSinglePulseAck:
      return "SinglePulseAck";
    case Command::kStimulationError:
      return "StimulationError";
  }
  return "unknown command";
}

const char* result_name(std::int8_t r) {
  switch (r) {
    case kResultOk:
      return "ok";
    case kResultTransferError:
      return "transfer error (checksum or length)";
    case kResultParameterError:
      return "parameter error";
    case kResultWrongMode:
      return "wrong mode";
    case kResultIncompatibleVersion:
      return "incompatible protocol version";
    case kResultBusy:
      return "busy";
    default:
      return "unknown result";
  }
}

const char* stimulation_error_name(std::int8_t code) {
  switch (code) {
    case kErrorEmergencySwitch:
      return "emergency switch pressed or not connected";
    case kErrorElectrode:
      return "electrode error";
    case kErrorModule:
      return "stimulation module error";
    default:
      return "unknown stimulation error";
  }
}

std::uint8_t crc8(const std::uint8_t* bytes, std::size_t n) {
  std::uint8_t crc = 0;
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= bytes[i];
    for (int b = 0; b < 8; ++b) {
      crc = static_cast<std::uint8_t>((crc & 0x80) ? (crc << 1) ^ 0x07 : crc << 1);
    }
  }
  return crc;
}

std::vector<std::uint8_t> encode(const Packet& p) {
  if (p.data.size() > kMaxData) {
    throw std::invalid_argument("ScienceMode 2 packet " + std::string(command_name(p.command)) +
                                ": " + std::to_string(p.data.size()) + " data bytes (at most " +
                                std::to_string(kMaxData) + ")");
  }
  std::vector<std::uint8_t> stuffed;
  stuffed.reserve(2 * (2 + p.data.size()));
  framing::put_stuffed(stuffed, p.number);
  framing::put_stuffed(stuffed, p.command);
  for (const auto b : p.data) framing::put_stuffed(stuffed, b);
  std::vector<std::uint8_t> frame;
  frame.reserve(stuffed.size() + 6);
  frame.push_back(kStart);
  framing::put_always_stuffed(frame, crc8(stuffed.data(), stuffed.size()));
  framing::put_always_stuffed(frame, static_cast<std::uint8_t>(stuffed.size()));
  frame.insert(frame.end(), stuffed.begin(), stuffed.end());
  frame.push_back(kStop);
  return frame;
}

framing::Parsed<Packet> parse_body(const std::vector<std::uint8_t>& body) {
  using framing::Drop;
  const auto refuse = [](Drop why, std::optional<Packet> p = std::nullopt) {
    return framing::Parsed<Packet>{std::nullopt, why, std::move(p)};
  };
  if (body.size() < kHeader + 2) return refuse(Drop::kShort);
  if (body[0] != kStuff || body[2] != kStuff) return refuse(Drop::kStuffing);
  const std::uint8_t crc = body[1] ^ kStuffKey;
  const std::size_t length = body[3] ^ kStuffKey;
  const std::uint8_t* payload = body.data() + kHeader;
  const std::size_t stuffed = body.size() - kHeader;
  std::vector<std::uint8_t> raw;
  if (!framing::unstuff(payload, stuffed, raw)) return refuse(Drop::kStuffing);
  if (raw.size() < 2) return refuse(Drop::kShort);
  Packet p;
  p.number = raw[0];
  p.command = raw[1];
  p.data.assign(raw.begin() + 2, raw.end());
  if (length != stuffed) return refuse(Drop::kLength, std::move(p));
  if (crc8(payload, stuffed) != crc) return refuse(Drop::kChecksum, std::move(p));
  return {std::move(p), Drop::kShort, std::nullopt};
}

int active_channel_count(std::uint8_t mask) {
  int n = 0;
  for (int i = 0; i < kChannels; ++i) n += (mask >> i) & 1;
  return n;
}

std::vector<std::uint8_t> init_channel_list_data(const ChannelListConfig& c) {
  const auto bad = [](const std::string& what) {
    throw std::invalid_argument("ScienceMode 2 InitChannelListMode: " + what);
  };
  if (c.active_mask == 0) bad("no active channel");
  if ((c.low_frequency_mask & ~c.active_mask) != 0)
    bad("a low-frequency channel that is not active");
  if (c.low_frequency_factor > 7)
    bad(field_error("low-frequency factor", c.low_frequency_factor, "[0, 7]"));
  const int t1 = half_ms_code(c.main_interval_ms, 1.0);
  // The sheet: t1 = 1 + 0.5 k ms with k of 11 bits; the current firmware takes 8 ms at least.
  if (t1 < 14 || t1 > 2047)
    bad(field_error("main interval t1 (ms)", c.main_interval_ms, "[8, 1024.5] on a 0.5 ms grid"));
  const int t2 = half_ms_code(c.inter_pulse_interval_ms, 1.5);
  if (t2 < 0 || t2 > 31)
    bad(field_error("inter-pulse interval t2 (ms)", c.inter_pulse_interval_ms,
                    "[1.5, 17] on a 0.5 ms grid"));
  if (c.channel_execution > 1) bad(field_error("channel execution", c.channel_execution, "{0, 1}"));
  return {c.low_frequency_factor,
          c.active_mask,
          c.low_frequency_mask,
          static_cast<std::uint8_t>(t2),
          static_cast<std::uint8_t>(t1 >> 8),
          static_cast<std::uint8_t>(t1 & 0xFF),
          c.channel_execution};
}

std::optional<ChannelListConfig> parse_init_channel_list_data(const std::vector<std::uint8_t>& d,
                                                              std::string& why) {
  if (d.size() != 7) {
    why = std::to_string(d.size()) + " data bytes, InitChannelListMode has 7";
    return std::nullopt;
  }
  ChannelListConfig c;
  c.low_frequency_factor = d[0];
  c.active_mask = d[1];
  c.low_frequency_mask = d[2];
  c.inter_pulse_interval_ms = 1.5 + 0.5 * d[3];
  c.main_interval_ms = 1.0 + 0.5 * ((d[4] << 8) | d[5]);
  c.channel_execution = d[6];
  try {
    init_channel_list_data(c);
  } catch (const std::invalid_argument& e) {
    why = e.what();
    return std::nullopt;
  }
  if (d[4] > 7) {
    why = "main interval MSB " + std::to_string(d[4]) + " above 11 bits";
    return std::nullopt;
  }
  return c;
}

std::vector<std::uint8_t> start_channel_list_data(const std::vector<ChannelPulse>& pulses) {
  std::vector<std::uint8_t> d;
  d.reserve(4 * pulses.size());
  if (pulses.empty() || pulses.size() > static_cast<std::size_t>(kChannels)) {
    throw std::invalid_argument("ScienceMode 2 StartChannelListMode: " +
                                std::to_string(pulses.size()) + " channels (1 to 8)");
  }
  for (std::size_t i = 0; i < pulses.size(); ++i) {
    const auto& p = pulses[i];
    const auto where = "ScienceMode 2 StartChannelListMode: active channel " + std::to_string(i);
    if (p.mode > 2) throw std::invalid_argument(where + field_error(": mode", p.mode, "{0, 1, 2}"));
    if (p.pulse_width_us > kMaxPulseWidthUs)
      throw std::invalid_argument(where +
                                  field_error(": pulse width (us)", p.pulse_width_us, "[0, 500]"));
    if (p.current_ma > kMaxCurrentMa)
      throw std::invalid_argument(where + field_error(": current (mA)", p.current_ma, "[0, 130]"));
    d.push_back(p.mode);
    d.push_back(static_cast<std::uint8_t>(p.pulse_width_us >> 8));
    d.push_back(static_cast<std::uint8_t>(p.pulse_width_us & 0xFF));
    d.push_back(p.current_ma);
  }
  return d;
}

std::optional<std::vector<ChannelPulse>> parse_start_channel_list_data(
    const std::vector<std::uint8_t>& d, int active_channels, std::string& why) {
  if (d.size() != 4 * static_cast<std::size_t>(active_channels)) {
    why = std::to_string(d.size()) + " data bytes for " + std::to_string(active_channels) +
          " active channels (4 each)";
    return std::nullopt;
  }
  std::vector<ChannelPulse> out;
  for (std::size_t i = 0; i < d.size(); i += 4) {
    ChannelPulse p;
    p.mode = d[i];
    p.pulse_width_us = static_cast<std::uint16_t>((d[i + 1] << 8) | d[i + 2]);
    p.current_ma = d[i + 3];
    out.push_back(p);
  }
  try {
    start_channel_list_data(out);
  } catch (const std::invalid_argument& e) {
    why = e.what();
    return std::nullopt;
  }
  return out;
}

std::string hex(const std::vector<std::uint8_t>& bytes) {
  std::string s;
  char buf[4];
  for (const auto b : bytes) {
    std::snprintf(buf, sizeof buf, s.empty() ? "%02X" : " %02X", b);
    s += buf;
  }
  return s;
}

}  // namespace rehab::sciencemode::sm2
