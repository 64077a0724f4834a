// Protocol aan driven through Session with a simulated limb: repetitions, EOT, triggers, events.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "session_test_support.hpp"

namespace rehab::session {
namespace {

using test::PathLoop;

// What the simulated participant does in one repetition (resist mode, before assistance).
struct Behaviour {
  double trigger_after_s;  // NaN: no EMG trigger
  double voluntary_m_s;    // own velocity from 1 s after the start (without FES)
  double with_fes_m_s;     // velocity while FES is on
};

constexpr double kNone = std::numeric_limits<double>::quiet_NaN();

// Runs a whole session, one behaviour per repetition index, labelling each repetition.
void run_session(Session& s, PathLoop& loop, const std::vector<Behaviour>& plan,
                 const std::vector<AanState>& labels, double max_s) {
  std::vector<bool> pushed(plan.size() + 2, false);
  int labelled = 0;
  loop.set_patient([&](double since, StimMode stim) {
    const Behaviour& b = plan[static_cast<std::size_t>(s.outputs().repetition - 1)];
    if (stim == StimMode::kFes) return b.with_fes_m_s;
    return since >= 1.0 ? b.voluntary_m_s : 0.0;
  });
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  const long steps = std::lround(max_s / 0.02);
  for (long k = 0; k < steps && s.outputs().phase != Phase::kFinished; ++k) {
    const SessionOutputs& o = s.outputs();
    if (o.repetition_active) {
      const auto rep = static_cast<std::size_t>(o.repetition);
      if (labelled < o.repetition) {
        s.label_repetition(labels[rep - 1]);
        labelled = o.repetition;
      }
      const Behaviour& b = plan[rep - 1];
      const double start = s.current_repetition().start_t_s;
      if (!pushed[rep] && !std::isnan(b.trigger_after_s) &&
          loop.now_s() - start >= b.trigger_after_s - 1e-9) {
        // Detected 0.12 s after the trigger's own time, as the feature service would.
        s.emg_trigger(start + b.trigger_after_s - 0.12);
        pushed[rep] = true;
      }
    }
    loop.step();
  }
}

TEST(SessionAan, FullMultiRepetitionSessionReachesEveryState) {
  const std::vector<Behaviour> plan = {
      {0.8, 0.05, 0.05},   // moves on its own: Vol
      {1.0, 0.0, 0.03},    // tries, cannot move, FES helps: FES Trig
      {kNone, 0.0, 0.03},  // no attempt, FES helps: FES Auto
      {1.0, 0.0, 0.0},     // tries, FES not enough: FES & Mech after Trig
      {kNone, 0.0, 0.0},   // nothing: FES & Mech after Auto
  };
  const std::vector<AanState> labels = {AanState::kVol, AanState::kFesTrig, AanState::kFesAuto,
                                        AanState::kFesMech, AanState::kFesMech};
  SessionConfig c = test::knee_config();
  c.repetitions = 5;
  Session session(c);
  PathLoop l(session);
  run_session(session, l, plan, labels, 200.0);

  ASSERT_EQ(session.outputs().phase, Phase::kFinished);
  const auto& out = session.outcomes();
  ASSERT_EQ(out.size(), 5u);
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_TRUE(out[i].completed) << i;
    EXPECT_EQ(out[i].repetition, static_cast<int>(i + 1));
    ASSERT_TRUE(out[i].target_state.has_value());
    EXPECT_EQ(out[i].final_state, *out[i].target_state) << "repetition " << i + 1;
  }
  // Vol: moves from 1 s at 50 mm/s to 290 mm: 1 + 5.8 s.
  EXPECT_NEAR(out[0].completion_s, 6.8, 0.05);
  EXPECT_TRUE(std::isnan(out[0].fes_onset_t_s));
  // FES Trig: trigger at 0.88 s (its own time), still limb → FES 2.00 s later.
  EXPECT_NEAR(out[1].decisive_trigger_t_s - out[1].start_t_s, 0.88, 1e-6);
  EXPECT_NEAR(out[1].fes_onset_delay_s, 2.0, 0.02 + 1e-9);
  EXPECT_GE(out[1].fes_onset_delay_s, 2.0 - 1e-6);
  EXPECT_EQ(out[1].change_count, 1);
  EXPECT_EQ(out[1].changes[0].to, AanState::kFesTrig);
  // FES Auto at exactly t_T.
  EXPECT_NEAR(out[2].fes_onset_t_s - out[2].start_t_s, 10.0, 1e-6);
  EXPECT_NEAR(out[2].fes_onset_delay_s, 10.0, 1e-6);
  // Mechanical assistance 2 s after FES, from both FES states.
  EXPECT_EQ(out[3].changes[0].to, AanState::kFesTrig);
  EXPECT_NEAR(out[3].mech_after_fes_s, 2.0, 1e-6);
  EXPECT_EQ(out[4].changes[0].to, AanState::kFesAuto);
  EXPECT_NEAR(out[4].mech_after_fes_s, 2.0, 1e-6);
  // Completion times in the paper's order: Vol < Trig < Auto, Mech after Trig < after Auto.
  EXPECT_LT(out[0].completion_s, out[1].completion_s);
  EXPECT_LT(out[1].completion_s, out[2].completion_s);
  EXPECT_LT(out[3].completion_s, out[4].completion_s);
  for (const auto& o : out) EXPECT_GE(o.rom_m, 0.29 - 1e-9);

