#include "rehab/session/session.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "format.hpp"

namespace rehab::session {
namespace {

constexpr double kEps = AanStateMachine::kTimeEpsilonS;
constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

using detail::format;

bool finite(double v) { return std::isfinite(v); }

}  // namespace

Session::Session(SessionConfig config) : config_(std::move(config)), calibration_(config_) {
  const bool aan_like = config_.protocol != Protocol::kOscs;
  if (config_.repetitions < 1) throw std::invalid_argument("session: repetitions must be >= 1");
  if (aan_like && !config_.uses_path) {
    throw std::invalid_argument("session: protocol " + std::string(to_string(config_.protocol)) +
                                " needs an end-effector path exercise");
  }
  if (!aan_like && !config_.uses_joints) {
    throw std::invalid_argument("session: protocol oscs needs a joint exercise");
  }
  if (config_.protocol != Protocol::kAan && !config_.uses_pain) {
    throw std::invalid_argument("session: protocol needs a pain configuration");
  }
  aan_ = config_.aan;
  emg_threshold_scale_ = aan_like ? config_.emg_trigger.threshold_scale : 1.0;
  pain_threshold_ = config_.pain.threshold;
  manual_mode_ = config_.pain.manual_mode;
  activation_ = config_.pain.activation;
  outcomes_.reserve(static_cast<std::size_t>(config_.repetitions) * 2 + 16);
  events_.reserve(256);
  compute_outputs(0.0);
}

// ---------------------------------------------------------------------------------------------
// Audit trail and phases.

namespace {
void answers(Event& e, const Command& c, bool accepted) {
  e.command = c.kind;
  e.command_accepted = accepted;
  e.command_sequence = c.sequence;
  e.command_origin = c.origin;
}
}  // namespace

void Session::emit(double t_s, EventKind kind, std::string from, std::string to,
                   std::string reason) {
  Event e;
  e.sequence = next_sequence_++;
  e.t_s = t_s;
  e.kind = kind;
  e.repetition = in_repetition_ || session_in_progress_ ? repetition_ : 0;
  e.from = std::move(from);
  e.to = std::move(to);
  e.reason = std::move(reason);
  events_.push_back(std::move(e));
}

void Session::set_phase(double t_s, Phase to, const std::string& reason) {
  if (to == phase_) return;
  const Phase from = phase_;
  phase_ = to;
  emit(t_s, EventKind::kPhaseChanged, to_string(from), to_string(to), reason);
  events_.back().from_phase = from;
  events_.back().to_phase = to;
}

// ---------------------------------------------------------------------------------------------
// Repetitions.

void Session::start_repetition(double t_s) {
  repetition_ = completed_ + 1;
  current_ = RepetitionOutcome{};
  current_.repetition = repetition_;
  current_.start_t_s = t_s;
  current_.target_state = pending_label_;
  pending_label_.reset();
  for (std::size_t j = 0; j < kJointCount; ++j) current_.rom_rad[j] = 0.0;
  in_repetition_ = true;
  first_repetition_pending_ = false;
  std::string reason;
  if (config_.protocol == Protocol::kOscs) {
    reason = format("iteration %d of %d started; robot moves to the end angles", repetition_,
                    config_.repetitions);
    emit(t_s, EventKind::kRepetitionStarted, "", "", reason);
  } else {
    machine_.start(t_s);
    reason = format(
        "repetition %d of %d started in Vol; robot resists (level %.2f, tunnel +/-%.1f mm); "
        "EMG triggers before %.2f s are blanked",
        repetition_, config_.repetitions, config_.robot.resistance_level,
        config_.robot.tunnel_half_width_m * 1000.0, t_s + config_.emg_trigger.blanking_s);
    emit(t_s, EventKind::kRepetitionStarted, "", to_string(AanState::kVol), reason);
  }
  set_phase(t_s, Phase::kRunning, reason);
}

void Session::finish_repetition(double t_s, bool completed, Interruption interruption) {
  if (!in_repetition_) return;
  current_.end_t_s = t_s;
  current_.completed = completed;
  current_.interruption = interruption;
  const bool aan_like = config_.protocol != Protocol::kOscs;
  if (aan_like) current_.final_state = machine_.state();
  if (completed) current_.completion_s = t_s - current_.start_t_s;
  machine_.end();
  in_repetition_ = false;
  outcomes_.push_back(current_);
  if (completed) {
    ++completed_;
    std::string reason =
        aan_like ? format("repetition %d completed in %s after %.2f s (%d of %d done)",
                          current_.repetition, to_string(current_.final_state),
                          current_.completion_s, completed_, config_.repetitions)
                 : format("iteration %d completed after %.2f s (%d remaining)", current_.repetition,
                          current_.completion_s, config_.repetitions - completed_);
    emit(t_s, EventKind::kRepetitionCompleted, aan_like ? to_string(current_.final_state) : "", "",
         reason);
  } else {
    emit(t_s, EventKind::kRepetitionInterrupted, aan_like ? to_string(current_.final_state) : "",
         "",
         format("repetition %d interrupted (%s) after %.2f s; it will be repeated",
                current_.repetition, to_string(interruption), t_s - current_.start_t_s));
  }
}

void Session::after_repetition(double t_s) {
  if (completed_ >= config_.repetitions) {
    session_in_progress_ = false;
    finished_t_s_ = t_s;
    std::string relax;
    if (config_.uses_pain && config_.pain.relax_at_end_s > 0.0) {
      relax = format("; relax stimulation for %.0f s", config_.pain.relax_at_end_s);
    }
    const std::string reason =
        format("all %d repetitions completed%s", config_.repetitions, relax.c_str());
    emit(t_s, EventKind::kSessionFinished, "", "", reason);
    set_phase(t_s, Phase::kFinished, reason);
    return;
  }
  begin_return(t_s, ReturnPurpose::kBeforeRepetition,
               format("assistance off; robot returns the limb to the start for repetition %d",
                      completed_ + 1));
}

void Session::begin_return(double t_s, ReturnPurpose purpose, const std::string& reason) {
  return_purpose_ = purpose;
  return_start_t_s_ = t_s;
  at_start_since_s_ = kNoTime;
  set_phase(t_s, Phase::kReturning, reason);
}

bool Session::calibration_enabled() const {
  return config_.protocol != Protocol::kOscs && config_.calibration.enabled;
}

void Session::take_calibration_notes() {
  for (auto& n : calibration_.take_notes()) emit(n.t_s, n.kind, "", "", std::move(n.reason));
}

void Session::begin_calibration(double t_s) {
  calibrated_amplitude_ma_ = kNoTime;
  calibration_.begin(t_s);
  take_calibration_notes();
  set_phase(t_s, Phase::kCalibrating,
            "calibration before repetition " + std::to_string(completed_ + 1));
}

void Session::step_calibrating(const SessionInputs& in) {
  const auto progress = calibration_.update(in, aan_.velocity_threshold_m_s);
  take_calibration_notes();
  switch (progress) {
    case Calibration::Progress::kContinue:
      break;
    case Calibration::Progress::kSucceeded:
      calibrated_amplitude_ma_ = calibration_.record().fes_amplitude_ma;
      first_repetition_pending_ = true;
      begin_return(in.t_s, ReturnPurpose::kBeforeRepetition,
                   format("calibrated (FES %.1f mA, EMG threshold %.2f uV); robot brings the limb "
                          "to the start for repetition %d",
                          calibrated_amplitude_ma_, calibration_.record().rest.threshold_uv,
                          completed_ + 1));
      break;
    case Calibration::Progress::kFailed:
      set_phase(in.t_s, Phase::kCalibrationFailed, calibration_.record().reason);
      break;
    case Calibration::Progress::kReturnTimeout:
      calibration_.abort(in.t_s, "the robot did not bring the limb to the start");
      take_calibration_notes();
      enter_latch(in.t_s, Phase::kFaulted,
                  format("robot did not bring the limb to the start within %.1f s",
                         config_.robot.return_timeout_s));
      break;
  }
}

bool Session::rest_calibration_result(const RestResult& result) {
  const bool taken = calibration_.on_rest_result(result);
  const double now = std::isnan(last_t_s_) ? 0.0 : last_t_s_;
  if (!taken) {
    emit(now, EventKind::kCalibration, "", "",
         format("EMG rest result for request %u ignored: no such segment in progress",
                result.request_id));
  }
  return taken;
}

void Session::enter_pause(double t_s, PauseCause cause, const std::string& reason) {
  calibration_.abort(t_s, reason);
  take_calibration_notes();
  finish_repetition(t_s, false,
                    cause == PauseCause::kPain ? Interruption::kPainPause : Interruption::kPause);
  pause_cause_ = cause;
  set_phase(t_s, Phase::kPaused, reason);
}

void Session::enter_latch(double t_s, Phase latch, const std::string& reason) {
  const bool estop = latch == Phase::kEstopped;
  calibration_.abort(t_s, reason);
  take_calibration_notes();
  finish_repetition(t_s, false, estop ? Interruption::kEmergencyStop : Interruption::kFault);
  if (phase_ != Phase::kEstopped && phase_ != Phase::kFaulted) phase_before_latch_ = phase_;
  emit(t_s, estop ? EventKind::kEmergencyStop : EventKind::kFault, to_string(phase_),
       to_string(latch), reason + "; stimulation off, robot safe, latched until reset");
  set_phase(t_s, latch, reason);
}

// ---------------------------------------------------------------------------------------------
// Pain supervision.

bool Session::pain_action(PainRobotAction action) const {
  if (!config_.uses_pain || config_.pain.robot_action != action || !pain_active_) return false;
  return true;
}

void Session::update_pain(const SessionInputs& in) {
  const double t = in.t_s;
  const PainInput& p = in.pain;
  pain_fresh_ =
      p.present && finite(p.level) && finite(p.t_s) && t - p.t_s <= config_.pain.max_age_s + kEps;
  if (config_.protocol == Protocol::kAan) {
    // aan has no pain supervision; an estimate is shown and kept as peak pain only.
    pain_fresh_ = p.present && finite(p.level) && finite(p.t_s);
  }
  pain_level_ = pain_fresh_ ? p.level : kNoTime;
  const bool supervised =
      config_.protocol == Protocol::kHybrid ||
      (config_.protocol == Protocol::kOscs && activation_ == StimActivation::kAutomatic);
  if (!supervised) return;
  if (pain_fresh_) {
    pain_stale_reported_ = false;
    const double release = pain_threshold_ - config_.pain.hysteresis;
    if (!pain_active_ && p.level >= pain_threshold_) {
      pain_active_ = true;
      std::string action;
      switch (config_.pain.robot_action) {
        case PainRobotAction::kNone:
          action = "robot unchanged";
          break;
        case PainRobotAction::kReduceSpeed:
          action = format("robot speed x%.2f", config_.pain.speed_scale);
          break;
        case PainRobotAction::kReduceRange:
          action = format("robot range x%.2f", config_.pain.range_scale);
          break;
        case PainRobotAction::kPause:
          action = "session pauses";
          break;
      }
      emit(t, EventKind::kPainSupervision, "below", "above",
           format("pain %.1f >= threshold %.1f: %s stimulation (when FES is not needed), %s",
                  p.level, pain_threshold_, to_string(config_.pain.pain_mode), action.c_str()));
    } else if (pain_active_ && p.level < release) {
      pain_active_ = false;
      emit(t, EventKind::kPainSupervision, "above", "below",
           format("pain %.1f < release level %.1f (threshold %.1f - hysteresis %.1f): released",
                  p.level, release, pain_threshold_, config_.pain.hysteresis));
    }
  } else if (p.present && !pain_stale_reported_ && session_in_progress_) {
    pain_stale_reported_ = true;
    emit(t, EventKind::kPainSupervision, "", "",
         format("pain estimate stale (age %.2f s > %.2f s): supervision keeps its last decision "
                "(pain %s)",
                t - p.t_s, config_.pain.max_age_s, pain_active_ ? "above" : "below"));
  }
}

// ---------------------------------------------------------------------------------------------
// Geometry.

double Session::speed_scale() const {
  return pain_action(PainRobotAction::kReduceSpeed) ? config_.pain.speed_scale : 1.0;
}

double Session::effective_length_m() const {
  const double scale = pain_action(PainRobotAction::kReduceRange) ? config_.pain.range_scale : 1.0;
  return config_.path.length_m * scale;
}

double Session::effective_end_rad(std::size_t j) const {
  const JointRange& r = config_.joints.joints[j];
  const double scale = pain_action(PainRobotAction::kReduceRange) ? config_.pain.range_scale : 1.0;
  return r.start_rad + (r.end_rad - r.start_rad) * scale;
}

bool Session::at_start(const SessionInputs& in) const {
  if (in.robot_at_start) return true;
  if (config_.protocol != Protocol::kOscs) return in.position_m <= config_.path.start_tolerance_m;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const JointRange& r = config_.joints.joints[j];
    if (r.enabled && std::fabs(in.joint_angle_rad[j] - r.start_rad) > r.tolerance_rad) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Per-sample logic.

void Session::track_repetition(const SessionInputs& in) {
  if (!in_repetition_) return;
  current_.rom_m = std::max(current_.rom_m, in.position_m);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (!config_.uses_joints || !config_.joints.joints[j].enabled) continue;
    const double excursion = std::fabs(in.joint_angle_rad[j] - config_.joints.joints[j].start_rad);
    current_.rom_rad[j] = std::max(current_.rom_rad[j], excursion);
  }
  if (pain_fresh_ && (std::isnan(current_.peak_pain) || pain_level_ > current_.peak_pain)) {
    current_.peak_pain = pain_level_;
  }
}

void Session::record_transition(const AanTransition& tr) {
  if (current_.change_count < static_cast<int>(current_.changes.size())) {
    current_.changes[static_cast<std::size_t>(current_.change_count)] = {tr.from, tr.to, tr.t_s};
  }
  ++current_.change_count;
  const double vt_mm_s = tr.velocity_threshold_m_s * 1000.0;
  std::string reason;
  switch (tr.cause) {
    case TransitionCause::kTriggerAndSlow:
      current_.fes_onset_t_s = tr.t_s;
      current_.fes_onset_delay_s = tr.t_s - tr.window_start_s;
      current_.decisive_trigger_t_s = tr.trigger_t_s;
      reason = format(
          "velocity %.1f mm/s < %.1f mm/s for %.2f s after EMG trigger at %.2f s (counted from "
          "%.2f s); FES on",
          tr.velocity_m_s * 1000.0, vt_mm_s, tr.below_for_s, tr.trigger_t_s, tr.window_start_s);
      break;
    case TransitionCause::kWaitLimit:
      current_.fes_onset_t_s = tr.t_s;
      current_.fes_onset_delay_s = tr.t_s - tr.window_start_s;
      reason = format(
          "no EMG trigger within t_T %.2f s of the repetition start at %.2f s (waited %.2f s); "
          "FES on",
          tr.wait_limit_s, tr.window_start_s, tr.waited_s);
      break;
    case TransitionCause::kSlowWithFes:
      current_.mech_onset_t_s = tr.t_s;
      current_.mech_after_fes_s = tr.t_s - current_.fes_onset_t_s;
      reason = format(
          "velocity %.1f mm/s < %.1f mm/s for %.2f s with FES on since %.2f s; robot assists to "
          "the end of the trajectory",
          tr.velocity_m_s * 1000.0, vt_mm_s, tr.below_for_s, current_.fes_onset_t_s);
      break;
  }
  emit(tr.t_s, EventKind::kStateTransition, to_string(tr.from), to_string(tr.to), reason);
}

void Session::step_running(const SessionInputs& in) {
  const double t = in.t_s;
  if (pain_action(PainRobotAction::kPause)) {
    enter_pause(t, PauseCause::kPain,
                format("pain %.1f >= threshold %.1f: paused until it falls below %.1f",
                       std::isnan(pain_level_) ? 0.0 : pain_level_, pain_threshold_,
                       pain_threshold_ - config_.pain.hysteresis));
    return;
  }
  if (config_.protocol == Protocol::kOscs) {
    bool all_at_end = true;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      const JointRange& r = config_.joints.joints[j];
      if (!r.enabled) continue;
      // Past the end counts as reached: progress along start→end, not distance to the end.
      const double direction = r.end_rad > r.start_rad ? 1.0 : -1.0;
      if ((effective_end_rad(j) - in.joint_angle_rad[j]) * direction > r.tolerance_rad) {
        all_at_end = false;
      }
    }
    if (!all_at_end) return;
    std::string where;  // built only for the event: no allocation on ordinary samples
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (!config_.joints.joints[j].enabled) continue;
      where += format("%s%s %.1f deg (end %.1f deg)", where.empty() ? "" : ", ",
                      to_string(static_cast<Joint>(j)), in.joint_angle_rad[j] * kDegPerRad,
                      effective_end_rad(j) * kDegPerRad);
    }
    if (all_at_end) {
      emit(t, EventKind::kEndOfTrajectory, "", "", "end angles reached: " + where);
      begin_return(t, ReturnPurpose::kIterationWayBack,
                   format("iteration %d: robot returns to the start angles", repetition_));
    }
    return;
  }
  const double end = effective_length_m();
  const double eot_at = end - config_.path.eot_tolerance_m;
  if (in.position_m >= eot_at) {
    emit(t, EventKind::kEndOfTrajectory, to_string(machine_.state()), "",
         format("position %.1f mm >= end %.1f mm - tolerance %.1f mm in %s", in.position_m * 1000.0,
                end * 1000.0, config_.path.eot_tolerance_m * 1000.0, to_string(machine_.state())));
    finish_repetition(t, true, Interruption::kNone);
    after_repetition(t);
    return;
  }
  AanTransition tr;
  if (machine_.update(t, in.velocity_m_s, aan_, tr)) record_transition(tr);
}

