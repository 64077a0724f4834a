#include "rehab/gateway/gateway.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace rehab::gateway {

namespace {

FileSourceConfig load_file_source(config::JsonObject o, const GatewayConfig& gw) {
  FileSourceConfig f;
  const auto path = o.string("path");
  if (path.empty()) o.fail("path", "must name the recording");
  f.path = config::resolve_relative(o.file(), path);
  if (o.has("columns")) {
    const auto cols = o.numbers("columns", 1, 8, 1, 1000);
    for (std::size_t i = 0; i < cols.size(); ++i) {
      if (cols[i] != std::floor(cols[i]))
        o.fail("columns", "entry " + std::to_string(i) + " is not a whole column number");
      f.columns.push_back(static_cast<int>(cols[i]));
    }
    if (static_cast<int>(f.columns.size()) != gw.channels) {
      o.fail("columns", std::to_string(f.columns.size()) + " column(s) chosen for " +
                            std::to_string(gw.channels) +
                            " channel(s); choose one column per channel");
    }
  }
  f.sample_rate_hz = o.number("sample_rate_hz", 200, 10000);
  if (std::abs(f.sample_rate_hz - gw.sample_rate_hz) > 1e-9 * gw.sample_rate_hz) {
    o.fail("sample_rate_hz", "the recording's rate " + std::to_string(f.sample_rate_hz) +
                                 " Hz differs from the gateway's sample_rate_hz " +
                                 std::to_string(gw.sample_rate_hz) + " Hz (no resampling)");
  }
  f.scale_uv = o.number("scale_uv", -1e9, 1e9);
  if (f.scale_uv == 0) o.fail("scale_uv", "must not be 0");
  f.offset = o.optional_number("offset", -1e12, 1e12).value_or(0.0);
  f.adc_limit_uv = o.optional_number("adc_limit_uv", 0, 1e12).value_or(0.0);
  f.block_samples =
      static_cast<int>(o.optional_integer("block_samples", 1, 10000).value_or(gw.frame_samples));
  f.at_end = o.choice("at_end", {"loop", "stop"}) == "loop" ? AtEnd::kLoop : AtEnd::kStop;
  o.finish();
  return f;
}

}  // namespace

GatewayConfig load_gateway_config(config::JsonObject root) {
  GatewayConfig c;
  c.source = root.choice("source", {"simulated", "file", "cyton"});
  c.channels = static_cast<int>(root.integer("channels", 1, 8));
  c.sample_rate_hz = root.number("sample_rate_hz", 200, 10000);
  c.frame_samples = static_cast<int>(root.integer("frame_samples", 1, 10000));
  c.flat_channel_uv = root.number("flat_channel_uv", 0, 1000);
  c.input_range_uv = root.number("input_range_uv", 10, 1e6);
  if (c.source == "file") {
    c.file = load_file_source(root.object("file"), c);
    // The recording's own clipping level cannot be above what the amplifier could deliver.
    if (c.file.adc_limit_uv > c.input_range_uv) {
      root.fail("input_range_uv", "below the file's adc_limit_uv " +
                                      std::to_string(c.file.adc_limit_uv) +
                                      ": its clipped samples would be refused");
    }
  } else if (root.has("file")) {
    root.fail("file", "only allowed with \"source\": \"file\"");
  }
  if (c.source == "cyton") {
    // OpenBCI: "the Cyton with USB Dongle cannot and will not stream data over 250SPS".
    if (c.sample_rate_hz != 250) {
      root.fail("sample_rate_hz", "the Cyton streams 250 Hz over its USB dongle, not " +
                                      std::to_string(c.sample_rate_hz) +
                                      " (faster needs its WiFi shield; see docs/devices.md)");
    }
    auto o = root.object("cyton");
    c.cyton.port = o.string("port");
    if (c.cyton.port.empty()) o.fail("port", "empty");
    c.cyton.gain = static_cast<int>(o.optional_integer("gain", 1, 24).value_or(24));
    if (c.cyton.gain != 1 && c.cyton.gain != 2 && c.cyton.gain != 4 && c.cyton.gain != 6 &&
        c.cyton.gain != 8 && c.cyton.gain != 12 && c.cyton.gain != 24) {
      o.fail("gain", "the board's gains are 1, 2, 4, 6, 8, 12 and 24");
    }
    c.cyton.block_samples =
        static_cast<int>(o.optional_integer("block_samples", 1, 250).value_or(c.frame_samples));
    o.finish();
  } else if (root.has("cyton")) {
    root.fail("cyton", "only allowed with \"source\": \"cyton\"");
  }
  root.finish();
  return c;
}

Gateway::Gateway(GatewayConfig config) : cfg_(std::move(config)) {
  if (!(cfg_.input_range_uv > 0) || !std::isfinite(cfg_.input_range_uv)) {
    throw std::invalid_argument(
        "gateway: input_range_uv (the amplifier's input range) must be a "
        "finite number > 0 µV");
  }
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
    const float v = b.samples[i];
    // NaN fails the comparison too; a finite 3e38 µV is as impossible as an infinite one.
    if (!(std::abs(v) <= cfg_.input_range_uv)) {
      const auto where =
          " at index " +
          std::to_string(b.first_index + i / static_cast<std::size_t>(cfg_.channels)) +
          " channel " + std::to_string(i % static_cast<std::size_t>(cfg_.channels));
      if (!std::isfinite(v)) return reject("non-finite sample" + where);
      ++counters_.out_of_range_blocks;
      char value[64];
      std::snprintf(value, sizeof value, "sample %.6g uV beyond the input range +-%.6g uV",
                    static_cast<double>(v), cfg_.input_range_uv);
      return reject(value + where);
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
      pending_.timestamp_ns =
          b.timestamp_ns + static_cast<std::int64_t>(static_cast<double>(s) * dt_ns);
    }
    for (int c = 0; c < cfg_.channels; ++c) {
      const float v =
          b.samples[s * static_cast<std::size_t>(cfg_.channels) + static_cast<std::size_t>(c)];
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
        counters_.flat[c] =
            std::sqrt(flat_sum_sq_[c] / static_cast<double>(flat_count_)) < cfg_.flat_channel_uv;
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
