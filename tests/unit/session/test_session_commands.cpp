// Therapist commands and safety latches: emergency stop in every state, faults, pause/resume, stop.
#include <gtest/gtest.h>

#include <algorithm>

#include "session_test_support.hpp"

namespace rehab::session {
namespace {

using test::PathLoop;

// Where the session is when the emergency stop comes.
enum class Where { kIdle, kReturning, kVol, kFesTrig, kFesAuto, kFesMech, kPaused, kFinished };

const char* name(Where w) {
  switch (w) {
    case Where::kIdle:
      return "idle";
    case Where::kReturning:
      return "returning";
    case Where::kVol:
      return "Vol";
    case Where::kFesTrig:
      return "FES_Trig";
    case Where::kFesAuto:
      return "FES_Auto";
    case Where::kFesMech:
      return "FES_Mech";
    case Where::kPaused:
      return "paused";
    case Where::kFinished:
      return "finished";
  }
  return "?";
}

// Drives a one- or two-repetition session to `w`.
void drive_to(Where w, Session& s, PathLoop& loop) {
  loop.set_patient([](double, StimMode) { return 0.0; });
  if (w == Where::kIdle) {
    loop.step();
    return;
  }
  if (w == Where::kReturning) loop.set_position(0.15);
  s.command(0.0, Command::start());
  loop.step();
  if (w == Where::kReturning) {
    ASSERT_EQ(s.outputs().phase, Phase::kReturning);
    return;
  }
  ASSERT_EQ(s.outputs().phase, Phase::kRunning);
  switch (w) {
    case Where::kVol:
      loop.run_until([&] { return loop.now_s() >= 3.0; }, 4.0);
      break;
    case Where::kFesTrig:
      s.emg_trigger(1.0);
      loop.run_until([&] { return s.outputs().aan_state == AanState::kFesTrig; }, 4.0);
      break;
    case Where::kFesAuto:
      loop.run_until([&] { return s.outputs().aan_state == AanState::kFesAuto; }, 11.0);
      break;
    case Where::kFesMech:
      loop.run_until([&] { return s.outputs().aan_state == AanState::kFesMech; }, 13.0);
      break;
    case Where::kPaused:
      loop.run_until([&] { return loop.now_s() >= 1.0; }, 2.0);
      ASSERT_TRUE(s.command(1.0, Command::pause()).accepted);
      loop.step();
      break;
    case Where::kFinished:
      loop.run_until([&] { return s.outputs().phase == Phase::kFinished; }, 60.0);
      break;
    default:
      break;
  }
}

Phase expected_phase(Where w) {
  switch (w) {
    case Where::kIdle:
      return Phase::kIdle;
    case Where::kReturning:
      return Phase::kReturning;
    case Where::kPaused:
      return Phase::kPaused;
    case Where::kFinished:
      return Phase::kFinished;
    default:
      return Phase::kRunning;
  }
}

class SessionEmergencyStop : public ::testing::TestWithParam<Where> {};

TEST_P(SessionEmergencyStop, StimulationOffRobotSafeLatchedUntilReset) {
  const Where w = GetParam();
  SessionConfig c = test::knee_config();
  c.repetitions = 1;
  Session s(c);
  PathLoop loop(s);
  drive_to(w, s, loop);
  ASSERT_EQ(s.outputs().phase, expected_phase(w)) << name(w);
  const bool in_repetition = s.outputs().repetition_active;
  const std::size_t outcomes_before = s.outcomes().size();

  ASSERT_TRUE(s.command(loop.now_s(), Command::emergency_stop()).accepted);
  // Takes effect at once, before the next sample.
  EXPECT_EQ(s.outputs().phase, Phase::kEstopped);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  for (const auto& ch : s.outputs().stimulation.channels) EXPECT_FALSE(ch.enabled);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kSafe);
  EXPECT_TRUE(test::has_event(s, EventKind::kEmergencyStop, "latched until reset"));
  if (in_repetition) {
    ASSERT_EQ(s.outcomes().size(), outcomes_before + 1);
    EXPECT_EQ(s.outcomes().back().interruption, Interruption::kEmergencyStop);
    EXPECT_FALSE(s.outcomes().back().completed);
  }
  // Latched: samples (limb at start, triggers) and commands do not leave it.
  for (int i = 0; i < 100; ++i) loop.step();
  s.emg_trigger(loop.last_s());
  EXPECT_EQ(s.outputs().phase, Phase::kEstopped);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_FALSE(s.command(loop.now_s(), Command::start()).accepted);
  EXPECT_FALSE(s.command(loop.now_s(), Command::resume()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kEstopped);

  ASSERT_TRUE(s.command(loop.now_s(), Command::reset_emergency_stop()).accepted);
  const bool session_was_running = w != Where::kIdle && w != Where::kFinished;
  EXPECT_EQ(s.outputs().phase, session_was_running ? Phase::kPaused : expected_phase(w));
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_NE(s.outputs().robot.mode, RobotMode::kSafe);
  if (session_was_running) {
    // Resume repeats the interrupted repetition from the start.
    ASSERT_TRUE(s.command(loop.now_s(), Command::resume()).accepted);
    ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kRunning; }, 10.0));
    EXPECT_EQ(s.outputs().repetition, 1);
    EXPECT_EQ(s.outputs().aan_state, AanState::kVol);
  }
}

