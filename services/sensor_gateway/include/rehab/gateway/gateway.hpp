// Sensor gateway logic: takes blocks of samples from an EmgSource, checks them (NaN/Inf, samples
// beyond the amplifier's input range, channel count, sample rate, index gaps, clipping, flat
// channels) and cuts them into frames of the
// configured length. Pure; the node adapts it to DDS.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"

namespace rehab::gateway {

enum class AtEnd { kLoop, kStop };

// A recorded text file replayed as the source (see file_source.hpp).
struct FileSourceConfig {
  std::string path;           // resolved (absolute, or relative to the working directory)
  std::vector<int> columns;   // 1-based fields to replay, in channel order; empty: every field
  double sample_rate_hz = 0;  // rate at which the recording was made
  double scale_uv = 1;        // µV per raw unit
  double offset = 0;          // raw value of 0 µV (e.g. the ADC mid-scale), subtracted first
  double adc_limit_uv = 0;    // |value| at which a sample counts as clipped (0: unknown)
  int block_samples = 0;      // samples per channel per block handed to the gateway
  AtEnd at_end = AtEnd::kStop;
};

// An OpenBCI Cyton on its USB dongle as the source (see cyton.hpp).
struct CytonSourceConfig {
  std::string port;       // the dongle's serial port, e.g. /dev/ttyUSB0
  int gain = 24;          // the board's programmable gain (its default)
  int block_samples = 0;  // samples per channel per block (0: frame_samples)
};

struct GatewayConfig {
  std::string source;          // "simulated", "file" or "cyton"
  int channels = 0;            // 1..8
  double sample_rate_hz = 0;   // 200..10000
  int frame_samples = 0;       // samples per channel per published frame
  double flat_channel_uv = 0;  // a channel whose RMS over 1 s is below this is flagged flat
  double input_range_uv = 0;   // the amplifier's input range (±µV): a block holding a sample
                               // beyond it is refused (it cannot have come from the electrodes)
  FileSourceConfig file;       // source "file" only
  CytonSourceConfig cyton;     // source "cyton" only
};
// Reads the gateway JSON. With "source": "file" the "file" object is required:
//   {"path": P, "columns": [K, ...], "sample_rate_hz": F, "scale_uv": S, "offset": O,
//    "adc_limit_uv": L, "block_samples": B, "at_end": "loop" | "stop"}
// P is relative to the config file's folder. Optional: "columns" (absent: every field of the
// file), "offset" (absent: 0), "adc_limit_uv" (absent: clipping not counted), "block_samples"
// (absent: frame_samples). The recording's rate and column count must equal sample_rate_hz and
// channels: the gateway does not resample or drop channels.
GatewayConfig load_gateway_config(config::JsonObject root);

// One block from a source.
struct SourceBlock {
  std::int64_t timestamp_ns = 0;  // acquisition time of the first sample
  std::uint64_t first_index = 0;
  double sample_rate_hz = 0;
  int channels = 0;
  std::vector<float> samples;  // interleaved sample-major
  float adc_limit = 0;         // |x| >= limit counts as clipped (0: unknown)
};

// An EMG source: the simulated amplifier, a recorded file, or a device.
class EmgSource {
 public:
  virtual ~EmgSource() = default;
  // Waits up to timeout for the next block; false on timeout.
  virtual bool next(SourceBlock& out, std::chrono::milliseconds timeout) = 0;
  // True once the source will never deliver another block (a recording that ended).
  virtual bool finished() const { return false; }
  // Input problems the source itself counted (e.g. skipped lines of a recording), cumulative.
  virtual std::uint64_t input_problems() const { return 0; }
  // The source's own counters for the heartbeat detail ("" when it has none).
  virtual std::string health_detail() const { return {}; }
};

struct Frame {
  std::int64_t timestamp_ns = 0;
  std::uint64_t first_index = 0;
  std::vector<float> samples;
  std::uint32_t clipped = 0;
};

struct GatewayCounters {
  std::uint64_t frames = 0;
  std::uint64_t samples = 0;
  std::uint64_t gaps = 0;                 // blocks whose first index skipped ahead
  std::uint64_t missing_samples = 0;      // samples lost in those gaps
  std::uint64_t rejected_blocks = 0;      // wrong channel count / rate, NaN or Inf, out of range
  std::uint64_t out_of_range_blocks = 0;  // of those: a sample beyond input_range_uv
  std::uint64_t clipped = 0;
  std::vector<bool> flat;  // per channel, last 1 s window
};

class Gateway {
 public:
  explicit Gateway(GatewayConfig config);
  // Checks a block; emits complete frames through `emit`. Returns "" or why it was rejected.
  std::string push(const SourceBlock& block, const std::function<void(const Frame&)>& emit);
  const GatewayCounters& counters() const { return counters_; }
  const GatewayConfig& config() const { return cfg_; }

 private:
  GatewayConfig cfg_;
  GatewayCounters counters_;
  Frame pending_;
  std::uint64_t expected_index_ = 0;
  bool started_ = false;
  std::vector<double> flat_sum_sq_;
  std::uint64_t flat_count_ = 0;
};

}  // namespace rehab::gateway
