// EMG trigger: on the real BioSPPy recording (three clear bursts), and on synthetic window
// patterns for the 2-of-3 rule, re-arming, blanking and the run-time threshold scale.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "dsp_test_util.hpp"
#include "rehab/dsp/sos_filter.hpp"
#include "rehab/dsp/trigger.hpp"

namespace {

using rehab::dsp::RestStatistics;
using rehab::dsp::TriggerConfig;
using rehab::dsp::TriggerDetector;
using rehab::dsp::TriggerEvent;

constexpr double kFs = 1000.0;

std::vector<double> filtered_recording() {
  std::vector<double> x = dsp_test::load_biosppy();
  rehab::dsp::FilterChainConfig c;
  c.fs_hz = kFs;
  c.channels = 1;
  c.band = rehab::dsp::BandType::kBandpass;
  c.band_order = 4;
  c.band_low_hz = 20.0;
  c.band_high_hz = 450.0;
  c.mains = rehab::dsp::MainsFilter::kNone;
  rehab::dsp::FilterChain chain(c);
  EXPECT_TRUE(chain.process(x.data(), x.data(), x.size()).ok());
  return x;
}

std::vector<TriggerEvent> detect(TriggerDetector& d, const double* x, std::size_t n,
                                 std::size_t frame = 0) {
  if (frame == 0) frame = n;
  std::vector<TriggerEvent> events;
  for (std::size_t i = 0; i < n; i += frame) {
    EXPECT_TRUE(d.push(x + i, std::min(frame, n - i), [&](const TriggerEvent& e) {
                   events.push_back(e);
                 }).ok());
  }
  return events;
}

struct Segment {
  double rest_begin_s;
  double rest_end_s;
  double onset_s;
};

// Rests chosen on the band-passed envelope. The first burst comes 1.5 s into the recording, so its
// rest is the quiet 0.3–1.4 s (the first 0.3 s hold the band-pass's response to the 2040-count ADC
// offset switching on). The third rest (22.5–25.5 s) contains the weak activity near 23.2 s on
// purpose: it must raise the threshold, not fire.
const Segment kSegments[] = {{0.3, 1.4, 1.5}, {12.4, 15.4, 15.5}, {22.5, 25.5, 25.6}};

class DspTriggerRecording : public ::testing::TestWithParam<double> {};

TEST_P(DspTriggerRecording, FiresWithin100msOfEachOnsetAndNeverInTheRest) {
  const double k = GetParam();
  const std::vector<double> y = filtered_recording();
  ASSERT_EQ(y.size(), 63880u);
  for (const Segment& s : kSegments) {
    SCOPED_TRACE("onset " + std::to_string(s.onset_s) + " s, k = " + std::to_string(k));
    const auto r0 = static_cast<std::size_t>(s.rest_begin_s * kFs);
    const auto r1 = static_cast<std::size_t>(s.rest_end_s * kFs);
    const auto end = static_cast<std::size_t>((s.onset_s + 1.0) * kFs);
    RestStatistics rest;
    ASSERT_TRUE(rest.add(y.data() + r0, r1 - r0).ok());
    TriggerConfig cfg;
    cfg.fs_hz = kFs;
    cfg.threshold = rest.threshold(k);
    TriggerDetector d(cfg);
    const auto events = detect(d, y.data() + r0, end - r0);
    ASSERT_FALSE(events.empty()) << "no trigger; threshold " << cfg.threshold;
    for (const TriggerEvent& e : events) {
      EXPECT_GE(static_cast<double>(r0 + e.detected_sample) / kFs, s.rest_end_s)
          << "trigger during the rest";
    }
    const double t = static_cast<double>(r0 + events.front().start_sample) / kFs;
    EXPECT_NEAR(t, s.onset_s, 0.1) << "threshold " << cfg.threshold;
    // The trigger is reported (detected) after its group start, within the 2-of-3 latency.
    EXPECT_LE(events.front().start_sample, events.front().detected_sample);
    EXPECT_LE(events.front().detected_sample - events.front().start_sample, 150u);
  }
}

INSTANTIATE_TEST_SUITE_P(SdMultiplier, DspTriggerRecording, ::testing::Values(2.0, 3.0));

TEST(DspTriggerStreaming, FrameSizesGiveIdenticalEvents) {
  const std::vector<double> y = filtered_recording();
  RestStatistics rest;
  rest.add(y.data() + 12400, 3000);
  TriggerConfig cfg;
  cfg.fs_hz = kFs;
  cfg.threshold = rest.threshold(3.0);
  TriggerDetector whole(cfg);
  const auto ref = detect(whole, y.data() + 1000, y.size() - 1000);
  ASSERT_GE(ref.size(), 3u);
  for (std::size_t frame : {std::size_t{1}, std::size_t{7}, std::size_t{64}}) {
    SCOPED_TRACE("frame size " + std::to_string(frame));
    TriggerDetector d(cfg);
    const auto got = detect(d, y.data() + 1000, y.size() - 1000, frame);
    ASSERT_EQ(got.size(), ref.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].start_sample, ref[i].start_sample);
      EXPECT_EQ(got[i].detected_sample, ref[i].detected_sample);
      EXPECT_EQ(got[i].window_mean, ref[i].window_mean);
    }
  }
}

