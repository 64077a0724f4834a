#include "rehab/dsp/normalise.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace rehab::dsp {
namespace {

std::string where(const std::vector<Feature>& features, int channels, std::size_t i) {
  const std::size_t nc = static_cast<std::size_t>(channels);
  return std::string(to_string(features[i / nc])) + " channel " + std::to_string(i % nc + 1);
}

}  // namespace

Normaliser::Normaliser(std::vector<Feature> features, int channels,
                       std::vector<FeatureRange> ranges)
    : features_(std::move(features)), channels_(channels), ranges_(std::move(ranges)) {
  if (channels_ < 1 || channels_ > kMaxChannels) {
    throw std::invalid_argument("normaliser: channels must be 1.." + std::to_string(kMaxChannels));
  }
  const std::size_t expected = features_.size() * static_cast<std::size_t>(channels_);
  if (ranges_.size() != expected) {
    throw std::invalid_argument("normaliser: expected " + std::to_string(expected) +
                                " ranges (features × channels), got " +
                                std::to_string(ranges_.size()));
  }
  for (std::size_t i = 0; i < ranges_.size(); ++i) {
    const FeatureRange& r = ranges_[i];
    if (!std::isfinite(r.min) || !std::isfinite(r.max) || !(r.min < r.max)) {
      throw std::invalid_argument("normaliser: range of " + where(features_, channels_, i) +
                                  " must be finite with min < max, got [" + std::to_string(r.min) +
                                  ", " + std::to_string(r.max) + "]");
    }
  }
}

void Normaliser::apply(const double* values, double* out) const noexcept {
  for (std::size_t i = 0; i < ranges_.size(); ++i) out[i] = normalise_0_10(values[i], ranges_[i]);
}

Calibrator::Calibrator(std::vector<Feature> features, int channels)
    : features_(std::move(features)), channels_(channels) {
  if (channels_ < 1 || channels_ > kMaxChannels) {
    throw std::invalid_argument("calibrator: channels must be 1.." + std::to_string(kMaxChannels));
  }
  if (features_.empty()) throw std::invalid_argument("calibrator: no feature selected");
  ranges_.resize(features_.size() * static_cast<std::size_t>(channels_));
}

void Calibrator::observe(const FeatureWindow& window) noexcept {
  for (std::size_t i = 0; i < ranges_.size(); ++i) {
    const double v = window.values[i];
    if (windows_ == 0 || v < ranges_[i].min) ranges_[i].min = v;
    if (windows_ == 0 || v > ranges_[i].max) ranges_[i].max = v;
  }
  ++windows_;
}

void Calibrator::reset() noexcept { windows_ = 0; }

std::vector<FeatureRange> Calibrator::ranges() const {
  if (windows_ == 0) throw std::runtime_error("calibration: no feature window observed");
  for (std::size_t i = 0; i < ranges_.size(); ++i) {
    if (!(ranges_[i].min < ranges_[i].max)) {
      throw std::runtime_error("calibration: " + where(features_, channels_, i) +
                               " did not vary over " + std::to_string(windows_) +
                               " window(s) (flat or disconnected channel?)");
    }
  }
  return ranges_;
}

Normaliser Calibrator::make_normaliser() const {
  return Normaliser(features_, channels_, ranges());
}

}  // namespace rehab::dsp
