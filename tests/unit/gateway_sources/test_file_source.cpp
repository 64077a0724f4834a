// The recorded-file source: parsing (separators, comments, CRLF, chosen columns), corrupted lines
// skipped and counted, start-up errors, real-time pacing in virtual time, loop / stop at the end,
// and a replay of a real recording.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <sstream>

#include "rehab/common/config.hpp"
#include "test_util.hpp"

namespace rehab::gateway::test {
namespace {

using std::chrono::milliseconds;

std::string error_of(const FileSourceConfig& c, int expected_channels = 0) {
  FakeClock clock;
  try {
    FileEmgSource s(c, clock, expected_channels);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

struct SeparatorCase {
  const char* name;
  const char* text;
};

class Separators : public ::testing::TestWithParam<SeparatorCase> {};

TEST_P(Separators, DetectedAndParsed) {
  FakeClock clock;
  FileEmgSource source(file_config(write_file("rec.txt", GetParam().text), 1000, 2), clock);
  ASSERT_EQ(source.channels(), 2);
  const auto all = concat(drain(source));
  EXPECT_EQ(all, (std::vector<float>{1.5f, -2, 3, 4.25f, -5e-3f, 6}));
  EXPECT_EQ(source.counters().skipped(), 0u);
}

INSTANTIATE_TEST_SUITE_P(FileSource, Separators,
                         ::testing::Values(SeparatorCase{"comma", "1.5,-2\n3,4.25\n-5e-3,6\n"},
                                           SeparatorCase{"comma_spaces",
                                                         " 1.5 , -2\n3 ,4.25\n-5e-3,  6\n"},
                                           SeparatorCase{"tab", "1.5\t-2\n3\t4.25\n-5e-3\t6\n"},
                                           SeparatorCase{"spaces", "1.5 -2\n  3    4.25\n-5e-3 6"}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(FileSource, CommentsBlankLinesAndCrlf) {
  FakeClock clock;
  const auto path = write_file("rec.txt",
                               "# Sampling Rate (Hz):= 1000\r\n# Labels:= EMG\r\n\r\n10\r\n  # "
                               "mid-file note\r\n20\r\n\r\n30\r\n");
  FileEmgSource source(file_config(path, 1000, 2), clock);
  EXPECT_EQ(concat(drain(source)), (std::vector<float>{10, 20, 30}));
  EXPECT_EQ(source.counters().comments, 5u);
  EXPECT_EQ(source.counters().samples, 3u);
  EXPECT_EQ(source.counters().skipped(), 0u);
}

TEST(FileSource, OffsetAndScaleGiveMicrovolts) {
  FakeClock clock;
  auto c = file_config(write_file("rec.txt", "2048\n4095\n0\n2100\n"), 1000, 4);
  c.offset = 2048;
  c.scale_uv = 0.5;
  FileEmgSource source(c, clock);
  EXPECT_EQ(concat(drain(source)), (std::vector<float>{0, 1023.5f, -1024, 26}));
}

TEST(FileSource, ChosenColumnsInChannelOrder) {
  FakeClock clock;
  auto c = file_config(write_file("rec.csv", "t,a,b,c\n0.000,1,2,3\n0.001,4,5,6\n"), 1000, 8);
  c.columns = {4, 2};
  FileEmgSource source(c, clock, 2);
  EXPECT_EQ(source.channels(), 2);
  EXPECT_EQ(concat(drain(source)), (std::vector<float>{3, 1, 6, 4}));
  // The header row of names is not a sample: skipped and counted as corrupted.
  EXPECT_EQ(source.counters().corrupted, 1u);
}

TEST(FileSource, CorruptedLinesAreSkippedCountedAndNamed) {
  FakeClock clock;
  const std::string text =
      "1,1\n"       // 1
      "2,x\n"       // 2 corrupted
      "3,3\n"       // 3
      "4,4,4\n"     // 4 ragged
      "5\n"         // 5 ragged
      "nan,6\n"     // 6 NaN
      "7,-inf\n"    // 7 Inf
      "8,1e300\n"   // 8 finite, but not as a float in µV
      ",9\n"        // 9 empty field
      "10,10\r\n";  // 10
  auto c = file_config(write_file("rec.txt", text), 1000, 3);
  c.scale_uv = 10;
  FileEmgSource source(c, clock);
  const auto blocks = drain(source);
  EXPECT_EQ(concat(blocks), (std::vector<float>{10, 10, 30, 30, 100, 100}));
  const auto& n = source.counters();
  EXPECT_EQ(n.lines, 10u);
  EXPECT_EQ(n.samples, 3u);
  EXPECT_EQ(n.corrupted, 2u);
  EXPECT_EQ(n.ragged, 2u);
  EXPECT_EQ(n.non_finite, 3u);
  EXPECT_EQ(n.skipped(), 7u);
  EXPECT_EQ(source.input_problems(), 7u);
  // Skipped lines take no sample index: the stream stays continuous.
  ASSERT_EQ(blocks.size(), 1u);
  EXPECT_EQ(blocks[0].first_index, 0u);
  EXPECT_EQ(source.last_skip(), c.path + ":9: field 1 is not a number");
  const auto detail = source.health_detail();
  EXPECT_NE(
      detail.find(
          "7 lines skipped (2 corrupted, 2 ragged, 3 NaN/Inf, 0 missing column; last at line 9)"),
      std::string::npos)
      << detail;
  EXPECT_NE(detail.find("recording ended"), std::string::npos) << detail;
}

TEST(FileSource, FloatOverflowNamedInLastSkip) {
  FakeClock clock;
  const auto path = write_file("rec.txt", "1\n1e300\n");
  FileEmgSource source(file_config(path, 1000, 4), clock);
  drain(source);
  EXPECT_EQ(source.last_skip(), path + ":2: value out of range once scaled to uV");
}

TEST(FileSource, RandomGarbageNeverCrashesAndEveryLineIsAccounted) {
  std::mt19937 rng(1234);
  std::string text = "0,0\n";
  std::uniform_int_distribution<int> byte(0, 255), len(0, 40), kind(0, 3);
  int good = 1;
  for (int i = 0; i < 3000; ++i) {
    if (kind(rng) == 0) {
      text += std::to_string(i) + "," + std::to_string(-i) + "\n";
      ++good;
    } else {
      std::string line;
      for (int k = len(rng); k > 0; --k) {
        const char ch = static_cast<char>(byte(rng));
        if (ch != '\n') line += ch;
      }
      text += line + "\n";
    }
  }
  FakeClock clock;
  FileEmgSource source(file_config(write_file("garbage.txt", text), 1000, 16), clock);
  const auto all = concat(drain(source));
  const auto& n = source.counters();
  EXPECT_EQ(n.lines, n.samples + n.comments + n.skipped());
  // Random bytes can form a number now and then; every line written as a sample must be there.
  EXPECT_GE(n.samples, static_cast<std::uint64_t>(good));
  EXPECT_EQ(all.size(), 2 * n.samples);
  for (float v : all) EXPECT_TRUE(std::isfinite(v));
}

TEST(FileSource, StartupErrorsNameTheFileAndWhy) {
  const auto dir = work_dir();
  EXPECT_NE(
      error_of(file_config((dir / "absent.txt").string(), 1000, 4)).find("absent.txt: cannot open"),
      std::string::npos);
  EXPECT_NE(error_of(file_config(dir.string(), 1000, 4)).find("is a folder"), std::string::npos);
  const auto only_comments = write_file("comments.txt", "# a\n\n# b\nchannel\n");
  EXPECT_NE(
      error_of(file_config(only_comments, 1000, 4)).find("comments.txt: no samples in 4 line(s)"),
      std::string::npos);
  EXPECT_NE(
      error_of(file_config(write_file("empty.txt", ""), 1000, 4)).find("no samples in 0 line(s)"),
      std::string::npos);

  auto missing = file_config(write_file("two.csv", "# x\n1,2\n3,4\n"), 1000, 4);
  missing.columns = {1, 5};
  EXPECT_NE(error_of(missing).find(
                "two.csv: line 2: column 5 selected but the input has only 2 field(s)"),
            std::string::npos)
      << error_of(missing);
  auto zero = missing;
  zero.columns = {0};
  EXPECT_NE(error_of(zero).find("1-based"), std::string::npos);

  const auto three = write_file("three.csv", "1,2,3\n");
  EXPECT_NE(
      error_of(file_config(three, 1000, 4), 2)
          .find("line 1 has 3 value(s) per sample, the gateway is configured for 2 channel(s)"),
      std::string::npos);
  const auto nine = write_file("nine.csv", "1,2,3,4,5,6,7,8,9\n");
  EXPECT_NE(error_of(file_config(nine, 1000, 4)).find("more than the 8 channels"),
            std::string::npos);
  EXPECT_NE(error_of(file_config(three, 1000, 0)).find("block_samples"), std::string::npos);
  EXPECT_NE(error_of(file_config(three, 0, 4)).find("sample rate"), std::string::npos);
}

TEST(FileSource, PacedInRealTimeWithExactTimestamps) {
  FakeClock clock;
  std::string text;
  for (int i = 0; i < 100; ++i) text += std::to_string(i) + "\n";
  FileEmgSource source(file_config(write_file("rec.txt", text), 1000, 10), clock);
  const std::int64_t t0 = clock.steady;
  SourceBlock b;

  // Block k is released when its last sample would have been acquired: t0 + (k+1)·10 ms.
  ASSERT_TRUE(source.next(b, milliseconds(100)));
  EXPECT_EQ(clock.steady - t0, 10'000'000);
  EXPECT_EQ(b.timestamp_ns, FakeClock::kWallAtZero + t0);
  EXPECT_EQ(b.first_index, 0u);
  EXPECT_EQ(b.sample_rate_hz, 1000);
  EXPECT_EQ(b.channels, 1);
  EXPECT_EQ(b.samples.size(), 10u);
  EXPECT_EQ(b.samples.front(), 0);

  // A timeout shorter than the wait returns false after exactly the timeout, without the block.
  ASSERT_FALSE(source.next(b, milliseconds(4)));
  EXPECT_EQ(clock.steady - t0, 14'000'000);
  ASSERT_TRUE(source.next(b, milliseconds(100)));
  EXPECT_EQ(clock.steady - t0, 20'000'000);
  EXPECT_EQ(b.first_index, 10u);
  EXPECT_EQ(b.samples.front(), 10);
  EXPECT_EQ(b.timestamp_ns, FakeClock::kWallAtZero + t0 + 10'000'000);

  // A consumer that fell behind gets the due blocks at once; the timestamps keep the schedule.
  clock.steady = t0 + 55'000'000;
  const auto sleeps_before = clock.sleeps.size();
  for (int k = 2; k < 5; ++k) {
    ASSERT_TRUE(source.next(b, milliseconds(0)));
    EXPECT_EQ(clock.steady, t0 + 55'000'000);
    EXPECT_EQ(b.timestamp_ns, FakeClock::kWallAtZero + t0 + k * 10'000'000);
    EXPECT_EQ(b.first_index, static_cast<std::uint64_t>(10 * k));
  }
  EXPECT_FALSE(source.next(b, milliseconds(0)));  // block 5 is due at 60 ms
  EXPECT_EQ(clock.steady, t0 + 55'000'000);
  ASSERT_TRUE(source.next(b, milliseconds(50)));
  EXPECT_EQ(clock.steady, t0 + 60'000'000);
  for (std::size_t i = sleeps_before; i < clock.sleeps.size(); ++i)
    EXPECT_LE(clock.sleeps[i], t0 + 60'000'000);
}

TEST(FileSource, FractionalSamplePeriodDoesNotDrift) {
  // 3 kHz: the period is 333 333.3 ns; each block time is rounded from the exact sample time.
  FakeClock clock;
  std::string text;
  for (int i = 0; i < 3000; ++i) text += "1\n";
  FileEmgSource source(file_config(write_file("rec.txt", text), 3000, 7), clock);
  const std::int64_t t0 = clock.steady;
  const auto blocks = drain(source);
  ASSERT_EQ(blocks.size(), 429u);  // 428 full blocks and one of 4 samples
  EXPECT_EQ(blocks.back().samples.size(), 4u);
  EXPECT_EQ(clock.steady - t0, 1'000'000'000);
  EXPECT_EQ(blocks[300].timestamp_ns - blocks[0].timestamp_ns, std::llround(2100 * 1e9 / 3000));
}

TEST(FileSource, StopAtEndDeliversTheTailThenFinishes) {
  FakeClock clock;
  FileEmgSource source(file_config(write_file("rec.txt", "1\n2\n3\n4\n5\n"), 1000, 3), clock);
  SourceBlock b;
  ASSERT_TRUE(source.next(b, milliseconds(100)));
  ASSERT_TRUE(source.next(b, milliseconds(100)));
  EXPECT_EQ(b.samples, (std::vector<float>{4, 5}));
  EXPECT_FALSE(source.finished());
  const auto t = clock.steady;
  EXPECT_FALSE(source.next(b, milliseconds(100)));
  EXPECT_TRUE(source.finished());
  EXPECT_EQ(clock.steady, t);  // no waiting for data that will never come
  EXPECT_FALSE(source.next(b, milliseconds(100)));
}

TEST(FileSource, LoopKeepsTheStreamContinuous) {
  FakeClock clock;
  FileEmgSource source(
      file_config(write_file("rec.txt", "# h\n1\n2\nbad\n3\n4\n5\n"), 1000, 3, AtEnd::kLoop),
      clock);
  SourceBlock b;
  std::vector<float> all;
  std::uint64_t expected_index = 0;
  for (int k = 0; k < 6; ++k) {
    ASSERT_TRUE(source.next(b, milliseconds(100)));
    EXPECT_EQ(b.first_index, expected_index);
    expected_index += b.samples.size();
    all.insert(all.end(), b.samples.begin(), b.samples.end());
  }
  EXPECT_EQ(all, (std::vector<float>{1, 2, 3, 4, 5, 1, 2, 3, 4, 5, 1, 2, 3, 4, 5, 1, 2, 3}));
  EXPECT_EQ(source.counters().loops, 3u);
  EXPECT_EQ(source.counters().corrupted, 4u);  // "bad" once per pass
  EXPECT_FALSE(source.finished());
  EXPECT_NE(source.health_detail().find("looped 3x"), std::string::npos);
}

TEST(FileSource, ReplaysTheBiosppyRecordingInVirtualTime) {
  // Real EMG: 4 '#' header lines, then one 12-bit ADC count per line at 1 kHz.
  const std::string path = std::string(GATEWAY_SOURCES_DATA_DIR) + "/biosppy_emg_1.txt";
  // The gateway config that replays it, generated here as a deployment would write it.
  const auto dir = work_dir();
  const auto cfg_file = (dir / "biosppy_replay.json").string();
  {
    std::ofstream out(cfg_file);
    out << R"({"source": "file", "channels": 1, "sample_rate_hz": 1000, "frame_samples": 50,
               "flat_channel_uv": 0.5, "input_range_uv": 5000,
               "file": {"path": ")"
        << path << R"(", "columns": [1], "sample_rate_hz": 1000,
                        "scale_uv": 0.7985, "offset": 2048, "adc_limit_uv": 1634,
                        "block_samples": 20, "at_end": "stop"}})";
  }
  const auto json = config::load_json_file(cfg_file);
  const auto cfg = load_gateway_config(config::JsonObject(json, cfg_file));
  FakeClock clock;
  const std::int64_t t0 = clock.steady;
  FileEmgSource source(cfg.file, clock, cfg.channels);
  Gateway gw(cfg);
  std::uint64_t frames = 0, frame_samples = 0;
  std::int64_t last_ts = 0;
  SourceBlock b;
  while (!source.finished()) {
    if (!source.next(b, milliseconds(50))) continue;
    ASSERT_EQ(gw.push(b,
                      [&](const Frame& f) {
                        ++frames;
                        frame_samples += f.samples.size();
                        if (last_ts != 0) {
                          EXPECT_EQ(f.timestamp_ns - last_ts, 50'000'000);
                        }
                        last_ts = f.timestamp_ns;
                      }),
              "");
  }
  EXPECT_EQ(source.counters().samples, 63880u);
  EXPECT_EQ(source.counters().comments, 4u);
  EXPECT_EQ(source.counters().skipped(), 0u);
  EXPECT_EQ(clock.steady - t0, 63'880'000'000);  // as long as the recording
  EXPECT_EQ(frames, 63880u / 50);                // the last 30 samples wait for a full frame
  EXPECT_EQ(frame_samples, frames * 50);
  EXPECT_EQ(gw.counters().gaps, 0u);
  EXPECT_EQ(gw.counters().rejected_blocks, 0u);
  EXPECT_EQ(gw.counters().clipped, 0u);  // counts 1412..2443, far from 0 and 4095
  EXPECT_FALSE(gw.counters().flat[0]);
}

}  // namespace
}  // namespace rehab::gateway::test