void Session::step_returning(const SessionInputs& in) {
  const double t = in.t_s;
  if (!at_start(in)) {
    at_start_since_s_ = kNoTime;
    if (t - return_start_t_s_ > config_.robot.return_timeout_s + kEps) {
      enter_latch(t, Phase::kFaulted,
                  format("robot did not bring the limb to the start within %.1f s",
                         config_.robot.return_timeout_s));
    }
    return;
  }
  if (std::isnan(at_start_since_s_)) at_start_since_s_ = t;
  if (return_purpose_ == ReturnPurpose::kIterationWayBack) {
    finish_repetition(t, true, Interruption::kNone);
    if (completed_ >= config_.repetitions) {
      after_repetition(t);
      return;
    }
    return_purpose_ = ReturnPurpose::kBeforeRepetition;
    at_start_since_s_ = t;
  }
  const double rest = first_repetition_pending_ ? 0.0 : config_.robot.rest_s;
  if (t - at_start_since_s_ + kEps < rest) return;
  if (pain_action(PainRobotAction::kPause)) {
    enter_pause(t, PauseCause::kPain,
                format("pain above threshold %.1f at the start: repetition %d waits until it "
                       "falls below %.1f",
                       pain_threshold_, completed_ + 1, pain_threshold_ - config_.pain.hysteresis));
    return;
  }
  start_repetition(t);
}

