// Streaming cascaded second-order sections over interleaved multi-channel frames, and the EMG
// filter chain (Butterworth band + mains rejection) of the feature service.
//
// Each section runs in transposed direct form II with the exact operation order of SciPy's
// sosfilt, state is kept per channel and section across calls, and samples are processed one frame
// at a time, so any split of a stream into frames gives bit-identical output. process() never
// allocates.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "rehab/dsp/butterworth.hpp"
#include "rehab/dsp/frame_check.hpp"

namespace rehab::dsp {

class SosFilter {
 public:
  // Throws std::invalid_argument for no sections or channels outside 1..kMaxChannels.
  SosFilter(std::vector<Biquad> sections, int channels);

  // Filters `frames` interleaved frames (x[i*channels + c]); `out` may alias `in`. A frame buffer
  // holding NaN/Inf is rejected whole (status names it) and neither state nor `out` is touched.
  FrameStatus process(const double* in, double* out, std::size_t frames) noexcept;

  // Zero state: the next sample is filtered as the first of a new stream (sosfilt with zi = 0).
  void reset() noexcept;

  // Steady state for a constant input equal to `frame` (one value per channel), as
  // sosfilt_zi(sos) * x[0] in SciPy: avoids the start-up transient of a DC offset (ADC mid-scale,
  // electrode potential) ringing through a high-pass. Non-finite values leave the state unchanged.
  FrameStatus prime(const double* frame) noexcept;

  int channels() const { return channels_; }
  const std::vector<Biquad>& sections() const { return sections_; }

 private:
  // parameters
  std::vector<Biquad> sections_;
  int channels_;
  // state: two delay values per section per channel, laid out [section][channel] so the inner
  // loop over channels is contiguous.
  std::vector<double> z1_;
  std::vector<double> z2_;
};

enum class MainsFilter { kNone, kNotch, kBandstop };

// What the feature service filters with: an optional Butterworth band (band-pass in practice),
// followed by an optional mains rejection, either the iirnotch biquad or a Butterworth band-stop
// around the mains frequency ([A] uses 2nd-order 48–52 Hz).
struct FilterChainConfig {
  double fs_hz = 0.0;
  int channels = 1;

  bool band_enabled = true;
  BandType band = BandType::kBandpass;
  int band_order = 4;
  double band_low_hz = 20.0;  // the only edge for low/high-pass
  double band_high_hz = 450.0;

  MainsFilter mains = MainsFilter::kNotch;
  double notch_hz = 50.0;  // 50 or 60 Hz by site; any 0 < f < fs/2 is accepted
  double notch_quality = kDefaultNotchQuality;
  int bandstop_order = 2;  // SciPy's N: 2N poles
  double bandstop_low_hz = 48.0;
  double bandstop_high_hz = 52.0;

  // > 0: the amplifier's input range (±, in the samples' unit). A frame holding a sample beyond it
  // is refused (kOutOfRange) before it touches the state, and the output is guarded: no input
  // within the range can drive a stable filter beyond input_range × its ℓ1 gain (the sum of
  // |impulse response|, computed at construction), so an output beyond that proves the state
  // corrupt; the chain then resets its state and returns kFilterDiverged. 0: no range, no guard.
  double input_range = 0.0;
};

// The ℓ1 norm of the impulse response of a cascade (its worst-case amplitude gain over all inputs,
// the BIBO gain), summed until the response has decayed below 1e-15 of the sum; +inf when it has
// not decayed within 10^7 samples (a filter at the edge of stability has no useful bound).
double l1_gain(const std::vector<Biquad>& sections);

// The sections of a chain, band first then mains (the order SciPy would cascade them in when the
// two sos arrays are concatenated). Throws std::invalid_argument naming the bad parameter, or when
// the config enables no filter at all.
std::vector<Biquad> design_chain(const FilterChainConfig& config);

class FilterChain {
 public:
  explicit FilterChain(const FilterChainConfig& config);

  // As SosFilter::process, with the input range and output guard of config.input_range. On
  // kFilterDiverged `out` holds the diverged values and the state has been reset to zero.
  FrameStatus process(const double* in, double* out, std::size_t frames) noexcept;
  void reset() noexcept { filter_.reset(); }
  // The bound of the output guard (input_range × l1_gain × 1.01); 0 without a range.
  double output_limit() const { return output_limit_; }
  std::uint64_t resets() const { return resets_; }
  FrameStatus prime(const double* frame) noexcept { return filter_.prime(frame); }

  const FilterChainConfig& config() const { return config_; }
  const std::vector<Biquad>& sections() const { return filter_.sections(); }
  int channels() const { return filter_.channels(); }

 private:
  FilterChainConfig config_;
  SosFilter filter_;
  double output_limit_ = 0.0;
  std::uint64_t resets_ = 0;
};

}  // namespace rehab::dsp
