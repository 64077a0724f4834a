// Validation of incoming sample frames, shared by the filters, features and trigger (which refuse
// bad frames) and by the gateway / feature node (which also track stream format and sequence).
//
// Policy: a frame holding any NaN or ±Inf, or (where the caller knows the amplifier's input range)
// a finite sample beyond that range, is rejected as a whole, before it touches any filter or
// window state, and the caller gets a FrameStatus naming the first bad sample. A finite 3e38 µV
// would otherwise pass and leave the filters ringing for seconds. Rejecting (rather
// than replacing values) keeps every published number traceable to real input, and guarantees that
// no NaN ever reaches the features: the caller decides whether to drop, hold or flag the gap.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace rehab::dsp {

enum class FrameError {
  kNone,
  kNonFinite,           // a NaN or ±Inf sample
  kChannelMismatch,     // sample count not a multiple of the channels, or wrong channel count
  kSampleRateMismatch,  // the stream's declared rate differs from the configured one
  kOutOfRange,          // a finite sample beyond the input range (check_bounded)
  kFilterDiverged,      // a filter output beyond what the input range allows (FilterChain guard)
};

const char* to_string(FrameError error);

struct FrameStatus {
  FrameError error = FrameError::kNone;
  std::size_t frame = 0;  // index of the offending frame inside the buffer (kNonFinite)
  int channel = 0;        // 0-based channel of the offending sample (kNonFinite, kOutOfRange, …)
  double value = 0.0;     // the offending value (kOutOfRange, kFilterDiverged)
  double limit = 0.0;     // the bound it broke (kOutOfRange, kFilterDiverged)

  bool ok() const { return error == FrameError::kNone; }
  // e.g. "non-finite sample (NaN or Inf) at frame 12, channel 3" (channel printed 1-based), or
  // "sample 3e+38 beyond the input range ±5000 at frame 0, channel 1".
  std::string message() const;
};

// First NaN/Inf in `frames` interleaved frames of `channels` samples (x[i*channels + c]).
FrameStatus check_finite(const double* x, std::size_t frames, int channels) noexcept;
// As check_finite, and also kOutOfRange for the first |x| > range (range > 0; 0 checks finiteness
// only).
FrameStatus check_bounded(const double* x, std::size_t frames, int channels, double range) noexcept;

// Per-stream checks for a node receiving frames with a declared format and a sequence number.
// Gaps are not an error of the frame (its samples are fine) but a health event: they are counted
// and reported through `missing` so the caller can flag them and reset windows if it wants to.
class FrameValidator {
 public:
  // Throws std::invalid_argument unless channels is 1..kMaxChannels and fs > 0.
  FrameValidator(int channels, double fs_hz);

  struct Result {
    FrameStatus status;
    std::uint64_t missing = 0;  // frames skipped since the previous sequence number (0: none)
  };

  // `samples` is the total number of values in the frame (frames × declared_channels).
  Result check(std::uint64_t sequence, int declared_channels, double declared_fs_hz,
               const double* x, std::size_t samples) noexcept;

  std::uint64_t frames_checked() const { return frames_checked_; }
  std::uint64_t frames_rejected() const { return frames_rejected_; }
  std::uint64_t gaps() const { return gaps_; }
  std::uint64_t missing_total() const { return missing_total_; }

 private:
  // parameters
  int channels_;
  double fs_hz_;
  // state
  bool have_sequence_ = false;
  std::uint64_t last_sequence_ = 0;
  std::uint64_t frames_checked_ = 0;
  std::uint64_t frames_rejected_ = 0;
  std::uint64_t gaps_ = 0;
  std::uint64_t missing_total_ = 0;
};

inline constexpr int kMaxChannels = 8;

}  // namespace rehab::dsp
