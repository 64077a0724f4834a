// Protocol oscs (automatic and manual stimulation, relax at the end) and hybrid pain supervision.
#include <gtest/gtest.h>

#include <cmath>

#include "session_test_support.hpp"

namespace rehab::session {
namespace {

using test::fresh_pain;
using test::PathLoop;

constexpr double kRad = 3.14159265358979323846 / 180.0;

SessionConfig oscs_config() { return test::load_example("elbow_oscs.json"); }

TEST(SessionOscs, AutomaticModeRelievesPainAndRelaxesAtTheEnd) {
  Session s(oscs_config());
  PathLoop loop(s);
  loop.path_exercise = false;
  loop.joints_rad = {20.0 * kRad, 0.0};
  s.command(0.0, Command::start());
  int pain_relief_samples = 0;
  int pain_relief_outside = 0;
  int hysteresis_samples = 0;
  int last_remaining = 30;
  bool remaining_monotonic = true;
  double slow_speed = 0.0;
  // Pain 7 in iterations 5 and 6, 5.5 (between release 5 and threshold 6) in 7, 2 otherwise.
  while (s.outputs().phase != Phase::kFinished && loop.now_s() < 400.0) {
    const int it = s.outputs().repetition;
    const double level = (it == 5 || it == 6) ? 7.0 : it == 7 ? 5.5 : 2.0;
    loop.pain = fresh_pain(level, loop.now_s());
    loop.step();
    const SessionOutputs& o = s.outputs();
    const bool relief = o.stimulation.mode == StimMode::kPainRelief;
    if (relief) ++pain_relief_samples;
    if (relief && o.repetition < 5) ++pain_relief_outside;
    if (relief && o.repetition == 7) ++hysteresis_samples;
    if (relief && o.robot.mode == RobotMode::kAssist) slow_speed = o.robot.joint_speed_rad_s;
    if (o.repetitions_remaining > last_remaining) remaining_monotonic = false;
    last_remaining = o.repetitions_remaining;
  }
  ASSERT_EQ(s.outputs().phase, Phase::kFinished);
  EXPECT_EQ(s.outcomes().size(), 30u);
  EXPECT_TRUE(remaining_monotonic);
  EXPECT_EQ(s.outputs().repetitions_remaining, 0);
  EXPECT_GT(pain_relief_samples, 0);
  EXPECT_EQ(pain_relief_outside, 0);
  EXPECT_GT(hysteresis_samples, 0);            // 5.5 does not release (release below 5.0)
  EXPECT_NEAR(slow_speed, 15.0 * kRad, 1e-9);  // reduce_speed x0.5 of 30 deg/s
  EXPECT_TRUE(test::has_event(s, EventKind::kPainSupervision, "pain 7.0 >= threshold 6.0"));
  EXPECT_TRUE(test::has_event(s, EventKind::kPainSupervision, "released"));
  for (const auto& o : s.outcomes()) {
    EXPECT_TRUE(o.completed);
    EXPECT_NEAR(o.rom_rad[0], 80.0 * kRad, 2.0 * kRad + 1e-9);
    EXPECT_DOUBLE_EQ(o.rom_rad[1], 0.0);  // forearm disabled
  }
  EXPECT_DOUBLE_EQ(s.outcomes()[5].peak_pain, 7.0);
  // Iterations 1-4 and 8+ ran at the full speed: shorter than the slowed 5 and 6.
  EXPECT_LT(s.outcomes()[0].completion_s, s.outcomes()[4].completion_s);
  // Relax right after the last iteration, for 60 s, then off.
  const double finished_at = loop.last_s();
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kRelax);
  EXPECT_TRUE(s.outputs().stimulation.channels[0].enabled);
  EXPECT_DOUBLE_EQ(s.outputs().stimulation.channels[0].frequency_hz, 2.0);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kHold);
  loop.run_until([&] { return loop.now_s() >= finished_at + 59.9; }, 61.0);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kRelax);
  loop.run_until([&] { return loop.now_s() >= finished_at + 60.1; }, 1.0);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
}

TEST(SessionOscs, ManualModeRunsTheTherapistsChoice) {
  SessionConfig c = oscs_config();
  c.pain.activation = StimActivation::kManual;
  c.pain.manual_mode = StimMode::kMassage;
  c.repetitions = 3;
  c.joints.joints[1].enabled = true;  // both joints move together
  Session s(c);
  PathLoop loop(s);
  loop.path_exercise = false;
  loop.joints_rad = {20.0 * kRad, -45.0 * kRad};
  s.command(0.0, Command::start());
  loop.pain = fresh_pain(9.0, 0.0);  // ignored in manual mode
  loop.step();
  ASSERT_EQ(s.outputs().phase, Phase::kRunning);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kMassage);
  EXPECT_FALSE(s.outputs().pain_active);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kAssist);
  EXPECT_NEAR(s.outputs().robot.target_angle_rad[0], 100.0 * kRad, 1e-9);
  EXPECT_NEAR(s.outputs().robot.target_angle_rad[1], 45.0 * kRad, 1e-9);
  EXPECT_DOUBLE_EQ(s.outputs().robot.joint_speed_rad_s, 30.0 * kRad);  // pain does not slow it
  EXPECT_FALSE(s.command(loop.now_s(), Command::set_manual_stim_mode(StimMode::kFes)).accepted);
  ASSERT_TRUE(
      s.command(loop.now_s(), Command::set_manual_stim_mode(StimMode::kPainRelief)).accepted);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kPainRelief);  // at once
  EXPECT_FALSE(s.command(loop.now_s(), Command::set_velocity_threshold_mm_s(5.0)).accepted);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kFinished; }, 60.0));
  EXPECT_EQ(s.outcomes().size(), 3u);
  EXPECT_NEAR(s.outcomes()[0].rom_rad[1], 90.0 * kRad, 2.0 * kRad + 1e-9);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kRelax);
}

