// Calibration before the repetitions (calibration.hpp): the EMG rest segment announced, its result
// checked and recorded; the FES amplitude raised until the movement completes, capped at the
// patient's tolerance; invalid segments refused; repetitions only after success.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "rehab/common/config.hpp"
#include "session_test_support.hpp"

namespace rehab::session {
namespace {

// The knee example (path 0.30 m, EOT at 0.29 m, resistance 0.3) with a known calibration block.
SessionConfig calibrating_config() {
  SessionConfig c = test::load_example("knee_extension_aan.json");
  c.calibration.enabled = true;
  c.calibration.rest_s = 3.0;
  c.calibration.fes_amplitude_start_ma = 12.0;
  c.calibration.fes_amplitude_step_ma = 4.0;
  c.calibration.fes_tolerance_ma = 30.0;
  c.calibration.fes_attempt_timeout_s = 8.0;
  c.robot.rest_s = 0.5;
  c.repetitions = 2;
  return c;
}

// A limb on the path in virtual time (50 Hz). Against the resistance it moves only with FES: the
// velocity is gain x (amplitude - motor threshold), none below the threshold; assist and return
// move it at the demanded speed; hold keeps it still.
class Limb {
 public:
  explicit Limb(Session& s) : s_(s) {}

  double threshold_ma = 8.0;
  double gain_m_s_per_ma = 0.004;  // 20 mA → 48 mm/s
  double position_m = 0.0;
  double extra_velocity_m_s = 0.0;  // added in hold (a patient who moves during the rest)

  void step() {
    SessionInputs in;
    in.t_s = t_;
    in.position_m = position_m;
    in.velocity_m_s = velocity_;
    in.robot_at_start = position_m <= 0.0005;
    in.robot_holding = true;
    s_.update(in);
    const auto& o = s_.outputs();
    double fes_ma = 0.0;
    if (o.stimulation.mode == StimMode::kFes) fes_ma = o.stimulation.channels[0].amplitude_ma;
    max_fes_ma = std::max(max_fes_ma, fes_ma);
    switch (o.robot.mode) {
      case RobotMode::kResist:
        velocity_ = gain_m_s_per_ma * std::max(0.0, fes_ma - threshold_ma);
        break;
      case RobotMode::kAssist:
        velocity_ = o.robot.path_speed_m_s;
        break;
      case RobotMode::kReturnToStart:
        velocity_ = -o.robot.path_speed_m_s;
        break;
      default:
        velocity_ = extra_velocity_m_s;
        break;
    }
    position_m = std::max(0.0, position_m + velocity_ * kDt);
    t_ += kDt;
    for (const auto& e : s_.events()) events.push_back(e);
    s_.clear_events();
  }
  bool run_until(const std::function<bool()>& done, double max_s) {
    for (double end = t_ + max_s; t_ < end;) {
      step();
      if (done()) return true;
    }
    return false;
  }
  // Answers the announced rest segment like the feature service would.
  RestResult answer(bool valid = true, double duration_s = 3.0) const {
    RestResult r;
    r.request_id = s_.calibration().segment().request_id;
    r.valid = valid;
    r.reason = valid ? "" : "EMG gap of 40 samples at sample 1200";
    r.mean_uv = 4.0;
    r.sd_uv = 2.5;
    r.k_sd = s_.calibration().segment().k_sd;
    r.threshold_uv = r.mean_uv + r.k_sd * r.sd_uv;
    r.duration_s = duration_s;
    r.samples = static_cast<std::uint64_t>(duration_s * 1000.0);
    r.expected_samples = 3000;
    return r;
  }
  bool has_event(EventKind kind, const std::string& text) const {
    for (const auto& e : events) {
      if (e.kind == kind && e.reason.find(text) != std::string::npos) return true;
    }
    return false;
  }
  double now() const { return t_; }

  std::vector<Event> events;
  double max_fes_ma = 0.0;