  EXPECT_EQ(test::count_events(session, EventKind::kRepetitionStarted), 5);
  EXPECT_EQ(test::count_events(session, EventKind::kRepetitionCompleted), 5);
  EXPECT_EQ(test::count_events(session, EventKind::kEndOfTrajectory), 5);
  EXPECT_TRUE(test::has_event(session, EventKind::kSessionFinished, "all 5 repetitions"));
  EXPECT_TRUE(test::has_event(session, EventKind::kStateTransition,
                              "< 20.0 mm/s for 2.00 s after EMG trigger at"));
  EXPECT_TRUE(test::has_event(session, EventKind::kStateTransition, "no EMG trigger within t_T"));
  // The limb was returned to the start between repetitions but not after the last one.
  EXPECT_EQ(session.outputs().robot.mode, RobotMode::kHold);
  EXPECT_EQ(session.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_EQ(session.outputs().repetitions_remaining, 0);
  // Events are in time order with increasing sequence numbers.
  for (std::size_t i = 1; i < session.events().size(); ++i) {
    EXPECT_GE(session.events()[i].t_s, session.events()[i - 1].t_s - 1e-9);
    EXPECT_EQ(session.events()[i].sequence, session.events()[i - 1].sequence + 1);
  }
}

TEST(SessionAan, DemandsFollowTheState) {
  Session s(test::knee_config());
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.0; });
  s.command(0.0, Command::start());
  loop.step();
  ASSERT_EQ(s.outputs().phase, Phase::kRunning);
  EXPECT_EQ(s.outputs().aan_state, AanState::kVol);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kResist);
  EXPECT_DOUBLE_EQ(s.outputs().robot.resistance_level, 0.3);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  loop.run_until([&] { return s.outputs().aan_state == AanState::kFesAuto; }, 11.0);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kResist);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kFes);
  const auto& ch = s.outputs().stimulation.channels;
  EXPECT_TRUE(ch[0].enabled);
  EXPECT_DOUBLE_EQ(ch[0].amplitude_ma, 30.0);
  EXPECT_DOUBLE_EQ(ch[0].frequency_hz, 30.0);
  EXPECT_DOUBLE_EQ(ch[0].pulse_width_us, 300.0);
  EXPECT_FALSE(ch[1].enabled);
  loop.run_until([&] { return s.outputs().aan_state == AanState::kFesMech; }, 3.0);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kAssist);
  EXPECT_DOUBLE_EQ(s.outputs().robot.path_speed_m_s, 0.05);
  EXPECT_DOUBLE_EQ(s.outputs().robot.target_position_m, 0.30);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kFes);
  loop.run_until([&] { return s.outputs().phase == Phase::kReturning; }, 10.0);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kReturnToStart);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_EQ(s.outcomes().back().final_state, AanState::kFesMech);
  EXPECT_EQ(s.outputs().repetition, 1);
  loop.run_until([&] { return s.outputs().phase == Phase::kRunning; }, 10.0);
  EXPECT_EQ(s.outputs().repetition, 2);
  EXPECT_EQ(s.outputs().aan_state, AanState::kVol);
}

