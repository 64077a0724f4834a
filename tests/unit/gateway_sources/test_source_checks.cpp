// What happens to bad input on its way from a source through the gateway: the file-source config
// (strict, paths relative to the config), NaN/Inf, a wrong channel count, a sample-rate mismatch,
// sequence gaps, clipping and flat channels — each a clear error or a health flag.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "rehab/common/config.hpp"
#include "rehab/gateway/health.hpp"
#include "test_util.hpp"

namespace rehab::gateway::test {
namespace {

using std::chrono::milliseconds;

GatewayConfig load_text(const std::string& text, const std::string& file) {
  const auto json = config::parse_json_text(text, file);
  return load_gateway_config(config::JsonObject(json, file));
}

std::string load_error(const std::string& text) {
  try {
    load_text(text, (work_dir() / "gw.json").string());
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

const std::string kFileHead =
    R"({"source": "file", "channels": 2, "sample_rate_hz": 1000, "frame_samples": 10, "flat_channel_uv": 0.5, "input_range_uv": 5000, "file": )";

GatewayConfig gateway_config(int channels, double fs, int frame) {
  GatewayConfig c;
  c.source = "file";
  c.channels = channels;
  c.sample_rate_hz = fs;
  c.frame_samples = frame;
  c.flat_channel_uv = 0.5;
  c.input_range_uv = 5000;
  return c;
}

// A source that hands over prepared blocks (a device backend, say).
class ScriptedSource : public EmgSource {
 public:
  bool next(SourceBlock& out, milliseconds) override {
    if (blocks.empty()) return false;
    out = blocks.front();
    blocks.erase(blocks.begin());
    return true;
  }
  std::vector<SourceBlock> blocks;
};

SourceBlock block(std::uint64_t first, int channels, std::size_t n, float value = 10.0f,
                  double fs = 1000) {
  SourceBlock b;
  b.first_index = first;
  b.timestamp_ns = static_cast<std::int64_t>(first) * 1'000'000;
  b.sample_rate_hz = fs;
  b.channels = channels;
  for (std::size_t i = 0; i < n * static_cast<std::size_t>(channels); ++i) {
    b.samples.push_back(i % 2 == 0 ? value : -value);
  }
  return b;
}

TEST(SourceConfig, FileSourceLoadedWithPathRelativeToTheConfig) {
  const auto dir = work_dir();
  const auto file = (dir / "sub" / "gw.json").string();
  const auto cfg =
      load_text(kFileHead + R"({"path": "../rec/emg.csv", "columns": [3, 1], "sample_rate_hz": 1000,
      "scale_uv": 0.5, "offset": 2048, "adc_limit_uv": 1000, "block_samples": 4, "at_end": "loop"}})",
                file);
  EXPECT_EQ(cfg.source, "file");
  EXPECT_EQ(cfg.file.path, (dir / "rec" / "emg.csv").lexically_normal().string());
  EXPECT_EQ(cfg.file.columns, (std::vector<int>{3, 1}));
  EXPECT_EQ(cfg.file.scale_uv, 0.5);
  EXPECT_EQ(cfg.file.offset, 2048);
  EXPECT_EQ(cfg.file.adc_limit_uv, 1000);
  EXPECT_EQ(cfg.file.block_samples, 4);
  EXPECT_EQ(cfg.file.at_end, AtEnd::kLoop);
  // Optional keys: every column, no offset, no clipping limit, blocks of one frame.
  const auto minimal =
      load_text(kFileHead + R"({"path": "/data/emg.txt", "sample_rate_hz": 1000, "scale_uv": 1,
      "at_end": "stop"}})",
                file);
  EXPECT_EQ(minimal.file.path, "/data/emg.txt");
  EXPECT_TRUE(minimal.file.columns.empty());
  EXPECT_EQ(minimal.file.offset, 0);
  EXPECT_EQ(minimal.file.adc_limit_uv, 0);
  EXPECT_EQ(minimal.file.block_samples, 10);
  EXPECT_EQ(minimal.file.at_end, AtEnd::kStop);
}

