#include "rehab/gateway/gateway.hpp"

#include <cmath>

namespace rehab::gateway {

GatewayConfig load_gateway_config(config::JsonObject root) {
  GatewayConfig c;
  c.source = root.choice("source", {"simulated"});
  c.channels = static_cast<int>(root.integer("channels", 1, 8));
  c.sample_rate_hz = root.number("sample_rate_hz", 200, 10000);
  c.frame_samples = static_cast<int>(root.integer("frame_samples", 1, 10000));
  c.flat_channel_uv = root.number("flat_channel_uv", 0, 1000);
  root.finish();
  return c;
}

Gateway::Gateway(GatewayConfig config) : cfg_(std::move(config)) {
  counters_.flat.assign(static_cast<std::size_t>(cfg_.channels), false);
  flat_sum_sq_.assign(static_cast<std::size_t>(cfg_.channels), 0.0);
  pending_.samples.reserve(static_cast<std::size_t>(cfg_.channels * cfg_.frame_samples));
}

std::string Gateway::push(const SourceBlock& b, const std::function<void(const Frame&)>& emit) {
  const auto reject = [&](const std::string& why) {
    ++counters_.rejected_blocks;
    return why;
  };
  if (b.channels != cfg_.channels) {
    return reject("block has " + std::to_string(b.channels) + " channels, configured " +
                  std::to_string(cfg_.channels));
  }
  if (std::abs(b.sample_rate_hz - cfg_.sample_rate_hz) > 1e-6 * cfg_.sample_rate_hz) {
    return reject("block sample rate " + std::to_string(b.sample_rate_hz) + " Hz, configured " +
                  std::to_string(cfg_.sample_rate_hz) + " Hz");
  }
  if (b.samples.size() % static_cast<std::size_t>(cfg_.channels) != 0) {
    return reject("block length not a multiple of the channel count");
  }
  for (std::size_t i = 0; i < b.samples.size(); ++i) {
    if (!std::isfinite(b.samples[i])) {
      return reject("non-finite sample at index " + std::to_string(b.first_index + i / static_cast<std::size_t>(cfg_.channels)) +
                    " channel " + std::to_string(i % static_cast<std::size_t>(cfg_.channels)));
    }
  }
  const std::size_t n = b.samples.size() / static_cast<std::size_t>(cfg_.channels);
  if (started_ && b.first_index != expected_index_) {
    if (b.first_index > expected_index_) {
      ++counters_.gaps;
      counters_.missing_samples += b.first_index - expected_index_;
    }
    // A frame never spans a gap: flush what we have as a short frame.
    if (!pending_.samples.empty()) {
      ++counters_.frames;
      emit(pending_);
      pending_.samples.clear();
      pending_.clipped = 0;
    }
  }
  started_ = true;
  expected_index_ = b.first_index + n;
  const double dt_ns = 1e9 / cfg_.sample_rate_hz;
  const std::size_t per_frame = static_cast<std::size_t>(cfg_.channels * cfg_.frame_samples);
  for (std::size_t s = 0; s < n; ++s) {
    if (pending_.samples.empty()) {
      pending_.first_index = b.first_index + s;
      pending_.timestamp_ns = b.timestamp_ns + static_cast<std::int64_t>(static_cast<double>(s) * dt_ns);
    }
    for (int c = 0; c < cfg_.channels; ++c) {
      const float v = b.samples[s * static_cast<std::size_t>(cfg_.channels) + static_cast<std::size_t>(c)];
      if (b.adc_limit > 0 && std::abs(v) >= b.adc_limit) {
        ++pending_.clipped;
        ++counters_.clipped;
      }
      flat_sum_sq_[static_cast<std::size_t>(c)] += static_cast<double>(v) * v;
      pending_.samples.push_back(v);
    }
    ++counters_.samples;
    if (++flat_count_ >= static_cast<std::uint64_t>(cfg_.sample_rate_hz)) {
      for (std::size_t c = 0; c < flat_sum_sq_.size(); ++c) {
        counters_.flat[c] = std::sqrt(flat_sum_sq_[c] / static_cast<double>(flat_count_)) < cfg_.flat_channel_uv;
        flat_sum_sq_[c] = 0;
      }
      flat_count_ = 0;
    }
    if (pending_.samples.size() == per_frame) {
      ++counters_.frames;
      emit(pending_);
      pending_.samples.clear();
      pending_.clipped = 0;
    }
  }
  return "";
}

}  // namespace rehab::gateway
