// Features against LibEMG's MATLAB values on real Myo EMG, definitions on hand-computed windows,
// streaming equality, normalisation and calibration.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "dsp_test_util.hpp"
#include "rehab/dsp/features.hpp"
#include "rehab/dsp/normalise.hpp"

namespace {

using rehab::dsp::Feature;
using rehab::dsp::FeatureExtractor;
using rehab::dsp::FeatureExtractorConfig;
using rehab::dsp::FeatureWindow;

struct Window {
  std::uint64_t start;
  std::vector<double> values;
};

std::vector<Window> run(FeatureExtractor& fx, const std::vector<double>& x, std::size_t frames,
                        std::size_t frame_size) {
  std::vector<Window> out;
  const std::size_t nc = static_cast<std::size_t>(fx.config().channels);
  for (std::size_t i = 0; i < frames; i += frame_size) {
    const std::size_t n = std::min(frame_size, frames - i);
    const auto status = fx.push(&x[i * nc], n, [&](const FeatureWindow& w) {
      out.push_back(
          {w.start_sample, std::vector<double>(w.values, w.values + fx.values_per_window())});
    });
    EXPECT_TRUE(status.ok());
  }
  return out;
}

class DspFeaturesMatlab : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto rows = dsp_test::read_csv(dsp_test::data_dir() + "/libemg_emg_data_myo.csv");
    ASSERT_EQ(rows.size(), 500u);
    for (const auto& r : rows) {
      ASSERT_EQ(r.size(), 8u);
      x_.insert(x_.end(), r.begin(), r.end());
    }
    FeatureExtractorConfig cfg;
    cfg.channels = 8;
    cfg.window = 200;
    cfg.hop = 25;
    cfg.features = {Feature::kRms, Feature::kMav,   Feature::kIemg,
                    Feature::kWl,  Feature::kLog1p, Feature::kVar};
    FeatureExtractor fx(cfg);
    windows_ = run(fx, x_, 500, 500);
  }

  // Feature index k of `windows_` against reference/libemg_matlab_NAME.csv.
  double worst_relative(std::size_t k, const std::string& name, double scale = 1.0) {
    const auto ref =
        dsp_test::read_csv(dsp_test::data_dir() + "/reference/libemg_matlab_" + name + ".csv");
    EXPECT_EQ(ref.size(), windows_.size());
    double worst = 0.0;
    for (std::size_t w = 0; w < ref.size() && w < windows_.size(); ++w) {
      EXPECT_EQ(ref[w].size(), 8u);
      for (std::size_t c = 0; c < 8; ++c) {
        const double mine = windows_[w].values[k * 8 + c] * scale;
        worst = std::max(worst, std::fabs(mine - ref[w][c]) / std::fabs(ref[w][c]));
      }
    }
    return worst;
  }

  std::vector<double> x_;
  std::vector<Window> windows_;
};

TEST_F(DspFeaturesMatlab, WindowsStartEvery25Samples) {
  ASSERT_EQ(windows_.size(), 13u);
  for (std::size_t w = 0; w < windows_.size(); ++w) EXPECT_EQ(windows_[w].start, 25u * w);
}

// The reference is printed with 5 significant digits (≤ 5e-5 relative rounding): 1e-4 is tight.
TEST_F(DspFeaturesMatlab, RmsMavIavWlLdMatchWithinRelative1e4) {
  EXPECT_LE(worst_relative(0, "RMS"), 1e-4);
  EXPECT_LE(worst_relative(1, "MAV"), 1e-4);
  EXPECT_LE(worst_relative(2, "IAV"), 1e-4);
  EXPECT_LE(worst_relative(3, "WL"), 1e-4);
  EXPECT_LE(worst_relative(4, "LD"), 1e-4);
}

// VAR is Σx²/(N−1) here (the documented definition). The MATLAB file agrees only to ~5e-3: its
// values are Σx²/N, i.e. ours × (N−1)/N to 1e-4. We assert both, so a change of either the
// definition or the data shows up: direct within (N/(N−1) − 1) + rounding = 5.03e-3 + 1e-4.
TEST_F(DspFeaturesMatlab, VarMatchesToTheDocumentedNormalisation) {
  const double direct = worst_relative(5, "VAR");
  EXPECT_LE(direct, 200.0 / 199.0 - 1.0 + 1e-4);
  EXPECT_GT(direct, 4e-3);  // the N vs N−1 difference is real, not rounding
  EXPECT_LE(worst_relative(5, "VAR", 199.0 / 200.0), 1e-4);
}