 private:
  static constexpr double kDt = 0.02;
  Session& s_;
  double t_ = 0.0;
  double velocity_ = 0.0;
};

// Start, wait for the rest segment to be announced and to end, answer it.
void through_rest(Session& s, Limb& limb, const RestResult* answer = nullptr) {
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  ASSERT_EQ(s.outputs().phase, Phase::kCalibrating);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id > 0; }, 5.0));
  const double end = s.calibration().segment().end_t_s;
  ASSERT_TRUE(limb.run_until([&] { return limb.now() > end + 0.1; }, 10.0));
  EXPECT_TRUE(s.rest_calibration_result(answer ? *answer : limb.answer()));
  limb.step();  // checked at the next sample
}

TEST(Calibration, RestSegmentAnnouncedWithRobotHoldingAndStimulatorOff) {
  Session s(calibrating_config());
  Limb limb(s);
  limb.position_m = 0.05;  // the limb is first brought to the start
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kReturnToStart);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id > 0; }, 5.0));
  const RestSegment seg = s.calibration().segment();
  EXPECT_EQ(seg.request_id, 1u);
  EXPECT_NEAR(seg.end_t_s - seg.start_t_s, 3.0, 1e-9);
  EXPECT_NEAR(seg.start_t_s, limb.now() - 0.02 + Calibration::kRestLeadS, 1e-9);
  EXPECT_DOUBLE_EQ(seg.k_sd, 3.0);
  EXPECT_EQ(s.calibration().record().status, CalibrationStatus::kRest);
  // Through the whole segment: robot holds, stimulator off, no repetition.
  while (limb.now() < seg.end_t_s) {
    limb.step();
    EXPECT_EQ(s.outputs().robot.mode, RobotMode::kHold);
    EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
    EXPECT_FALSE(s.outputs().repetition_active);
  }
  EXPECT_TRUE(limb.has_event(EventKind::kCalibration, "patient relaxes"));
}

TEST(Calibration, RestResultRecordedThenAmplitudeRaisedUntilTheMovementCompletes) {
  Session s(calibrating_config());
  Limb limb(s);  // completes 0.29 m within 8 s from 20 mA: (20-8)*4 mm/s = 48 mm/s → 6.0 s
  through_rest(s, limb);
  const auto& rec = s.calibration().record();
  ASSERT_TRUE(rec.rest_valid);
  EXPECT_DOUBLE_EQ(rec.rest.threshold_uv, 4.0 + 3.0 * 2.5);
  EXPECT_TRUE(limb.has_event(EventKind::kCalibration, "EMG trigger threshold 11.50 uV"));

  // Attempts: between them the limb is returned to the start; FES only during an attempt.
  std::vector<double> amplitudes_seen;
  bool returned_between = false;
  ASSERT_TRUE(limb.run_until(
      [&] {
        const auto& o = s.outputs();
        if (o.stimulation.mode == StimMode::kFes) {
          EXPECT_EQ(o.robot.mode, RobotMode::kResist);
          EXPECT_DOUBLE_EQ(o.robot.resistance_level, 0.3);
          const double a = o.stimulation.channels[0].amplitude_ma;
          if (amplitudes_seen.empty() || amplitudes_seen.back() != a) amplitudes_seen.push_back(a);
        }
        if (o.robot.mode == RobotMode::kReturnToStart && amplitudes_seen.size() == 1) {
          returned_between = true;
        }
        return o.phase != Phase::kCalibrating;
      },
      120.0));
  EXPECT_TRUE(returned_between);
  EXPECT_EQ(amplitudes_seen, (std::vector<double>{12.0, 16.0, 20.0}));
  EXPECT_EQ(rec.status, CalibrationStatus::kSucceeded);
  ASSERT_EQ(rec.attempts.size(), 3u);
  EXPECT_FALSE(rec.attempts[0].completed);
  EXPECT_FALSE(rec.attempts[1].completed);
  EXPECT_TRUE(rec.attempts[2].completed);
  // 12 mA: 16 mm/s for 8 s ≈ 128 mm; 16 mA: 32 mm/s ≈ 256 mm; both short of 290 mm.
  EXPECT_NEAR(rec.attempts[0].reached_position_m, 0.128, 0.002);
  EXPECT_NEAR(rec.attempts[1].reached_position_m, 0.256, 0.002);
  EXPECT_NEAR(rec.attempts[0].duration_s, 8.0, 0.021);
  EXPECT_GE(rec.attempts[2].reached_position_m, 0.29);
  EXPECT_NEAR(rec.attempts[2].duration_s, 0.29 / 0.048, 0.05);
  EXPECT_DOUBLE_EQ(rec.fes_amplitude_ma, 20.0);
  EXPECT_DOUBLE_EQ(rec.ceiling_ma, 20.0);
  EXPECT_DOUBLE_EQ(s.calibrated_fes_amplitude_ma(), 20.0);

  // The repetitions follow; without a trigger FES Auto stimulates at the calibrated 20 mA, not the
  // configured 30 mA.
  EXPECT_EQ(s.outputs().phase, Phase::kReturning);
  limb.max_fes_ma = 0.0;
  ASSERT_TRUE(limb.run_until([&] { return s.outputs().repetitions_completed >= 1; }, 60.0));
  EXPECT_DOUBLE_EQ(limb.max_fes_ma, 20.0);
  ASSERT_FALSE(s.outcomes().empty());
  EXPECT_EQ(s.outcomes()[0].final_state, AanState::kFesAuto);
}