UpdateStatus Session::update(const SessionInputs& in) {
  if (!finite(in.t_s) || !finite(in.position_m) || !finite(in.velocity_m_s) ||
      !finite(in.joint_angle_rad[0]) || !finite(in.joint_angle_rad[1])) {
    return UpdateStatus::kInvalidInput;
  }
  if (!std::isnan(last_t_s_) && in.t_s < last_t_s_) return UpdateStatus::kTimeWentBack;
  const double t = in.t_s;
  last_t_s_ = t;
  robot_holding_ = in.robot_holding;
  external_estop_ = in.external_estop;
  watchdog_fault_ = in.watchdog_fault;
  update_pain(in);

  if (in.external_estop && phase_ != Phase::kEstopped) {
    enter_latch(t, Phase::kEstopped, "emergency stop reported outside the session");
  } else if (in.watchdog_fault && phase_ != Phase::kFaulted && phase_ != Phase::kEstopped) {
    enter_latch(t, Phase::kFaulted, "system watchdog reports a fault");
  }

  switch (phase_) {
    case Phase::kRunning:
      track_repetition(in);
      step_running(in);
      break;
    case Phase::kReturning:
      track_repetition(in);  // the oscs way back belongs to the iteration
      step_returning(in);
      break;
    case Phase::kCalibrating:
      step_calibrating(in);
      break;
    case Phase::kPaused:
      if (pause_cause_ == PauseCause::kPain && !pain_active_) {
        begin_return(
            t, ReturnPurpose::kBeforeRepetition,
            format("pain released: repetition %d restarts from the start", completed_ + 1));
      }
      break;
    default:
      break;
  }
  compute_outputs(t);
  return UpdateStatus::kOk;
}

