#include "rehab/dsp/trigger.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rehab::dsp {

void RestStatistics::add(double filtered_sample) noexcept {
  const double a = std::fabs(filtered_sample);
  ++count_;
  const double delta = a - mean_;
  mean_ += delta / static_cast<double>(count_);
  m2_ += delta * (a - mean_);
}

FrameStatus RestStatistics::add(const double* x, std::size_t frames, std::size_t stride,
                                std::size_t offset) noexcept {
  for (std::size_t i = 0; i < frames; ++i) {
    if (!std::isfinite(x[i * stride + offset])) {
      FrameStatus status;
      status.error = FrameError::kNonFinite;
      status.frame = i;
      status.channel = static_cast<int>(offset);
      return status;
    }
  }
  for (std::size_t i = 0; i < frames; ++i) add(x[i * stride + offset]);
  return {};
}

double RestStatistics::sd() const {
  return count_ < 2 ? 0.0 : std::sqrt(m2_ / static_cast<double>(count_));
}

double RestStatistics::threshold(double k) const {
  if (!std::isfinite(k) || k < 0.0) {
    throw std::invalid_argument("trigger: k must be a finite number >= 0, got " +
                                std::to_string(k));
  }
  if (count_ == 0) throw std::runtime_error("trigger: the rest segment holds no samples");
  return mean_ + k * sd();
}

void RestStatistics::reset() noexcept {
  count_ = 0;
  mean_ = 0.0;
  m2_ = 0.0;
}

TriggerDetector::TriggerDetector(const TriggerConfig& config)
    : fs_hz_(config.fs_hz),
      window_len_(0),
      need_(config.need),
      of_(config.of),
      rearm_windows_(1),
      channels_(config.channels),
      channel_(config.channel),
      threshold_(config.threshold),
      scale_(config.threshold_scale),
      max_window_mean_(config.max_window_mean) {
  if (!(fs_hz_ > 0.0) || !std::isfinite(fs_hz_)) {
    throw std::invalid_argument("trigger: sample rate must be a finite number > 0 Hz");
  }
  if (!(config.window_ms > 0.0) || !std::isfinite(config.window_ms)) {
    throw std::invalid_argument("trigger: window_ms must be a finite number > 0");
  }
  const double len = std::round(config.window_ms * fs_hz_ / 1000.0);
  if (len < 1.0) {
    throw std::invalid_argument("trigger: window of " + std::to_string(config.window_ms) +
                                " ms is shorter than one sample at " + std::to_string(fs_hz_) +
                                " Hz");
  }
  window_len_ = static_cast<std::size_t>(len);
  if (of_ < 1 || of_ > kMaxGroup) {
    throw std::invalid_argument("trigger: 'of' must be 1.." + std::to_string(kMaxGroup) + ", got " +
                                std::to_string(of_));
  }
  if (need_ < 1 || need_ > of_) {
    throw std::invalid_argument("trigger: 'need' must be 1..of (" + std::to_string(of_) +
                                "), got " + std::to_string(need_));
  }
  if (!(config.rearm_ms >= 0.0) || !std::isfinite(config.rearm_ms)) {
    throw std::invalid_argument("trigger: rearm_ms must be a finite number >= 0");
  }
  const double rearm_samples = config.rearm_ms * fs_hz_ / 1000.0;
  const double windows = std::ceil(rearm_samples / static_cast<double>(window_len_) - 1e-9);
  rearm_windows_ = windows < 1.0 ? 1 : static_cast<std::size_t>(windows);
  if (!(threshold_ > 0.0) || !std::isfinite(threshold_)) {
    throw std::invalid_argument("trigger: threshold must be a finite number > 0");
  }
  if (!(scale_ > 0.0) || !std::isfinite(scale_)) {
    throw std::invalid_argument("trigger: threshold_scale must be a finite number > 0");
  }
  if (!(max_window_mean_ >= 0.0) || !std::isfinite(max_window_mean_)) {
    throw std::invalid_argument("trigger: max_window_mean must be a finite number >= 0 (0: none)");
  }
  if (channels_ < 1 || channels_ > kMaxChannels || channel_ < 0 || channel_ >= channels_) {
    throw std::invalid_argument("trigger: channel " + std::to_string(channel_) +
                                " is not one of the " + std::to_string(channels_) + " channel(s)");
  }
}