TEST(Calibration, CappedAtTheToleranceFailsAndStartsNoRepetition) {
  Session s(calibrating_config());
  Limb limb(s);
  limb.threshold_ma = 26.0;  // 30 mA (tolerance): 16 mm/s → 128 mm in 8 s
  through_rest(s, limb);
  std::vector<double> amplitudes_seen;
  ASSERT_TRUE(limb.run_until(
      [&] {
        const auto& o = s.outputs();
        if (o.stimulation.mode == StimMode::kFes) {
          const double a = o.stimulation.channels[0].amplitude_ma;
          if (amplitudes_seen.empty() || amplitudes_seen.back() != a) amplitudes_seen.push_back(a);
        }
        return o.phase != Phase::kCalibrating;
      },
      200.0));
  // 12, 16, 20, 24, 28, then the tolerance itself — never above it.
  EXPECT_EQ(amplitudes_seen, (std::vector<double>{12.0, 16.0, 20.0, 24.0, 28.0, 30.0}));
  EXPECT_LE(limb.max_fes_ma, 30.0);
  const auto& rec = s.calibration().record();
  EXPECT_EQ(rec.status, CalibrationStatus::kFailed);
  ASSERT_EQ(rec.attempts.size(), 6u);
  for (const auto& a : rec.attempts) EXPECT_FALSE(a.completed);
  EXPECT_NE(rec.reason.find("tolerance 30.0 mA was reached without completing"), std::string::npos)
      << rec.reason;
  EXPECT_DOUBLE_EQ(rec.fes_amplitude_ma, 0.0);
  EXPECT_DOUBLE_EQ(rec.ceiling_ma, 0.0);
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrationFailed);
  EXPECT_TRUE(limb.has_event(EventKind::kCalibrationFailed, "no repetition starts"));
  // Nothing starts by itself: robot holds, stimulation off, no repetition.
  ASSERT_FALSE(limb.run_until([&] { return s.outputs().repetition_active; }, 20.0));
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kHold);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_TRUE(s.outcomes().empty());
  // The therapist decides: recalibrate (here the patient now responds) or stop.
  EXPECT_FALSE(s.command(limb.now(), Command::resume()).accepted);
  limb.threshold_ma = 8.0;
  ASSERT_TRUE(s.command(limb.now(), Command::calibrate()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrating);
  EXPECT_EQ(s.calibration().record().calibration, 2);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id == 2; }, 5.0));
  const double end = s.calibration().segment().end_t_s;
  ASSERT_TRUE(limb.run_until([&] { return limb.now() > end; }, 10.0));
  ASSERT_TRUE(s.rest_calibration_result(limb.answer()));
  ASSERT_TRUE(limb.run_until([&] { return s.outputs().phase != Phase::kCalibrating; }, 120.0));
  EXPECT_TRUE(s.calibration().succeeded());
  EXPECT_DOUBLE_EQ(s.calibrated_fes_amplitude_ma(), 20.0);
}