// ---------------------------------------------------------------------------------------------
// Events from outside.

TriggerVerdict Session::emg_trigger(double trigger_t_s) {
  if (config_.protocol == Protocol::kOscs) return TriggerVerdict::kNoRepetition;  // unused
  const double now = std::isnan(last_t_s_) ? 0.0 : last_t_s_;
  if (!finite(trigger_t_s) || !in_repetition_ || phase_ != Phase::kRunning) {
    emit(now, EventKind::kEmgTriggerIgnored, "", "",
         format("EMG trigger at %.2f s ignored: no repetition in progress (phase %s)", trigger_t_s,
                to_string(phase_)));
    return TriggerVerdict::kNoRepetition;
  }
  const double start = current_.start_t_s;
  if (trigger_t_s < start - kEps) {
    emit(now, EventKind::kEmgTriggerIgnored, "", "",
         format("EMG trigger at %.2f s ignored: before the repetition start at %.2f s", trigger_t_s,
                start));
    return TriggerVerdict::kBeforeRepetition;
  }
  const double blanking = config_.emg_trigger.blanking_s;
  if (trigger_t_s < start + blanking - kEps) {
    emit(now, EventKind::kEmgTriggerIgnored, "", "",
         format("EMG trigger at %.2f s ignored: inside the %.2f s blanking after the repetition "
                "start at %.2f s",
                trigger_t_s, blanking, start));
    return TriggerVerdict::kInBlanking;
  }
  if (current_.trigger_count < static_cast<int>(current_.trigger_t_s.size())) {
    current_.trigger_t_s[static_cast<std::size_t>(current_.trigger_count)] = trigger_t_s;
  }
  ++current_.trigger_count;
  if (machine_.on_trigger(trigger_t_s)) {
    emit(now, EventKind::kEmgTrigger, "", "",
         format("EMG trigger at %.2f s accepted in Vol: FES Trig once velocity stays below "
                "%.1f mm/s for %.2f s after it",
                trigger_t_s, aan_.velocity_threshold_m_s * 1000.0, aan_.velocity_window_s));
    return TriggerVerdict::kAccepted;
  }
  const std::string why =
      machine_.state() == AanState::kVol
          ? format("the trigger at %.2f s already counts", machine_.trigger_t_s())
          : format("no effect in %s", to_string(machine_.state()));
  emit(now, EventKind::kEmgTrigger, "", "",
       format("EMG trigger at %.2f s recorded: %s", trigger_t_s, why.c_str()));
  return TriggerVerdict::kRecorded;
}

