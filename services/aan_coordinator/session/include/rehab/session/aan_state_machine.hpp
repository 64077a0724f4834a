// The assist-as-needed state machine of one repetition (SPEC §4.1, [A] 2.3 and Fig. 3).
//
// Timing rules, exactly as implemented:
// - A velocity sample is "below" when v < V_T (signed: moving backwards counts as below). A run
//   starts at the first sample below and ends at the first sample at or above V_T.
// - Vol → FES Trig at the first sample t at which a trigger has been seen in this repetition and
//   t - window_start >= velocity_window, window_start = max(run start, first accepted trigger
//   time): only samples after the trigger count. With a still limb FES starts at trigger + 2 s.
// - Vol → FES Auto at the first sample t with no trigger seen and t - repetition start >= t_T.
// - FES Trig / FES Auto → FES & Mech at the first sample t with t - max(run start, FES onset)
//   >= fes_window. [A] says "more than 2 s"; at a finite sample rate the run measured from its
//   first sample already understates the time below by up to one period, so the inclusive
//   comparison is used for both windows and onsets land on 2.00 s at 50 Hz with a still limb.
// - All comparisons allow 1e-6 s for time values accumulated in floating point.
// - Parameter changes (V_T, t_T) apply from the next sample and do NOT restart a run: samples
//   already judged keep their verdict, new samples are judged against the new V_T; the wait time
//   is always measured from the repetition start, so a t_T shorter than the time already waited
//   moves to FES Auto at the next sample.
// - The end of the trajectory is decided by the caller (Session) before the sample reaches here.
#pragma once

#include "rehab/session/session_config.hpp"
#include "rehab/session/types.hpp"

namespace rehab::session {

enum class TransitionCause {
  kTriggerAndSlow,  // Vol → FES Trig
  kWaitLimit,       // Vol → FES Auto
  kSlowWithFes,     // FES Trig / FES Auto → FES & Mech
};

// The numbers behind one transition, for the audit trail and the outcome.
struct AanTransition {
  AanState from = AanState::kVol;
  AanState to = AanState::kVol;
  TransitionCause cause = TransitionCause::kWaitLimit;
  double t_s = kNoTime;
  double velocity_m_s = 0.0;            // the deciding sample
  double velocity_threshold_m_s = 0.0;  // V_T in force
  double below_for_s = 0.0;             // length of the counted window
  double window_start_s = kNoTime;      // where counting started
  double trigger_t_s = kNoTime;         // kTriggerAndSlow: the trigger that opened the window
  double waited_s = 0.0;                // kWaitLimit: time since repetition start
  double wait_limit_s = 0.0;
};

class AanStateMachine {
 public:
  static constexpr double kTimeEpsilonS = 1e-6;

  // Starts a repetition in Vol at session time t_s.
  void start(double t_s);
  // A trigger with its own time (start of its first EMG window). Only the first trigger at or
  // after the repetition start, seen while in Vol, opens the FES Trig condition.
  // Returns true when this trigger is the one that counts.
  bool on_trigger(double trigger_t_s);
  // One smoothed-velocity sample. Returns true and fills `transition` when the state changed.
  bool update(double t_s, double velocity_m_s, const AanParameters& parameters,
              AanTransition& transition);

  AanState state() const { return state_; }
  bool active() const { return active_; }
  double start_t_s() const { return start_t_s_; }
  bool trigger_seen() const { return trigger_seen_; }
  double trigger_t_s() const { return trigger_t_s_; }
  double fes_onset_t_s() const { return fes_onset_t_s_; }
  double below_run_start_s() const { return run_start_s_; }
  // Ends the repetition (EOT or interruption); later samples and triggers have no effect.
  void end() { active_ = false; }

 private:
  // state
  bool active_ = false;
  AanState state_ = AanState::kVol;
  double start_t_s_ = kNoTime;
  bool trigger_seen_ = false;
  double trigger_t_s_ = kNoTime;
  double fes_onset_t_s_ = kNoTime;
  double run_start_s_ = kNoTime;  // NaN: the last sample was at or above V_T
};

}  // namespace rehab::session
