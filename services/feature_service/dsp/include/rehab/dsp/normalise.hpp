// Normalisation of features to 0–10 ([O] eq. 6, SPEC §2) from ranges calibrated in the session,
// and the calibrator that learns those ranges from a calibration segment.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "rehab/dsp/features.hpp"

namespace rehab::dsp {

struct FeatureRange {
  double min = 0.0;
  double max = 0.0;
};

// 10·(y − min)/(max − min), clipped to [0, 10]. Requires min < max (Normaliser checks it).
inline double normalise_0_10(double y, const FeatureRange& range) noexcept {
  const double scaled = 10.0 * (y - range.min) / (range.max - range.min);
  return scaled < 0.0 ? 0.0 : (scaled > 10.0 ? 10.0 : scaled);
}

// Maps every value of a FeatureWindow ([feature][channel] layout) to 0–10.
class Normaliser {
 public:
  // `ranges` in the same [feature][channel] layout. Throws std::invalid_argument naming the
  // feature and channel of a range that is not finite or has min ≥ max.
  Normaliser(std::vector<Feature> features, int channels, std::vector<FeatureRange> ranges);

  // out[i] = normalise_0_10(values[i], range i) for all features × channels. Never allocates.
  void apply(const double* values, double* out) const noexcept;

  const FeatureRange& range(std::size_t feature_index, int channel) const {
    return ranges_[feature_index * static_cast<std::size_t>(channels_) +
                   static_cast<std::size_t>(channel)];
  }
  const std::vector<Feature>& features() const { return features_; }
  int channels() const { return channels_; }

 private:
  std::vector<Feature> features_;
  int channels_;
  std::vector<FeatureRange> ranges_;
};

// Learns [min, max] of each feature and channel over the windows of a calibration segment (for
// instance rest followed by a maximal contraction), so eq. 6 maps that segment onto 0–10.
class Calibrator {
 public:
  Calibrator(std::vector<Feature> features, int channels);

  void observe(const FeatureWindow& window) noexcept;
  std::size_t windows() const { return windows_; }
  void reset() noexcept;

  // The ranges seen so far. Throws std::runtime_error when no window was observed, or naming the
  // feature and channel whose values never varied (flat or disconnected electrode).
  std::vector<FeatureRange> ranges() const;
  Normaliser make_normaliser() const;

 private:
  std::vector<Feature> features_;
  int channels_;
  std::vector<FeatureRange> ranges_;
  std::size_t windows_ = 0;
};

}  // namespace rehab::dsp