bool TriggerDetector::start_blanking(std::uint64_t start_sample, double duration_ms) noexcept {
  if (!(duration_ms >= 0.0) || !std::isfinite(duration_ms)) return false;
  blank_begin_ = start_sample;
  blank_end_ = start_sample + static_cast<std::uint64_t>(std::ceil(duration_ms * fs_hz_ / 1000.0));
  return true;
}

bool TriggerDetector::hold_off(std::uint64_t start_sample, double duration_ms) noexcept {
  if (!(duration_ms >= 0.0) || !std::isfinite(duration_ms)) return false;
  const std::uint64_t end =
      start_sample + static_cast<std::uint64_t>(std::ceil(duration_ms * fs_hz_ / 1000.0));
  if (blank_begin_ < blank_end_ && blank_begin_ <= start_sample && start_sample < blank_end_) {
    blank_end_ = std::max(blank_end_, end);
  } else {
    blank_begin_ = start_sample;
    blank_end_ = end;
  }
  return true;
}

bool TriggerDetector::set_threshold_scale(double scale) noexcept {
  if (!(scale > 0.0) || !std::isfinite(scale)) return false;
  scale_ = scale;
  return true;
}

bool TriggerDetector::set_threshold(double threshold) noexcept {
  if (!(threshold > 0.0) || !std::isfinite(threshold)) return false;
  threshold_ = threshold;
  return true;
}

void TriggerDetector::reset() noexcept {
  seen_ = 0;
  window_sum_ = 0.0;
  in_window_ = 0;
  ring_head_ = 0;
  windows_done_ = 0;
  armed_ = true;
  false_run_ = 0;
  blank_begin_ = blank_end_ = 0;
}

bool TriggerDetector::add_sample(double x) noexcept {
  window_sum_ += std::fabs(x);
  ++in_window_;
  ++seen_;
  if (in_window_ < window_len_) return false;

  const std::uint64_t end = seen_;  // exclusive
  const std::uint64_t begin = end - window_len_;
  const double mean = window_sum_ / static_cast<double>(window_len_);
  window_sum_ = 0.0;
  in_window_ = 0;
  const bool blanked = blank_begin_ < blank_end_ && begin < blank_end_ && end > blank_begin_;
  const bool implausible = max_window_mean_ > 0.0 && !(mean <= max_window_mean_);
  if (implausible) ++implausible_windows_;
  const bool active = !blanked && !implausible && mean > threshold_ * scale_;

  active_[ring_head_] = active;
  window_start_[ring_head_] = begin;
  ring_head_ = (ring_head_ + 1) % of_;
  if (windows_done_ < of_) ++windows_done_;

  // The group: the last min(of, windows so far) windows, oldest first from ring_head_ backwards.
  int count = 0;
  std::uint64_t first_active = end;
  for (int k = windows_done_; k >= 1; --k) {
    const int idx = ((ring_head_ - k) % of_ + of_) % of_;
    if (active_[idx]) {
      if (count == 0) first_active = window_start_[idx];
      ++count;
    }
  }
  const bool condition = count >= need_;
  if (!armed_) {
    false_run_ = condition ? 0 : false_run_ + 1;
    if (false_run_ >= rearm_windows_) {
      armed_ = true;
      false_run_ = 0;
    }
    return false;
  }
  if (!condition) return false;
  armed_ = false;
  false_run_ = 0;
  last_event_.start_sample = first_active;
  last_event_.detected_sample = end - 1;
  last_event_.window_mean = mean;
  return true;
}

}  // namespace rehab::dsp