TEST(SessionAan, EndOfTrajectoryInsideTwoSecondWindowEndsInVol) {
  Session s(test::knee_config());
  PathLoop loop(s);
  // Fast to 275 mm, then 10 mm/s (below V_T) for the last 15 mm: EOT 1.5 s into the window.
  loop.set_patient([](double since, StimMode) { return since < 2.5 ? 0.11 : 0.01; });
  s.command(0.0, Command::start());
  loop.step();
  EXPECT_EQ(s.emg_trigger(0.6), TriggerVerdict::kAccepted);
  ASSERT_TRUE(loop.run_until([&] { return !s.outcomes().empty(); }, 10.0));
  const RepetitionOutcome& o = s.outcomes().front();
  EXPECT_TRUE(o.completed);
  EXPECT_EQ(o.final_state, AanState::kVol);
  EXPECT_EQ(o.change_count, 0);
  EXPECT_TRUE(std::isnan(o.fes_onset_t_s));
  EXPECT_EQ(o.trigger_count, 1);
  EXPECT_NEAR(o.trigger_t_s[0], 0.6, 1e-12);
  // The window was running: the limb had been below V_T for less than 2 s.
  EXPECT_GT(o.end_t_s - 2.52, 1.0);
  EXPECT_LT(o.end_t_s - 2.52, 2.0);
  EXPECT_TRUE(test::has_event(s, EventKind::kEndOfTrajectory, "in Vol"));
}

TEST(SessionAan, EndOfTrajectoryInsideFesWindowEndsInFesState) {
  Session s(test::knee_config());
  PathLoop loop(s);
  // FES Auto at 10 s, then FES moves the limb at 25 mm/s to 200 mm and it slows to 15 mm/s.
  loop.set_patient([&](double, StimMode stim) {
    if (stim != StimMode::kFes) return 0.0;
    return loop.position_m() < 0.27 ? 0.05 : 0.015;
  });
  s.command(0.0, Command::start());
  ASSERT_TRUE(loop.run_until([&] { return !s.outcomes().empty(); }, 30.0));
  const RepetitionOutcome& o = s.outcomes().front();
  EXPECT_EQ(o.final_state, AanState::kFesAuto);  // EOT came before the 2 s of the FES window
  EXPECT_TRUE(std::isnan(o.mech_onset_t_s));
}

TEST(SessionAan, TriggersOutsideTheRepetitionOrInBlankingAreIgnored) {
  Session s(test::knee_config());
  PathLoop loop(s);
  loop.set_position(0.1);  // limb away from the start: the session returns it first
  loop.set_patient([](double, StimMode) { return 0.0; });
  EXPECT_EQ(s.emg_trigger(0.0), TriggerVerdict::kNoRepetition);  // idle
  s.command(0.0, Command::start());
  loop.step();
  ASSERT_EQ(s.outputs().phase, Phase::kReturning);
  EXPECT_EQ(s.emg_trigger(0.02), TriggerVerdict::kNoRepetition);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().phase == Phase::kRunning; }, 5.0));
  const double start = s.current_repetition().start_t_s;
  EXPECT_EQ(s.emg_trigger(start - 0.05), TriggerVerdict::kBeforeRepetition);
  EXPECT_EQ(s.emg_trigger(start + 0.3), TriggerVerdict::kInBlanking);  // blanking 0.5 s
  EXPECT_TRUE(test::has_event(s, EventKind::kEmgTriggerIgnored, "blanking"));
  // A blanked trigger does not prevent FES Auto.
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().aan_state == AanState::kFesAuto; }, 11.0));
  EXPECT_NEAR(loop.last_s() - start, 10.0, 1e-6);
  EXPECT_EQ(s.emg_trigger(loop.last_s()), TriggerVerdict::kRecorded);
  EXPECT_EQ(s.current_repetition().trigger_count, 1);
}