TEST(DspFeatures, DefinitionsOnAHandComputedWindow) {
  const std::vector<double> x = {3.0, -4.0, 0.0, 1.0};
  const std::vector<Feature> all = rehab::dsp::all_features();
  rehab::dsp::FeatureParams p;
  p.v_order = 3.0;
  std::vector<double> out(all.size());
  rehab::dsp::compute_features(x.data(), x.size(), 1, all, p, out.data());
  std::map<Feature, double> v;
  for (std::size_t i = 0; i < all.size(); ++i) v[all[i]] = out[i];
  EXPECT_DOUBLE_EQ(v[Feature::kRms], std::sqrt(26.0 / 4.0));
  EXPECT_DOUBLE_EQ(v[Feature::kMav], 2.0);
  EXPECT_DOUBLE_EQ(v[Feature::kIemg], 8.0);
  EXPECT_DOUBLE_EQ(v[Feature::kSsi], 26.0);
  EXPECT_DOUBLE_EQ(v[Feature::kVar], 26.0 / 3.0);
  EXPECT_DOUBLE_EQ(v[Feature::kWl], 7.0 + 4.0 + 1.0);
  EXPECT_NEAR(v[Feature::kVOrder], std::cbrt((27.0 + 64.0 + 0.0 + 1.0) / 4.0), 1e-12);
  // The zero sample is floored at log_floor, not allowed to give exp(-inf) = 0.
  EXPECT_NEAR(v[Feature::kLog],
              std::exp((std::log(3.0) + std::log(4.0) + std::log(1e-12) + 0.0) / 4.0), 1e-15);
  EXPECT_GT(v[Feature::kLog], 0.0);
  EXPECT_NEAR(v[Feature::kLog1p],
              std::exp((std::log(4.0) + std::log(5.0) + 0.0 + std::log(2.0)) / 4), 1e-12);
}

TEST(DspFeatures, StridedInputAndVOrderTwoIsRms) {
  const std::vector<double> interleaved = {1.0, 100.0, -2.0, 100.0, 2.0, 100.0, 4.0, 100.0};
  const std::vector<Feature> f = {Feature::kRms, Feature::kVOrder, Feature::kWl};
  double out[3];
  rehab::dsp::compute_features(interleaved.data(), 4, 2, f, {}, out);
  EXPECT_DOUBLE_EQ(out[0], std::sqrt(25.0 / 4.0));
  EXPECT_DOUBLE_EQ(out[1], out[0]);
  EXPECT_DOUBLE_EQ(out[2], 3.0 + 4.0 + 2.0);
}

TEST(DspFeaturesStreaming, FrameSizesGiveIdenticalWindows) {
  FeatureExtractorConfig cfg;
  cfg.channels = 3;
  cfg.window = 50;
  cfg.hop = 13;
  cfg.features = rehab::dsp::all_features();
  cfg.params.v_order = 1.5;
  const std::size_t frames = 1000;
  std::vector<double> x(frames * 3);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(0.37 * i) * (1.0 + 0.01 * i);
  FeatureExtractor whole(cfg);
  const auto ref = run(whole, x, frames, frames);
  ASSERT_EQ(ref.size(), (frames - 50) / 13 + 1);
  // The streaming extractor (block sums) equals the one-shot computation.
  for (const Window& w : ref) {
    for (std::size_t c = 0; c < 3; ++c) {
      std::vector<double> direct(cfg.features.size());
      rehab::dsp::compute_features(&x[w.start * 3 + c], 50, 3, cfg.features, cfg.params,
                                   direct.data());
      for (std::size_t k = 0; k < direct.size(); ++k) {
        // Equal to rounding: the extractor groups its sums by block.
        ASSERT_NEAR(w.values[k * 3 + c], direct[k], 1e-12 * std::fabs(direct[k]))
            << "window " << w.start << " feature " << k;
      }
    }
  }
  for (std::size_t size : {std::size_t{1}, std::size_t{7}, std::size_t{64}}) {
    SCOPED_TRACE("frame size " + std::to_string(size));
    FeatureExtractor fx(cfg);
    const auto got = run(fx, x, frames, size);
    ASSERT_EQ(got.size(), ref.size());
    for (std::size_t w = 0; w < got.size(); ++w) {
      EXPECT_EQ(got[w].start, ref[w].start);
      EXPECT_EQ(got[w].values, ref[w].values);  // bit-identical
    }
  }
}

