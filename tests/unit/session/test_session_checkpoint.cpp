// Checkpoint and restore (Session::progress / Session::restore): a restarted coordinator continues
// the session after its completed repetitions, with what the therapist set, paused until resumed;
// a checkpoint of another session or with a value out of range is refused and changes nothing.
#include <gtest/gtest.h>

#include "session_test_support.hpp"

namespace rehab::session {
namespace {

using test::PathLoop;

// A patient who moves alone at 50 mm/s: every repetition completes in Vol.
void voluntary(PathLoop& loop) {
  loop.set_patient([](double, StimMode) { return 0.05; });
}

SessionConfig four_repetitions() {
  SessionConfig c = test::knee_config();
  c.repetitions = 4;
  return c;
}

// Runs a session until `done` repetitions are completed and returns its progress.
SessionProgress after_repetitions(const SessionConfig& c, int done,
                                  double velocity_threshold_mm_s = 0.0) {
  Session s(c);
  PathLoop loop(s);
  voluntary(loop);
  EXPECT_TRUE(s.command(0.0, Command::start()).accepted);
  if (velocity_threshold_mm_s > 0.0) {
    EXPECT_TRUE(
        s.command(0.0, Command::set_velocity_threshold_mm_s(velocity_threshold_mm_s)).accepted);
  }
  EXPECT_TRUE(loop.run_until([&] { return s.outputs().repetitions_completed >= done; }, 120.0));
  return s.progress();
}

TEST(SessionCheckpoint, ProgressSaysWhatIsDone) {
  const auto p = after_repetitions(four_repetitions(), 2);
  EXPECT_TRUE(p.in_progress);
  EXPECT_EQ(p.completed, 2);
  EXPECT_EQ(p.repetitions_total, 4);
  EXPECT_EQ(p.protocol, Protocol::kAan);
  EXPECT_FALSE(p.calibrated);  // calibration disabled in this configuration
  Session idle(four_repetitions());
  EXPECT_FALSE(idle.progress().in_progress);
  const auto finished = after_repetitions(four_repetitions(), 4);
  EXPECT_FALSE(finished.in_progress);  // nothing to continue
}

TEST(SessionCheckpoint, RestoredSessionWaitsPausedThenRunsTheNextRepetition) {
  const auto p = after_repetitions(four_repetitions(), 2);
  Session s(four_repetitions());
  PathLoop loop(s);
  voluntary(loop);
  loop.step();
  const auto r = s.restore(loop.now_s(), p);
  ASSERT_TRUE(r.accepted) << r.reason;
  EXPECT_NE(r.reason.find("after 2 of 4 repetitions"), std::string::npos) << r.reason;
  EXPECT_TRUE(test::has_event(s, EventKind::kRestored, "repetition 3"));
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  // Paused: the robot holds and nothing stimulates, however long nobody resumes.
  loop.run_until([] { return false; }, 3.0);
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kHold);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_EQ(s.outputs().repetitions_completed, 2);
  EXPECT_EQ(s.outputs().repetitions_remaining, 2);
  // A start is refused: a session is in progress.
  EXPECT_FALSE(s.command(loop.now_s(), Command::start()).accepted);
  ASSERT_TRUE(s.command(loop.now_s(), Command::resume()).accepted);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().repetition_active; }, 10.0));
  EXPECT_EQ(s.current_repetition().repetition, 3);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kFinished; }, 120.0));
  ASSERT_EQ(s.outcomes().size(), 2u);  // repetitions 3 and 4; 1 and 2 are in the old recording
  EXPECT_EQ(s.outcomes()[0].repetition, 3);
  EXPECT_EQ(s.outcomes()[1].repetition, 4);
  EXPECT_EQ(s.outputs().repetitions_completed, 4);
}