void Session::label_repetition(AanState target_state) {
  if (in_repetition_) {
    current_.target_state = target_state;
  } else {
    pending_label_ = target_state;
  }
}

CommandResult Session::command(double t_s, const Command& c) {
  double t = finite(t_s) ? t_s : (std::isnan(last_t_s_) ? 0.0 : last_t_s_);
  if (!std::isnan(last_t_s_)) t = std::max(t, last_t_s_);
  const char* name = to_string(c.kind);
  const bool aan_like = config_.protocol != Protocol::kOscs;
  CommandResult result;
  auto reject = [&](const std::string& why) {
    result.accepted = false;
    result.reason = why;
    emit(t, EventKind::kCommandRejected, to_string(phase_), "",
         std::string("therapist ") + name + " rejected: " + why);
    answers(events_.back(), c, false);
  };
  auto accept = [&](const std::string& what) {
    result.accepted = true;
    result.reason = what;
    emit(t, EventKind::kCommand, to_string(phase_), "",
         std::string("therapist ") + name + ": " + what);
    answers(events_.back(), c, true);
  };
  auto latched = [&]() { return phase_ == Phase::kEstopped || phase_ == Phase::kFaulted; };
  auto range_check = [&](double v, double lo, double hi, const char* unit) {
    if (finite(v) && v >= lo && v <= hi) return true;
    reject(format("value %g %s out of range; allowed [%g, %g] %s", v, unit, lo, hi, unit));
    return false;
  };

  switch (c.kind) {
    case CommandKind::kStart: {
      if (phase_ != Phase::kIdle && phase_ != Phase::kFinished && phase_ != Phase::kStopped) {
        reject(latched()
                   ? std::string("emergency stop / fault latched: reset first")
                   : std::string("a session is in progress (phase ") + to_string(phase_) + ")");
        break;
      }
      accept("new session");
      completed_ = 0;
      repetition_ = 1;
      outcomes_.clear();
      session_in_progress_ = true;
      first_repetition_pending_ = true;
      finished_t_s_ = kNoTime;
      pain_active_ = false;
      emit(
          t, EventKind::kSessionStarted, "", "",
          aan_like
              ? format("protocol %s, exercise %s, %d repetitions, V_T %.1f mm/s, t_T %.2f s",
                       to_string(config_.protocol), config_.exercise_name.c_str(),
                       config_.repetitions, aan_.velocity_threshold_m_s * 1000.0, aan_.wait_limit_s)
              : format("protocol oscs, exercise %s, %d iterations, stimulation %s",
                       config_.exercise_name.c_str(), config_.repetitions, to_string(activation_)));
      if (calibration_enabled()) {
        begin_calibration(t);
      } else {
        begin_return(t, ReturnPurpose::kBeforeRepetition,
                     "robot brings the limb to the start before repetition 1");
      }
      break;
    }
    case CommandKind::kPause:
      if (phase_ == Phase::kCalibrating) {
        accept("robot holds, stimulation off; the calibration runs again on resume");
        enter_pause(t, PauseCause::kTherapist, "therapist pause");
      } else if (phase_ == Phase::kRunning || phase_ == Phase::kReturning) {
        accept("robot holds, stimulation off; the current repetition will be repeated");
        enter_pause(t, PauseCause::kTherapist, "therapist pause");
      } else if (phase_ == Phase::kPaused && pause_cause_ == PauseCause::kPain) {
        accept("pain pause becomes a therapist pause (no automatic resume)");
        pause_cause_ = PauseCause::kTherapist;
      } else {
        reject(std::string("nothing to pause in phase ") + to_string(phase_));
      }
      break;
    case CommandKind::kResume:
      if (phase_ != Phase::kPaused) {
        reject(std::string("not paused (phase ") + to_string(phase_) + ")");
      } else if (pause_cause_ == PauseCause::kPain) {
        reject(format("pain pause: resumes by itself when pain falls below %.1f",
                      pain_threshold_ - config_.pain.hysteresis));
      } else if (!robot_holding_) {
        reject("the robot has not reported holding position");
      } else if (calibration_enabled() && !calibration_.succeeded()) {
        accept("the calibration runs again before the repetitions");
        begin_calibration(t);
      } else {
        accept(format("repetition %d restarts from the start", completed_ + 1));
        begin_return(t, ReturnPurpose::kBeforeRepetition, "therapist resume");
      }
      break;
    case CommandKind::kCalibrate:
      if (!calibration_enabled()) {
        reject("calibration is disabled in the session configuration");
      } else if (phase_ == Phase::kCalibrationFailed) {
        accept("the calibration runs again");
        begin_calibration(t);
      } else if (phase_ == Phase::kPaused && pause_cause_ != PauseCause::kPain) {
        if (!robot_holding_) {
          reject("the robot has not reported holding position");
        } else {
          accept(format("calibration, then repetition %d from the start", completed_ + 1));
          begin_calibration(t);
        }
      } else {
        reject(std::string("calibration runs after a failed calibration or from a therapist pause "
                           "(phase ") +
               to_string(phase_) + ")");
      }
      break;
    case CommandKind::kStop:
      if (phase_ == Phase::kRunning || phase_ == Phase::kReturning || phase_ == Phase::kPaused ||
          phase_ == Phase::kCalibrating || phase_ == Phase::kCalibrationFailed) {
        accept(format("session ended after %d of %d repetitions", completed_, config_.repetitions));
        calibration_.abort(t, "therapist stop");
        take_calibration_notes();
        finish_repetition(t, false, Interruption::kStop);
        session_in_progress_ = false;
        set_phase(t, Phase::kStopped, "therapist stop");
      } else if (latched() && session_in_progress_) {
        accept("session ended; the latch stays until reset");
        session_in_progress_ = false;
        phase_before_latch_ = Phase::kStopped;
      } else {
        reject(std::string("no session in progress (phase ") + to_string(phase_) + ")");
      }
      break;
    case CommandKind::kEmergencyStop:
      accept(phase_ == Phase::kEstopped ? "already latched" : "latched");
      if (phase_ != Phase::kEstopped) enter_latch(t, Phase::kEstopped, "therapist emergency stop");
      break;
    case CommandKind::kResetEmergencyStop: {
      if (!latched()) {
        reject(std::string("no emergency stop or fault latched (phase ") + to_string(phase_) + ")");
        break;
      }
      if (external_estop_) {
        reject("the external emergency stop is still reported");
        break;
      }
      if (watchdog_fault_) {
        reject("the system watchdog still reports a fault");
        break;
      }
      const Phase latch = phase_;
      const bool resume_later = session_in_progress_;
      accept(resume_later ? "session paused; resume to repeat the interrupted repetition"
                          : std::string("back to ") + to_string(phase_before_latch_));
      emit(t, EventKind::kReset, to_string(latch), "", "latch cleared by the therapist");
      if (resume_later) {
        pause_cause_ = PauseCause::kAfterReset;
        set_phase(t, Phase::kPaused, "reset after " + std::string(to_string(latch)));
      } else {
        set_phase(t, phase_before_latch_, "reset after " + std::string(to_string(latch)));
      }
      break;
    }
    case CommandKind::kSetVelocityThreshold: {
      if (!aan_like) {
        reject("protocol oscs has no velocity threshold");
        break;
      }
      if (!range_check(c.value * 1000.0, SessionLimits::kVelocityThresholdMinMmS,
                       SessionLimits::kVelocityThresholdMaxMmS, "mm/s")) {
        break;
      }
      const double old = aan_.velocity_threshold_m_s;
      aan_.velocity_threshold_m_s = c.value;
      accept(format("V_T %.1f -> %.1f mm/s from the next sample; windows not restarted",
                    old * 1000.0, c.value * 1000.0));
      emit(t, EventKind::kParameterChanged, format("V_T %.1f mm/s", old * 1000.0),
           format("V_T %.1f mm/s", c.value * 1000.0), "therapist changed the velocity threshold");
      break;
    }
    case CommandKind::kSetWaitLimit: {
      if (!aan_like) {
        reject("protocol oscs has no wait limit");
        break;
      }
      if (!range_check(c.value, SessionLimits::kWaitLimitMinS, SessionLimits::kWaitLimitMaxS,
                       "s")) {
        break;
      }
      const double old = aan_.wait_limit_s;
      aan_.wait_limit_s = c.value;
      accept(format("t_T %.2f -> %.2f s from the next sample, measured from the repetition start",
                    old, c.value));
      emit(t, EventKind::kParameterChanged, format("t_T %.2f s", old),
           format("t_T %.2f s", c.value), "therapist changed the wait limit");
      break;
    }
    case CommandKind::kSetEmgThresholdScale: {
      if (!aan_like) {
        reject("protocol oscs uses no EMG trigger");
        break;
      }
      if (!range_check(c.value, SessionLimits::kThresholdScaleMin,
                       SessionLimits::kThresholdScaleMax, "x")) {
        break;
      }
      const double old = emg_threshold_scale_;
      emg_threshold_scale_ = c.value;
      accept(format("EMG threshold scale %.2f -> %.2f (applied by the trigger detector)", old,
                    c.value));
      emit(t, EventKind::kParameterChanged, format("scale %.2f", old),
           format("scale %.2f", c.value), "therapist changed the EMG trigger threshold scale");
      break;
    }
    case CommandKind::kSetPainThreshold: {
      if (!config_.uses_pain) {
        reject("protocol aan has no pain supervision");
        break;
      }
      if (!range_check(c.value, config_.pain.hysteresis + 0.1, SessionLimits::kPainMax, "")) break;
      const double old = pain_threshold_;
      pain_threshold_ = c.value;
      accept(format("pain threshold %.1f -> %.1f from the next estimate", old, c.value));
      emit(t, EventKind::kParameterChanged, format("pain threshold %.1f", old),
           format("pain threshold %.1f", c.value), "therapist changed the pain threshold");
      break;
    }
    case CommandKind::kSetManualStimMode: {
      if (!config_.uses_pain) {
        reject("protocol aan has no manual stimulation mode");
        break;
      }
      if (c.mode == StimMode::kFes) {
        reject("fes is not a manual mode; allowed: off, pain_relief, massage, relax");
        break;
      }
      const StimMode old = manual_mode_;
      manual_mode_ = c.mode;
      accept(format("manual stimulation mode %s -> %s at once%s", to_string(old), to_string(c.mode),
                    activation_ == StimActivation::kManual
                        ? ""
                        : " (used when the activation mode is manual)"));
      emit(t, EventKind::kParameterChanged, to_string(old), to_string(c.mode),
           "therapist changed the manual stimulation mode");
      break;
    }
    case CommandKind::kSetStimActivation: {
      if (!config_.uses_pain) {
        reject("protocol aan has no stimulation activation mode");
        break;
      }
      const StimActivation old = activation_;
      activation_ = c.activation;
      // oscs supervises pain only while automatic: back to automatic, the next estimate moves the
      // last decision through the threshold and its hysteresis as usual (a pain pause is never
      // ended by the switch itself; hybrid supervises pain all along).
      accept(format("stimulation activation %s -> %s at once (%s)", to_string(old),
                    to_string(activation_),
                    activation_ == StimActivation::kManual
                        ? (std::string("manual mode ") + to_string(manual_mode_)).c_str()
                        : "the pain estimate chooses the mode"));
      emit(t, EventKind::kParameterChanged, format("activation %s", to_string(old)),
           format("activation %s", to_string(activation_)),
           "therapist changed the stimulation activation");
      break;
    }
  }
  compute_outputs(t);
  return result;
}

