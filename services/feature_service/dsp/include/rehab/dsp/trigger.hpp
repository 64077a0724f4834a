// The EMG trigger of [A] 2.2 (SPEC §2), fed with FILTERED samples.
//
// Threshold: mean + k·SD of the RECTIFIED filtered samples |x| of a rest segment (k = 2 "SDx2" or
// 3 "SDx3"), as [A] describes: the statistics are over individual rectified samples, not over
// window means, and SD is the population standard deviation (divide by n; over a 3 s rest at 1 kHz
// the difference to n − 1 is below 0.02 %).
//
// Detection: the mean of |x| is computed over consecutive non-overlapping windows (default 50 ms),
// aligned to the first sample fed. A window is "active" when its mean exceeds
// threshold × threshold_scale. The detector fires when at least `need` of the last `of` windows
// are active (default 2 of 3). The event carries the start (sample index) of the first ACTIVE
// window of that group — the earliest evidence of the contraction, which is what the coordinator
// needs as the trigger time; a leading inactive window of the group says nothing about the onset.
//
// Re-arming: after firing, the detector stays quiet until the condition ("need of of") has been
// false for rearm_ms, counted in whole windows (at least one).
//
// Blanking: start_blanking(s, d) suppresses firing for samples [s, s + d). Every window that
// overlaps the interval counts as inactive, so after blanking `need` fresh windows are required —
// the limb drop at a repetition start ([A] §4) cannot fire the trigger the moment blanking ends.
//
// Plausibility: a window whose mean |x| exceeds max_window_mean (when > 0; the feature service
// sets the amplifier's input range) is not muscle activity but filter ringing or corrupt input: it
// counts as inactive, like a blanked one, and is counted in implausible_windows().
//
// The threshold scale (the therapist's online adjustment, e.g. 0.8 for "−20 %") can be changed at
// any time and applies from the next window.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>

#include "rehab/dsp/frame_check.hpp"

namespace rehab::dsp {

// Streaming mean and SD of |x| over a rest segment (Welford's update, numerically stable).
class RestStatistics {
 public:
  void add(double filtered_sample) noexcept;
  // All samples x[i*stride + offset], i < frames; rejects the buffer on NaN/Inf.
  FrameStatus add(const double* x, std::size_t frames, std::size_t stride = 1,
                  std::size_t offset = 0) noexcept;
  std::uint64_t count() const { return count_; }
  double mean() const { return mean_; }
  double sd() const;  // population SD; 0 for fewer than 2 samples
  // mean + k·SD. Throws std::invalid_argument for k not finite or < 0, std::runtime_error for an
  // empty segment.
  double threshold(double k) const;
  void reset() noexcept;

 private:
  std::uint64_t count_ = 0;
  double mean_ = 0.0;
  double m2_ = 0.0;
};

struct TriggerConfig {
  double fs_hz = 0.0;
  double threshold = 0.0;  // mean + k·SD of the rest (RestStatistics::threshold), > 0
  double window_ms = 50.0;
  int need = 2;
  int of = 3;
  double rearm_ms = 500.0;
  double threshold_scale = 1.0;
  int channels = 1;              // frames fed are interleaved with this many channels…
  int channel = 0;               // …and the detector watches this one (0-based)
  double max_window_mean = 0.0;  // > 0: windows with a larger mean |x| never count as active
};

struct TriggerEvent {
  std::uint64_t start_sample = 0;     // first sample of the first active window of the group
  std::uint64_t detected_sample = 0;  // last sample of the window that completed the group
  double window_mean = 0.0;           // mean |x| of the completing window
};

class TriggerDetector {
 public:
  // Throws std::invalid_argument naming the bad field (window shorter than one sample, need not in
  // 1..of, of not in 1..kMaxGroup, threshold or scale not > 0, channel out of range).
  explicit TriggerDetector(const TriggerConfig& config);

  static constexpr int kMaxGroup = 64;

  // Consumes `frames` interleaved frames; calls on_trigger(const TriggerEvent&) for each trigger.
  // A buffer holding NaN/Inf (in any channel) is rejected whole. Never allocates.
  template <typename OnTrigger>
  FrameStatus push(const double* x, std::size_t frames, OnTrigger&& on_trigger) {
    const FrameStatus status = check_finite(x, frames, channels_);
    if (!status.ok()) return status;
    const std::size_t nc = static_cast<std::size_t>(channels_);
    for (std::size_t i = 0; i < frames; ++i) {
      if (add_sample(x[i * nc + static_cast<std::size_t>(channel_)])) on_trigger(last_event_);
    }
    return status;
  }

  // Suppress firing for stream samples [start_sample, start_sample + duration_ms·fs/1000).
  // Replaces any previous interval. Returns false (and changes nothing) for a negative or
  // non-finite duration.
  bool start_blanking(std::uint64_t start_sample, double duration_ms) noexcept;
  // As start_blanking, but an interval in force at start_sample is only ever lengthened (a
  // repetition's blanking is not cut short by a later, shorter hold-off).
  bool hold_off(std::uint64_t start_sample, double duration_ms) noexcept;
  // Returns false (and keeps the old value) unless scale is finite and > 0.
  bool set_threshold_scale(double scale) noexcept;
  bool set_threshold(double threshold) noexcept;

  double threshold() const { return threshold_; }
  double threshold_scale() const { return scale_; }
  std::size_t window_samples() const { return window_len_; }
  std::uint64_t samples_seen() const { return seen_; }
  bool armed() const { return armed_; }
  std::uint64_t implausible_windows() const { return implausible_windows_; }
  void reset() noexcept;  // back to the first sample of a new stream, armed, no blanking

 private:
  bool add_sample(double x) noexcept;  // true when a trigger fired

  // parameters
  double fs_hz_;
  std::size_t window_len_;
  int need_;
  int of_;
  std::size_t rearm_windows_;
  int channels_;
  int channel_;
  double threshold_;
  double scale_;
  double max_window_mean_;
  // state
  std::uint64_t seen_ = 0;
  double window_sum_ = 0.0;
  std::size_t in_window_ = 0;
  // the last `of` windows as a ring: active flag and first sample
  bool active_[kMaxGroup] = {};
  std::uint64_t window_start_[kMaxGroup] = {};
  int ring_head_ = 0;
  int windows_done_ = 0;
  bool armed_ = true;
  std::size_t false_run_ = 0;
  std::uint64_t blank_begin_ = 0;
  std::uint64_t blank_end_ = 0;  // exclusive; begin == end means no blanking
  std::uint64_t implausible_windows_ = 0;
  // outputs
  TriggerEvent last_event_;
};

}  // namespace rehab::dsp
