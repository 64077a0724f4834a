// The feature service's frame processing (FeatureNode), as the node and the latency benchmark run
// it: its features equal the DSP library's on the whole signal, bad frames are rejected with a
// health flag and change nothing, and the trigger calibrates and fires on a burst.
#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>

#include <cmath>
#include <functional>
#include <limits>

#include "rehab/feature_service/feature_node.hpp"

namespace rehab::feature_service {
namespace {

constexpr double kFs = 1000;
constexpr int kChannels = 2;
constexpr std::size_t kFrame = 5;
constexpr std::int64_t kT0 = 1'700'000'000'000'000'000;
constexpr double kBurstStartS = 4.5;

FeatureServiceConfig deploy_config() {
  return load_feature_service_config(std::string(GATEWAY_SOURCES_DEPLOY_DIR) +
                                     "/features/emg_1khz.json");
}

std::shared_ptr<spdlog::logger> quiet_logger() {
  return std::make_shared<spdlog::logger>("feature_node_test",
                                          std::make_shared<spdlog::sinks::null_sink_mt>());
}

// Uniform noise in [-0.5, 0.5) from a linear congruential generator (repeatable everywhere).
std::function<double()> uniform_noise(std::uint32_t seed) {
  return [lcg = seed]() mutable {
    lcg = lcg * 1664525u + 1013904223u;
    return static_cast<double>(lcg >> 8) / static_cast<double>(1u << 24) - 0.5;
  };
}

// 6 s of two channels: low-level noise and 50 Hz hum, a burst on channel 0 from 4.5 s to 5.5 s
// (with_burst; without, `seconds` of a relaxed patient).
std::vector<float> signal(bool with_burst = true, int seconds = 6) {
  std::vector<float> x;
  auto noise = uniform_noise(12345);
  for (int i = 0; i < seconds * 1000; ++i) {
    const double t = i / kFs;
    const bool burst = with_burst && t >= kBurstStartS && t < kBurstStartS + 1.0;
    for (int c = 0; c < kChannels; ++c) {
      const double hum = 20 * std::sin(2 * M_PI * 50 * t + c);
      const double emg =
          (burst && c == 0 ? 400 : 8) * noise() + 3 * std::sin(2 * M_PI * (90 + 40 * c) * t);
      x.push_back(static_cast<float>(hum + emg));
    }
  }
  return x;
}

msg::EmgFrame frame_at(const std::vector<float>& x, std::size_t first) {
  msg::EmgFrame f;
  f.sequence_number(first / kFrame + 1);
  f.source_timestamp_ns(kT0 + static_cast<std::int64_t>(first) * 1'000'000);
  f.first_sample_index(first);
  f.sample_rate_hz(kFs);
  f.channel_count(kChannels);
  f.samples_per_channel(static_cast<std::uint32_t>(kFrame));
  f.samples_uv(std::vector<float>(x.begin() + static_cast<long>(first * kChannels),
                                  x.begin() + static_cast<long>((first + kFrame) * kChannels)));
  return f;
}

struct Collected {
  std::vector<msg::EmgFeatures> features;
  std::vector<msg::EmgTrigger> triggers;
  std::vector<std::pair<NodeHealth, std::string>> health;
};

FeatureNode::Outputs collect(Collected& c) {
  return {[&c](msg::EmgFeatures& f) { c.features.push_back(f); },
          [&c](msg::EmgTrigger& t) { c.triggers.push_back(t); },
          [&c](NodeHealth h, const std::string& d) { c.health.emplace_back(h, d); }};
}

TEST(FeatureNode, FeaturesEqualTheLibraryOnTheWholeSignal) {
  const auto cfg = deploy_config();
  Collected got;
  FeatureNode node(cfg, collect(got), quiet_logger());
  const auto x = signal();
  for (std::size_t i = 0; i + kFrame <= x.size() / kChannels; i += kFrame)
    node.on_frame(frame_at(x, i));

  // Reference: the same filters and features over the whole signal at once.
  std::vector<double> y(x.begin(), x.end());
  dsp::FilterChain filter(cfg.filter);
  ASSERT_TRUE(filter.process(y.data(), y.data(), y.size() / kChannels).ok());
  dsp::FeatureParams params;
  params.v_order = cfg.v_order;
  const std::size_t window = 200, hop = 50;
  ASSERT_EQ(node.window_samples(), window);
  ASSERT_EQ(node.hop_samples(), hop);
  dsp::FeatureExtractor reference({kChannels, window, hop, dsp::all_features(), params});
  std::vector<std::vector<double>> expected;
  std::vector<std::uint64_t> starts;
  reference.push(y.data(), y.size() / kChannels, [&](const dsp::FeatureWindow& w) {
    starts.push_back(w.start_sample);
    expected.emplace_back(w.values, w.values + 9 * kChannels);
  });

  ASSERT_EQ(got.features.size(), expected.size());
  ASSERT_EQ(got.features.size(), (6000 - window) / hop + 1);
  for (std::size_t k = 0; k < expected.size(); ++k) {
    const auto& f = got.features[k];
    EXPECT_EQ(f.window_start_index(), starts[k]);
    // Stamped with the time of the window's last sample; the frame that completed it ends there.
    EXPECT_EQ(f.source_timestamp_ns(),
              kT0 + static_cast<std::int64_t>(starts[k] + window - 1) * 1'000'000);
    EXPECT_EQ(f.emg_frame_timestamp_ns(),
              kT0 + static_cast<std::int64_t>(starts[k] + window - kFrame) * 1'000'000);
    EXPECT_EQ(f.window_length_samples(), window);
    EXPECT_EQ(f.hop_samples(), hop);
    ASSERT_EQ(f.channels().size(), 2u);
    for (int c = 0; c < kChannels; ++c) {
      const auto& s = f.channels()[static_cast<std::size_t>(c)];
      const auto v = [&](int feature) {
        return expected[k][static_cast<std::size_t>(feature * kChannels + c)];
      };
      EXPECT_EQ(s.rms_uv(), v(0));
      EXPECT_EQ(s.mav_uv(), v(1));
      EXPECT_EQ(s.iemg_uv(), v(2));
      EXPECT_EQ(s.ssi_uv2(), v(3));
      EXPECT_EQ(s.var_uv2(), v(4));
      EXPECT_EQ(s.wl_uv(), v(5));
      EXPECT_EQ(s.v_order_uv(), v(6));
      EXPECT_EQ(s.log_uv(), v(7));
      EXPECT_EQ(s.log1p_uv(), v(8));
      const auto& n = f.normalised()[static_cast<std::size_t>(c)];
      EXPECT_EQ(n.rms(), dsp::normalise_0_10(v(0), cfg.rms));
      EXPECT_EQ(n.ssi(), dsp::normalise_0_10(v(3), cfg.ssi));
      EXPECT_GE(n.rms(), 0.0);
      EXPECT_LE(n.rms(), 10.0);
    }
  }
  // The burst raises channel 0's RMS well above its rest; channel 1 stays where it was.
  const auto& rest = got.features[40].channels();   // window 2.0–2.2 s
  const auto& burst = got.features[96].channels();  // window 4.8–5.0 s
  EXPECT_GT(burst[0].rms_uv(), 20 * rest[0].rms_uv());
  EXPECT_NEAR(burst[1].rms_uv(), rest[1].rms_uv(), 0.5 * rest[1].rms_uv());
}

TEST(FeatureNode, CalibratesThenTriggersOnTheBurstWithTheRepetition) {
  const auto cfg = deploy_config();  // settle 0.5 s, rest 3 s, k = 3, channel 0
  Collected got;
  FeatureNode node(cfg, collect(got), quiet_logger());
  const auto x = signal();
  for (std::size_t i = 0; i + kFrame <= x.size() / kChannels; i += kFrame) {
    if (i == 4000) node.on_repetition_started(3);
    node.on_frame(frame_at(x, i));
    if (i + kFrame < 3500) {
      EXPECT_FALSE(node.calibrated()) << i;
    }
  }
  EXPECT_TRUE(node.calibrated());
  ASSERT_FALSE(got.health.empty());
  EXPECT_EQ(got.health.front().first, NodeHealth::kOk);
  ASSERT_GE(got.triggers.size(), 1u);
  const auto& t = got.triggers.front();
  EXPECT_EQ(t.repetition(), 3u);
  EXPECT_EQ(t.channel(), 0u);
  EXPECT_NEAR(static_cast<double>(t.onset_sample_index()), kBurstStartS * kFs, 100);
  EXPECT_EQ(t.source_timestamp_ns(),
            kT0 + static_cast<std::int64_t>(t.onset_sample_index()) * 1'000'000);
  EXPECT_GT(t.window_mean_uv(), t.threshold_uv());
  EXPECT_GT(t.detected_timestamp_ns(), t.source_timestamp_ns());
}

TEST(FeatureNode, BadFramesAreRejectedFlaggedAndChangeNothing) {
  const auto cfg = deploy_config();
  const auto x = signal();
  Collected clean, dirty;
  FeatureNode a(cfg, collect(clean), quiet_logger());
  FeatureNode b(cfg, collect(dirty), quiet_logger());
  for (std::size_t i = 0; i + kFrame <= 1000; i += kFrame) {
    a.on_frame(frame_at(x, i));
    if (i == 300) {
      auto nan = frame_at(x, i);
      nan.samples_uv()[3] = std::numeric_limits<float>::quiet_NaN();
      b.on_frame(nan);
      auto inf = frame_at(x, i);
      inf.samples_uv()[0] = std::numeric_limits<float>::infinity();
      b.on_frame(inf);
      auto channels = frame_at(x, i);
      channels.channel_count(3);
      b.on_frame(channels);
      auto rate = frame_at(x, i);
      rate.sample_rate_hz(2000);
      b.on_frame(rate);
      auto short_frame = frame_at(x, i);
      short_frame.samples_per_channel(6);
      b.on_frame(short_frame);
    }
    b.on_frame(frame_at(x, i));
  }
  EXPECT_EQ(b.rejected(), 5u);
  EXPECT_EQ(b.processed(), a.processed());
  ASSERT_EQ(dirty.health.size(), 5u);
  for (const auto& [h, detail] : dirty.health) EXPECT_EQ(h, NodeHealth::kDegraded);
  EXPECT_EQ(dirty.health[0].second,
            "1 frames rejected (non-finite sample (NaN or Inf) at frame 1, channel 2)");
  EXPECT_EQ(dirty.health[2].second, "3 frames rejected (channel count / rate)");
  ASSERT_EQ(dirty.features.size(), clean.features.size());
  for (std::size_t k = 0; k < clean.features.size(); ++k) {
    EXPECT_EQ(dirty.features[k].channels()[0].rms_uv(), clean.features[k].channels()[0].rms_uv());
    EXPECT_TRUE(std::isfinite(dirty.features[k].channels()[0].log_uv()));
  }
}

// A foreign frame of 2 x 5 samples at 3e38 uV (finite, so the NaN/Inf check alone passes it)
// between the genuine frames at 4 s, once the trigger is calibrated.
msg::EmgFrame foreign_frame(std::size_t first) {
  msg::EmgFrame f = frame_at(std::vector<float>((first + kFrame) * kChannels, 3e38f), first);
  f.sequence_number(999'999);
  return f;
}

TEST(FeatureNode, AFrameBeyondTheInputRangeIsRefusedAndNeverTriggers) {
  const auto cfg = deploy_config();
  ASSERT_EQ(cfg.filter.input_range, 5000);
  // Relaxed for 12 s: the frame once left the filters ringing for over 10 s and triggered 6.4 s
  // later. Refused now before the filters, it changes no feature and fires nothing.
  const auto x = signal(false, 12);
  Collected clean, dirty;
  FeatureNode a(cfg, collect(clean), quiet_logger());
  FeatureNode b(cfg, collect(dirty), quiet_logger());
  for (std::size_t i = 0; i + kFrame <= x.size() / kChannels; i += kFrame) {
    a.on_frame(frame_at(x, i));
    if (i == 4000) b.on_frame(foreign_frame(i));
    b.on_frame(frame_at(x, i));
  }
  ASSERT_TRUE(b.calibrated());
  EXPECT_EQ(b.rejected(), 1u);
  ASSERT_EQ(dirty.health.size(), 2u);  // the provisional threshold (ok), then the rejection
  EXPECT_EQ(dirty.health[1].first, NodeHealth::kDegraded);
  EXPECT_EQ(dirty.health[1].second,
            "1 frames rejected (sample beyond the input range: 3e+38 (bound ±5000) at frame 0, "
            "channel 1)");
  EXPECT_TRUE(clean.triggers.empty());
  EXPECT_TRUE(dirty.triggers.empty());
  ASSERT_EQ(dirty.features.size(), clean.features.size());
  for (std::size_t k = 0; k < clean.features.size(); ++k) {
    for (int c = 0; c < kChannels; ++c) {
      EXPECT_EQ(dirty.features[k].channels()[c].rms_uv(), clean.features[k].channels()[c].rms_uv());
      EXPECT_EQ(dirty.features[k].channels()[c].ssi_uv2(),
                clean.features[k].channels()[c].ssi_uv2());
    }
  }
  // A contraction after the refused frame still triggers, as it would have without it.
  const auto burst = signal(true, 6);
  Collected clean_burst, dirty_burst;
  FeatureNode c(cfg, collect(clean_burst), quiet_logger());
  FeatureNode d(cfg, collect(dirty_burst), quiet_logger());
  for (std::size_t i = 0; i + kFrame <= burst.size() / kChannels; i += kFrame) {
    c.on_frame(frame_at(burst, i));
    if (i == 4000) d.on_frame(foreign_frame(i));
    d.on_frame(frame_at(burst, i));
  }
  ASSERT_EQ(clean_burst.triggers.size(), 1u);
  ASSERT_EQ(dirty_burst.triggers.size(), 1u);
  EXPECT_EQ(dirty_burst.triggers[0].onset_sample_index(),
            clean_burst.triggers[0].onset_sample_index());
}

TEST(FeatureNode, ThresholdScaleChangesOnlyWhenPositiveAndNew) {
  Collected got;
  FeatureNode node(deploy_config(), collect(got), quiet_logger());
  node.on_threshold_scale(0);
  node.on_threshold_scale(-1);
  node.on_threshold_scale(0.8);
  const auto x = signal();
  for (std::size_t i = 0; i + kFrame <= x.size() / kChannels; i += kFrame)
    node.on_frame(frame_at(x, i));
  ASSERT_FALSE(got.triggers.empty());
  Collected unscaled;
  FeatureNode reference(deploy_config(), collect(unscaled), quiet_logger());
  for (std::size_t i = 0; i + kFrame <= x.size() / kChannels; i += kFrame)
    reference.on_frame(frame_at(x, i));
  ASSERT_FALSE(unscaled.triggers.empty());
  EXPECT_NEAR(got.triggers[0].threshold_uv(), 0.8 * unscaled.triggers[0].threshold_uv(), 1e-9);
}

// Coordinator-driven rest segment. The signal is loud (a contraction) from 0.5 s to 1.2 s and from
// 4.5 s to 5.5 s, quiet in between; the segment announced is [1.5 s, 4.5 s).
std::vector<float> rest_signal() {
  std::vector<float> x;
  auto noise = uniform_noise(777);
  for (int i = 0; i < 6000; ++i) {
    const double t = i / kFs;
    const bool loud = (t >= 0.5 && t < 1.2) || (t >= 4.5 && t < 5.5);
    for (int c = 0; c < kChannels; ++c) {
      x.push_back(static_cast<float>((loud && c == 0 ? 300 : 6) * noise() +
                                     10 * std::sin(2 * M_PI * 50 * t)));
    }
  }
  return x;
}

msg::RestSegmentRequest rest_request(std::uint32_t id, double start_s, double end_s, double k) {
  msg::RestSegmentRequest r;
  r.request_id(id);
  r.segment_start_ns(kT0 + static_cast<std::int64_t>(std::llround(start_s * 1e9)));
  r.segment_end_ns(kT0 + static_cast<std::int64_t>(std::llround(end_s * 1e9)));
  r.k_sd(k);
  return r;
}

// Reference: the whole signal through the same filters, statistics of |x| over [first, last).
dsp::RestStatistics reference_rest(const FeatureServiceConfig& cfg, const std::vector<float>& x,
                                   std::size_t first, std::size_t last) {
  std::vector<double> y(x.begin(), x.end());
  dsp::FilterChain filter(cfg.filter);
  EXPECT_TRUE(filter.process(y.data(), y.data(), y.size() / kChannels).ok());
  dsp::RestStatistics st;
  for (std::size_t i = first; i < last; ++i) st.add(std::abs(y[i * kChannels]));
  return st;
}

TEST(FeatureNodeRest, StatisticsOverTheAnnouncedSegmentOnlyBecomeTheThreshold) {
  const auto cfg = deploy_config();
  Collected got;
  std::vector<msg::EmgRestCalibration> results;
  FeatureNode node(cfg, collect(got), quiet_logger());
  node.set_rest_calibration_output([&](msg::EmgRestCalibration& r) { results.push_back(r); });
  const auto x = rest_signal();
  for (std::size_t i = 0; i + kFrame <= x.size() / kChannels; i += kFrame) {
    if (i == 1000) node.on_rest_request(rest_request(4, 1.5, 4.5, 3.0));
    node.on_frame(frame_at(x, i));
    if (i + kFrame <= 4500) {
      EXPECT_TRUE(results.empty()) << i;  // not before the segment ends
    }
  }
  ASSERT_EQ(results.size(), 1u);
  const auto& r = results[0];
  EXPECT_TRUE(r.valid()) << r.reason();
  EXPECT_EQ(r.request_id(), 4u);
  EXPECT_EQ(r.channel(), 0u);
  EXPECT_EQ(r.samples(), 3000u);
  EXPECT_EQ(r.expected_samples(), 3000u);
  EXPECT_DOUBLE_EQ(r.duration_s(), 3.0);
  const auto ref = reference_rest(cfg, x, 1500, 4500);
  EXPECT_NEAR(r.mean_uv(), ref.mean(), 1e-9 * ref.mean());
  EXPECT_NEAR(r.sd_uv(), ref.sd(), 1e-9 * ref.sd());
  EXPECT_NEAR(r.threshold_uv(), ref.mean() + 3.0 * ref.sd(), 1e-9 * ref.mean());
  // One sample more on either side would change the result: the boundaries are exact.
  const auto wider = reference_rest(cfg, x, 1499, 4501);
  EXPECT_GT(std::abs(wider.mean() - r.mean_uv()), 1e-9 * r.mean_uv());
  // The start-up rest (0.5-3.5 s) includes the contraction: its provisional threshold is far
  // higher; triggers after the segment use the announced one.
  const auto startup = reference_rest(cfg, x, 500, 3500);
  EXPECT_GT(startup.threshold(3.0), 3.0 * r.threshold_uv());
  ASSERT_FALSE(got.triggers.empty());
  EXPECT_NEAR(got.triggers.back().threshold_uv(), r.threshold_uv(), 1e-12);
  EXPECT_GE(got.triggers.back().onset_sample_index(), 4500u);
}

TEST(FeatureNodeRest, GapRejectedFrameOrLateRequestMakeTheSegmentInvalid) {
  const auto cfg = deploy_config();
  const auto x = rest_signal();
  const auto run = [&](const std::function<void(FeatureNode&, std::size_t)>& feed) {
    Collected got;
    std::vector<msg::EmgRestCalibration> results;
    FeatureNode node(cfg, collect(got), quiet_logger());
    node.set_rest_calibration_output([&](msg::EmgRestCalibration& r) { results.push_back(r); });
    for (std::size_t i = 0; i + kFrame <= x.size() / kChannels; i += kFrame) feed(node, i);
    EXPECT_EQ(results.size(), 1u);
    return results.empty() ? msg::EmgRestCalibration{} : results[0];
  };
  // A frame lost inside the segment (index gap).
  auto r = run([&](FeatureNode& n, std::size_t i) {
    if (i == 1000) n.on_rest_request(rest_request(1, 1.5, 4.5, 3.0));
    if (i != 2000) n.on_frame(frame_at(x, i));
  });
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.reason(), "EMG index gap of 5 samples at sample 2000");
  EXPECT_EQ(r.threshold_uv(), 0.0);
  // A frame with NaN inside the segment.
  r = run([&](FeatureNode& n, std::size_t i) {
    if (i == 1000) n.on_rest_request(rest_request(2, 1.5, 4.5, 3.0));
    auto f = frame_at(x, i);
    if (i == 3000) {
      auto bad = f;
      bad.samples_uv()[3] = std::numeric_limits<float>::quiet_NaN();
      n.on_frame(bad);
    }
    n.on_frame(f);
  });
  EXPECT_FALSE(r.valid());
  EXPECT_NE(r.reason().find("rejected during the segment (non-finite sample"), std::string::npos)
      << r.reason();
  // Announced after its start: the first second is missing, too short.
  r = run([&](FeatureNode& n, std::size_t i) {
    if (i == 2500) n.on_rest_request(rest_request(3, 1.5, 4.5, 3.0));
    n.on_frame(frame_at(x, i));
  });
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.samples(), 2000u);
  EXPECT_EQ(r.reason(), "too short: 2000 samples of the 3000 in the segment");
  // A flat channel.
  std::vector<float> flat(x.size(), 0.0f);
  Collected got;
  std::vector<msg::EmgRestCalibration> results;
  FeatureNode node(cfg, collect(got), quiet_logger());
  node.set_rest_calibration_output([&](msg::EmgRestCalibration& res) { results.push_back(res); });
  node.on_rest_request(rest_request(5, 1.0, 2.0, 3.0));
  for (std::size_t i = 0; i + kFrame <= 2500; i += kFrame) node.on_frame(frame_at(flat, i));
  ASSERT_EQ(results.size(), 1u);
  EXPECT_FALSE(results[0].valid());
  EXPECT_EQ(results[0].reason(), "flat EMG on the trigger channel (SD 0)");
}

TEST(FeatureNodeRest, MalformedRequestIsAnsweredAtOnce) {
  Collected got;
  std::vector<msg::EmgRestCalibration> results;
  FeatureNode node(deploy_config(), collect(got), quiet_logger());
  node.set_rest_calibration_output([&](msg::EmgRestCalibration& r) { results.push_back(r); });
  node.on_rest_request(rest_request(1, 2.0, 1.0, 3.0));
  node.on_rest_request(rest_request(2, 1.0, 2.0, std::nan("")));
  ASSERT_EQ(results.size(), 2u);
  EXPECT_FALSE(results[0].valid());
  EXPECT_NE(results[0].reason().find("end must be after start"), std::string::npos);
  EXPECT_FALSE(results[1].valid());
  EXPECT_NE(results[1].reason().find("k_sd"), std::string::npos);
  EXPECT_FALSE(node.rest_segment_active());
}

}  // namespace
}  // namespace rehab::feature_service