TEST(SessionOscs, TheTherapistSwitchesBetweenAutomaticAndManualActivation) {
  SessionConfig c = oscs_config();
  c.pain.manual_mode = StimMode::kMassage;
  c.repetitions = 3;
  Session s(c);
  PathLoop loop(s);
  loop.path_exercise = false;
  loop.joints_rad = {20.0 * kRad, 0.0};
  s.command(0.0, Command::start());
  ASSERT_EQ(s.stim_activation(), StimActivation::kAutomatic);
  loop.pain = fresh_pain(8.0, 0.0);
  loop.step();
  ASSERT_EQ(s.outputs().phase, Phase::kRunning);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kPainRelief);  // pain 8 >= 6: the pain mode
  // Manual: the therapist's mode at once, whatever the pain.
  const auto manual =
      s.command(loop.now_s(), Command::set_stim_activation(StimActivation::kManual));
  ASSERT_TRUE(manual.accepted) << manual.reason;
  EXPECT_NE(manual.reason.find("automatic -> manual"), std::string::npos) << manual.reason;
  EXPECT_EQ(s.stim_activation(), StimActivation::kManual);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kMassage);
  loop.pain = fresh_pain(9.0, loop.now_s());
  loop.step();
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kMassage);
  EXPECT_EQ(s.progress().activation, StimActivation::kManual);  // the checkpoint keeps it
  // Automatic again, pain low: the next estimate releases the pain mode (below 6 - hysteresis).
  ASSERT_TRUE(
      s.command(loop.now_s(), Command::set_stim_activation(StimActivation::kAutomatic)).accepted);
  loop.pain = fresh_pain(1.0, loop.now_s());
  loop.step();
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_TRUE(test::has_event(s, EventKind::kParameterChanged,
                              "therapist changed the stimulation activation"));
  // A restored session keeps the activation the therapist chose.
  SessionProgress p = s.progress();
  p.activation = StimActivation::kManual;
  Session r(c);
  ASSERT_TRUE(r.restore(0.0, p).accepted);
  EXPECT_EQ(r.stim_activation(), StimActivation::kManual);
}

TEST(SessionAan, HasNoStimulationActivation) {
  Session s(test::knee_config());
  const auto r = s.command(0.0, Command::set_stim_activation(StimActivation::kManual));
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("no stimulation activation"), std::string::npos) << r.reason;
}

SessionConfig hybrid_config(PainRobotAction action) {
  SessionConfig c = test::without_calibration(test::load_example("main_hybrid.json"));
  // The expectations below are for a 0.30 m path and a 60 s relax phase, whatever the demo uses.
  c.path.length_m = 0.30;
  c.pain.relax_at_end_s = 60.0;
  c.pain.robot_action = action;
  c.robot.rest_s = 0.0;
  return c;
}

TEST(SessionHybrid, PainReliefWhenFesIsNotNeededAndReducedRange) {
  Session s(hybrid_config(PainRobotAction::kReduceRange));
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.0; });
  s.command(0.0, Command::start());
  loop.pain = fresh_pain(7.0, 0.0);
  loop.step();
  ASSERT_EQ(s.outputs().aan_state, AanState::kVol);
  // Vol: FES not needed → pain relief on channel 2 only.
  EXPECT_TRUE(s.outputs().pain_active);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kPainRelief);
  EXPECT_FALSE(s.outputs().stimulation.channels[0].enabled);
  EXPECT_TRUE(s.outputs().stimulation.channels[1].enabled);
  EXPECT_NEAR(s.outputs().robot.target_position_m, 0.21, 1e-9);  // range x0.7
  s.emg_trigger(0.6);
  auto keep_pain = [&] {
    loop.pain = fresh_pain(7.0, loop.now_s());
    return false;
  };
  auto until = [&](AanState st) {
    return loop.run_until(
        [&] {
          keep_pain();
          return s.outputs().aan_state == st;
        },
        10.0);
  };
  ASSERT_TRUE(until(AanState::kFesTrig));
  // FES Trig: FES is the movement support and keeps priority over pain relief.
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kFes);
  EXPECT_TRUE(s.outputs().stimulation.channels[0].enabled);
  ASSERT_TRUE(until(AanState::kFesMech));
  // FES & Mech: the robot completes the movement, so pain relief replaces FES.
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kPainRelief);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kAssist);
  EXPECT_NEAR(s.outputs().robot.target_position_m, 0.21, 1e-9);
  ASSERT_TRUE(loop.run_until(
      [&] {
        keep_pain();
        return !s.outcomes().empty();
      },
      10.0));
  const RepetitionOutcome& o = s.outcomes()[0];
  EXPECT_TRUE(o.completed);
  EXPECT_EQ(o.final_state, AanState::kFesMech);
  EXPECT_NEAR(o.rom_m, 0.20, 0.003);  // EOT at 0.21 - 0.01
  EXPECT_DOUBLE_EQ(o.peak_pain, 7.0);
  // Returning with pain: pain relief continues.
  EXPECT_EQ(s.outputs().phase, Phase::kReturning);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kPainRelief);
  // Pain gone: full range again, stimulation off in Vol.
  loop.pain = fresh_pain(1.0, loop.now_s());
  ASSERT_TRUE(loop.run_until(
      [&] {
        loop.pain = fresh_pain(1.0, loop.now_s());
        return s.outputs().phase == Phase::kRunning;
      },
      10.0));
  EXPECT_FALSE(s.outputs().pain_active);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_NEAR(s.outputs().robot.target_position_m, 0.30, 1e-9);
}