TEST(SessionCheckpoint, ParametersTheTherapistSetAreKept) {
  const auto p = after_repetitions(four_repetitions(), 1, 7.5);
  EXPECT_DOUBLE_EQ(p.velocity_threshold_m_s, 0.0075);
  Session s(four_repetitions());
  ASSERT_NE(s.progress().velocity_threshold_m_s, 0.0075);
  ASSERT_TRUE(s.restore(0.0, p).accepted);
  EXPECT_DOUBLE_EQ(s.progress().velocity_threshold_m_s, 0.0075);
  EXPECT_DOUBLE_EQ(s.outputs().velocity_threshold_m_s, 0.0075);
  EXPECT_DOUBLE_EQ(s.progress().wait_limit_s, p.wait_limit_s);
}

// Every refusal leaves the session idle, as it was, with the reason in the audit trail.
void expect_refused(const SessionProgress& p, const std::string& why,
                    SessionConfig c = four_repetitions()) {
  Session s(c);
  const auto r = s.restore(0.0, p);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find(why), std::string::npos)
      << "reason: " << r.reason << "; expected: " << why;
  EXPECT_EQ(s.outputs().phase, Phase::kIdle);
  EXPECT_EQ(s.outputs().repetitions_completed, 0);
  EXPECT_TRUE(test::has_event(s, EventKind::kCommandRejected, "checkpoint refused"));
  EXPECT_TRUE(s.command(0.0, Command::start()).accepted);  // a new session still starts
}

TEST(SessionCheckpoint, CheckpointOfAnotherSessionIsRefused) {
  const auto p = after_repetitions(four_repetitions(), 2);
  SessionConfig six = four_repetitions();
  six.repetitions = 6;
  expect_refused(p, "4 repetitions; this session is aan", six);
  auto other = p;
  other.exercise = "elbow flexion";
  expect_refused(other, "exercise 'elbow flexion'");
  auto oscs = p;
  oscs.protocol = Protocol::kOscs;
  expect_refused(oscs, "protocol oscs");
}

TEST(SessionCheckpoint, CheckpointWithNothingToContinueOrAValueOutOfRangeIsRefused) {
  const auto p = after_repetitions(four_repetitions(), 2);
  auto done = p;
  done.in_progress = false;
  expect_refused(done, "no session in progress");
  auto all = p;
  all.completed = 4;
  expect_refused(all, "4 of 4 repetitions completed");
  auto negative = p;
  negative.completed = -1;
  expect_refused(negative, "-1 of 4");
  auto nan = p;
  nan.velocity_threshold_m_s = std::nan("");
  expect_refused(nan, "out of range");
  auto slow = p;
  slow.wait_limit_s = 1e6;
  expect_refused(slow, "out of range");
}

TEST(SessionCheckpoint, RefusedOnceASessionRuns) {
  const auto p = after_repetitions(four_repetitions(), 1);
  Session s(four_repetitions());
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  const auto r = s.restore(0.0, p);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("not idle"), std::string::npos) << r.reason;
  EXPECT_EQ(s.outputs().repetitions_completed, 0);
}

TEST(SessionCheckpoint, HybridKeepsThePainThresholdAndManualMode) {
  SessionConfig c = test::without_calibration(test::load_example("main_hybrid.json"));
  c.robot.rest_s = 0.0;
  Session a(c);
  ASSERT_TRUE(a.command(0.0, Command::start()).accepted);
  ASSERT_TRUE(a.command(0.0, Command::set_pain_threshold(c.pain.threshold + 0.5)).accepted);
  ASSERT_TRUE(a.command(0.0, Command::set_manual_stim_mode(StimMode::kMassage)).accepted);
  const auto p = a.progress();
  Session b(c);
  ASSERT_TRUE(b.restore(0.0, p).accepted);
  EXPECT_DOUBLE_EQ(b.progress().pain_threshold, c.pain.threshold + 0.5);
  EXPECT_EQ(b.progress().manual_mode, StimMode::kMassage);
  auto fes = p;
  fes.manual_mode = StimMode::kFes;
  expect_refused(fes, "manual stimulation mode fes", c);
}

}  // namespace
}  // namespace rehab::session