TEST(Calibration, InvalidRestSegmentReportedByTheFeatureServiceIsRefused) {
  Session s(calibrating_config());
  Limb limb(s);
  const RestResult bad = [&] {
    RestResult r;
    r.request_id = 1;
    r.valid = false;
    r.reason = "EMG gap of 40 samples at sample 1200";
    return r;
  }();
  through_rest(s, limb, &bad);
  limb.step();
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrationFailed);
  EXPECT_NE(s.calibration().record().reason.find("refused by the feature service: EMG gap"),
            std::string::npos);
  EXPECT_FALSE(s.calibration().record().rest_valid);
  EXPECT_TRUE(s.calibration().record().attempts.empty());
}

TEST(Calibration, RestSegmentShorterThanAnnouncedIsRefused) {
  Session s(calibrating_config());
  Limb limb(s);
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id > 0; }, 5.0));
  const RestResult short_one = limb.answer(true, 2.5);
  const double end = s.calibration().segment().end_t_s;
  ASSERT_TRUE(limb.run_until([&] { return limb.now() > end + 0.1; }, 10.0));
  ASSERT_TRUE(s.rest_calibration_result(short_one));
  limb.step();
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrationFailed);
  EXPECT_NE(s.calibration().record().reason.find("too short: 2.500 s"), std::string::npos)
      << s.calibration().record().reason;
}

TEST(Calibration, RestResultWithNonFiniteNumbersIsRefused) {
  Session s(calibrating_config());
  Limb limb(s);
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id > 0; }, 5.0));
  RestResult r = limb.answer();
  r.sd_uv = std::nan("");
  r.threshold_uv = std::nan("");
  const double end = s.calibration().segment().end_t_s;
  ASSERT_TRUE(limb.run_until([&] { return limb.now() > end + 0.1; }, 10.0));
  ASSERT_TRUE(s.rest_calibration_result(r));
  limb.step();
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrationFailed);
  EXPECT_NE(s.calibration().record().reason.find("unusable"), std::string::npos);
}

TEST(Calibration, MovementDuringTheRestSegmentIsRefused) {
  Session s(calibrating_config());
  Limb limb(s);
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id > 0; }, 5.0));
  limb.run_until([&] { return limb.now() > s.calibration().segment().start_t_s + 1.0; }, 5.0);
  ASSERT_EQ(s.outputs().phase, Phase::kCalibrating);
  limb.extra_velocity_m_s = 0.03;  // the patient moves the leg: 30 mm/s >= V_T 20 mm/s
  limb.step();
  limb.step();
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrationFailed);
  EXPECT_NE(s.calibration().record().reason.find("movement during the EMG rest segment"),
            std::string::npos)
      << s.calibration().record().reason;
  // A late answer for the failed segment changes nothing.
  EXPECT_FALSE(s.rest_calibration_result(limb.answer()));
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrationFailed);
}

TEST(Calibration, NoFeatureServiceResultFails) {
  Session s(calibrating_config());
  Limb limb(s);
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id > 0; }, 5.0));
  const double end = s.calibration().segment().end_t_s;
  ASSERT_TRUE(limb.run_until([&] { return s.outputs().phase != Phase::kCalibrating; }, 20.0));
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrationFailed);
  EXPECT_NEAR(limb.now() - 0.02, end + Calibration::kRestResultTimeoutS, 0.05);
  EXPECT_NE(s.calibration().record().reason.find("no EMG rest result from the feature service"),
            std::string::npos);
}

