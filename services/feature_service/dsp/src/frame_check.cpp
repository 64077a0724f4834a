#include "rehab/dsp/frame_check.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace rehab::dsp {

const char* to_string(FrameError error) {
  switch (error) {
    case FrameError::kNone:
      return "ok";
    case FrameError::kNonFinite:
      return "non-finite sample (NaN or Inf)";
    case FrameError::kChannelMismatch:
      return "channel count mismatch";
    case FrameError::kSampleRateMismatch:
      return "sample rate mismatch";
    case FrameError::kOutOfRange:
      return "sample beyond the input range";
    case FrameError::kFilterDiverged:
      return "filter output beyond what the input range allows (state reset)";
  }
  return "unknown frame error";
}

std::string FrameStatus::message() const {
  std::string text = to_string(error);
  if (error == FrameError::kOutOfRange || error == FrameError::kFilterDiverged) {
    char numbers[96];
    std::snprintf(numbers, sizeof numbers, ": %.6g (bound ±%.6g)", value, limit);
    text += numbers;
  }
  if (error == FrameError::kNonFinite || error == FrameError::kOutOfRange ||
      error == FrameError::kFilterDiverged) {
    text += " at frame " + std::to_string(frame) + ", channel " + std::to_string(channel + 1);
  }
  return text;
}

FrameStatus check_finite(const double* x, std::size_t frames, int channels) noexcept {
  const std::size_t n = frames * static_cast<std::size_t>(channels);
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i])) {
      FrameStatus status;
      status.error = FrameError::kNonFinite;
      status.frame = i / static_cast<std::size_t>(channels);
      status.channel = static_cast<int>(i % static_cast<std::size_t>(channels));
      return status;
    }
  }
  return {};
}

FrameStatus check_bounded(const double* x, std::size_t frames, int channels,
                          double range) noexcept {
  if (!(range > 0.0)) return check_finite(x, frames, channels);
  const std::size_t n = frames * static_cast<std::size_t>(channels);
  for (std::size_t i = 0; i < n; ++i) {
    // One comparison covers both: NaN fails it, and so do ±Inf and finite values beyond the range.
    if (!(std::abs(x[i]) <= range)) {
      FrameStatus status;
      status.error = std::isfinite(x[i]) ? FrameError::kOutOfRange : FrameError::kNonFinite;
      status.frame = i / static_cast<std::size_t>(channels);
      status.channel = static_cast<int>(i % static_cast<std::size_t>(channels));
      status.value = x[i];
      status.limit = range;
      return status;
    }
  }
  return {};
}

FrameValidator::FrameValidator(int channels, double fs_hz) : channels_(channels), fs_hz_(fs_hz) {
  if (channels < 1 || channels > kMaxChannels) {
    throw std::invalid_argument("channels must be 1.." + std::to_string(kMaxChannels) + ", got " +
                                std::to_string(channels));
  }
  if (!(fs_hz > 0.0) || !std::isfinite(fs_hz)) {
    throw std::invalid_argument("sample rate must be a finite number > 0 Hz");
  }
}

FrameValidator::Result FrameValidator::check(std::uint64_t sequence, int declared_channels,
                                             double declared_fs_hz, const double* x,
                                             std::size_t samples) noexcept {
  Result result;
  ++frames_checked_;
  if (have_sequence_ && sequence > last_sequence_ + 1) {
    result.missing = sequence - last_sequence_ - 1;
    ++gaps_;
    missing_total_ += result.missing;
  }
  // A sequence going backwards (publisher restart) restarts the count instead of reporting a gap.
  have_sequence_ = true;
  last_sequence_ = sequence;

  if (declared_channels != channels_ || samples % static_cast<std::size_t>(channels_) != 0) {
    result.status.error = FrameError::kChannelMismatch;
  } else if (declared_fs_hz != fs_hz_) {
    result.status.error = FrameError::kSampleRateMismatch;
  } else {
    result.status = check_finite(x, samples / static_cast<std::size_t>(channels_), channels_);
  }
  if (!result.status.ok()) ++frames_rejected_;
  return result;
}

}  // namespace rehab::dsp
