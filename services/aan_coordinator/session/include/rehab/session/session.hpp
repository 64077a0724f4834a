// One therapy session: protocol aan, oscs or hybrid, therapist commands, safety latches and the
// audit trail. Pure logic: the caller passes session time and inputs and reads the demands back.
// The coordinator node calls update() at 50 Hz in real time; the validation harness calls it in
// virtual time. Events (triggers, commands) are pushed between updates.
//
// Phases. start → returning (limb to the start) → running (a repetition) → returning → … →
// finished. aan/hybrid: the repetition ends at EOT (position >= length - tolerance, checked before
// the state machine sees the sample, so EOT inside a 2 s window ends the repetition in its current
// state); after the last EOT the robot holds where it is ([A]: no return once the exercise ends).
// oscs: an iteration is the way out (robot assist to the end angles) and back (return to start);
// it is complete when back at start. The next repetition starts when the limb is at start (the
// robot reports it, or the position / angles are within the start tolerance) and robot.rest_s has
// passed since; the first one starts without rest. A return not finished within
// robot.return_timeout_s is a fault.
//
// Commands take effect at the moment they are given (the current outputs change at once, so an
// emergency stop can be published without waiting for the next sample); parameter changes are
// used from the next update on. Every command is an event, accepted or rejected with the reason.
// - start: from idle, finished or stopped; a new session (counters cleared).
// - pause: from running or returning. The current repetition is abandoned (outcome recorded as
//   interrupted) and will be repeated with the same index; robot holds, stimulation off.
// - resume: from a therapist pause (or from the paused state after a reset), once the robot
//   reports holding; the limb is returned to start and the repetition starts again in Vol.
// - stop: from any non-terminal phase; robot holds, stimulation off; the session ends.
// - emergency stop (command or SessionInputs::external_estop), in every phase: robot safe,
//   stimulation off, latched. Watchdog faults (SessionInputs::watchdog_fault, or a return
//   timeout) latch the same way in phase faulted. Neither is left by any input or command but
//   reset, which is refused while the cause is still reported; a session in progress then waits
//   paused for resume (or stop), otherwise it goes back to where it was (idle/finished/stopped).
// - set V_T / t_T / EMG threshold scale / pain threshold / manual stimulation mode: range checked
//   like the configuration; V_T and t_T windows are not restarted (see aan_state_machine.hpp).
//
// Stimulation priority.
// - aan: FES in FES Trig, FES Auto and FES & Mech; off otherwise.
// - oscs: manual — the therapist's mode while the robot runs the iterations; automatic — off,
//   switched to pain.pain_mode while pain is active. Relax for pain.relax_at_end_s after the last
//   iteration (both activation modes), then off.
// - hybrid: FES is the movement support in FES Trig and FES Auto and keeps priority there (taking
//   it away would leave a patient unable to finish); in FES & Mech the robot guarantees the
//   movement, so active pain replaces FES with pain.pain_mode (automatic activation); in Vol and
//   while returning the stimulator runs pain.pain_mode while pain is active (automatic) or the
//   therapist's manual mode (manual). Relax at end. In a pain pause: pain.pain_mode (automatic).
// Pain supervision (oscs automatic, hybrid always): pain becomes active when a fresh estimate
// (age <= pain.max_age_s) is >= threshold and is released when a fresh estimate is < threshold -
// hysteresis; a stale or absent estimate changes nothing (the watchdog covers a lost estimator).
// While active the robot action applies: reduce_speed scales the assist and return speeds,
// reduce_range scales the exercise range (the EOT and the oscs end angles move towards the
// start; a limb already past the reduced end reaches EOT), pause abandons the repetition and
// holds until pain is released, then the repetition is repeated from the start automatically.
#pragma once

#include <vector>

#include "rehab/session/aan_state_machine.hpp"
#include "rehab/session/calibration.hpp"
#include "rehab/session/session_config.hpp"
#include "rehab/session/types.hpp"

namespace rehab::session {

// A session's progress as a restarted coordinator needs it to continue (the coordinator node keeps
// it in a checkpoint file after every change): the repetitions done, what the therapist set, and
// the calibration. Outcomes themselves are in the recording.
struct SessionProgress {
  Protocol protocol = Protocol::kAan;
  std::string exercise;
  int repetitions_total = 0;
  int completed = 0;
  bool in_progress = false;  // false: nothing to continue (not started, finished or stopped)
  double velocity_threshold_m_s = kNoTime;   // V_T in force (aan, hybrid)
  double wait_limit_s = kNoTime;             // t_T in force (aan, hybrid)
  double emg_threshold_scale = kNoTime;      // (aan, hybrid)
  double pain_threshold = kNoTime;           // (oscs, hybrid)
  StimMode manual_mode = StimMode::kOff;     // (oscs, hybrid)
  std::optional<StimActivation> activation;  // (oscs, hybrid; none: the configuration's)
  bool calibrated = false;                   // the calibration succeeded: `calibration` holds it
  CalibrationRecord calibration;
};

class Session {
 public:
  explicit Session(SessionConfig config);