// Samples whose rectified mean over each 50-sample window equals `levels[w]` (alternating sign).
std::vector<double> windows_of(const std::vector<double>& levels) {
  std::vector<double> x;
  for (double level : levels) {
    for (int i = 0; i < 50; ++i) x.push_back(i % 2 ? -level : level);
  }
  return x;
}

TriggerConfig unit_config() {
  TriggerConfig cfg;
  cfg.fs_hz = kFs;
  cfg.threshold = 1.0;
  return cfg;  // 50 ms windows = 50 samples, 2 of 3, re-arm 500 ms = 10 windows
}

TEST(DspTriggerRule, TwoOfThreeWindowsAndGroupStart) {
  TriggerDetector d(unit_config());
  const auto x = windows_of({0, 2, 0, 0, 2, 0, 2, 0});
  const auto e = detect(d, x.data(), x.size());
  // Window 1 alone never fires (next two inactive); windows 4 and 6 fire at window 6.
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].start_sample, 4u * 50u);  // first active window of the group
  EXPECT_EQ(e[0].detected_sample, 7u * 50u - 1u);
  EXPECT_DOUBLE_EQ(e[0].window_mean, 2.0);

  TriggerConfig one_of_one = unit_config();
  one_of_one.need = 1;
  one_of_one.of = 1;
  TriggerDetector d1(one_of_one);
  const auto e1 = detect(d1, x.data(), x.size());
  ASSERT_EQ(e1.size(), 1u);  // the first single window fires; then it is not re-armed yet
  EXPECT_EQ(e1[0].start_sample, 50u);
}

TEST(DspTriggerRule, ThresholdIsStrictlyExceeded) {
  TriggerDetector d(unit_config());
  const auto x = windows_of({1, 1, 1, 1});
  EXPECT_TRUE(detect(d, x.data(), x.size()).empty());
}

TEST(DspTriggerRule, RearmsOnlyAfterTheConditionWasFalseLongEnough) {
  std::vector<double> burst = {2, 2, 2, 2, 2};
  auto with_gap = [&](int gap) {
    std::vector<double> levels = burst;
    levels.insert(levels.end(), static_cast<std::size_t>(gap), 0.0);
    levels.insert(levels.end(), burst.begin(), burst.end());
    return windows_of(levels);
  };
  {
    TriggerDetector d(unit_config());
    const auto x = with_gap(5);  // 250 ms quiet: still disarmed
    EXPECT_EQ(detect(d, x.data(), x.size()).size(), 1u);
  }
  {
    TriggerDetector d(unit_config());
    const auto x = with_gap(15);  // 750 ms quiet: re-armed
    const auto e = detect(d, x.data(), x.size());
    ASSERT_EQ(e.size(), 2u);
    EXPECT_EQ(e[1].start_sample, 20u * 50u);
  }
  {
    TriggerConfig cfg = unit_config();
    cfg.rearm_ms = 100.0;  // two windows
    TriggerDetector d(cfg);
    const auto x = with_gap(5);
    EXPECT_EQ(detect(d, x.data(), x.size()).size(), 2u);
  }
}

TEST(DspTriggerRule, BlankingSuppressesAndNeedsFreshWindowsAfterwards) {
  TriggerDetector d(unit_config());
  ASSERT_TRUE(d.start_blanking(100, 200.0));  // samples [100, 300): windows 2..5 overlap
  const auto x = windows_of({0, 0, 2, 2, 2, 2, 2, 2, 2});
  const auto e = detect(d, x.data(), x.size());
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].start_sample, 300u);            // window 6, the first after blanking
  EXPECT_EQ(e[0].detected_sample, 8u * 50 - 1);  // window 7 ([350, 400)) completes 2 of 3
  EXPECT_FALSE(d.start_blanking(0, -1.0));
  EXPECT_FALSE(d.start_blanking(0, NAN));
}

TEST(DspTriggerRule, AWindowAboveThePlausibleMeanNeverCounts) {
  TriggerConfig cfg = unit_config();
  cfg.max_window_mean = 10.0;
  TriggerDetector d(cfg);
  // Ringing far above the amplifier's range (1e6) in windows 1-3: inactive, counted; then real
  // activity (2) fires from window 5 on, its group not helped by the implausible windows.
  const auto x = windows_of({0, 1e6, 1e6, 1e6, 0, 2, 2});
  const auto e = detect(d, x.data(), x.size());
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].start_sample, 5u * 50u);
  EXPECT_EQ(d.implausible_windows(), 3u);
  // Without the bound the ringing fires.
  TriggerDetector open(unit_config());
  const auto e_open = detect(open, x.data(), x.size());
  ASSERT_FALSE(e_open.empty());
  EXPECT_EQ(e_open[0].start_sample, 50u);
  cfg.max_window_mean = -1.0;
  EXPECT_THROW(TriggerDetector{cfg}, std::invalid_argument);
}

