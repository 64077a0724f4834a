// OpenBCI Cyton (8-channel ADS1299 board) over its USB dongle: the 33-byte packet, the link's
// start-up and the EMG source it makes. As OpenBCI's documentation states it
// (../shared/devices/README.md, C):
//   serial  115 200 baud 8N1; 'v' resets the board (it answers with text ending in "$$$"), 'b'
//           starts streaming, 's' stops it
//   packet  A0 · sample counter · 8 × 24-bit signed MSB-first channels · 6 aux bytes · footer Cx
//   scale   4.5 V / gain / (2^23 - 1) per count (0.02235 µV at the default gain of 24)
//   rate    250 Hz: "the Cyton with USB Dongle cannot and will not stream data over 250SPS"
// The one-byte counter wraps at 256, so a loss of 256 packets or more is not seen as one.
#pragma once

#include <array>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "rehab/common/serial_link.hpp"
#include "rehab/gateway/gateway.hpp"

namespace rehab::gateway::cyton {

constexpr std::size_t kPacketBytes = 33;
constexpr std::uint8_t kHeader = 0xA0;
constexpr double kSampleRateHz = 250;
constexpr int kChannels = 8;
constexpr serial::Settings kLine{115200, 'N', 1, false};

// µV per count at `gain` (1, 2, 4, 6, 8, 12 or 24).
double uv_per_count(int gain);

struct Packet {
  std::uint8_t counter = 0;
  std::array<std::int32_t, kChannels> counts{};  // 24-bit signed
  std::array<std::uint8_t, 6> aux{};
  std::uint8_t footer = 0xC0;
};
std::array<std::uint8_t, kPacketBytes> encode(const Packet& p);

// Packets out of the byte stream: a header A0 whose byte 32 is a footer Cx. Anything else is
// dropped and counted, and the parser resynchronises on the next A0.
class Parser {
 public:
  void feed(const std::uint8_t* bytes, std::size_t n, std::vector<Packet>& out);
  std::uint64_t dropped_bytes() const { return dropped_; }

 private:
  std::vector<std::uint8_t> buf_;
  std::uint64_t dropped_ = 0;
};

struct CytonConfig {
  std::string port;
  int channels = 2;  // the first N of the board's 8
  int gain = 24;
  int block_samples = 5;         // samples per channel per block handed to the gateway
  double stall_s = 0.1;          // no packet for this long while streaming: the link is stalled
  double reset_timeout_s = 3.0;  // for the board's "$$$" after 'v'
};

// The link as a state machine (pure): reset, start, stream; samples are queued for the source.
class CytonLink : public serial::LinkProtocol {
 public:
  explicit CytonLink(CytonConfig config);
  void on_link_open(double now_s) override;
  void on_link_closed(const std::string& why, double now_s) override;
  void on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) override;
  std::vector<std::uint8_t> poll(double now_s) override;
  bool wants_reconnect() const override { return reconnect_; }
  bool awaiting_answer() const override { return false; }
  std::vector<std::uint8_t> next_closing_frame(double now_s) override;  // 's'
  std::vector<std::string> take_log() override;

  struct Sample {
    std::uint64_t index;  // counted from the first sample, with the gaps the counter shows
    double received_s;
    std::array<float, kChannels> uv;
  };
  // Samples since the last call.
  std::vector<Sample> take_samples();
  bool streaming() const { return state_ == State::kStreaming; }
  std::uint64_t missing_samples() const { return missing_; }
  std::uint64_t dropped_bytes() const { return parser_.dropped_bytes(); }
  const std::string& problem() const { return problem_; }

 private:
  enum class State { kDown, kResetting, kStarting, kStreaming };
  CytonConfig cfg_;
  State state_ = State::kDown;
  Parser parser_;
  std::string text_;  // what the board said after 'v'
  bool sent_ = false, reconnect_ = false, closed_ = false;
  double since_s_ = 0, last_packet_s_ = 0;
  int last_counter_ = -1;
  std::uint64_t next_index_ = 0, missing_ = 0;
  std::vector<Sample> samples_;
  std::vector<std::string> log_;
  std::string problem_ = "no link to the amplifier yet";
};

// The EMG source: the link run on its serial port by an I/O thread; next() hands out blocks of
// block_samples, each stamped with the wall time its first sample was acquired (the receipt time
// of the block's last packet less the samples after the first).
class CytonEmgSource : public EmgSource {
 public:
  explicit CytonEmgSource(CytonConfig config, std::function<void(const std::string&)> log = {});
  ~CytonEmgSource() override;
  bool next(SourceBlock& out, std::chrono::milliseconds timeout) override;
  std::uint64_t input_problems() const override;
  std::string health_detail() const override;

 private:
  CytonConfig cfg_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  CytonLink link_;
  std::deque<CytonLink::Sample> queue_;
  std::unique_ptr<serial::LinkRunner> runner_;
  double wall_minus_steady_s_ = 0;
};

}  // namespace rehab::gateway::cyton