  // One sample. Returns a status instead of throwing; an ignored sample leaves outputs unchanged.
  UpdateStatus update(const SessionInputs& inputs);
  // A therapist command at session time t_s (clamped to the last update time if earlier).
  CommandResult command(double t_s, const Command& command);
  // An EMG trigger; trigger_t_s is the trigger's own time (start of its first window).
  TriggerVerdict emg_trigger(double trigger_t_s);
  // What a checkpoint keeps (see SessionProgress).
  SessionProgress progress() const;
  // From idle only: the session continues where `p` left it, in phase paused (robot holding,
  // stimulation off) until the therapist's resume, which returns the limb to the start and runs
  // repetition p.completed + 1 (a calibration first when it had not succeeded). Refused, with the
  // reason, unless `p` is a session in progress of this configuration's protocol, exercise and
  // repetition count, and every value is within the limits the therapist commands obey.
  CommandResult restore(double t_s, const SessionProgress& p);
  // Labels the repetition in progress or, if none, the next one to start (validation harness).
  void label_repetition(AanState target_state);
  // The feature service's statistics of the announced EMG rest segment (calibration.hpp). False
  // when it answers no segment in progress (ignored).
  bool rest_calibration_result(const RestResult& result);

  const SessionOutputs& outputs() const { return outputs_; }
  const SessionConfig& config() const { return config_; }
  // Events produced since the last clear_events(); the caller publishes / logs and clears them.
  const std::vector<Event>& events() const { return events_; }
  void clear_events() { events_.clear(); }
  // Every finished or interrupted repetition, in order.
  const std::vector<RepetitionOutcome>& outcomes() const { return outcomes_; }
  // The repetition in progress (valid while outputs().repetition_active).
  const RepetitionOutcome& current_repetition() const { return current_; }
  // Calibration state, the announced rest segment and the record (aan, hybrid).
  const Calibration& calibration() const { return calibration_; }
  // FES amplitude of the FES channels in the repetitions: the calibrated one when calibration is
  // enabled (repetitions start only after it succeeded), else the configured one (NaN).
  double calibrated_fes_amplitude_ma() const { return calibrated_amplitude_ma_; }
  // Who chooses the stimulation mode now, and the therapist's manual mode (oscs, hybrid).
  StimActivation stim_activation() const { return activation_; }
  StimMode manual_stim_mode() const { return manual_mode_; }

 private:
  enum class PauseCause { kTherapist, kPain, kAfterReset };
  enum class ReturnPurpose { kBeforeRepetition, kIterationWayBack };

  void set_phase(double t_s, Phase to, const std::string& reason);
  void emit(double t_s, EventKind kind, std::string from, std::string to, std::string reason);
  void start_repetition(double t_s);
  void finish_repetition(double t_s, bool completed, Interruption interruption);
  void after_repetition(double t_s);
  void begin_return(double t_s, ReturnPurpose purpose, const std::string& reason);
  bool calibration_enabled() const;
  void begin_calibration(double t_s);
  void step_calibrating(const SessionInputs& in);
  void take_calibration_notes();
  void enter_pause(double t_s, PauseCause cause, const std::string& reason);
  void enter_latch(double t_s, Phase latch, const std::string& reason);
  void update_pain(const SessionInputs& in);
  void track_repetition(const SessionInputs& in);
  void step_running(const SessionInputs& in);
  void step_returning(const SessionInputs& in);
  void record_transition(const AanTransition& tr);
  bool at_start(const SessionInputs& in) const;
  bool pain_action(PainRobotAction action) const;
  double effective_length_m() const;
  double effective_end_rad(std::size_t joint) const;
  double speed_scale() const;
  void compute_outputs(double t_s);
  void set_stimulation(StimMode mode);
  void set_program(const StimProgram& program, StimMode mode);

  // parameters
  SessionConfig config_;
  AanParameters aan_;  // V_T and t_T in force (therapist may change them)
  double emg_threshold_scale_ = 1.0;
  double pain_threshold_ = 0.0;
  StimMode manual_mode_ = StimMode::kOff;
  StimActivation activation_ =
      StimActivation::kAutomatic;  // in force (the therapist may switch it)

  // state
  Phase phase_ = Phase::kIdle;
  Phase phase_before_latch_ = Phase::kIdle;
  PauseCause pause_cause_ = PauseCause::kTherapist;
  ReturnPurpose return_purpose_ = ReturnPurpose::kBeforeRepetition;
  double return_start_t_s_ = 0.0;
  double at_start_since_s_ = kNoTime;
  bool first_repetition_pending_ = true;
  bool session_in_progress_ = false;
  bool in_repetition_ = false;  // oscs: includes the way back
  AanStateMachine machine_;
  int repetition_ = 0;  // index of the current / next repetition (1-based)
  int completed_ = 0;
  std::optional<AanState> pending_label_;
  double last_t_s_ = kNoTime;
  double finished_t_s_ = kNoTime;
  bool pain_active_ = false;
  bool pain_fresh_ = false;
  bool pain_stale_reported_ = false;
  double pain_level_ = kNoTime;
  bool robot_holding_ = false;
  bool external_estop_ = false;
  bool watchdog_fault_ = false;
  std::uint64_t next_sequence_ = 0;
  Calibration calibration_;
  double calibrated_amplitude_ma_ = kNoTime;

  // outputs
  RepetitionOutcome current_;
  std::vector<RepetitionOutcome> outcomes_;
  std::vector<Event> events_;
  SessionOutputs outputs_;
};

}  // namespace rehab::session