TEST(SessionAan, SecondTriggerDoesNotRestartTheWindow) {
  Session s(test::knee_config());
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.0; });
  s.command(0.0, Command::start());
  loop.run_until([&] { return loop.now_s() >= 1.0; }, 2.0);
  EXPECT_EQ(s.emg_trigger(1.0), TriggerVerdict::kAccepted);
  loop.run_until([&] { return loop.now_s() >= 2.0; }, 2.0);
  EXPECT_EQ(s.emg_trigger(2.0), TriggerVerdict::kRecorded);
  ASSERT_TRUE(loop.run_until([&] { return s.outputs().aan_state == AanState::kFesTrig; }, 5.0));
  EXPECT_NEAR(loop.last_s(), 3.0, 1e-6);
  EXPECT_EQ(s.current_repetition().trigger_count, 2);
}

TEST(SessionAan, ThresholdsChangedMidRepetition) {
  Session s(test::knee_config());
  PathLoop loop(s);
  loop.set_patient([](double, StimMode) { return 0.010; });  // 10 mm/s
  s.command(0.0, Command::start());
  loop.run_until([&] { return loop.now_s() >= 1.0; }, 2.0);
  s.emg_trigger(1.0);
  loop.run_until([&] { return loop.now_s() >= 2.0; }, 2.0);
  // V_T 20 → 5 mm/s: 10 mm/s is no longer slow; no FES Trig at 3.00 s.
  CommandResult r = s.command(2.0, Command::set_velocity_threshold_mm_s(5.0));
  ASSERT_TRUE(r.accepted) << r.reason;
  EXPECT_NEAR(s.outputs().velocity_threshold_m_s, 0.005, 1e-12);
  EXPECT_TRUE(test::has_event(s, EventKind::kParameterChanged));
  loop.run_until([&] { return loop.now_s() >= 4.0; }, 3.0);
  EXPECT_EQ(s.outputs().aan_state, AanState::kVol);
  // Out-of-range values are refused with the allowed range.
  r = s.command(4.0, Command::set_velocity_threshold_mm_s(0.0));
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("out of range"), std::string::npos) << r.reason;
  EXPECT_TRUE(test::has_event(s, EventKind::kCommandRejected, "set_velocity_threshold"));
  EXPECT_FALSE(s.command(4.0, Command::set_wait_limit_s(-1.0)).accepted);
  EXPECT_FALSE(s.command(4.0, Command::set_emg_threshold_scale(100.0)).accepted);
  ASSERT_TRUE(s.command(4.0, Command::set_emg_threshold_scale(0.8)).accepted);
  EXPECT_DOUBLE_EQ(s.outputs().emg_threshold_scale, 0.8);
  EXPECT_FALSE(s.command(4.0, Command::set_pain_threshold(5.0)).accepted);  // aan: no pain

  // t_T shortened below the time already waited: FES Auto at the next sample (next repetition).
  Session a(test::knee_config());
  PathLoop la(a);
  la.set_patient([](double, StimMode) { return 0.0; });
  a.command(0.0, Command::start());
  la.run_until([&] { return la.now_s() >= 6.0; }, 7.0);
  ASSERT_EQ(a.outputs().aan_state, AanState::kVol);
  ASSERT_TRUE(a.command(6.0, Command::set_wait_limit_s(5.0)).accepted);
  EXPECT_EQ(a.outputs().aan_state, AanState::kVol);  // applies from the next sample
  la.step();
  EXPECT_EQ(a.outputs().aan_state, AanState::kFesAuto);
  EXPECT_NEAR(a.current_repetition().fes_onset_t_s, 6.0, 1e-6);
}

TEST(SessionAan, BadSamplesAreRefusedWithAStatus) {
  Session s(test::knee_config());
  SessionInputs in;
  in.t_s = 1.0;
  EXPECT_EQ(s.update(in), UpdateStatus::kOk);
  in.t_s = 0.5;
  EXPECT_EQ(s.update(in), UpdateStatus::kTimeWentBack);
  in.t_s = 1.1;
  in.velocity_m_s = std::nan("");
  EXPECT_EQ(s.update(in), UpdateStatus::kInvalidInput);
  EXPECT_DOUBLE_EQ(s.outputs().t_s, 1.0);
}

}  // namespace
}  // namespace rehab::session
