// Time-domain EMG features per channel over sliding windows (N samples, hop H).
//
// Definitions (x = samples of one channel in the window, N = window length):
//   rms    sqrt(Σx² / N)
//   mav    Σ|x| / N
//   iemg   Σ|x|                        (LibEMG/MATLAB "IAV")
//   ssi    Σx²
//   var    Σx² / (N−1)                 the EMG convention of Phinyomark et al. 2012 and LibEMG: the
//                                      mean is taken as zero (band-passed EMG has no DC), so no
//                                      window mean is subtracted. It is not the sample variance
//                                      of a signal with an offset; filter first.
//   wl     Σ_{i=1}^{N−1} |x_i − x_{i−1}|   (differences inside the window only)
//   vorder (Σ|x|^v / N)^(1/v)          v configurable (FeatureParams::v_order)
//   log    exp(Σ log|x| / N)           the standard log detector; guard: |x| is floored at
//                                      FeatureParams::log_floor (> 0) so one zero sample does not
//                                      drive the whole window to exp(−inf) = 0
//   log1p  exp(Σ log(|x| + 1) / N)     LibEMG's "LD"; no guard needed. Computed as log(1 + |x|),
//                                      not log1p: the result is exp of a mean of terms ≥ 0, so
//                                      only their absolute error (≤ 1 ulp of 1 + |x|) matters,
//                                      and glibc's log is 4× faster than its log1p.
//
// Where the printed formulas of [O] eq. 1–4 differ (SPEC §2): [O] prints SSI as Σ|x| — that is
// IEMG, published here under its own name, and SSI is the standard Σx²; [O]'s v-order is the
// v = 2 case of the general form above; [O]'s LOG is implemented as the standard one with the
// zero guard, and the "+1" variant that LibEMG calls LD is a separate feature (log1p).
//
// Streaming: samples are summed once into blocks of gcd(N, H) samples, aligned to the stream, and
// each window adds up the N / gcd blocks it spans. So every sample pays for its log/pow once
// however many windows overlap it; nothing is ever subtracted (no running-sum drift over a long
// session); and results are bit-identical however the stream is split into frames. They equal
// compute_features() on the same samples to rounding (the summation is grouped by block).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rehab/dsp/frame_check.hpp"

namespace rehab::dsp {

enum class Feature { kRms, kMav, kIemg, kSsi, kVar, kWl, kVOrder, kLog, kLog1p };

// "rms", "mav", "iemg", "ssi", "var", "wl", "vorder", "log", "log1p".
const char* to_string(Feature feature);
std::optional<Feature> parse_feature(std::string_view name);
// Comma-separated names; throws std::invalid_argument naming the unknown or repeated item.
std::vector<Feature> parse_feature_list(std::string_view list);
std::vector<Feature> all_features();

struct FeatureParams {
  double v_order = 2.0;      // > 0
  double log_floor = 1e-12;  // > 0, in signal units
};

// Throws std::invalid_argument unless v_order and log_floor are finite and > 0.
void validate(const FeatureParams& params);

// Features of one window x[0], x[stride], … x[(n−1)·stride] into out[0..features.size()).
// n ≥ 2 (VAR divides by n − 1); never allocates.
void compute_features(const double* x, std::size_t n, std::size_t stride,
                      const std::vector<Feature>& features, const FeatureParams& params,
                      double* out) noexcept;

struct FeatureExtractorConfig {
  int channels = 1;
  std::size_t window = 0;  // N samples, ≥ 2
  std::size_t hop = 0;     // H samples, ≥ 1 (H > N leaves gaps between windows)
  std::vector<Feature> features;
  FeatureParams params;
};

// One finished window. values() is laid out [feature][channel] in the configured feature order.
struct FeatureWindow {
  std::uint64_t start_sample = 0;  // stream index of the window's first sample
  int channels = 0;
  const std::vector<Feature>* features = nullptr;
  const double* values = nullptr;

  double value(std::size_t feature_index, int channel) const {
    return values[feature_index * static_cast<std::size_t>(channels) +
                  static_cast<std::size_t>(channel)];
  }
};

class FeatureExtractor {
 public:
  // Throws std::invalid_argument naming the bad field.
  explicit FeatureExtractor(FeatureExtractorConfig config);

  // Consumes `frames` interleaved frames and calls on_window(const FeatureWindow&) for every window
  // that completes, in order (windows start at 0, H, 2H, … of the stream). A buffer holding
  // NaN/Inf is rejected whole before any sample is consumed. Never allocates.
  template <typename OnWindow>
  FrameStatus push(const double* x, std::size_t frames, OnWindow&& on_window) {
    const FrameStatus status = check_finite(x, frames, config_.channels);
    if (!status.ok()) return status;
    const std::size_t nc = static_cast<std::size_t>(config_.channels);
    for (std::size_t i = 0; i < frames; ++i) {
      if (add_frame(x + i * nc)) on_window(window_);
    }
    return status;
  }

  void reset() noexcept;

  const FeatureExtractorConfig& config() const { return config_; }
  std::uint64_t samples_seen() const { return seen_; }
  std::size_t values_per_window() const { return values_.size(); }

 private:
  bool add_frame(const double* frame) noexcept;  // true when a window just completed

  // Sums of one block of samples; a window is the sum of the blocks it spans.
  struct BlockSums {
    double sq = 0.0, abs = 0.0, wl_inner = 0.0, lead = 0.0, vpow = 0.0, log = 0.0, log1p = 0.0;
  };

  // parameters
  FeatureExtractorConfig config_;
  std::size_t block_len_ = 1;          // gcd(window, hop): every window starts and ends on one
  std::size_t blocks_per_window_ = 1;  // window / block_len_
  bool need_sq_ = false, need_abs_ = false, need_wl_ = false, need_vpow_ = false, need_log_ = false,
       need_log1p_ = false;
  // state
  std::vector<BlockSums> blocks_;   // ring of the last blocks_per_window_ blocks, [slot][channel]
  std::vector<BlockSums> current_;  // the block being filled, per channel
  std::vector<double> previous_;    // last sample per channel (for WL across block edges)
  std::size_t slot_ = 0;
  std::size_t in_block_ = 0;
  std::uint64_t seen_ = 0;
  // outputs
  std::vector<double> values_;
  FeatureWindow window_;
};

}  // namespace rehab::dsp
