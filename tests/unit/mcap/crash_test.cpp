// Fault test: the recorder process is killed with SIGKILL; the file then reads up to at most 1 s
// before the kill, and after recovery it is whole.
#include <gtest/gtest.h>

#include "crash_safety.hpp"
#include "rehab/mcap/reader.hpp"
#include "rehab/mcap/recover.hpp"
#include "test_messages.hpp"

namespace rehab::mcap {
namespace {

TEST(CrashSafety, KilledRecorderLosesAtMostTheLastSecond) {
  const std::string dir = test::make_temp_dir("crash");
  const std::string path = dir + "/killed.mcap";
  const test::CrashRun run = test::run_and_kill_recorder(path, 1500);
  ASSERT_GT(run.reports, 2u) << "the child never reported a flush";

  Reader r;
  r.open(path);
  EXPECT_FALSE(r.report().has_footer);
  ASSERT_NE(r.find_channel("rehab/test/sample"), nullptr);
  ASSERT_EQ(r.metadata().size(), 1u);
  int64_t expected_seq = 0;
  uint64_t last_log_time = 0;
  r.read_messages([&](const MessageView& m) {
    EXPECT_EQ(static_cast<int64_t>(m.sequence), expected_seq) << "gap in the recorded messages";
    ++expected_seq;
    last_log_time = m.log_time_ns;
    return true;
  });
  // Everything the recorder said was on disk is there...
  EXPECT_GT(expected_seq, run.last_reported_durable);
  // ...and the newest message on disk is less than 1 s older than the kill.
  ASSERT_GT(last_log_time, 0u);
  EXPECT_GT(last_log_time + 1'000'000'000ull, run.kill_time_ns)
      << "file ends " << (run.kill_time_ns - last_log_time) / 1e6 << " ms before the kill";

  const RecoverResult rr = recover(path, dir + "/killed.recovered.mcap");
  EXPECT_FALSE(rr.input_was_complete);
  EXPECT_EQ(rr.messages, static_cast<uint64_t>(expected_seq));
  Reader whole;
  whole.open(dir + "/killed.recovered.mcap");
  EXPECT_TRUE(whole.report().has_footer);
  EXPECT_TRUE(whole.report().summary_valid);
  EXPECT_EQ(whole.statistics().message_count, static_cast<uint64_t>(expected_seq));
  EXPECT_EQ(whole.metadata().size(), 1u);
  std::string crc;
  EXPECT_TRUE(whole.check_data_crc(crc)) << crc;
}

}  // namespace
}  // namespace rehab::mcap
