#include "rehab/dsp/sos_filter.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace rehab::dsp {

SosFilter::SosFilter(std::vector<Biquad> sections, int channels)
    : sections_(std::move(sections)), channels_(channels) {
  if (sections_.empty()) throw std::invalid_argument("SosFilter needs at least one section");
  if (channels < 1 || channels > kMaxChannels) {
    throw std::invalid_argument("filter channels must be 1.." + std::to_string(kMaxChannels) +
                                ", got " + std::to_string(channels));
  }
  const std::size_t n = sections_.size() * static_cast<std::size_t>(channels_);
  z1_.assign(n, 0.0);
  z2_.assign(n, 0.0);
}

namespace {

// One section at a time over the whole buffer, with the channel count fixed at compile time so
// the channel loop vectorises and the state stays in registers. Per sample and section the
// operations are exactly those of scipy/signal/_sosfilt.pyx, in its order, so the result does not
// depend on the loop order (nor on how the stream is split into buffers).
template <std::size_t C>
void run_sections(const Biquad* sos, std::size_t sections, double* z1, double* z2, const double* in,
                  double* out, std::size_t frames) noexcept {
  for (std::size_t s = 0; s < sections; ++s) {
    const Biquad q = sos[s];
    double d1[C];
    double d2[C];
    for (std::size_t c = 0; c < C; ++c) {
      d1[c] = z1[s * C + c];
      d2[c] = z2[s * C + c];
    }
    // The first section reads the input, the others refine `out` in place; copying each frame
    // first makes `out` aliasing `in` harmless.
    const double* src = s == 0 ? in : out;
    for (std::size_t i = 0; i < frames; ++i) {
      double x[C];
      double y[C];
      for (std::size_t c = 0; c < C; ++c) x[c] = src[i * C + c];
      for (std::size_t c = 0; c < C; ++c) {
        y[c] = q.b0 * x[c] + d1[c];
        d1[c] = q.b1 * x[c] - q.a1 * y[c] + d2[c];
        d2[c] = q.b2 * x[c] - q.a2 * y[c];
      }
      for (std::size_t c = 0; c < C; ++c) out[i * C + c] = y[c];
    }
    for (std::size_t c = 0; c < C; ++c) {
      z1[s * C + c] = d1[c];
      z2[s * C + c] = d2[c];
    }
  }
}

}  // namespace

FrameStatus SosFilter::process(const double* in, double* out, std::size_t frames) noexcept {
  const FrameStatus status = check_finite(in, frames, channels_);
  if (!status.ok() || frames == 0) return status;
  const Biquad* sos = sections_.data();
  const std::size_t ns = sections_.size();
  double* z1 = z1_.data();
  double* z2 = z2_.data();
  switch (channels_) {
    case 1:
      run_sections<1>(sos, ns, z1, z2, in, out, frames);
      break;
    case 2:
      run_sections<2>(sos, ns, z1, z2, in, out, frames);
      break;
    case 3:
      run_sections<3>(sos, ns, z1, z2, in, out, frames);
      break;
    case 4:
      run_sections<4>(sos, ns, z1, z2, in, out, frames);
      break;
    case 5:
      run_sections<5>(sos, ns, z1, z2, in, out, frames);
      break;
    case 6:
      run_sections<6>(sos, ns, z1, z2, in, out, frames);
      break;
    case 7:
      run_sections<7>(sos, ns, z1, z2, in, out, frames);
      break;
    default:
      run_sections<8>(sos, ns, z1, z2, in, out, frames);
      break;
  }
  return status;
}

void SosFilter::reset() noexcept {
  for (double& v : z1_) v = 0.0;
  for (double& v : z2_) v = 0.0;
}

FrameStatus SosFilter::prime(const double* frame) noexcept {
  const FrameStatus status = check_finite(frame, 1, channels_);
  if (!status.ok()) return status;
  const std::size_t nc = static_cast<std::size_t>(channels_);
  for (std::size_t c = 0; c < nc; ++c) {
    double u = frame[c];
    for (std::size_t s = 0; s < sections_.size(); ++s) {
      const Biquad& q = sections_[s];
      // Constant input u forever: output is u times the section's DC gain, and the delays hold
      // what makes the next output equal to it again.
      const double y = u * (q.b0 + q.b1 + q.b2) / (1.0 + q.a1 + q.a2);
      z1_[s * nc + c] = y - q.b0 * u;
      z2_[s * nc + c] = q.b2 * u - q.a2 * y;
      u = y;
    }
  }
  return status;
}

std::vector<Biquad> design_chain(const FilterChainConfig& config) {
  std::vector<Biquad> sections;
  if (config.band_enabled) {
    sections = design_butterworth(config.band_order, config.band, config.band_low_hz,
                                  config.band_high_hz, config.fs_hz);
  }
  switch (config.mains) {
    case MainsFilter::kNone:
      break;
    case MainsFilter::kNotch:
      sections.push_back(design_notch(config.notch_hz, config.notch_quality, config.fs_hz));
      break;
    case MainsFilter::kBandstop: {
      const std::vector<Biquad> stop =
          design_butterworth(config.bandstop_order, BandType::kBandstop, config.bandstop_low_hz,
                             config.bandstop_high_hz, config.fs_hz);
      sections.insert(sections.end(), stop.begin(), stop.end());
      break;
    }
  }
  if (sections.empty()) {
    throw std::invalid_argument("filter chain: no filter enabled (neither band nor mains)");
  }
  return sections;
}

double l1_gain(const std::vector<Biquad>& sections) {
  SosFilter impulse(sections, 1);
  double x = 1.0;
  double y = 0.0;
  double sum = 0.0;
  double tail = 0.0;  // sum over the current block of kBlock samples
  constexpr std::size_t kBlock = 4096;
  constexpr std::size_t kMaxSamples = 10'000'000;
  for (std::size_t n = 0; n < kMaxSamples; ++n) {
    impulse.process(&x, &y, 1);
    x = 0.0;
    sum += std::fabs(y);
    tail += std::fabs(y);
    if ((n + 1) % kBlock == 0) {
      // A stable cascade decays geometrically: once a whole block adds less than 1e-15 of the
      // sum, the rest cannot add a measurable amount.
      if (tail <= 1e-15 * sum) return sum;
      tail = 0.0;
    }
  }
  return std::numeric_limits<double>::infinity();
}

FilterChain::FilterChain(const FilterChainConfig& config)
    : config_(config), filter_(design_chain(config), config.channels) {
  if (!(config.input_range >= 0.0) || !std::isfinite(config.input_range)) {
    throw std::invalid_argument("filter chain: input_range must be a finite number >= 0 (0: none)");
  }
  if (config.input_range > 0.0) {
    // 1 % above the exact bound leaves room for rounding in the sections; it is still far below
    // what a corrupt state (or a sample beyond the range that got in) produces.
    output_limit_ = config.input_range * l1_gain(filter_.sections()) * 1.01;
  }
}

FrameStatus FilterChain::process(const double* in, double* out, std::size_t frames) noexcept {
  if (config_.input_range > 0.0) {
    const FrameStatus range = check_bounded(in, frames, filter_.channels(), config_.input_range);
    if (!range.ok()) return range;
  }
  const FrameStatus status = filter_.process(in, out, frames);
  if (!status.ok() || !(output_limit_ > 0.0)) return status;
  FrameStatus guard = check_bounded(out, frames, filter_.channels(), output_limit_);
  if (guard.ok()) return status;
  filter_.reset();
  ++resets_;
  guard.error = FrameError::kFilterDiverged;
  guard.limit = output_limit_;
  return guard;
}

}  // namespace rehab::dsp
