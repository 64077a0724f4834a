#include "rehab/session/aan_state_machine.hpp"

#include <algorithm>

namespace rehab::session {

void AanStateMachine::start(double t_s) {
  active_ = true;
  state_ = AanState::kVol;
  start_t_s_ = t_s;
  trigger_seen_ = false;
  trigger_t_s_ = kNoTime;
  fes_onset_t_s_ = kNoTime;
  // A run from before the repetition must not count: the first sample of this repetition opens
  // a new one if it is below V_T.
  run_start_s_ = kNoTime;
}

bool AanStateMachine::on_trigger(double trigger_t_s) {
  if (!active_ || state_ != AanState::kVol || trigger_seen_) return false;
  if (trigger_t_s < start_t_s_ - kTimeEpsilonS) return false;
  trigger_seen_ = true;
  trigger_t_s_ = trigger_t_s;
  return true;
}

bool AanStateMachine::update(double t_s, double velocity_m_s, const AanParameters& p,
                             AanTransition& tr) {
  if (!active_) return false;
  const double vt = p.velocity_threshold_m_s;
  if (velocity_m_s < vt) {
    if (std::isnan(run_start_s_)) run_start_s_ = t_s;
  } else {
    run_start_s_ = kNoTime;
  }
  const bool below = !std::isnan(run_start_s_);

  auto fill = [&](AanState to, TransitionCause cause) {
    tr = AanTransition{};
    tr.from = state_;
    tr.to = to;
    tr.cause = cause;
    tr.t_s = t_s;
    tr.velocity_m_s = velocity_m_s;
    tr.velocity_threshold_m_s = vt;
    tr.trigger_t_s = trigger_t_s_;
    tr.waited_s = t_s - start_t_s_;
    tr.wait_limit_s = p.wait_limit_s;
  };

  switch (state_) {
    case AanState::kVol: {
      if (trigger_seen_) {
        if (!below) return false;
        const double window_start = std::max(run_start_s_, trigger_t_s_);
        const double counted = t_s - window_start;
        if (counted + kTimeEpsilonS < p.velocity_window_s) return false;
        fill(AanState::kFesTrig, TransitionCause::kTriggerAndSlow);
        tr.window_start_s = window_start;
        tr.below_for_s = counted;
        state_ = AanState::kFesTrig;
        fes_onset_t_s_ = t_s;
        return true;
      }
      if (t_s - start_t_s_ + kTimeEpsilonS < p.wait_limit_s) return false;
      fill(AanState::kFesAuto, TransitionCause::kWaitLimit);
      tr.window_start_s = start_t_s_;
      state_ = AanState::kFesAuto;
      fes_onset_t_s_ = t_s;
      return true;
    }
    case AanState::kFesTrig:
    case AanState::kFesAuto: {
      if (!below) return false;
      const double window_start = std::max(run_start_s_, fes_onset_t_s_);
      const double counted = t_s - window_start;
      if (counted + kTimeEpsilonS < p.fes_window_s) return false;
      fill(AanState::kFesMech, TransitionCause::kSlowWithFes);
      tr.window_start_s = window_start;
      tr.below_for_s = counted;
      state_ = AanState::kFesMech;
      return true;
    }
    case AanState::kFesMech:
      return false;
  }
  return false;
}

}  // namespace rehab::session
