// Latency figures shared by `rehab bench latency` and `rehab report`: nearest-rank percentiles of
// one-way latencies, and the pairing of a command with the first status that reports it applied.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <unordered_map>
#include <vector>

namespace rehab::latency {

struct Percentiles {
  std::size_t count = 0;
  double p50 = 0, p99 = 0, p999 = 0, max = 0;  // µs
};

inline Percentiles percentiles(std::vector<std::int64_t> ns) {
  Percentiles s;
  s.count = ns.size();
  if (ns.empty()) return s;
  std::sort(ns.begin(), ns.end());
  const auto at = [&](double q) {  // nearest rank
    const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(ns.size())));
    return static_cast<double>(ns[std::min(ns.size() - 1, rank == 0 ? 0 : rank - 1)]) / 1000.0;
  };
  s.p50 = at(0.5);
  s.p99 = at(0.99);
  s.p999 = at(0.999);
  s.max = static_cast<double>(ns.back()) / 1000.0;
  return s;
}

inline nlohmann::json to_json(const Percentiles& s) {
  return {{"count", s.count},
          {"p50_us", s.p50},
          {"p99_us", s.p99},
          {"p99_9_us", s.p999},
          {"max_us", s.max}};
}

inline Percentiles from_json(const nlohmann::json& j) {
  Percentiles s;
  s.count = j.at("count").get<std::size_t>();
  if (s.count == 0) return s;
  s.p50 = j.at("p50_us").get<double>();
  s.p99 = j.at("p99_us").get<double>();
  s.p999 = j.at("p99_9_us").get<double>();
  s.max = j.at("max_us").get<double>();
  return s;
}

// The acquisition time of a frame's newest sample, from its first sample's (an EmgFrame's
// source_timestamp_ns), its samples per channel and its rate: where the EMG sample -> stimulation
// path starts. The frame cannot exist before its newest sample does, so the time from its first
// sample to its newest, (n - 1) / fs, is the frame size's (a signal-processing choice), not the
// path's.
inline std::int64_t newest_sample_ns(std::int64_t first_sample_ns,
                                     std::uint32_t samples_per_channel, double sample_rate_hz) {
  if (samples_per_channel <= 1 || !(sample_rate_hz > 0)) return first_sample_ns;
  return first_sample_ns +
         static_cast<std::int64_t>(
             std::llround(static_cast<double>(samples_per_channel - 1) * 1e9 / sample_rate_hz));
}

// A command (seq = its sequence_number) or a status (seq = its last_command_sequence), and when it
// was written.
struct Stamped {
  std::uint64_t seq = 0;
  std::int64_t t_ns = 0;
};

// For every command, the time to the first status reporting it applied.
inline std::vector<std::int64_t> command_to_status(const std::vector<Stamped>& commands,
                                                   const std::vector<Stamped>& statuses) {
  std::unordered_map<std::uint64_t, std::int64_t> first;
  for (const auto& s : statuses) first.emplace(s.seq, s.t_ns);
  std::vector<std::int64_t> out;
  for (const auto& c : commands) {
    const auto it = first.find(c.seq);
    if (it != first.end() && it->second >= c.t_ns) out.push_back(it->second - c.t_ns);
  }
  return out;
}

}  // namespace rehab::latency