TEST(Calibration, ResultForAnotherRequestIsIgnored) {
  Session s(calibrating_config());
  Limb limb(s);
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  ASSERT_TRUE(limb.run_until([&] { return s.calibration().segment().request_id > 0; }, 5.0));
  RestResult other = limb.answer();
  other.request_id = 7;
  EXPECT_FALSE(s.rest_calibration_result(other));
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrating);
}

TEST(Calibration, PauseDuringCalibrationRecalibratesOnResume) {
  Session s(calibrating_config());
  Limb limb(s);
  through_rest(s, limb);
  ASSERT_TRUE(limb.run_until([&] { return s.outputs().stimulation.mode == StimMode::kFes; }, 10.0));
  ASSERT_TRUE(s.command(limb.now(), Command::pause()).accepted);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);  // at once
  EXPECT_EQ(s.outputs().phase, Phase::kPaused);
  EXPECT_EQ(s.calibration().record().status, CalibrationStatus::kFailed);
  limb.step();
  ASSERT_TRUE(s.command(limb.now(), Command::resume()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kCalibrating);
  EXPECT_EQ(s.calibration().record().calibration, 2);
}

TEST(Calibration, EmergencyStopDuringAnAttemptSwitchesFesOffAtOnce) {
  Session s(calibrating_config());
  Limb limb(s);
  through_rest(s, limb);
  ASSERT_TRUE(limb.run_until([&] { return s.outputs().stimulation.mode == StimMode::kFes; }, 10.0));
  ASSERT_TRUE(s.command(limb.now(), Command::emergency_stop()).accepted);
  EXPECT_EQ(s.outputs().stimulation.mode, StimMode::kOff);
  EXPECT_EQ(s.outputs().robot.mode, RobotMode::kSafe);
  EXPECT_EQ(s.calibration().record().status, CalibrationStatus::kFailed);
}

TEST(Calibration, DisabledSessionsStartTheRepetitionsDirectly) {
  Session s(test::without_calibration(calibrating_config()));
  Limb limb(s);
  ASSERT_TRUE(s.command(0.0, Command::start()).accepted);
  EXPECT_EQ(s.outputs().phase, Phase::kReturning);
  EXPECT_FALSE(s.command(0.0, Command::calibrate()).accepted);
  ASSERT_TRUE(limb.run_until([&] { return s.outputs().repetitions_completed >= 1; }, 60.0));
  EXPECT_DOUBLE_EQ(limb.max_fes_ma, 30.0);  // the configured amplitude
  EXPECT_EQ(s.calibration().segment().request_id, 0u);
}

// A restarted coordinator keeps a succeeded calibration (checkpoint): the repetitions continue at
// the calibrated amplitude without calibrating again; one it cannot trust is refused.
TEST(Calibration, CheckpointKeepsASucceededCalibration) {
  Session a(calibrating_config());
  Limb la(a);
  through_rest(a, la);
  ASSERT_TRUE(la.run_until([&] { return a.outputs().repetitions_completed >= 1; }, 200.0));
  const SessionProgress p = a.progress();
  ASSERT_TRUE(p.calibrated);
  EXPECT_DOUBLE_EQ(p.calibration.fes_amplitude_ma, 20.0);
  EXPECT_EQ(p.completed, 1);

  Session b(calibrating_config());
  Limb lb(b);
  const auto r = b.restore(0.0, p);
  ASSERT_TRUE(r.accepted) << r.reason;
  EXPECT_NE(r.reason.find("calibration 1 kept (FES 20.0 mA, ceiling 20.0 mA)"), std::string::npos)
      << r.reason;
  EXPECT_EQ(b.calibration().record().status, CalibrationStatus::kSucceeded);
  EXPECT_GT(b.calibration().record().revision, 0u);  // published again
  EXPECT_DOUBLE_EQ(b.calibrated_fes_amplitude_ma(), 20.0);
  lb.step();
  ASSERT_TRUE(b.command(lb.now(), Command::resume()).accepted);
  EXPECT_EQ(b.outputs().phase, Phase::kReturning);  // not calibrating
  ASSERT_TRUE(lb.run_until([&] { return b.outputs().repetitions_completed >= 2; }, 60.0));
  EXPECT_DOUBLE_EQ(lb.max_fes_ma, 20.0);
  EXPECT_EQ(b.calibration().segment().request_id, 0u);  // no rest segment announced
}