TEST(SourceConfig, BadFileSourceConfigsNameTheKey) {
  const std::string ok_tail = R"("sample_rate_hz": 1000, "scale_uv": 1, "at_end": "stop"}})";
  struct Case {
    std::string text;
    std::string expected;
  };
  const std::vector<Case> cases{
      {kFileHead + R"({"path": "a.txt", "sample_rate_hz": 2000, "scale_uv": 1, "at_end": "stop"}})",
       "file.sample_rate_hz: the recording's rate 2000.000000 Hz differs from the gateway's "
       "sample_rate_hz 1000.000000 Hz"},
      {kFileHead + R"({"path": "a.txt", "columns": [1], )" + ok_tail,
       "file.columns: 1 column(s) chosen for 2 channel(s)"},
      {kFileHead + R"({"path": "a.txt", "columns": [1, 2.5], )" + ok_tail,
       "file.columns: entry 1 is not a whole"},
      {kFileHead + R"({"path": "a.txt", "columns": [0, 1], )" + ok_tail, "file.columns[0]"},
      {kFileHead + R"({"path": "a.txt", "sample_rate_hz": 1000, "scale_uv": 0, "at_end": "stop"}})",
       "file.scale_uv: must not be 0"},
      {kFileHead +
           R"({"path": "a.txt", "sample_rate_hz": 1000, "scale_uv": 1, "at_end": "rewind"}})",
       "file.at_end: value \"rewind\" is not allowed; allowed: \"loop\", \"stop\""},
      {kFileHead +
           R"({"path": "a.txt", "sample_rate_hz": 1000, "scale_uv": 1, "at_end": "stop", "gain": 2}})",
       "gain"},
      {kFileHead + R"({"path": "", )" + ok_tail, "file.path: must name the recording"},
      {kFileHead + R"({"sample_rate_hz": 1000, "scale_uv": 1, "at_end": "stop"}})",
       "file.path: missing required key"},
      {R"({"source": "file", "channels": 1, "sample_rate_hz": 1000, "frame_samples": 10, "flat_channel_uv": 0.5, "input_range_uv": 5000})",
       "file: missing required key"},
      {R"({"source": "simulated", "channels": 1, "sample_rate_hz": 1000, "frame_samples": 10, "flat_channel_uv": 0.5, "input_range_uv": 5000,
           "file": {}})",
       "only allowed with \"source\": \"file\""},
      {R"({"source": "device", "channels": 1, "sample_rate_hz": 1000, "frame_samples": 10, "flat_channel_uv": 0.5, "input_range_uv": 5000})",
       "allowed: \"simulated\", \"file\""},
  };
  for (const auto& c : cases) {
    const auto e = load_error(c.text);
    EXPECT_NE(e.find(c.expected), std::string::npos) << "got: " << e << "\nfor: " << c.text;
    EXPECT_NE(e.find("gw.json"), std::string::npos) << e;
  }
}

TEST(SourceConfig, DeployExampleLoads) {
  const std::string file =
      std::string(GATEWAY_SOURCES_DEPLOY_DIR) + "/gateway/file_replay_1khz.json";
  const auto json = config::load_json_file(file);
  const auto cfg = load_gateway_config(config::JsonObject(json, file));
  EXPECT_EQ(cfg.source, "file");
  EXPECT_EQ(cfg.channels, 1);
  EXPECT_EQ(cfg.file.sample_rate_hz, cfg.sample_rate_hz);
  EXPECT_TRUE(std::filesystem::path(cfg.file.path).is_absolute());
}