TEST(DspFeaturesStreaming, HopLongerThanWindowAndReset) {
  FeatureExtractorConfig cfg;
  cfg.window = 4;
  cfg.hop = 10;
  cfg.features = {Feature::kIemg};
  FeatureExtractor fx(cfg);
  std::vector<double> x(35);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<double>(i);
  auto w = run(fx, x, x.size(), 3);
  ASSERT_EQ(w.size(), 4u);  // starts 0, 10, 20, 30
  EXPECT_EQ(w[1].start, 10u);
  EXPECT_DOUBLE_EQ(w[1].values[0], 10.0 + 11.0 + 12.0 + 13.0);
  fx.reset();
  EXPECT_EQ(fx.samples_seen(), 0u);
  w = run(fx, x, 4, 4);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].start, 0u);
}

TEST(DspFeaturesValidation, NanFrameNeverReachesFeatures) {
  FeatureExtractorConfig cfg;
  cfg.channels = 2;
  cfg.window = 4;
  cfg.hop = 2;
  cfg.features = rehab::dsp::all_features();
  FeatureExtractor fx(cfg);
  std::vector<double> good = {1, 2, 3, 4, 5, 6, 7, 8};
  std::vector<double> bad = {1, 2, NAN, 4};
  int windows = 0;
  bool saw_nan = false;
  auto on_window = [&](const FeatureWindow& w) {
    ++windows;
    for (std::size_t i = 0; i < fx.values_per_window(); ++i) saw_nan |= !std::isfinite(w.values[i]);
  };
  ASSERT_TRUE(fx.push(good.data(), 4, on_window).ok());
  const auto status = fx.push(bad.data(), 2, on_window);
  EXPECT_EQ(status.error, rehab::dsp::FrameError::kNonFinite);
  EXPECT_EQ(status.frame, 1u);
  EXPECT_EQ(status.channel, 0);
  EXPECT_EQ(fx.samples_seen(), 4u);  // nothing of the bad buffer was consumed
  bad[2] = -INFINITY;
  EXPECT_FALSE(fx.push(bad.data(), 2, on_window).ok());
  ASSERT_TRUE(fx.push(good.data(), 4, on_window).ok());
  EXPECT_EQ(windows, 3);
  EXPECT_FALSE(saw_nan);
}

