// ScienceMode 2 (Hasomed RehaStim 2): the packet codec and the typed payloads of the channel list
// mode. Pure: bytes in, bytes out, no I/O, no clock.
//
// The protocol as the maker's "ScienceMode2 Description and Protocol" v1.24 (2012-12-12) states it
// (../shared/devices/README.md, section A1, cites each fact by section):
//   frame   F0 · 81 checksum^55 · 81 length^55 · packet-no · command · data (< 61 bytes) · 0F
//   stuffing inside the frame, F0, 0F and 81 are sent as 81 followed by the byte XOR 55;
//           checksum and length are always sent so (two bytes each)
//   CRC-8   polynomial x^8+x^2+x+1 (0x07), initial 0, over the *stuffed* packet number, command
//           and data; the length is the stuffed length of that span
//   order   16-bit values MSB first (pulse width, main interval), as the sheet's tables put them
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rehab/sciencemode/framing.hpp"

namespace rehab::sciencemode::sm2 {

using framing::kStart;
using framing::kStop;
using framing::kStuff;
using framing::kStuffKey;
constexpr std::size_t kMaxData = 60;  // "data (< 61 bytes)"
constexpr int kChannels = 8;

enum class Command : std::uint8_t {
  kInit = 1,  // device → PC, every 500 ms until answered; data: protocol version
  kInitAck = 2,
  kUnknownCommand = 3,  // device → PC: the command it did not know
  kWatchdog = 4,
  kGetStimulationMode = 10,
  kGetStimulationModeAck = 11,
  kInitChannelListMode = 30,
  kInitChannelListModeAck = 31,
  kStartChannelListMode = 32,  // start and update
  kStartChannelListModeAck = 33,
  kStopChannelListMode = 34,
  kStopChannelListModeAck = 35,
  kSinglePulse = 36,
  kSinglePulseAck = 37,
  kStimulationError = 38,  // device → PC: emergency switch, electrode or module error
};
const char* command_name(std::uint8_t command);

// Results of an acknowledgement (signed byte).
constexpr std::int8_t kResultOk = 0;
constexpr std::int8_t kResultTransferError = -1;  // checksum or length
constexpr std::int8_t kResultParameterError = -2;
constexpr std::int8_t kResultWrongMode = -3;
constexpr std::int8_t kResultIncompatibleVersion = -5;  // InitAck only
constexpr std::int8_t kResultBusy = -8;
const char* result_name(std::int8_t result);
// StimulationError codes.
constexpr std::int8_t kErrorEmergencySwitch = -1;
constexpr std::int8_t kErrorElectrode = -2;
constexpr std::int8_t kErrorModule = -3;
const char* stimulation_error_name(std::int8_t code);

// GetStimulationModeAck's mode byte.
enum class StimulationMode : std::uint8_t { kStart = 0, kInitialised = 1, kStarted = 2 };

struct Packet {
  std::uint8_t number = 0;
  std::uint8_t command = 0;
  std::vector<std::uint8_t> data;
};

std::uint8_t crc8(const std::uint8_t* bytes, std::size_t n);
// The frame of a packet; throws std::invalid_argument for data longer than kMaxData.
std::vector<std::uint8_t> encode(const Packet& packet);

// One frame body (between start and stop) as a packet, or why not.
framing::Parsed<Packet> parse_body(const std::vector<std::uint8_t>& body);
using Decoder = framing::Decoder<Packet, parse_body, 4, 4 + 2 * (2 + kMaxData)>;

// InitChannelListMode: the channel list, fixed until the next StopChannelListMode.
struct ChannelListConfig {
  std::uint8_t active_mask = 0;           // bit 0 = channel 1
  std::uint8_t low_frequency_mask = 0;    // channels that fire every (factor + 1)-th period
  std::uint8_t low_frequency_factor = 0;  // 0..7
  double inter_pulse_interval_ms = 8.0;   // t2, doublets and triplets: 1.5 + 0.5 k ms
  double main_interval_ms = 25.0;         // t1: 1 + 0.5 k ms, k < 2048 (0 = one-shot mode)
  std::uint8_t channel_execution = 0;     // 0: fixed 1.5 ms slot per channel
};
// Throws std::invalid_argument naming the field for a value the device cannot take: t1 below the
// firmware's 8 ms or above 1024.5 ms or off the 0.5 ms grid, t2 outside 1.5..17 ms, a factor above
// 7, no active channel, a low-frequency channel that is not active.
std::vector<std::uint8_t> init_channel_list_data(const ChannelListConfig& c);
// The device side's reading; nullopt and `why` for a payload the device answers with -2.
std::optional<ChannelListConfig> parse_init_channel_list_data(const std::vector<std::uint8_t>& d,
                                                              std::string& why);

// StartChannelListMode: one pulse description per active channel, in channel order.
struct ChannelPulse {
  std::uint8_t mode = 0;             // 0 single, 1 doublet, 2 triplet
  std::uint16_t pulse_width_us = 0;  // 0..500 (the device makes values below 20 into 20)
  std::uint8_t current_ma = 0;       // 0..130
};
constexpr std::uint16_t kMaxPulseWidthUs = 500;
constexpr std::uint8_t kMaxCurrentMa = 130;
// Throws std::invalid_argument naming the channel and field for a value outside the device's range.
std::vector<std::uint8_t> start_channel_list_data(const std::vector<ChannelPulse>& pulses);
std::optional<std::vector<ChannelPulse>> parse_start_channel_list_data(
    const std::vector<std::uint8_t>& d, int active_channels, std::string& why);

int active_channel_count(std::uint8_t mask);
std::string hex(const std::vector<std::uint8_t>& bytes);

}  // namespace rehab::sciencemode::sm2