TEST(SourceChecks, NanInARecordingNeverReachesTheGateway) {
  FakeClock clock;
  const auto cfg = gateway_config(1, 1000, 4);
  FileEmgSource source(
      file_config(write_file("rec.txt", "1\n-1\nnan\n1\n-1\ninf\n1\n-1\n1\n"), 1000, 4), clock, 1);
  Gateway gw(cfg);
  HealthMonitor monitor(2);
  std::vector<float> published;
  for (const auto& b : drain(source)) {
    EXPECT_EQ(gw.push(b,
                      [&](const Frame& f) {
                        published.insert(published.end(), f.samples.begin(), f.samples.end());
                      }),
              "");
  }
  // 7 finite samples: one frame of 4 published, 3 waiting for the next frame.
  EXPECT_EQ(published, (std::vector<float>{1, -1, 1, -1}));
  EXPECT_EQ(gw.counters().samples, 7u);
  EXPECT_EQ(gw.counters().rejected_blocks, 0u);
  EXPECT_EQ(source.counters().non_finite, 2u);
  const auto h = monitor.assess(gw.counters(), source);
  EXPECT_TRUE(h.degraded);
  EXPECT_NE(h.detail.find("the source reported input problems"), std::string::npos) << h.detail;
  EXPECT_NE(h.detail.find("2 lines skipped (0 corrupted, 0 ragged, 2 NaN/Inf"), std::string::npos)
      << h.detail;
}

TEST(SourceChecks, NanFromADeviceRejectsTheBlockNamingTheSample) {
  Gateway gw(gateway_config(2, 1000, 5));
  auto b = block(100, 2, 5);
  b.samples[7] = std::numeric_limits<float>::quiet_NaN();
  int frames = 0;
  EXPECT_EQ(gw.push(b, [&](const Frame&) { ++frames; }),
            "non-finite sample at index 103 channel 1");
  b.samples[7] = -std::numeric_limits<float>::infinity();
  EXPECT_EQ(gw.push(b, [&](const Frame&) { ++frames; }),
            "non-finite sample at index 103 channel 1");
  EXPECT_EQ(frames, 0);
  EXPECT_EQ(gw.counters().rejected_blocks, 2u);
  EXPECT_EQ(gw.counters().samples, 0u);
  ScriptedSource src;
  HealthMonitor monitor(3);
  const auto h = monitor.assess(gw.counters(), src, "non-finite sample at index 103 channel 1");
  EXPECT_TRUE(h.degraded);
  EXPECT_EQ(
      h.detail.rfind("blocks rejected (non-finite sample at index 103 channel 1) | frames 0", 0),
      0u)
      << h.detail;
}

TEST(SourceChecks, WrongChannelCountIsRejectedWithBothCounts) {
  FakeClock clock;
  // No channel check at construction (0): the recording has 2 columns, the gateway wants 1.
  FileEmgSource source(file_config(write_file("rec.csv", "1,2\n3,4\n5,6\n"), 1000, 3), clock, 0);
  Gateway gw(gateway_config(1, 1000, 3));
  SourceBlock b;
  ASSERT_TRUE(source.next(b, milliseconds(100)));
  EXPECT_EQ(gw.push(b, [](const Frame&) { ADD_FAILURE() << "frame from a rejected block"; }),
            "block has 2 channels, configured 1");
  // The same mismatch is caught at start-up when the gateway passes its channel count.
  EXPECT_THROW(FileEmgSource(file_config(source.config().path, 1000, 3), clock, 1),
               config::ConfigError);
}

TEST(SourceChecks, SampleRateMismatchIsRejectedWithBothRates) {
  FakeClock clock;
  FileEmgSource source(file_config(write_file("rec.txt", "1\n2\n3\n"), 2000, 3), clock, 1);
  Gateway gw(gateway_config(1, 1000, 3));
  SourceBlock b;
  ASSERT_TRUE(source.next(b, milliseconds(100)));
  const auto why = gw.push(b, [](const Frame&) { ADD_FAILURE() << "frame from a rejected block"; });
  EXPECT_NE(why.find("block sample rate 2000"), std::string::npos) << why;
  EXPECT_NE(why.find("configured 1000"), std::string::npos) << why;
  EXPECT_EQ(gw.counters().rejected_blocks, 1u);
}