// ---------------------------------------------------------------------------------------------
// Checkpoint.

SessionProgress Session::progress() const {
  SessionProgress p;
  p.protocol = config_.protocol;
  p.exercise = config_.exercise_name;
  p.repetitions_total = config_.repetitions;
  p.completed = completed_;
  p.in_progress = session_in_progress_;
  const bool aan_like = config_.protocol != Protocol::kOscs;
  if (aan_like) {
    p.velocity_threshold_m_s = aan_.velocity_threshold_m_s;
    p.wait_limit_s = aan_.wait_limit_s;
    p.emg_threshold_scale = emg_threshold_scale_;
  }
  if (config_.uses_pain) {
    p.pain_threshold = pain_threshold_;
    p.manual_mode = manual_mode_;
    p.activation = activation_;
  }
  p.calibrated = calibration_enabled() && calibration_.succeeded();
  if (p.calibrated) p.calibration = calibration_.record();
  return p;
}

CommandResult Session::restore(double t_s, const SessionProgress& p) {
  CommandResult result;
  const auto refuse = [&](const std::string& why) {
    result.reason = "checkpoint refused: " + why;
    emit(t_s, EventKind::kCommandRejected, to_string(phase_), "", result.reason);
    return result;
  };
  const auto within = [](double v, double lo, double hi) {
    return finite(v) && v >= lo && v <= hi;
  };
  if (phase_ != Phase::kIdle)
    return refuse(std::string("the session is not idle (phase ") + to_string(phase_) + ")");
  if (!p.in_progress) return refuse("no session in progress in it");
  if (p.protocol != config_.protocol || p.exercise != config_.exercise_name ||
      p.repetitions_total != config_.repetitions) {
    return refuse(
        format("it is of protocol %s, exercise '%s', %d repetitions; this session is %s, '%s', %d",
               to_string(p.protocol), p.exercise.c_str(), p.repetitions_total,
               to_string(config_.protocol), config_.exercise_name.c_str(), config_.repetitions));
  }
  if (p.completed < 0 || p.completed >= config_.repetitions) {
    return refuse(format("%d of %d repetitions completed: nothing left to run", p.completed,
                         config_.repetitions));
  }
  const bool aan_like = config_.protocol != Protocol::kOscs;
  if (aan_like) {
    if (!within(p.velocity_threshold_m_s * 1000.0, SessionLimits::kVelocityThresholdMinMmS,
                SessionLimits::kVelocityThresholdMaxMmS) ||
        !within(p.wait_limit_s, SessionLimits::kWaitLimitMinS, SessionLimits::kWaitLimitMaxS) ||
        !within(p.emg_threshold_scale, SessionLimits::kThresholdScaleMin,
                SessionLimits::kThresholdScaleMax)) {
      return refuse(format("V_T %g mm/s, t_T %g s or EMG threshold scale %g out of range",
                           p.velocity_threshold_m_s * 1000.0, p.wait_limit_s,
                           p.emg_threshold_scale));
    }
  }
  if (config_.uses_pain) {
    if (!within(p.pain_threshold, config_.pain.hysteresis + 0.1, SessionLimits::kPainMax)) {
      return refuse(format("pain threshold %g out of range", p.pain_threshold));
    }
    if (p.manual_mode == StimMode::kFes) return refuse("manual stimulation mode fes");
  }
  std::string calibration_note = calibration_enabled() ? "; calibration runs again on resume" : "";
  if (calibration_enabled() && p.calibrated) {
    std::string why;
    if (!calibration_.restore(p.calibration, why)) return refuse(why);
    calibrated_amplitude_ma_ = calibration_.record().fes_amplitude_ma;
    calibration_note =
        format("; calibration %d kept (FES %.1f mA, ceiling %.1f mA)", p.calibration.calibration,
               p.calibration.fes_amplitude_ma, p.calibration.ceiling_ma);
  }
  if (aan_like) {
    aan_.velocity_threshold_m_s = p.velocity_threshold_m_s;
    aan_.wait_limit_s = p.wait_limit_s;
    emg_threshold_scale_ = p.emg_threshold_scale;
  }
  if (config_.uses_pain) {
    pain_threshold_ = p.pain_threshold;
    manual_mode_ = p.manual_mode;
    if (p.activation) activation_ = *p.activation;
  }
  completed_ = p.completed;
  repetition_ = completed_ + 1;
  outcomes_.clear();
  session_in_progress_ = true;
  first_repetition_pending_ = false;
  finished_t_s_ = kNoTime;
  pain_active_ = false;
  pause_cause_ = PauseCause::kAfterReset;
  result.accepted = true;
  result.reason = format(
      "continues after %d of %d repetitions; paused until the therapist resumes (repetition %d "
      "from the "
      "start)%s",
      completed_, config_.repetitions, repetition_, calibration_note.c_str());
  emit(t_s, EventKind::kRestored, "", "", "checkpoint: " + result.reason);
  set_phase(t_s, Phase::kPaused, "restored from a checkpoint");
  compute_outputs(t_s);
  return result;
}

