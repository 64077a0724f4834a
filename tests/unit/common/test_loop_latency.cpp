// node::PeriodicLoop keeps its phase across an overrun (the plant's sample clock relies on it), and
// latency::newest_sample_ns, where the EMG sample -> stimulation path starts.
#include <gtest/gtest.h>

#include <thread>

#include "rehab/common/latency.hpp"
#include "rehab/common/node.hpp"

namespace rehab {
namespace {

TEST(PeriodicLoop, KeepsItsPhaseAfterAnOverrun) {
  constexpr auto kPeriod = std::chrono::milliseconds(2);
  node::PeriodicLoop loop(kPeriod);
  const auto first = loop.next_deadline();
  loop.wait();
  // On time or (on a loaded host) late, the next deadline stays on the grid: nothing here depends
  // on how soon this thread runs.
  EXPECT_EQ((loop.next_deadline() - first) % kPeriod, SteadyClock::duration::zero());
  EXPECT_GT(loop.next_deadline(), first);
  const auto overruns = loop.overruns();
  // The next deadline is at most one period away: this misses at least two.
  std::this_thread::sleep_for(std::chrono::milliseconds(7));
  const auto before = SteadyClock::now();
  loop.wait();
  const auto after = SteadyClock::now();
  EXPECT_EQ(loop.overruns(), overruns + 1) << "one late wake-up counts once";
  const auto offset = loop.next_deadline() - first;
  EXPECT_EQ(offset % kPeriod, SteadyClock::duration::zero()) << "the deadlines left the grid";
  // The next deadline is the first one on the grid after the late wake-up, not a burst of old ones.
  EXPECT_GT(loop.next_deadline(), before);
  EXPECT_LE(loop.next_deadline(), after + kPeriod);
}

TEST(Latency, NewestSampleOfAFrame) {
  EXPECT_EQ(latency::newest_sample_ns(1'000'000'000, 5, 1000.0), 1'004'000'000);
  EXPECT_EQ(latency::newest_sample_ns(1'000'000'000, 1, 1000.0), 1'000'000'000);
  EXPECT_EQ(latency::newest_sample_ns(0, 3, 2048.0), 976'563);  // 2 / 2048 s, rounded to the ns
  // A frame without a rate (an older recording) starts where its first sample does.
  EXPECT_EQ(latency::newest_sample_ns(7, 5, 0.0), 7);
}

}  // namespace
}  // namespace rehab
