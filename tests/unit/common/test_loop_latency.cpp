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
  EXPECT_EQ(loop.next_deadline() - first, kPeriod);
  EXPECT_EQ(loop.overruns(), 0u);
  std::this_thread::sleep_for(std::chrono::milliseconds(7));  // misses at least two deadlines
  const auto before = SteadyClock::now();
  loop.wait();
  const auto after = SteadyClock::now();
  EXPECT_EQ(loop.overruns(), 1u);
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
