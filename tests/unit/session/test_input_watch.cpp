#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "rehab/session/input_watch.hpp"

namespace rehab::session {
namespace {

InputWatch features_and_pain() {
  return InputWatch({{"rehab/emg/features", 0.06}, {"rehab/pain/estimate", 0.06}});
}

TEST(InputWatch, AStreamSilentLongerThanItsBoundIsLostTheFirstOneNamed) {
  auto w = features_and_pain();
  for (int ms = 0; ms <= 1000; ms += 50) {  // both at 20 Hz
    w.seen(0, ms / 1000.0);
    w.seen(1, (ms + 10) / 1000.0);
    EXPECT_FALSE(w.lost((ms + 40) / 1000.0, 0.0)) << ms;
  }
  // Pain estimates stop after 1.01 s, features go on.
  for (int ms = 1050; ms <= 1200; ms += 50) w.seen(0, ms / 1000.0);
  EXPECT_FALSE(w.lost(1.069, 0.0));  // 59 ms of silence: still within the bound
  const auto l = w.lost(1.075, 0.0);
  ASSERT_TRUE(l);
  EXPECT_EQ(l->stream, 1u);
  EXPECT_NEAR(l->silent_s, 0.065, 1e-9);
  EXPECT_FALSE(l->never_heard);
  EXPECT_EQ(w.describe(*l), "rehab/pain/estimate: no sample for 0.065 s (bound 0.060 s)");
}

TEST(InputWatch, AStreamNeverHeardIsLostOnceTheGraceHasPassed) {
  auto w = features_and_pain();
  w.seen(0, 0.0);
  // A coordinator started at 10 s (restarted into a session): silence counts from then.
  w.seen(0, 10.03);
  EXPECT_FALSE(w.lost(10.05, 10.0));
  const auto l = w.lost(10.07, 10.0);
  ASSERT_TRUE(l);
  EXPECT_EQ(l->stream, 1u);
  EXPECT_TRUE(l->never_heard);
  EXPECT_EQ(w.describe(*l), "rehab/pain/estimate: never received (bound 0.060 s)");
  // A sample older than not_before counts from not_before, not from the sample.
  w.seen(1, 5.0);
  EXPECT_FALSE(w.lost(10.05, 10.0));
  EXPECT_TRUE(w.lost(10.07, 10.0));
}

TEST(InputWatch, ASessionStartsOnlyWithEveryStreamFresh) {
  auto w = features_and_pain();
  auto s = w.stale(0.0);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->stream, 0u);
  EXPECT_TRUE(s->never_heard);
  w.seen(0, 1.0);
  s = w.stale(1.0);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->stream, 1u);  // no pain estimate yet: a pair that never matched refuses the start
  w.seen(1, 1.0);
  EXPECT_FALSE(w.stale(1.059));
  s = w.stale(1.061);
  ASSERT_TRUE(s);
  EXPECT_FALSE(s->never_heard);
}

TEST(InputWatch, NoStreamsNothingLostAndBadBoundsRefused) {
  InputWatch none;
  EXPECT_FALSE(none.lost(1e9, 0.0));
  EXPECT_FALSE(none.stale(1e9));
  EXPECT_THROW(InputWatch({{"x", 0.0}}), std::invalid_argument);
  EXPECT_THROW(InputWatch({{"x", -1.0}}), std::invalid_argument);
  EXPECT_THROW(InputWatch({{"x", std::nan("")}}), std::invalid_argument);
  EXPECT_THROW(InputWatch({{"", 0.1}}), std::invalid_argument);
  auto w = features_and_pain();
  EXPECT_THROW(w.seen(2, 0.0), std::out_of_range);
}

}  // namespace
}  // namespace rehab::session