// ---------------------------------------------------------------------------------------------
// Demands.

void Session::set_program(const StimProgram& program, StimMode mode) {
  auto& s = outputs_.stimulation;
  s.mode = mode;
  for (std::size_t i = 0; i < kStimChannelCount; ++i) {
    s.channels[i] = StimChannelDemand{};
    if (!program.channels[i]) continue;
    s.channels[i] = {true, program.parameters.amplitude_ma, program.parameters.frequency_hz,
                     program.parameters.pulse_width_us};
  }
}

void Session::set_stimulation(StimMode mode) {
  auto& s = outputs_.stimulation;
  switch (mode) {
    case StimMode::kOff:
      s = StimulationDemand{};
      return;
    case StimMode::kFes:
      s = StimulationDemand{};
      s.mode = StimMode::kFes;
      for (const auto& ch : config_.fes_channels) {
        const double amplitude = phase_ == Phase::kCalibrating ? calibration_.amplitude_ma()
                                 : std::isnan(calibrated_amplitude_ma_) ? ch.parameters.amplitude_ma
                                                                        : calibrated_amplitude_ma_;
        s.channels[static_cast<std::size_t>(ch.channel - 1)] = {
            true, amplitude, ch.parameters.frequency_hz, ch.parameters.pulse_width_us};
      }
      return;
    case StimMode::kPainRelief:
      set_program(config_.pain_relief_program, mode);
      return;
    case StimMode::kMassage:
      set_program(config_.massage_program, mode);
      return;
    case StimMode::kRelax:
      set_program(config_.relax_program, mode);
      return;
  }
}

