// The AAN state machine of one repetition: every transition and its edges, sample by sample.
#include <gtest/gtest.h>

#include <functional>

#include "rehab/session/aan_state_machine.hpp"

namespace rehab::session {
namespace {

constexpr double kDt = 0.02;  // 50 Hz velocity samples

AanParameters params() {
  AanParameters p;
  p.velocity_threshold_m_s = 0.020;
  p.wait_limit_s = 10.0;
  p.velocity_window_s = 2.0;
  p.fes_window_s = 2.0;
  return p;
}

struct Drive {
  AanStateMachine m;
  AanParameters p = params();
  std::vector<AanTransition> transitions;
  int sample = 0;
  double t() const { return sample * kDt; }
  // Feeds samples up to and including time `until_s` with velocity v(t).
  void feed_until(double until_s, const std::function<double(double)>& v) {
    while (sample * kDt <= until_s + 1e-9) {
      AanTransition tr;
      if (m.update(sample * kDt, v(sample * kDt), p, tr)) transitions.push_back(tr);
      ++sample;
    }
  }
};

double still(double) { return 0.0; }

TEST(SessionAanMachine, StartsInVol) {
  Drive r;
  r.m.start(0.0);
  EXPECT_EQ(r.m.state(), AanState::kVol);
  r.feed_until(9.98, still);
  EXPECT_TRUE(r.transitions.empty());
  EXPECT_EQ(r.m.state(), AanState::kVol);
}

TEST(SessionAanMachine, NoTriggerGivesFesAutoExactlyAtWaitLimit) {
  Drive r;
  r.m.start(0.0);
  r.feed_until(9.98, still);
  EXPECT_EQ(r.m.state(), AanState::kVol);
  r.feed_until(10.0, still);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_EQ(r.transitions[0].to, AanState::kFesAuto);
  EXPECT_EQ(r.transitions[0].cause, TransitionCause::kWaitLimit);
  EXPECT_NEAR(r.transitions[0].t_s, 10.0, 1e-9);
  EXPECT_NEAR(r.m.fes_onset_t_s(), 10.0, 1e-9);
}

TEST(SessionAanMachine, NoTriggerGivesFesAutoEvenWhileMoving) {
  // [A] Fig. 3: the wait time is time without an EMG trigger; velocity does not enter it.
  Drive r;
  r.m.start(0.0);
  r.feed_until(10.0, [](double) { return 0.05; });
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_EQ(r.transitions[0].to, AanState::kFesAuto);
}

TEST(SessionAanMachine, TriggerWithStillLimbGivesFesTrigTwoSecondsAfterTrigger) {
  Drive r;
  r.m.start(0.0);
  r.feed_until(4.36, still);
  ASSERT_TRUE(r.m.on_trigger(4.36));
  r.feed_until(6.34, still);
  EXPECT_TRUE(r.transitions.empty());
  r.feed_until(6.36, still);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_EQ(r.transitions[0].to, AanState::kFesTrig);
  EXPECT_NEAR(r.transitions[0].t_s, 6.36, 1e-9);
  EXPECT_NEAR(r.transitions[0].below_for_s, 2.0, 1e-9);
  EXPECT_NEAR(r.transitions[0].window_start_s, 4.36, 1e-9);
  EXPECT_NEAR(r.transitions[0].trigger_t_s, 4.36, 1e-9);
}

TEST(SessionAanMachine, LateTriggerCountsFromItsOwnTime) {
  // The trigger is detected 120 ms after its first window started; samples after its own time
  // (already seen) count, so FES still starts 2 s after the trigger time, not after detection.
  Drive r;
  r.m.start(0.0);
  r.feed_until(3.12, still);
  ASSERT_TRUE(r.m.on_trigger(3.005));
  r.feed_until(5.0, still);
  EXPECT_TRUE(r.transitions.empty());
  r.feed_until(5.02, still);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_NEAR(r.transitions[0].t_s, 5.02, 1e-9);  // first sample >= 3.005 + 2
}

TEST(SessionAanMachine, OnlySamplesAfterTheTriggerCount) {
  // Still for 5 s before the trigger: the 2 s window starts at the trigger, not at the run start.
  Drive r;
  r.m.start(0.0);
  r.feed_until(5.0, still);
  r.m.on_trigger(5.0);
  r.feed_until(6.98, still);
  EXPECT_TRUE(r.transitions.empty());
  r.feed_until(7.0, still);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_NEAR(r.transitions[0].t_s, 7.0, 1e-9);
}

TEST(SessionAanMachine, MovingAfterTriggerDelaysWindowToFirstSlowSample) {
  Drive r;
  r.m.start(0.0);
  r.m.on_trigger(1.0);
  auto v = [](double t) { return t < 3.0 ? 0.05 : 0.002; };  // moves, then stalls at 3.00
  r.feed_until(4.98, v);
  EXPECT_TRUE(r.transitions.empty());
  r.feed_until(5.0, v);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_NEAR(r.transitions[0].window_start_s, 3.0, 1e-9);
  EXPECT_NEAR(r.transitions[0].t_s, 5.0, 1e-9);
}

TEST(SessionAanMachine, VelocityReachingThresholdAtExactlyTwoSecondsBreaksTheWindow) {
  // Below V_T from 1.00 to 2.98, exactly V_T at 3.00 (would complete the 2 s): at V_T is not below.
  Drive r;
  r.m.start(0.0);
  r.m.on_trigger(1.0);
  auto v = [](double t) {
    if (t < 1.0 - 1e-9) return 0.05;
    if (std::fabs(t - 3.0) < 1e-9) return 0.020;
    return 0.0;
  };
  r.feed_until(3.0, v);
  EXPECT_TRUE(r.transitions.empty());
  EXPECT_TRUE(std::isnan(r.m.below_run_start_s()));
  // The run restarts at 3.02; the window completes at 5.02.
  r.feed_until(5.0, v);
  EXPECT_TRUE(r.transitions.empty());
  r.feed_until(5.02, v);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_NEAR(r.transitions[0].t_s, 5.02, 1e-9);
}

TEST(SessionAanMachine, VelocityJustBelowThresholdAtTwoSecondsCompletesTheWindow) {
  Drive r;
  r.m.start(0.0);
  r.m.on_trigger(1.0);
  auto v = [](double t) { return t < 1.0 - 1e-9 ? 0.05 : 0.0199; };
  r.feed_until(3.0, v);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_NEAR(r.transitions[0].t_s, 3.0, 1e-9);
}

TEST(SessionAanMachine, TriggerJustBeforeWaitLimitPreventsFesAuto) {
  Drive r;
  r.m.start(0.0);
  r.feed_until(9.98, still);
  ASSERT_TRUE(r.m.on_trigger(9.98));
  r.feed_until(11.96, still);
  EXPECT_TRUE(r.transitions.empty());  // no FES Auto at 10.00
  r.feed_until(11.98, still);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_EQ(r.transitions[0].to, AanState::kFesTrig);
}

TEST(SessionAanMachine, TriggerAfterWaitLimitHasNoEffect) {
  Drive r;
  r.m.start(0.0);
  r.feed_until(10.0, still);
  ASSERT_EQ(r.m.state(), AanState::kFesAuto);
  EXPECT_FALSE(r.m.on_trigger(10.01));
  EXPECT_EQ(r.m.state(), AanState::kFesAuto);
}

TEST(SessionAanMachine, TriggerBeforeRepetitionStartIsRejected) {
  Drive r;
  r.m.start(5.0);
  EXPECT_FALSE(r.m.on_trigger(4.9));
  EXPECT_FALSE(r.m.trigger_seen());
  EXPECT_TRUE(r.m.on_trigger(5.0));
}

TEST(SessionAanMachine, FesMechTwoSecondsAfterFesOnsetFromTrigAndAuto) {
  for (bool with_trigger : {true, false}) {
    Drive r;
    r.m.start(0.0);
    if (with_trigger) r.m.on_trigger(1.0);
    r.feed_until(12.5, still);
    const double onset = with_trigger ? 3.0 : 10.0;
    ASSERT_EQ(r.transitions.size(), 2u) << with_trigger;
    EXPECT_EQ(r.transitions[0].to, with_trigger ? AanState::kFesTrig : AanState::kFesAuto);
    EXPECT_EQ(r.transitions[1].to, AanState::kFesMech);
    EXPECT_EQ(r.transitions[1].from, r.transitions[0].to);
    EXPECT_NEAR(r.transitions[1].t_s - onset, 2.0, 1e-9);
    EXPECT_NEAR(r.transitions[1].window_start_s, onset, 1e-9);
  }
}

TEST(SessionAanMachine, FesMovingLimbStaysInFesState) {
  Drive r;
  r.m.start(0.0);
  r.feed_until(10.0, still);
  ASSERT_EQ(r.m.state(), AanState::kFesAuto);
  // FES makes the limb move at 30 mm/s: no mechanical assistance needed.
  r.feed_until(20.0, [](double) { return 0.03; });
  EXPECT_EQ(r.m.state(), AanState::kFesAuto);
  // A brief movement at 11.0 restarts the FES window.
  Drive q;
  q.m.start(0.0);
  auto v = [](double t) { return std::fabs(t - 11.0) < 1e-9 ? 0.03 : 0.0; };
  q.feed_until(13.0, v);
  EXPECT_EQ(q.m.state(), AanState::kFesAuto);
  q.feed_until(13.02, v);
  EXPECT_EQ(q.m.state(), AanState::kFesMech);
}

TEST(SessionAanMachine, VelocityThresholdChangeAppliesFromNextSampleWithoutRestart) {
  Drive r;
  r.m.start(0.0);
  r.m.on_trigger(0.5);
  auto v = [](double) { return 0.010; };  // 10 mm/s: below 20, above 5
  r.feed_until(2.0, v);
  EXPECT_NEAR(r.m.below_run_start_s(), 0.0, 1e-12);
  // Raise V_T mid-window: the run from 0.00 is kept, so the 2 s after the trigger end at 2.50.
  r.p.velocity_threshold_m_s = 0.030;
  r.feed_until(2.48, v);
  EXPECT_TRUE(r.transitions.empty());
  r.feed_until(2.5, v);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_NEAR(r.transitions[0].t_s, 2.5, 1e-9);

  // Lower V_T below the current velocity: the next sample breaks the run.
  Drive q;
  q.m.start(0.0);
  q.m.on_trigger(0.5);
  q.feed_until(2.0, v);
  q.p.velocity_threshold_m_s = 0.005;
  q.feed_until(2.02, v);
  EXPECT_TRUE(std::isnan(q.m.below_run_start_s()));
  q.feed_until(9.0, v);
  EXPECT_EQ(q.m.state(), AanState::kVol);
}

TEST(SessionAanMachine, WaitLimitShortenedBelowElapsedGivesAutoAtNextSample) {
  Drive r;
  r.m.start(0.0);
  r.feed_until(6.0, still);
  r.p.wait_limit_s = 5.0;
  r.feed_until(6.02, still);
  ASSERT_EQ(r.transitions.size(), 1u);
  EXPECT_EQ(r.transitions[0].to, AanState::kFesAuto);
  EXPECT_NEAR(r.transitions[0].t_s, 6.02, 1e-9);
}

TEST(SessionAanMachine, AnySamplePeriodWorks) {
  // 33 Hz: transitions land on the first sample at or after the exact time.
  AanStateMachine m;
  AanParameters p = params();
  m.start(0.0);
  const double dt = 1.0 / 33.0;
  std::vector<AanTransition> ts;
  for (int k = 0; k * dt < 13.0; ++k) {
    AanTransition tr;
    if (m.update(k * dt, 0.0, p, tr)) ts.push_back(tr);
  }
  ASSERT_EQ(ts.size(), 2u);
  EXPECT_GE(ts[0].t_s, 10.0 - 1e-6);
  EXPECT_LT(ts[0].t_s, 10.0 + dt);
  EXPECT_GE(ts[1].t_s - ts[0].t_s, 2.0 - 1e-6);
  EXPECT_LT(ts[1].t_s - ts[0].t_s, 2.0 + dt);
}

}  // namespace
}  // namespace rehab::session
