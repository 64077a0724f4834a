// Sensor gateway logic: takes blocks of samples from an EmgSource, checks them (NaN/Inf, channel
// count, sample rate, index gaps, clipping, flat channels) and cuts them into frames of the
// configured length. Pure; the node adapts it to DDS.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"

namespace rehab::gateway {

struct GatewayConfig {
  std::string source;              // "simulated"
  int channels = 0;                // 1..8
  double sample_rate_hz = 0;       // 200..10000
  int frame_samples = 0;           // samples per channel per published frame
  double flat_channel_uv = 0;      // a channel whose RMS over 1 s is below this is flagged flat
};
GatewayConfig load_gateway_config(config::JsonObject root);

// One block from a source.
struct SourceBlock {
  std::int64_t timestamp_ns = 0;   // acquisition time of the first sample
  std::uint64_t first_index = 0;
  double sample_rate_hz = 0;
  int channels = 0;
  std::vector<float> samples;      // interleaved sample-major
  float adc_limit = 0;             // |x| >= limit counts as clipped (0: unknown)
};

// An EMG source: the simulated amplifier, a recorded file, or a device.
class EmgSource {
 public:
  virtual ~EmgSource() = default;
  // Waits up to timeout for the next block; false on timeout.
  virtual bool next(SourceBlock& out, std::chrono::milliseconds timeout) = 0;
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
  std::uint64_t gaps = 0;              // blocks whose first index skipped ahead
  std::uint64_t missing_samples = 0;   // samples lost in those gaps
  std::uint64_t rejected_blocks = 0;   // wrong channel count / rate, NaN or Inf
  std::uint64_t clipped = 0;
  std::vector<bool> flat;              // per channel, last 1 s window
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