template <typename Fn>
std::string error_of(Fn&& fn) {
  try {
    fn();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(DspFeaturesValidation, BadConfigurationsNameTheField) {
  auto make = [](int channels, std::size_t window, std::size_t hop, double v) {
    FeatureExtractorConfig cfg;
    cfg.channels = channels;
    cfg.window = window;
    cfg.hop = hop;
    cfg.features = {Feature::kRms};
    cfg.params.v_order = v;
    FeatureExtractor fx(cfg);
  };
  EXPECT_NE(error_of([&] { make(1, 1, 1, 2); }).find("window must be at least 2"),
            std::string::npos);
  EXPECT_NE(error_of([&] { make(1, 10, 0, 2); }).find("hop"), std::string::npos);
  EXPECT_NE(error_of([&] { make(0, 10, 1, 2); }).find("channels must be 1..8, got 0"),
            std::string::npos);
  EXPECT_NE(error_of([&] { make(9, 10, 1, 2); }).find("got 9"), std::string::npos);
  EXPECT_NE(error_of([&] { make(1, 10, 1, 0); }).find("v-order"), std::string::npos);
  EXPECT_NE(
      error_of([] { rehab::dsp::parse_feature_list("rms,foo"); }).find("unknown feature 'foo'"),
      std::string::npos);
  EXPECT_NE(error_of([] { rehab::dsp::parse_feature_list("rms,rms"); }).find("twice"),
            std::string::npos);
  EXPECT_NE(error_of([] { rehab::dsp::parse_feature_list(""); }).find("unknown feature ''"),
            std::string::npos);
  const auto list = rehab::dsp::parse_feature_list("log1p,vorder,ssi");
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[0], Feature::kLog1p);
  EXPECT_STREQ(rehab::dsp::to_string(list[1]), "vorder");
}

TEST(DspNormalise, MapsCalibratedRangeToZeroTenWithClipping) {
  const rehab::dsp::FeatureRange r{2.0, 6.0};
  EXPECT_DOUBLE_EQ(rehab::dsp::normalise_0_10(2.0, r), 0.0);
  EXPECT_DOUBLE_EQ(rehab::dsp::normalise_0_10(4.0, r), 5.0);
  EXPECT_DOUBLE_EQ(rehab::dsp::normalise_0_10(6.0, r), 10.0);
  EXPECT_DOUBLE_EQ(rehab::dsp::normalise_0_10(1.0, r), 0.0);
  EXPECT_DOUBLE_EQ(rehab::dsp::normalise_0_10(9.0, r), 10.0);
}

TEST(DspNormalise, CalibratorLearnsRangesFromASegment) {
  FeatureExtractorConfig cfg;
  cfg.channels = 2;
  cfg.window = 10;
  cfg.hop = 10;
  cfg.features = {Feature::kMav, Feature::kRms};
  FeatureExtractor fx(cfg);
  rehab::dsp::Calibrator cal(cfg.features, 2);
  EXPECT_NE(error_of([&] { cal.ranges(); }).find("no feature window"), std::string::npos);
  // Calibration: channel 0 amplitude ramps 1..5 over five windows, channel 1 is 10× larger.
  std::vector<double> x;
  for (int w = 1; w <= 5; ++w) {
    for (int i = 0; i < 10; ++i) {
      const double sign = i % 2 ? -1.0 : 1.0;
      x.push_back(sign * w);
      x.push_back(sign * 10.0 * w);
    }
  }
  fx.push(x.data(), 50, [&](const FeatureWindow& w) { cal.observe(w); });
  ASSERT_EQ(cal.windows(), 5u);
  const auto ranges = cal.ranges();
  ASSERT_EQ(ranges.size(), 4u);
  EXPECT_DOUBLE_EQ(ranges[0].min, 1.0);  // mav ch1
  EXPECT_DOUBLE_EQ(ranges[0].max, 5.0);
  EXPECT_DOUBLE_EQ(ranges[1].max, 50.0);  // mav ch2
  const rehab::dsp::Normaliser norm = cal.make_normaliser();
  const double values[4] = {3.0, 60.0, 0.5, 30.0};
  double out[4];
  norm.apply(values, out);
  EXPECT_DOUBLE_EQ(out[0], 5.0);
  EXPECT_DOUBLE_EQ(out[1], 10.0);  // clipped
  EXPECT_DOUBLE_EQ(out[2], 0.0);   // clipped
  EXPECT_DOUBLE_EQ(out[3], 10.0 * (30.0 - 10.0) / 40.0);
}

TEST(DspNormalise, DegenerateRangesAreRejectedByName) {
  EXPECT_NE(error_of([] {
              rehab::dsp::Normaliser n({Feature::kRms, Feature::kWl}, 2,
                                       {{0, 1}, {0, 1}, {0, 1}, {3, 3}});
            }).find("wl channel 2"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              rehab::dsp::Normaliser n({Feature::kRms}, 2, {{0, 1}});
            }).find("expected 2 ranges"),
            std::string::npos);
  rehab::dsp::Calibrator cal({Feature::kRms}, 1);
  FeatureWindow w;
  const double v = 4.0;
  w.values = &v;
  w.channels = 1;
  cal.observe(w);
  cal.observe(w);
  EXPECT_NE(error_of([&] { cal.ranges(); }).find("rms channel 1 did not vary"), std::string::npos);
}

}  // namespace