void Session::compute_outputs(double t_s) {
  SessionOutputs& o = outputs_;
  const bool aan_like = config_.protocol != Protocol::kOscs;
  o.t_s = t_s;
  o.phase = phase_;
  o.aan_state = machine_.state();
  o.repetition_active = in_repetition_;
  o.repetition = repetition_;
  o.repetitions_total = config_.repetitions;
  o.repetitions_completed = completed_;
  o.repetitions_remaining = config_.repetitions - completed_;
  o.velocity_threshold_m_s = aan_.velocity_threshold_m_s;
  o.wait_limit_s = aan_.wait_limit_s;
  o.emg_threshold_scale = emg_threshold_scale_;
  o.pain_threshold = pain_threshold_;
  o.pain_active = pain_active_;
  o.pain_level = pain_level_;

  // Robot.
  RobotDemand r;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    r.joint_enabled[j] = config_.uses_joints && config_.joints.joints[j].enabled;
  }
  const double scale = speed_scale();
  switch (phase_) {
    case Phase::kRunning:
      if (aan_like) {
        r.target_position_m = effective_length_m();
        if (machine_.state() == AanState::kFesMech) {
          r.mode = RobotMode::kAssist;
          r.path_speed_m_s = config_.path.assist_speed_m_s * scale;
        } else {
          r.mode = RobotMode::kResist;
          r.resistance_level = config_.robot.resistance_level;
          r.tunnel_half_width_m = config_.robot.tunnel_half_width_m;
        }
      } else {
        r.mode = RobotMode::kAssist;
        for (std::size_t j = 0; j < kJointCount; ++j) r.target_angle_rad[j] = effective_end_rad(j);
        r.joint_speed_rad_s = config_.joints.speed_rad_s * scale;
      }
      break;
    case Phase::kReturning:
      r.mode = RobotMode::kReturnToStart;
      r.target_position_m = 0.0;
      for (std::size_t j = 0; j < kJointCount; ++j) {
        r.target_angle_rad[j] = config_.joints.joints[j].start_rad;
      }
      if (aan_like) {
        r.path_speed_m_s = config_.path.return_speed_m_s * scale;
      } else {
        r.joint_speed_rad_s = config_.joints.return_speed_rad_s * scale;
      }
      break;
    case Phase::kCalibrating:
      r.mode = calibration_.robot_mode();
      if (r.mode == RobotMode::kReturnToStart) {
        r.target_position_m = 0.0;
        r.path_speed_m_s = config_.path.return_speed_m_s;
      } else if (r.mode == RobotMode::kResist) {
        r.target_position_m = config_.path.length_m;
        r.resistance_level = config_.robot.resistance_level;
        r.tunnel_half_width_m = config_.robot.tunnel_half_width_m;
      }
      break;
    case Phase::kEstopped:
    case Phase::kFaulted:
      r.mode = RobotMode::kSafe;
      break;
    default:
      r.mode = RobotMode::kHold;
      break;
  }
  o.robot = r;

  // Stimulation.
  const bool automatic = config_.uses_pain && activation_ == StimActivation::kAutomatic;
  const StimMode base = !config_.uses_pain ? StimMode::kOff
                        : automatic ? (pain_active_ ? config_.pain.pain_mode : StimMode::kOff)
                                    : manual_mode_;
  StimMode mode = StimMode::kOff;
  switch (phase_) {
    case Phase::kRunning:
      if (config_.protocol == Protocol::kOscs) {
        mode = base;
      } else if (machine_.state() == AanState::kVol) {
        mode = base;
      } else if (config_.protocol == Protocol::kHybrid && automatic && pain_active_ &&
                 machine_.state() == AanState::kFesMech) {
        mode = config_.pain.pain_mode;  // the robot completes the movement; relieve pain instead
      } else {
        mode = StimMode::kFes;
      }
      break;
    case Phase::kReturning:
      mode = base;
      break;
    case Phase::kCalibrating:
      mode = calibration_.fes_on() ? StimMode::kFes : StimMode::kOff;
      break;
    case Phase::kPaused:
      mode =
          pause_cause_ == PauseCause::kPain && automatic ? config_.pain.pain_mode : StimMode::kOff;
      break;
    case Phase::kFinished:
      if (config_.uses_pain && !std::isnan(finished_t_s_) &&
          t_s - finished_t_s_ < config_.pain.relax_at_end_s) {
        mode = StimMode::kRelax;
      }
      break;
    default:
      mode = StimMode::kOff;
      break;
  }
  set_stimulation(mode);
  o.event_count = next_sequence_;
}

}  // namespace rehab::session
