#include "rehab/sciencemode/sm4.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "rehab/sciencemode/framing.hpp"

namespace rehab::sciencemode::sm4 {
namespace {

constexpr std::size_t kHeader = 8;  // 81 lenMSB 81 lenLSB 81 crcMSB 81 crcLSB (each ^55)

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

const char* command_name(std::uint16_t c) {
  switch (static_cast<Command>(c)) {
    case Command::kLlInit:
      return "Ll_Init";
    case Command::kLlInitAck:
      return "Ll_Init_Ack";
    case Command::kLlChannelConfig:
      return "Ll_Channel_Config";
    case Command::kLlChannelConfigAck:
      return "Ll_Channel_Config_Ack";
    case Command::kLlStop:
      return "Ll_Stop";
    case Command::kLlStopAck:
      return "Ll_Stop_Ack";
    case Command::kMlInit:
      return "Ml_Init";
    case Command::kMlInitAck:
      return "Ml_Init_Ack";
    case Command::kMlUpdate:
      return "Ml_Update";
    case Command::kMlUpdateAck:
      return "Ml_Update_Ack";
    case Command::kMlStop:
      return "Ml_Stop";
    case Command::kMlStopAck:
      return "Ml_Stop_Ack";
    case Command::kMlGetCurrentData:
      return "Ml_Get_Current_Data";
    case Command::kMlGetCurrentDataAck:
      return "Ml_Get_Current_Data_Ack";
  }
  return "unknown command";
}

const char* result_name(std::uint8_t r) {
  switch (r) {
    case kResultOk:
      return "ok";
    case kResultTransferError:
      return "transfer error";
    case kResultParameterError:
      return "parameter error";
    case kResultProtocolError:
      return "protocol error";
    case kResultNotInitialised:
      return "not initialised";
    case kResultElectrodeError:
      return "electrode error";
    case kResultInvalidCommand:
      return "invalid command";
    case kResultLowCurrentError:
      return "low current error";
    default:
      return "error";
  }
}

std::uint16_t crc16(const std::uint8_t* bytes, std::size_t n) {
  std::uint16_t crc = 0;
  for (std::size_t i = 0; i < n; ++i) {
    crc = static_cast<std::uint16_t>(crc ^ (bytes[i] << 8));
    for (int b = 0; b < 8; ++b) {
      crc = static_cast<std::uint16_t>((crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1);
    }
  }
  return crc;
}

std::vector<std::uint8_t> encode(const Packet& p) {
  if (p.number >= kPacketNumbers)
    throw std::invalid_argument("ScienceMode 4: packet number " + std::to_string(p.number) +
                                " (0 to 63)");
  if (p.command > 1023)
    throw std::invalid_argument("ScienceMode 4: command " + std::to_string(p.command) +
                                " (10 bits)");
  if (p.data.size() > kMaxData)
    throw std::invalid_argument(std::string("ScienceMode 4 ") + command_name(p.command) + ": " +
                                std::to_string(p.data.size()) + " data bytes (at most " +
                                std::to_string(kMaxData) + ")");
  std::vector<std::uint8_t> payload;
  payload.reserve(2 * (2 + p.data.size()));
  framing::put_stuffed(payload,
                       static_cast<std::uint8_t>((p.number << 2) | ((p.command >> 8) & 0x03)));
  framing::put_stuffed(payload, static_cast<std::uint8_t>(p.command & 0xFF));
  for (const auto b : p.data) framing::put_stuffed(payload, b);
  const auto length = static_cast<std::uint16_t>(1 + kHeader + payload.size() + 1);
  const auto crc = crc16(payload.data(), payload.size());
  std::vector<std::uint8_t> frame;
  frame.reserve(length);
  frame.push_back(kStart);
  framing::put_always_stuffed(frame, static_cast<std::uint8_t>(length >> 8));
  framing::put_always_stuffed(frame, static_cast<std::uint8_t>(length & 0xFF));
  framing::put_always_stuffed(frame, static_cast<std::uint8_t>(crc >> 8));
  framing::put_always_stuffed(frame, static_cast<std::uint8_t>(crc & 0xFF));
  frame.insert(frame.end(), payload.begin(), payload.end());
  frame.push_back(kStop);
  return frame;
}

framing::Parsed<Packet> parse_body(const std::vector<std::uint8_t>& body) {
  using framing::Drop;
  const auto refuse = [](Drop why, std::optional<Packet> p = std::nullopt) {
    return framing::Parsed<Packet>{std::nullopt, why, std::move(p)};
  };
  if (body.size() < kHeader + 2) return refuse(Drop::kShort);
  for (std::size_t i = 0; i < kHeader; i += 2) {
    if (body[i] != kStuff) return refuse(Drop::kStuffing);
  }
  const std::size_t length = ((body[1] ^ kStuffKey) << 8) | (body[3] ^ kStuffKey);
  const auto crc = static_cast<std::uint16_t>(((body[5] ^ kStuffKey) << 8) | (body[7] ^ kStuffKey));
  const std::uint8_t* payload = body.data() + kHeader;
  const std::size_t stuffed = body.size() - kHeader;
  std::vector<std::uint8_t> raw;
  if (!framing::unstuff(payload, stuffed, raw)) return refuse(Drop::kStuffing);
  if (raw.size() < 2) return refuse(Drop::kShort);
  Packet p;
  p.number = static_cast<std::uint8_t>(raw[0] >> 2);
  p.command = static_cast<std::uint16_t>(((raw[0] & 0x03) << 8) | raw[1]);
  p.data.assign(raw.begin() + 2, raw.end());
  if (length != 1 + body.size() + 1) return refuse(Drop::kLength, std::move(p));
  if (crc16(payload, stuffed) != crc) return refuse(Drop::kChecksum, std::move(p));
  return {std::move(p), Drop::kShort, std::nullopt};
}

std::vector<std::uint8_t> ml_update_data(const std::vector<ChannelConfig>& channels) {
  if (channels.size() > static_cast<std::size_t>(kChannels))
    throw std::invalid_argument("ScienceMode 4 Ml_Update: " + std::to_string(channels.size()) +
                                " channels (at most 8)");
  std::vector<std::uint8_t> d;
  std::uint8_t mask = 0;
  for (std::size_t i = 0; i < channels.size(); ++i) {
    if (channels[i].enabled) mask = static_cast<std::uint8_t>(mask | (1u << i));
  }
  d.push_back(mask);
  for (std::size_t i = 0; i < channels.size(); ++i) {
    const auto& c = channels[i];
    if (!c.enabled) continue;
    const auto bad = [&](const std::string& what) {
      throw std::invalid_argument("ScienceMode 4 Ml_Update: channel " + std::to_string(i) + ": " +
                                  what);
    };
    if (c.points.empty() || c.points.size() > 16)
      bad(std::to_string(c.points.size()) + " points (1 to 16)");
    if (c.ramp > 15) bad("ramp " + std::to_string(c.ramp) + " (0 to 15)");
    const double k = c.period_ms / 0.5;
    if (!(k >= 1 && k <= 32767) || std::fabs(k - std::round(k)) > 1e-6)
      bad("period " + fmt(c.period_ms) + " ms (0.5 to 16383.5 on a 0.5 ms grid)");
    d.push_back(static_cast<std::uint8_t>(((c.points.size() - 1) << 4) | c.ramp));
    const auto period =
        static_cast<std::uint16_t>(static_cast<int>(std::round(k)) << 1);  // accuracy bit 0
    d.push_back(static_cast<std::uint8_t>(period >> 8));
    d.push_back(static_cast<std::uint8_t>(period & 0xFF));
    for (const auto& pt : c.points) {
      const double units = pt.current_ma * 2 + 300;
      if (pt.time_us > 4095) bad("point time " + std::to_string(pt.time_us) + " us (0 to 4095)");
      if (!(units >= 0 && units <= 600) || std::fabs(units - std::round(units)) > 1e-6)
        bad("point current " + fmt(pt.current_ma) + " mA (-150 to 150 in 0.5 mA steps)");
      if (pt.interpolation > 3) bad("interpolation " + std::to_string(pt.interpolation));
      const std::uint32_t word = (std::uint32_t{pt.time_us} << 20) |
                                 (static_cast<std::uint32_t>(std::lround(units)) << 10) |
                                 (std::uint32_t{pt.interpolation} << 8);
      for (int s = 24; s >= 0; s -= 8) d.push_back(static_cast<std::uint8_t>(word >> s));
    }
  }
  return d;
}

std::optional<std::vector<ChannelConfig>> parse_ml_update_data(const std::vector<std::uint8_t>& d,
                                                               std::string& why) {
  if (d.empty()) {
    why = "no channel mask";
    return std::nullopt;
  }
  std::vector<ChannelConfig> out(kChannels);
  std::size_t i = 1;
  for (int ch = 0; ch < kChannels; ++ch) {
    if (((d[0] >> ch) & 1) == 0) continue;
    if (i + 3 > d.size()) {
      why = "channel " + std::to_string(ch) + " cut off";
      return std::nullopt;
    }
    auto& c = out[static_cast<std::size_t>(ch)];
    c.enabled = true;
    const std::size_t n = (d[i] >> 4) + 1u;
    c.ramp = d[i] & 0x0F;
    const int period = (d[i + 1] << 8) | d[i + 2];
    c.period_ms = (period >> 1) * ((period & 1) ? 0.25 : 0.5);
    i += 3;
    if (i + 4 * n > d.size()) {
      why = "channel " + std::to_string(ch) + ": " + std::to_string(n) + " points cut off";
      return std::nullopt;
    }
    for (std::size_t k = 0; k < n; ++k, i += 4) {
      const std::uint32_t w = (std::uint32_t{d[i]} << 24) | (std::uint32_t{d[i + 1]} << 16) |
                              (std::uint32_t{d[i + 2]} << 8) | d[i + 3];
      Point p;
      p.time_us = static_cast<std::uint16_t>(w >> 20);
      const int units = static_cast<int>((w >> 10) & 0x3FF);
      p.interpolation = static_cast<std::uint8_t>((w >> 8) & 0x03);
      if (units > 600) {
        why = "channel " + std::to_string(ch) + ": current code " + std::to_string(units) +
              " above 600 (150 mA)";
        return std::nullopt;
      }
      p.current_ma = (units - 300) / 2.0;
      c.points.push_back(p);
    }
    if (c.period_ms <= 0) {
      why = "channel " + std::to_string(ch) + ": period 0";
      return std::nullopt;
    }
  }
  if (i != d.size()) {
    why = std::to_string(d.size() - i) + " bytes after the last channel";
    return std::nullopt;
  }
  return out;
}

std::vector<std::uint8_t> current_data_ack_data(std::uint8_t result, std::uint8_t selection,
                                                const StimulationData& s) {
  std::vector<std::uint8_t> d{result, selection};
  const auto byte = [&](int first) {
    return static_cast<std::uint8_t>((s.running ? 0x10 : 0) |
                                     ((s.electrode_errors >> first) & 0x0F));
  };
  d.push_back(byte(0));
  if (selection == kDataStimulationEightChannels) d.push_back(byte(4));
  return d;
}

std::optional<StimulationData> parse_current_data_ack(const std::vector<std::uint8_t>& d,
                                                      std::uint8_t& result, std::string& why) {
  if (d.empty()) {
    why = "Ml_Get_Current_Data_Ack without a result";
    return std::nullopt;
  }
  result = d[0];
  if (result != kResultOk) return StimulationData{};
  if (d.size() < 3 || (d[1] != kDataStimulation && d[1] != kDataStimulationEightChannels) ||
      (d[1] == kDataStimulationEightChannels && d.size() < 4)) {
    why = "Ml_Get_Current_Data_Ack of " + std::to_string(d.size()) + " bytes, selection " +
          (d.size() > 1 ? std::to_string(d[1]) : std::string("none"));
    return std::nullopt;
  }
  StimulationData s;
  s.running = (d[2] & 0x10) != 0;
  s.electrode_errors = d[2] & 0x0F;
  if (d[1] == kDataStimulationEightChannels)
    s.electrode_errors = static_cast<std::uint8_t>(s.electrode_errors | ((d[3] & 0x0F) << 4));
  return s;
}

}  // namespace rehab::sciencemode::sm4