INSTANTIATE_TEST_SUITE_P(EveryState, SessionEmergencyStop,
                         ::testing::Values(Where::kIdle, Where::kReturning, Where::kVol,
                                           Where::kFesTrig, Where::kFesAuto, Where::kFesMech,
                                           Where::kPaused, Where::kFinished),
                         [](const auto& info) { return std::string(name(info.param)); });

TEST(SessionSafety, ExternalEmergencyStopAndWatchdogFaultLatch) {
  Session s(test::knee_config());
  PathLoop loop(s);
  drive_to(Where::kFesTrig, s, loop);
  loop.external_estop = true;
  loop.step();
  EXPECT_EQ(s.outputs().phase, Phase::kEstopped);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kSafe);
  CommandResult r = s.command(loop.now_s(), Command::reset_emergency_stop());
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("still reported"), std::string::npos) << r.reason;
  loop.external_estop = false;
  loop.step();
  EXPECT_EQ(s.outputs().phase, Phase::kEstopped);  // clearing the input does not clear the latch
  ASSERT_TRUE(s.command(loop.now_s(), Command::reset_emergency_stop()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);

  loop.watchdog_fault = true;
  loop.step();
  EXPECT_EQ(s.outputs().phase, Phase::kFaulted);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kSafe);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_TRUE(test::has_event(s, EventKind::kFault, "watchdog"));
  EXPECT_FALSE(s.command(loop.now_s(), Command::reset_emergency_stop()).accepted);
  loop.watchdog_fault = false;
  loop.step();
  EXPECT_EQ(s.outputs().phase, Phase::kFaulted);
  ASSERT_TRUE(s.command(loop.now_s(), Command::reset_emergency_stop()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  // Stop while latched ends the session; reset then leaves it stopped.
  s.command(loop.now_s(), Command::emergency_stop());
  ASSERT_TRUE(s.command(loop.now_s(), Command::stop()).accepted);
  ASSERT_TRUE(s.command(loop.now_s(), Command::reset_emergency_stop()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kStopped);
}

TEST(SessionSafety, ReturnNotReportedInTimeIsAFault) {
  Session s(test::knee_config());  // return_timeout_s 30
  PathLoop loop(s);
  loop.set_position(0.2);
  loop.robot_frozen = true;
  s.command(0.0, Command::start());
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kFaulted; }, 40.0));
  EXPECT_NEAR(loop.last_s(), 30.02, 1e-6);
  EXPECT_TRUE(test::has_event(s, EventKind::kFault, "within 30.0 s"));
}

TEST(SessionCommands, PauseAbandonsAndResumeRepeatsTheRepetition) {
  SessionConfig c = test::knee_config();
  c.repetitions = 2;
  Session s(c);
  PathLoop loop(s);
  drive_to(Where::kFesTrig, s, loop);
  const double t_pause = loop.now_s();
  ASSERT_TRUE(s.command(t_pause, Command::pause()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kHold);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  ASSERT_EQ(s.outcomes().size(), 1u);
  EXPECT_EQ(s.outcomes()[0].interruption, Interruption::kPause);
  EXPECT_EQ(s.outcomes()[0].final_state, AanState::kFesTrig);
  EXPECT_FALSE(s.command(t_pause, Command::pause()).accepted);  // already paused
  // Samples while paused change nothing.
  for (int i = 0; i < 500; ++i) loop.step();
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  EXPECT_EQ(s.outputs().repetitions_completed, 0);
  // Resume only once the robot reports it is holding.
  loop.holding = false;
  loop.step();
  CommandResult r = s.command(loop.now_s(), Command::resume());
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("holding"), std::string::npos);
  loop.holding = true;
  loop.step();
  ASSERT_TRUE(s.command(loop.now_s(), Command::resume()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kReturning);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kReturnToStart);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kRunning; }, 5.0));
  EXPECT_EQ(s.outputs().repetition, 1);  // repeated, same index
  EXPECT_EQ(s.outputs().aan_state, AanState::kVol);
  EXPECT_GT(s.current_repetition().start_t_s, t_pause);
  // Pause during the return: the return stops, resume continues it.
  SessionConfig c2 = test::knee_config();
  Session s2(c2);
  PathLoop l2(s2);
  drive_to(Where::kReturning, s2, l2);
  ASSERT_TRUE(s2.command(l2.now_s(), Command::pause()).accepted);
  l2.step();
  EXPECT_EQ(s2.outputs().robot.mode, RobotMode::kHold);
  EXPECT_TRUE(s2.outcomes().empty());  // no repetition was in progress
  ASSERT_TRUE(s2.command(l2.now_s(), Command::resume()).accepted);
  ASSERT_TRUE(l2.run_until([&] { return s2.outputs().phase == Phase::kRunning; }, 10.0));
}