TEST(SessionHybrid, PainReducesAssistSpeed) {
  Session s(hybrid_config(PainRobotAction::kReduceSpeed));
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.0; });
  s.command(0.0, Command::start());
  ASSERT_TRUE(loop.run_until(
      [&] {
        loop.pain = fresh_pain(8.0, loop.now_s());
        return s.outputs().aan_state == AanState::kFesMech;
      },
      10.0));
  EXPECT_DOUBLE_EQ(s.outputs().robot.path_speed_m_s, 0.025);  // 0.05 m/s x 0.5
  loop.pain = fresh_pain(3.0, loop.now_s());
  loop.step();
  EXPECT_DOUBLE_EQ(s.outputs().robot.path_speed_m_s, 0.05);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kFes);
}

TEST(SessionHybrid, PainPauseHoldsAndResumesByItself) {
  Session s(hybrid_config(PainRobotAction::kPause));
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.0; });
  s.command(0.0, Command::start());
  loop.pain = fresh_pain(1.0, 0.0);
  loop.run_until([&] { return loop.now_s() >= 2.0; }, 3.0);
  loop.pain = fresh_pain(6.5, loop.now_s());
  loop.step();
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kHold);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kPainRelief);
  ASSERT_EQ(s.outcomes().size(), 1u);
  EXPECT_EQ(s.outcomes()[0].interruption, Interruption::kPainPause);
  EXPECT_FALSE(s.command(loop.now_s(), Command::resume()).accepted);
  // Still above the release level (5.0): stays paused.
  for (int i = 0; i < 50; ++i) {
    loop.pain = fresh_pain(5.2, loop.now_s());
    loop.step();
  }
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  loop.pain = fresh_pain(4.0, loop.now_s());
  loop.step();
  EXPECT_NE(s.outputs().phase, Phase::kPaused);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kRunning; }, 5.0));
  EXPECT_EQ(s.outputs().repetition, 1);  // the interrupted repetition is repeated
}

TEST(SessionHybrid, StalePainKeepsTheLastDecisionAndThresholdCanChange) {
  Session s(hybrid_config(PainRobotAction::kNone));
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.0; });
  s.command(0.0, Command::start());
  loop.pain = fresh_pain(7.0, 0.0);
  loop.step();
  EXPECT_TRUE(s.outputs().pain_active);
  // No new estimate for 2 s (max age 1 s): stale, reported once, decision kept.
  loop.run_until([&] { return loop.now_s() >= 2.0; }, 3.0);
  EXPECT_TRUE(std::isnan(s.outputs().pain_level));
  EXPECT_TRUE(s.outputs().pain_active);
  EXPECT_EQ(test::count_events(s, EventKind::kPainSupervision), 2);  // above, then stale
  EXPECT_TRUE(test::has_event(s, EventKind::kPainSupervision, "stale"));
  // Raising the threshold: 7.0 is no longer above it once released by a fresh estimate.
  ASSERT_TRUE(s.command(loop.now_s(), Command::set_pain_threshold(8.5)).accepted);
  EXPECT_FALSE(s.command(loop.now_s(), Command::set_pain_threshold(11.0)).accepted);
  loop.pain = fresh_pain(7.0, loop.now_s());
  loop.step();
  EXPECT_FALSE(s.outputs().pain_active);  // 7.0 < 8.5 - 1.0
  EXPECT_DOUBLE_EQ(s.outputs().pain_threshold, 8.5);
}

TEST(SessionHybrid, RelaxAtTheEnd) {
  SessionConfig c = hybrid_config(PainRobotAction::kNone);
  c.repetitions = 2;
  Session s(c);
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.05; });
  s.command(0.0, Command::start());
  s.emg_trigger(0.0);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kFinished; }, 60.0));
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kRelax);
  EXPECT_EQ(s.outcomes().size(), 2u);
}

}  // namespace
}  // namespace rehab::session
