// ScienceMode 4 (Hasomed RehaMove 3, RehaMove P24): the packet codec and the mid-level commands.
// Pure: bytes in, bytes out, no I/O, no clock.
//
// As the maker's libsmpt (ScienceMode4_c_library @0cb1201) builds them (../shared/devices/README.md
// section A2, each fact with its file):
//   frame   F0 · 81 lenMSB^55 · 81 lenLSB^55 · 81 crcMSB^55 · 81 crcLSB^55 · payload · 0F; the
//           length counts the whole stuffed frame, start and stop included
//   payload (packet-no << 2 | command bits 9..8) · command & FF · data, then stuffed: F0, 81 and 0F
//           become 81 followed by the byte XOR 55
//   CRC-16  CCITT, polynomial 0x1021, initial 0 (XMODEM), over the stuffed payload
//   numbers packet numbers 0..63; each acknowledgement is its command + 1
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rehab/sciencemode/framing.hpp"

namespace rehab::sciencemode::sm4 {

using framing::kStart;
using framing::kStop;
using framing::kStuff;
using framing::kStuffKey;
constexpr std::size_t kMaxData = 600;  // an Ml_Update of 8 channels of 16 points is 537 bytes
constexpr int kChannels = 8;           // of the protocol; a RehaMove 3 has 4
constexpr std::uint8_t kPacketNumbers = 64;

enum class Command : std::uint16_t {
  kLlInit = 0,
  kLlInitAck = 1,
  kLlChannelConfig = 2,
  kLlChannelConfigAck = 3,
  kLlStop = 4,
  kLlStopAck = 5,
  kMlInit = 30,
  kMlInitAck = 31,
  kMlUpdate = 32,
  kMlUpdateAck = 33,
  kMlStop = 34,
  kMlStopAck = 35,
  kMlGetCurrentData = 36,
  kMlGetCurrentDataAck = 37,
};
const char* command_name(std::uint16_t command);

// Results (Smpt_Result): the ones the mid level answers with.
constexpr std::uint8_t kResultOk = 0;
constexpr std::uint8_t kResultTransferError = 1;
constexpr std::uint8_t kResultParameterError = 2;
constexpr std::uint8_t kResultProtocolError = 3;
constexpr std::uint8_t kResultNotInitialised = 7;
constexpr std::uint8_t kResultElectrodeError = 10;
constexpr std::uint8_t kResultInvalidCommand = 11;
constexpr std::uint8_t kResultLowCurrentError = 28;
const char* result_name(std::uint8_t result);

// Ml_Get_Current_Data's data selection.
constexpr std::uint8_t kDataStimulation = 2;               // electrode errors of channels 1-4
constexpr std::uint8_t kDataStimulationEightChannels = 3;  // of channels 1-8

struct Packet {
  std::uint8_t number = 0;    // 0..63
  std::uint16_t command = 0;  // 0..1023
  std::vector<std::uint8_t> data;
};

std::uint16_t crc16(const std::uint8_t* bytes, std::size_t n);
// Throws std::invalid_argument for a packet number above 63, a command above 1023 or too much data.
std::vector<std::uint8_t> encode(const Packet& packet);

// One frame body (between start and stop) as a packet, or why not.
framing::Parsed<Packet> parse_body(const std::vector<std::uint8_t>& body);
using Decoder = framing::Decoder<Packet, parse_body, 8, 8 + 2 * (2 + kMaxData)>;

// One point of a pulse: its duration and current.
struct Point {
  std::uint16_t time_us = 0;  // 0..4095 (the device makes values below 10 into 10)
  double current_ma = 0;      // -150..150 in 0.5 mA steps
  std::uint8_t interpolation = 0;
};

struct ChannelConfig {
  bool enabled = false;
  std::uint8_t ramp = 0;      // 0..15 pulses of rising current
  double period_ms = 0;       // 0.5 .. 16383.5 on a 0.5 ms grid
  std::vector<Point> points;  // 1..16
};

// Ml_Update's data for channels 0..n-1 (n <= 8). Throws std::invalid_argument naming the channel
// and field for a value the device cannot take.
std::vector<std::uint8_t> ml_update_data(const std::vector<ChannelConfig>& channels);
std::optional<std::vector<ChannelConfig>> parse_ml_update_data(const std::vector<std::uint8_t>& d,
                                                               std::string& why);

// Ml_Get_Current_Data_Ack with a stimulation selection: state and electrode errors.
struct StimulationData {
  bool running = false;
  std::uint8_t electrode_errors = 0;  // bit i: channel i
};
std::vector<std::uint8_t> current_data_ack_data(std::uint8_t result, std::uint8_t selection,
                                                const StimulationData& s);
std::optional<StimulationData> parse_current_data_ack(const std::vector<std::uint8_t>& d,
                                                      std::uint8_t& result, std::string& why);

}  // namespace rehab::sciencemode::sm4
