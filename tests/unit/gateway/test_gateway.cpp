// Sensor gateway logic: blocks with the wrong shape or non-finite samples are rejected whole, index
// gaps are counted and never spanned by a frame, samples are re-cut into frames of the configured
// length with their own index and timestamp, clipping and flat channels are reported.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "rehab/gateway/gateway.hpp"

namespace {

using rehab::gateway::Frame;
using rehab::gateway::Gateway;
using rehab::gateway::GatewayConfig;
using rehab::gateway::SourceBlock;

GatewayConfig config(int channels, double rate_hz, int frame_samples, double flat_uv = 0.0) {
  GatewayConfig c;
  c.source = "simulated";
  c.channels = channels;
  c.sample_rate_hz = rate_hz;
  c.frame_samples = frame_samples;
  c.flat_channel_uv = flat_uv;
  c.input_range_uv = 1e6;  // above every tag() value of these tests
  return c;
}

// A block whose sample s of channel c is value(first_index + s, c).
SourceBlock block(std::uint64_t first_index, int samples, int channels, double rate_hz,
                  const std::function<float(std::uint64_t, int)>& value) {
  SourceBlock b;
  b.first_index = first_index;
  b.timestamp_ns =
      static_cast<std::int64_t>(static_cast<double>(first_index) * 1e9 / rate_hz) + 1'000'000'000;
  b.sample_rate_hz = rate_hz;
  b.channels = channels;
  for (int s = 0; s < samples; ++s) {
    for (int c = 0; c < channels; ++c)
      b.samples.push_back(value(first_index + static_cast<std::uint64_t>(s), c));
  }
  return b;
}

// Sample value encoding its own index and channel, so a frame's content can be checked exactly.
float tag(std::uint64_t index, int channel) {
  return static_cast<float>(index) * 10.0f + static_cast<float>(channel);
}

struct Collector {
  std::vector<Frame> frames;
  std::function<void(const Frame&)> sink() {
    return [this](const Frame& f) { frames.push_back(f); };
  }
};

TEST(GatewayConfig, LoadsAValidConfig) {
  const auto j = nlohmann::json::parse(
      R"({"source": "simulated", "channels": 2, "sample_rate_hz": 1000, "frame_samples": 5, "flat_channel_uv": 0.5, "input_range_uv": 5000})");
  const auto c = rehab::gateway::load_gateway_config(rehab::config::JsonObject(j, "gw.json"));
  EXPECT_EQ(c.source, "simulated");
  EXPECT_EQ(c.channels, 2);
  EXPECT_EQ(c.sample_rate_hz, 1000.0);
  EXPECT_EQ(c.frame_samples, 5);
  EXPECT_EQ(c.flat_channel_uv, 0.5);
}

TEST(GatewayConfig, RejectsBadValuesNamingTheKey) {
  const auto error = [](const std::string& text) {
    const auto j = nlohmann::json::parse(text);
    try {
      rehab::gateway::load_gateway_config(rehab::config::JsonObject(j, "gw.json"));
    } catch (const rehab::config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string base =
      R"("source": "simulated", "sample_rate_hz": 1000, "frame_samples": 5, "flat_channel_uv": 0.5, "input_range_uv": 5000)";
  EXPECT_NE(error("{" + base + R"(, "channels": 9})")
                .find("gw.json: at channels: value 9 is out of range"),
            std::string::npos);
  EXPECT_NE(error("{" + base + R"(, "channels": 0})").find("at channels"), std::string::npos);
  EXPECT_NE(error("{" + base + R"(, "channels": 2, "gain": 1})").find("at gain: unknown key"),
            std::string::npos);
  EXPECT_NE(
      error(
          R"({"source": "simulated", "channels": 2, "frame_samples": 5, "flat_channel_uv": 0.5, "input_range_uv": 5000})")
          .find("at sample_rate_hz: missing required key"),
      std::string::npos);
  EXPECT_NE(
      error(
          R"({"source": "usb_amplifier", "channels": 2, "sample_rate_hz": 1000, "frame_samples": 5, "flat_channel_uv": 0.5, "input_range_uv": 5000})")
          .find("at source: value \"usb_amplifier\" is not allowed"),
      std::string::npos);
  EXPECT_NE(
      error(
          R"({"source": "simulated", "channels": 2, "sample_rate_hz": 199.9, "frame_samples": 5, "flat_channel_uv": 0.5, "input_range_uv": 5000})")
          .find("allowed [200, 10000]"),
      std::string::npos);
  EXPECT_NE(
      error(
          R"({"source": "simulated", "channels": 2, "sample_rate_hz": 1000, "frame_samples": 5, "flat_channel_uv": 0.5})")
          .find("at input_range_uv: missing required key"),
      std::string::npos);
  EXPECT_NE(
      error(
          R"({"source": "simulated", "sample_rate_hz": 1000, "frame_samples": 5, "flat_channel_uv": 0.5, "channels": 2, "input_range_uv": 1e7})")
          .find("at input_range_uv: value"),
      std::string::npos);
}

TEST(Gateway, ReframesContiguousBlocksExactly) {
  Gateway gw(config(2, 1000, 4));
  Collector out;
  for (std::uint64_t first = 0; first < 12; first += 3) {
    ASSERT_EQ(gw.push(block(first, 3, 2, 1000, tag), out.sink()), "");
  }
  ASSERT_EQ(out.frames.size(), 3u);
  for (std::size_t f = 0; f < 3; ++f) {
    const auto& fr = out.frames[f];
    EXPECT_EQ(fr.first_index, 4 * f);
    ASSERT_EQ(fr.samples.size(), 8u);
    for (int s = 0; s < 4; ++s) {
      for (int c = 0; c < 2; ++c) {
        EXPECT_EQ(fr.samples[static_cast<std::size_t>(s * 2 + c)],
                  tag(4 * f + static_cast<std::uint64_t>(s), c));
      }
    }
    // The timestamp of the frame's first sample: its block's time + offset inside the block.
    EXPECT_EQ(fr.timestamp_ns, 1'000'000'000 + static_cast<std::int64_t>(4 * f) * 1'000'000);
  }
  EXPECT_EQ(gw.counters().frames, 3u);
  EXPECT_EQ(gw.counters().samples, 12u);
  EXPECT_EQ(gw.counters().gaps, 0u);
  EXPECT_EQ(gw.counters().rejected_blocks, 0u);
}

TEST(Gateway, ALongBlockMakesSeveralFramesAndKeepsTheRest) {
  Gateway gw(config(1, 2000, 4));
  Collector out;
  ASSERT_EQ(gw.push(block(100, 10, 1, 2000, tag), out.sink()), "");
  ASSERT_EQ(out.frames.size(), 2u);
  EXPECT_EQ(out.frames[0].first_index, 100u);
  EXPECT_EQ(out.frames[1].first_index, 104u);
  // 500 µs per sample at 2 kHz.
  EXPECT_EQ(out.frames[1].timestamp_ns - out.frames[0].timestamp_ns, 2'000'000);
  ASSERT_EQ(gw.push(block(110, 2, 1, 2000, tag), out.sink()), "");
  ASSERT_EQ(out.frames.size(), 3u);
  EXPECT_EQ(out.frames[2].first_index, 108u);
  EXPECT_EQ(out.frames[2].samples,
            (std::vector<float>{tag(108, 0), tag(109, 0), tag(110, 0), tag(111, 0)}));
}

TEST(Gateway, RejectsAWrongChannelCount) {
  Gateway gw(config(2, 1000, 4));
  Collector out;
  EXPECT_EQ(gw.push(block(0, 4, 3, 1000, tag), out.sink()), "block has 3 channels, configured 2");
  EXPECT_TRUE(out.frames.empty());
  EXPECT_EQ(gw.counters().rejected_blocks, 1u);
  EXPECT_EQ(gw.counters().samples, 0u);
}

TEST(Gateway, RejectsASampleRateMismatchBeyondTheTolerance) {
  Gateway gw(config(1, 1000, 4));
  Collector out;
  const auto msg = gw.push(block(0, 4, 1, 1001, tag), out.sink());
  EXPECT_NE(msg.find("block sample rate 1001"), std::string::npos) << msg;
  EXPECT_NE(msg.find("configured 1000"), std::string::npos) << msg;
  EXPECT_EQ(gw.counters().rejected_blocks, 1u);
  // A relative difference of 1e-7 is a clock rounding, not a mismatch.
  EXPECT_EQ(gw.push(block(0, 4, 1, 1000.0001, tag), out.sink()), "");
  EXPECT_EQ(out.frames.size(), 1u);
  EXPECT_NE(gw.push(block(4, 4, 1, 999.99, tag), out.sink()), "");
  EXPECT_EQ(gw.counters().rejected_blocks, 2u);
}

TEST(Gateway, RejectsARaggedBlock) {
  Gateway gw(config(2, 1000, 4));
  Collector out;
  auto b = block(0, 4, 2, 1000, tag);
  b.samples.pop_back();
  EXPECT_EQ(gw.push(b, out.sink()), "block length not a multiple of the channel count");
  EXPECT_EQ(gw.counters().rejected_blocks, 1u);
}

TEST(Gateway, NonFiniteSampleIsRejectedWithItsIndexAndChannel) {
  Gateway gw(config(3, 1000, 2));
  Collector out;
  auto b = block(500, 4, 3, 1000, tag);
  b.samples[2 * 3 + 1] = std::numeric_limits<float>::quiet_NaN();  // sample 502, channel 1
  EXPECT_EQ(gw.push(b, out.sink()), "non-finite sample at index 502 channel 1");
  auto c = block(500, 4, 3, 1000, tag);
  c.samples[3 * 3 + 2] = -std::numeric_limits<float>::infinity();  // sample 503, channel 2
  EXPECT_EQ(gw.push(c, out.sink()), "non-finite sample at index 503 channel 2");
  // Rejected whole: nothing emitted, nothing counted as acquired.
  EXPECT_TRUE(out.frames.empty());
  EXPECT_EQ(gw.counters().samples, 0u);
  EXPECT_EQ(gw.counters().rejected_blocks, 2u);
}

TEST(Gateway, ASampleBeyondTheInputRangeIsRejectedWithItsValueIndexAndChannel) {
  // One foreign frame at 3e38 uV is finite: only the amplifier's range tells it from EMG.
  Gateway gw(config(2, 1000, 2));
  Collector out;
  auto b = block(500, 5, 2, 1000, [](std::uint64_t, int) { return 3e38f; });
  EXPECT_EQ(gw.push(b, out.sink()),
            "sample 3e+38 uV beyond the input range +-1e+06 uV at index 500 channel 0");
  auto c = block(500, 4, 2, 1000, tag);
  c.samples[5] = -1.5e6f;  // sample 502, channel 1
  EXPECT_EQ(gw.push(c, out.sink()),
            "sample -1.5e+06 uV beyond the input range +-1e+06 uV at index 502 channel 1");
  EXPECT_TRUE(out.frames.empty());
  EXPECT_EQ(gw.counters().rejected_blocks, 2u);
  EXPECT_EQ(gw.counters().out_of_range_blocks, 2u);
  // The range itself is the amplifier's full scale: accepted.
  auto edge = block(500, 2, 2, 1000, [](std::uint64_t i, int ch) {
    return (i + static_cast<std::uint64_t>(ch)) % 2 ? 1e6f : -1e6f;
  });
  EXPECT_EQ(gw.push(edge, out.sink()), "");
  ASSERT_EQ(out.frames.size(), 1u);
  EXPECT_EQ(gw.counters().out_of_range_blocks, 2u);
  // A gateway without a range would accept anything: refused at construction.
  auto no_range = config(1, 1000, 2);
  no_range.input_range_uv = 0;
  EXPECT_THROW(Gateway{no_range}, std::invalid_argument);
}

TEST(Gateway, ARejectedBlockLeavesAGapBehind) {
  Gateway gw(config(1, 1000, 4));
  Collector out;
  ASSERT_EQ(gw.push(block(0, 4, 1, 1000, tag), out.sink()), "");
  auto bad = block(4, 4, 1, 1000, tag);
  bad.samples[0] = std::numeric_limits<float>::infinity();
  EXPECT_NE(gw.push(bad, out.sink()), "");
  ASSERT_EQ(gw.push(block(8, 4, 1, 1000, tag), out.sink()), "");
  EXPECT_EQ(gw.counters().gaps, 1u);
  EXPECT_EQ(gw.counters().missing_samples, 4u);
  ASSERT_EQ(out.frames.size(), 2u);
  EXPECT_EQ(out.frames[1].first_index, 8u);
}

TEST(Gateway, AFrameNeverSpansAGap) {
  Gateway gw(config(2, 1000, 4));
  Collector out;
  ASSERT_EQ(gw.push(block(0, 3, 2, 1000, tag), out.sink()), "");
  EXPECT_TRUE(out.frames.empty());
  // Samples 3 and 4 lost.
  ASSERT_EQ(gw.push(block(5, 6, 2, 1000, tag), out.sink()), "");
  ASSERT_EQ(out.frames.size(), 2u);
  // The samples before the gap leave as a short frame…
  EXPECT_EQ(out.frames[0].first_index, 0u);
  EXPECT_EQ(out.frames[0].samples.size(), 3u * 2u);
  EXPECT_EQ(out.frames[0].samples.back(), tag(2, 1));
  // …and the next frame starts at the first sample after it, with that block's timestamp.
  EXPECT_EQ(out.frames[1].first_index, 5u);
  EXPECT_EQ(out.frames[1].samples.front(), tag(5, 0));
  EXPECT_EQ(out.frames[1].timestamp_ns, 1'000'000'000 + 5'000'000);
  EXPECT_EQ(gw.counters().gaps, 1u);
  EXPECT_EQ(gw.counters().missing_samples, 2u);
  // Every frame is index-contiguous inside.
  for (const auto& f : out.frames) {
    for (std::size_t s = 0; s < f.samples.size() / 2; ++s)
      EXPECT_EQ(f.samples[2 * s], tag(f.first_index + s, 0));
  }
}

TEST(Gateway, AGapAtAFrameBoundaryEmitsNoEmptyFrame) {
  Gateway gw(config(1, 1000, 4));
  Collector out;
  ASSERT_EQ(gw.push(block(0, 4, 1, 1000, tag), out.sink()), "");
  ASSERT_EQ(gw.push(block(10, 4, 1, 1000, tag), out.sink()), "");
  ASSERT_EQ(out.frames.size(), 2u);
  EXPECT_EQ(out.frames[1].first_index, 10u);
  EXPECT_EQ(out.frames[1].samples.size(), 4u);
  EXPECT_EQ(gw.counters().gaps, 1u);
  EXPECT_EQ(gw.counters().missing_samples, 6u);
}

TEST(Gateway, AnIndexGoingBackIsNotAGapButIsNotJoinedEither) {
  Gateway gw(config(1, 1000, 4));
  Collector out;
  ASSERT_EQ(gw.push(block(0, 2, 1, 1000, tag), out.sink()), "");
  ASSERT_EQ(gw.push(block(0, 4, 1, 1000, tag), out.sink()), "");  // source restarted
  EXPECT_EQ(gw.counters().gaps, 0u);
  ASSERT_EQ(out.frames.size(), 2u);
  EXPECT_EQ(out.frames[0].samples.size(), 2u);
  EXPECT_EQ(out.frames[1].first_index, 0u);
  EXPECT_EQ(out.frames[1].samples.size(), 4u);
}

TEST(Gateway, CountsClippedSamplesPerFrameAndInTotal) {
  Gateway gw(config(2, 1000, 3));
  Collector out;
  auto b = block(0, 6, 2, 1000, [](std::uint64_t, int) { return 10.0f; });
  b.adc_limit = 100.0f;
  b.samples[0] = 100.0f;   // at the limit: clipped
  b.samples[3] = -100.0f;  // at the negative limit: clipped
  b.samples[5] = 99.99f;   // just inside: not clipped
  b.samples[8] = -250.0f;  // beyond: clipped (second frame)
  ASSERT_EQ(gw.push(b, out.sink()), "");
  ASSERT_EQ(out.frames.size(), 2u);
  EXPECT_EQ(out.frames[0].clipped, 2u);
  EXPECT_EQ(out.frames[1].clipped, 1u);
  EXPECT_EQ(gw.counters().clipped, 3u);
  // Without a known ADC limit nothing can be called clipped.
  auto c = block(6, 3, 2, 1000, [](std::uint64_t, int) { return 1e6f; });
  ASSERT_EQ(gw.push(c, out.sink()), "");
  EXPECT_EQ(out.frames.back().clipped, 0u);
  EXPECT_EQ(gw.counters().clipped, 3u);
}

TEST(Gateway, FlagsAFlatChannelAfterOneSecond) {
  // 200 Hz: the flat check runs on every 200 samples.
  Gateway gw(config(2, 200, 10, 0.5));
  Collector out;
  const auto live_and_flat = [](std::uint64_t i, int c) {
    return c == 0 ? static_cast<float>(50.0 * std::sin(0.3 * static_cast<double>(i))) : 0.49f;
  };
  ASSERT_EQ(gw.push(block(0, 199, 2, 200, live_and_flat), out.sink()), "");
  EXPECT_EQ(gw.counters().flat, (std::vector<bool>{false, false}))
      << "no verdict before a full second";
  ASSERT_EQ(gw.push(block(199, 1, 2, 200, live_and_flat), out.sink()), "");
  EXPECT_EQ(gw.counters().flat, (std::vector<bool>{false, true}));
  // RMS exactly at the threshold is not flat; the verdict is per 1 s window.
  ASSERT_EQ(gw.push(block(200, 200, 2, 200, [](std::uint64_t, int) { return 0.5f; }), out.sink()),
            "");
  EXPECT_EQ(gw.counters().flat, (std::vector<bool>{false, false}));
  ASSERT_EQ(
      gw.push(block(400, 200, 2, 200, [](std::uint64_t, int c) { return c == 0 ? 0.0f : 3.0f; }),
              out.sink()),
      "");
  EXPECT_EQ(gw.counters().flat, (std::vector<bool>{true, false}));
}

TEST(Gateway, FlatThresholdZeroNeverFlags) {
  Gateway gw(config(1, 200, 10, 0.0));
  Collector out;
  ASSERT_EQ(gw.push(block(0, 400, 1, 200, [](std::uint64_t, int) { return 0.0f; }), out.sink()),
            "");
  EXPECT_EQ(gw.counters().flat, (std::vector<bool>{false}));
}

}  // namespace
