// The writer thread's queue: a clean stop loses nothing; queue overflow and disk-full losses are
// counted and reported, never silent.
#include "rehab/mcap/recording_queue.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <mutex>

#include "rehab/mcap/reader.hpp"
#include "test_messages.hpp"

namespace rehab::mcap {
namespace {

uint64_t count_messages(const std::string& path, uint32_t* first_gap = nullptr) {
  Reader r;
  r.open(path);
  uint64_t n = 0;
  uint32_t expect = 0;
  bool gap = false;
  r.read_messages([&](const MessageView& m) {
    if (m.sequence != expect && !gap) {
      gap = true;
      if (first_gap != nullptr) *first_gap = expect;
    }
    expect = m.sequence + 1;
    ++n;
    return true;
  });
  return n;
}

TEST(RecordingQueue, CleanStopLosesNothing) {
  const std::string dir = test::make_temp_dir("q");
  WriterOptions wo;
  wo.chunk_size_bytes = 64 * 1024;
  RecordingQueueOptions qo;
  qo.capacity_bytes = 8 * 1024 * 1024;
  std::vector<RecordingEvent> events;
  RecordingQueue q(dir + "/q.mcap", wo, qo, [&](const RecordingEvent& e) { events.push_back(e); });
  const uint16_t s = q.add_schema(test::kSampleType, "omgidl", test::kTestIdl);
  const uint16_t ch = q.add_channel("rehab/test/sample", "cdr", s);
  constexpr uint32_t kN = 20000;
  for (uint32_t i = 0; i < kN; ++i) {
    const auto b = test::encode(test::make_sample(i));
    ASSERT_TRUE(q.try_push(ch, i, i, i, b.data(), b.size()));
  }
  EXPECT_EQ(q.stop(), WriteStatus::kOk);
  const RecordingStats st = q.stats();
  EXPECT_EQ(st.pushed, kN);
  EXPECT_EQ(st.total_lost(), 0u);
  EXPECT_EQ(st.messages_durable, kN);
  EXPECT_TRUE(events.empty());
  uint32_t gap = UINT32_MAX;
  EXPECT_EQ(count_messages(dir + "/q.mcap", &gap), kN);
  EXPECT_EQ(gap, UINT32_MAX);
}

TEST(RecordingQueue, OverflowIsCountedAndReported) {
  const std::string dir = test::make_temp_dir("qfull");
  WriterOptions wo;
  RecordingQueueOptions qo;
  qo.capacity_bytes = 4096;  // room for 7 messages of 500 bytes
  qo.drain_period = std::chrono::milliseconds(50);
  std::mutex mu;
  uint64_t reported_full = 0, reported_large = 0;
  RecordingQueue q(dir + "/q.mcap", wo, qo, [&](const RecordingEvent& e) {
    std::lock_guard<std::mutex> lock(mu);
    if (e.reason == DropReason::kQueueFull) reported_full += e.count;
    if (e.reason == DropReason::kMessageTooLarge) reported_large += e.count;
    EXPECT_GE(e.total_lost, e.count);
  });
  const uint16_t ch = q.add_channel("rehab/test/raw", "bytes", 0);
  std::vector<uint8_t> payload(500, 0xab);
  uint64_t accepted = 0;
  constexpr uint32_t kN = 10000;
  for (uint32_t i = 0; i < kN; ++i)
    accepted += q.try_push(ch, i, i, i, payload.data(), payload.size());
  std::vector<uint8_t> huge(8192, 1);
  EXPECT_FALSE(q.try_push(ch, kN, kN, kN, huge.data(), huge.size()));
  q.stop();
  const RecordingStats st = q.stats();
  EXPECT_EQ(st.pushed, accepted);
  EXPECT_GT(st.dropped_queue_full, 0u);
  EXPECT_EQ(st.pushed + st.dropped_queue_full, kN);
  EXPECT_EQ(st.dropped_too_large, 1u);
  EXPECT_EQ(reported_full, st.dropped_queue_full);
  EXPECT_EQ(reported_large, 1u);
  EXPECT_EQ(count_messages(dir + "/q.mcap"), accepted);
  // Every loss is in the file too, where it happened: gap records summing to all of them.
  Reader r;
  r.open(dir + "/q.mcap");
  uint64_t in_gaps = 0, gaps = 0;
  for (const auto& m : r.metadata()) {
    if (m.name != "recording_gap") continue;
    ++gaps;
    in_gaps += std::stoull(m.entries.at("messages_lost"));
    EXPECT_FALSE(m.entries.at("reasons").empty());
  }
  EXPECT_GT(gaps, 0u);
  EXPECT_EQ(in_gaps, st.dropped_queue_full + st.dropped_too_large);
}

// The child process may write at most kLimit bytes (RLIMIT_FSIZE): writes beyond fail with EFBIG,
// as they would with ENOSPC on a full disk.
TEST(RecordingQueue, DiskFullIsCountedAndTheFileStaysReadable) {
  const std::string dir = test::make_temp_dir("qdisk");
  const std::string path = dir + "/full.mcap";
  constexpr rlim_t kLimit = 96 * 1024;
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::close(fds[0]);
    ::signal(SIGXFSZ, SIG_IGN);
    rlimit lim{kLimit, kLimit};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    WriterOptions wo;
    wo.compression = Compression::kNone;
    wo.chunk_size_bytes = 8 * 1024;
    uint64_t event_losses = 0, events = 0;
    RecordingQueue q(path, wo, {}, [&](const RecordingEvent& e) {
      if (e.reason == DropReason::kDiskFull) {
        event_losses += e.count;
        ++events;
      }
    });
    const uint16_t ch = q.add_channel("rehab/test/raw", "bytes", 0);
    std::vector<uint8_t> payload(200, 7);
    for (uint32_t i = 0; i < 2000; ++i) q.try_push(ch, i, i, i, payload.data(), payload.size());
    const WriteStatus close_status = q.stop();
    const RecordingStats st = q.stats();
    // The summary is small and may still fit after the chunks stopped fitting.
    const uint64_t out[7] = {st.pushed,
                             st.messages_durable,
                             st.lost_disk_full,
                             st.dropped_queue_full,
                             event_losses,
                             events,
                             close_status == WriteStatus::kOk ? 1u : 0u};
    if (::write(fds[1], out, sizeof out) != sizeof out) _exit(5);
    _exit(close_status == WriteStatus::kOk || close_status == WriteStatus::kDiskFull ? 0 : 6);
  }
  ::close(fds[1]);
  uint64_t got[7] = {};
  const ssize_t n = ::read(fds[0], got, sizeof got);
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_EQ(n, static_cast<ssize_t>(sizeof got));
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "close() failed other than with a full disk";
  const uint64_t pushed = got[0], durable = got[1], lost = got[2], queue_full = got[3];
  EXPECT_EQ(pushed + queue_full, 2000u);
  EXPECT_GT(lost, 0u);
  EXPECT_GT(durable, 0u);
  EXPECT_EQ(durable + lost, pushed) << "every accepted message is either on disk or counted lost";
  EXPECT_EQ(got[4], lost) << "events report every loss";
  EXPECT_GT(got[5], 0u);
  // What is on disk is exactly the durable part, readable without a summary.
  EXPECT_EQ(count_messages(path), durable);
  Reader r;
  r.open(path);
  EXPECT_EQ(r.report().summary_valid, got[6] == 1u);
  EXPECT_EQ(r.statistics().message_count, durable);
}

}  // namespace
}  // namespace rehab::mcap