TEST(Calibration, CheckpointWithAnAmplitudeAboveTheToleranceIsRefused) {
  Session a(calibrating_config());
  Limb la(a);
  through_rest(a, la);
  ASSERT_TRUE(la.run_until([&] { return a.outputs().phase == Phase::kReturning; }, 200.0));
  SessionProgress p = a.progress();
  ASSERT_TRUE(p.calibrated);
  p.calibration.fes_amplitude_ma = p.calibration.ceiling_ma = 31.0;  // tolerance 30 mA
  Session b(calibrating_config());
  const auto r = b.restore(0.0, p);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("outside (0, 30] mA"), std::string::npos) << r.reason;
  EXPECT_EQ(b.outputs().phase, Phase::kIdle);
  // Not calibrated at all: restored, and the calibration runs again on resume.
  p.calibrated = false;
  Session c(calibrating_config());
  Limb lc(c);
  ASSERT_TRUE(c.restore(0.0, p).accepted);
  lc.step();
  ASSERT_TRUE(c.command(lc.now(), Command::resume()).accepted);
  EXPECT_EQ(c.outputs().phase, Phase::kCalibrating);
}

// Configuration.

nlohmann::json knee_json() {
  return rehab::config::load_json_file(std::string(REHAB_SESSION_DEPLOY_DIR) +
                                       "/knee_extension_aan.json");
}

std::string error_of(const nlohmann::json& j) {
  try {
    parse_session_config(j, "bad.json");
  } catch (const rehab::config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(CalibrationConfig, ExampleIsEnabledWithItsValues) {
  const SessionConfig c = test::load_example("main_hybrid.json");
  EXPECT_TRUE(c.calibration.enabled);
  EXPECT_DOUBLE_EQ(c.calibration.rest_s, 3.0);
  EXPECT_DOUBLE_EQ(c.calibration.fes_tolerance_ma, 36.0);
}

TEST(CalibrationConfig, BadBlocksNameTheKey) {
  auto j = knee_json();
  j.erase("calibration");
  EXPECT_NE(error_of(j).find("calibration"), std::string::npos);
  j = knee_json();
  j["calibration"]["fes_tolerance_ma"] = 8.0;  // below the start (12)
  EXPECT_NE(error_of(j).find("calibration.fes_tolerance_ma"), std::string::npos) << error_of(j);
  j = knee_json();
  j["calibration"]["fes_amplitude_step_ma"] = 0.1;  // 241 attempts
  EXPECT_NE(error_of(j).find("attempts"), std::string::npos) << error_of(j);
  j = knee_json();
  j["calibration"]["rest_s"] = 0.2;
  EXPECT_NE(error_of(j).find("calibration.rest_s"), std::string::npos) << error_of(j);
  j = knee_json();
  j["calibration"]["extra"] = 1;
  EXPECT_NE(error_of(j).find("extra"), std::string::npos);
}

TEST(CalibrationConfig, RejectedForOscs) {
  auto j =
      rehab::config::load_json_file(std::string(REHAB_SESSION_DEPLOY_DIR) + "/elbow_oscs.json");
  j["calibration"] = knee_json()["calibration"];
  EXPECT_NE(error_of(j).find("not used by protocol \"oscs\""), std::string::npos) << error_of(j);
}

}  // namespace
}  // namespace rehab::session