TEST(DspTriggerRule, AHoldOffLengthensBlankingAndNeverShortensIt) {
  TriggerDetector d(unit_config());
  ASSERT_TRUE(d.start_blanking(0, 300.0));  // [0, 300)
  ASSERT_TRUE(d.hold_off(100, 50.0));       // inside: the interval stays [0, 300)
  const auto x = windows_of({2, 2, 2, 2, 2, 2, 2, 2});
  const auto e = detect(d, x.data(), x.size());
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].start_sample, 300u);
  TriggerDetector d2(unit_config());
  ASSERT_TRUE(d2.start_blanking(0, 100.0));  // [0, 100)
  ASSERT_TRUE(d2.hold_off(50, 300.0));       // lengthened to [0, 350)
  const auto x2 = windows_of({2, 2, 2, 2, 2, 2, 2, 2, 2, 2});
  const auto e2 = detect(d2, x2.data(), x2.size());
  ASSERT_EQ(e2.size(), 1u);
  EXPECT_EQ(e2[0].start_sample, 350u);
  EXPECT_FALSE(d2.hold_off(0, NAN));
}

TEST(DspTriggerRule, ThresholdScaleChangesAtRunTime) {
  TriggerConfig cfg = unit_config();
  cfg.threshold_scale = 2.0;
  TriggerDetector d(cfg);
  const auto x = windows_of({1.5, 1.5, 1.5});
  EXPECT_TRUE(detect(d, x.data(), x.size()).empty());
  EXPECT_FALSE(d.set_threshold_scale(0.0));
  EXPECT_FALSE(d.set_threshold_scale(NAN));
  EXPECT_DOUBLE_EQ(d.threshold_scale(), 2.0);
  ASSERT_TRUE(d.set_threshold_scale(0.8));  // the clinic's "−20 %"
  EXPECT_EQ(detect(d, x.data(), x.size()).size(), 1u);
  EXPECT_FALSE(d.set_threshold(-1.0));
}

TEST(DspTriggerRule, WatchesOneChannelOfInterleavedFrames) {
  TriggerConfig cfg = unit_config();
  cfg.channels = 2;
  cfg.channel = 1;
  TriggerDetector d(cfg);
  const auto active = windows_of({2, 2, 2});
  std::vector<double> frames;
  for (double v : active) {
    frames.push_back(0.0);  // channel 0 quiet
    frames.push_back(v);
  }
  std::vector<TriggerEvent> e;
  ASSERT_TRUE(
      d.push(frames.data(), active.size(), [&](const TriggerEvent& t) { e.push_back(t); }).ok());
  EXPECT_EQ(e.size(), 1u);
  frames[3] = NAN;
  d.reset();
  const auto status = d.push(frames.data(), active.size(), [](const TriggerEvent&) {});
  EXPECT_EQ(status.error, rehab::dsp::FrameError::kNonFinite);
  EXPECT_EQ(d.samples_seen(), 0u);
}

TEST(DspTriggerRest, StatisticsAreOfTheRectifiedSamples) {
  const std::vector<double> x = {1.0, -3.0, 2.0, -2.0};  // |x| = 1, 3, 2, 2
  RestStatistics r;
  ASSERT_TRUE(r.add(x.data(), x.size()).ok());
  EXPECT_DOUBLE_EQ(r.mean(), 2.0);
  EXPECT_DOUBLE_EQ(r.sd(), std::sqrt(0.5));  // population SD
  EXPECT_DOUBLE_EQ(r.threshold(3.0), 2.0 + 3.0 * std::sqrt(0.5));
  EXPECT_THROW(r.threshold(-1.0), std::invalid_argument);
  const double bad[2] = {1.0, INFINITY};
  EXPECT_FALSE(r.add(bad, 2).ok());
  EXPECT_EQ(r.count(), 4u);
  RestStatistics empty;
  EXPECT_THROW(empty.threshold(2.0), std::runtime_error);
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

TEST(DspTriggerValidation, BadConfigurationsNameTheField) {
  auto with = [](auto change) {
    TriggerConfig cfg = unit_config();
    change(cfg);
    TriggerDetector d(cfg);
  };
  EXPECT_NE(
      error_of([&] { with([](TriggerConfig& c) { c.need = 4; }); }).find("'need' must be 1..of"),
      std::string::npos);
  EXPECT_NE(error_of([&] { with([](TriggerConfig& c) { c.of = 0; }); }).find("'of'"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              with([](TriggerConfig& c) { c.window_ms = 0.1; });
            }).find("shorter than one sample"),
            std::string::npos);
  EXPECT_NE(error_of([&] { with([](TriggerConfig& c) { c.threshold = 0.0; }); }).find("threshold"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              with([](TriggerConfig& c) {
                c.channel = 2;
                c.channels = 2;
              });
            }).find("channel 2"),
            std::string::npos);
  EXPECT_NE(error_of([&] { with([](TriggerConfig& c) { c.rearm_ms = -5; }); }).find("rearm_ms"),
            std::string::npos);
}

}  // namespace