TEST(SessionCommands, StopEndsTheSessionAndStartBeginsANewOne) {
  Session s(test::knee_config());
  PathLoop loop(s);
  EXPECT_FALSE(s.command(0.0, Command::stop()).accepted);   // idle
  EXPECT_FALSE(s.command(0.0, Command::pause()).accepted);  // idle
  EXPECT_FALSE(s.command(0.0, Command::resume()).accepted);
  EXPECT_FALSE(s.command(0.0, Command::reset_emergency_stop()).accepted);
  drive_to(Where::kVol, s, loop);
  EXPECT_FALSE(s.command(loop.now_s(), Command::start()).accepted);  // in progress
  ASSERT_TRUE(s.command(loop.now_s(), Command::stop()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kStopped);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kHold);
  EXPECT_EQ(s.outcomes().back().interruption, Interruption::kStop);
  ASSERT_TRUE(s.command(loop.now_s(), Command::start()).accepted);
  EXPECT_TRUE(s.outcomes().empty());
  EXPECT_EQ(s.outputs().repetitions_completed, 0);
  // Every command is in the audit trail, rejected ones with their reason.
  EXPECT_GE(test::count_events(s, EventKind::kCommandRejected), 5);
  EXPECT_TRUE(test::has_event(s, EventKind::kCommandRejected, "a session is in progress"));
}

}  // namespace
}  // namespace rehab::session

namespace rehab::session {
namespace {

const Event* answer_to(const Session& s, std::uint64_t sequence, const std::string& origin) {
  for (const auto& e : s.events()) {
    if (e.command && e.command_sequence == sequence && e.command_origin == origin) return &e;
  }
  return nullptr;
}

// A tool confirms its command from typed fields of the answer, never from its words.
TEST(SessionCommands, EveryAnswerNamesItsCommandItsSenderAndTheVerdict) {
  SessionConfig c = test::knee_config();
  Session s(c);
  PathLoop loop(s);
  drive_to(Where::kVol, s, loop);
  s.clear_events();
  Command pause = Command::pause();
  pause.sequence = 7;
  pause.origin = "0f00000000000000000000a1";
  ASSERT_TRUE(s.command(loop.now_s(), pause).accepted);
  Command again = Command::pause();
  again.sequence = 3;  // another sender's own numbering
  again.origin = "0f00000000000000000000b2";
  ASSERT_FALSE(s.command(loop.now_s(), again).accepted);
  const Event* a = answer_to(s, 7, "0f00000000000000000000a1");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->kind, EventKind::kCommand);
  EXPECT_EQ(*a->command, CommandKind::kPause);
  EXPECT_TRUE(a->command_accepted);
  const Event* b = answer_to(s, 3, "0f00000000000000000000b2");
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->kind, EventKind::kCommandRejected);
  EXPECT_FALSE(b->command_accepted);
  EXPECT_EQ(answer_to(s, 7, "0f00000000000000000000b2"), nullptr);
  // The pause itself is a phase change with its phases typed; so is the resume's end of it.
  const auto paused = std::find_if(s.events().begin(), s.events().end(), [](const Event& e) {
    return e.kind == EventKind::kPhaseChanged && e.to_phase == Phase::kPaused;
  });
  ASSERT_NE(paused, s.events().end());
  EXPECT_EQ(paused->from_phase, Phase::kRunning);
  // Events that answer no command carry none.
  for (const auto& e : s.events()) {
    if (e.kind != EventKind::kCommand && e.kind != EventKind::kCommandRejected) {
      EXPECT_FALSE(e.command);
    }
  }
  s.clear_events();
  loop.step();
  ASSERT_TRUE(s.command(loop.now_s(), Command::resume()).accepted);
  const auto resumed = std::find_if(s.events().begin(), s.events().end(), [](const Event& e) {
    return e.kind == EventKind::kPhaseChanged && e.from_phase == Phase::kPaused;
  });
  ASSERT_NE(resumed, s.events().end());
  EXPECT_NE(resumed->to_phase, Phase::kPaused);
}

}  // namespace
}  // namespace rehab::session