TEST(SourceChecks, SequenceGapsAreCountedFlaggedAndNeverSpannedByAFrame) {
  Gateway gw(gateway_config(1, 1000, 10));
  HealthMonitor monitor(2);
  ScriptedSource src;
  std::vector<std::pair<std::uint64_t, std::size_t>> frames;  // first index, samples
  const auto emit = [&](const Frame& f) { frames.emplace_back(f.first_index, f.samples.size()); };
  ASSERT_EQ(gw.push(block(0, 1, 15), emit), "");
  EXPECT_FALSE(monitor.assess(gw.counters(), src).degraded);
  ASSERT_EQ(gw.push(block(20, 1, 10), emit), "");  // samples 15..19 lost
  EXPECT_EQ(gw.counters().gaps, 1u);
  EXPECT_EQ(gw.counters().missing_samples, 5u);
  EXPECT_EQ(frames,
            (std::vector<std::pair<std::uint64_t, std::size_t>>{{0, 10}, {10, 5}, {20, 10}}));
  auto h = monitor.assess(gw.counters(), src);
  EXPECT_TRUE(h.degraded);
  EXPECT_NE(h.detail.find("samples missing | frames 3, gaps 1 (5 samples missing)"),
            std::string::npos)
      << h.detail;
  // Held for 2 reports, then clear while no new gap comes.
  EXPECT_TRUE(monitor.assess(gw.counters(), src).degraded);
  h = monitor.assess(gw.counters(), src);
  EXPECT_FALSE(h.degraded) << h.detail;
  EXPECT_EQ(h.detail.rfind("frames 3, gaps 1 (5 samples missing)", 0), 0u) << h.detail;
}

TEST(SourceChecks, ClippingAndFlatChannelsFromARecording) {
  FakeClock clock;
  std::string text;
  // Channel 1: ±100 µV with two samples at the ADC limit; channel 2: an electrode off (0 µV).
  for (int i = 0; i < 1000; ++i)
    text += std::to_string(i == 10 || i == 500 ? 2000 : (i % 2 ? 100 : -100)) + ",0\n";
  auto fc = file_config(write_file("rec.csv", text), 1000, 25);
  fc.adc_limit_uv = 2000;
  FileEmgSource source(fc, clock, 2);
  Gateway gw(gateway_config(2, 1000, 50));
  HealthMonitor monitor(1);
  std::uint32_t clipped_in_frames = 0;
  for (const auto& b : drain(source)) {
    ASSERT_EQ(gw.push(b, [&](const Frame& f) { clipped_in_frames += f.clipped; }), "");
  }
  EXPECT_EQ(gw.counters().clipped, 2u);
  EXPECT_EQ(clipped_in_frames, 2u);
  EXPECT_EQ(gw.counters().flat, (std::vector<bool>{false, true}));
  const auto h = monitor.assess(gw.counters(), source);
  EXPECT_TRUE(h.degraded);
  EXPECT_EQ(h.detail.rfind("flat channel(s) 1 (electrode off?); clipping; source ended | ", 0), 0u)
      << h.detail;
  EXPECT_NE(h.detail.find("clipped samples 2, flat channels 1; file rec.csv: 1000 samples "
                          "replayed, 0 lines skipped"),
            std::string::npos)
      << h.detail;
}

TEST(SourceChecks, HealthyStreamIsOk) {
  FakeClock clock;
  std::string text;
  for (int i = 0; i < 2000; ++i) text += std::to_string(i % 2 ? 50 : -50) + "\n";
  FileEmgSource source(file_config(write_file("rec.txt", text), 1000, 10, AtEnd::kLoop), clock, 1);
  Gateway gw(gateway_config(1, 1000, 10));
  HealthMonitor monitor(1);
  SourceBlock b;
  for (int k = 0; k < 300; ++k) {
    ASSERT_TRUE(source.next(b, milliseconds(100)));
    ASSERT_EQ(gw.push(b, [](const Frame&) {}), "");
  }
  const auto h = monitor.assess(gw.counters(), source);
  EXPECT_FALSE(h.degraded) << h.detail;
  EXPECT_NE(h.detail.find("frames 300, gaps 0 (0 samples missing), rejected blocks 0, clipped "
                          "samples 0, flat channels none"),
            std::string::npos)
      << h.detail;
  EXPECT_NE(h.detail.find("looped 1x"), std::string::npos) << h.detail;
  EXPECT_THROW(HealthMonitor(0), std::invalid_argument);
}

}  // namespace
}  // namespace rehab::gateway::test
