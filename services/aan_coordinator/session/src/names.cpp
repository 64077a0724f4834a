// Names of the session enums, as used in configuration files, events and published state.
#include "rehab/session/types.hpp"

namespace rehab::session {

const char* to_string(Protocol p) {
  switch (p) {
    case Protocol::kAan:
      return "aan";
    case Protocol::kOscs:
      return "oscs";
    case Protocol::kHybrid:
      return "hybrid";
  }
  return "?";
}

const char* to_string(Joint j) {
  switch (j) {
    case Joint::kElbowFlexion:
      return "elbow_flexion";
    case Joint::kForearmPronation:
      return "forearm_pronation";
  }
  return "?";
}

const char* to_string(Phase p) {
  switch (p) {
    case Phase::kIdle:
      return "idle";
    case Phase::kRunning:
      return "running";
    case Phase::kReturning:
      return "returning";
    case Phase::kPaused:
      return "paused";
    case Phase::kFinished:
      return "finished";
    case Phase::kStopped:
      return "stopped";
    case Phase::kEstopped:
      return "estopped";
    case Phase::kFaulted:
      return "faulted";
    case Phase::kCalibrating:
      return "calibrating";
    case Phase::kCalibrationFailed:
      return "calibration_failed";
  }
  return "?";
}

const char* to_string(AanState s) {
  switch (s) {
    case AanState::kVol:
      return "Vol";
    case AanState::kFesTrig:
      return "FES Trig";
    case AanState::kFesAuto:
      return "FES Auto";
    case AanState::kFesMech:
      return "FES & Mech";
  }
  return "?";
}

const char* to_string(RobotMode m) {
  switch (m) {
    case RobotMode::kHold:
      return "hold";
    case RobotMode::kResist:
      return "resist";
    case RobotMode::kAssist:
      return "assist";
    case RobotMode::kReturnToStart:
      return "return_to_start";
    case RobotMode::kSafe:
      return "safe";
  }
  return "?";
}

const char* to_string(StimMode m) {
  switch (m) {
    case StimMode::kOff:
      return "off";
    case StimMode::kFes:
      return "fes";
    case StimMode::kPainRelief:
      return "pain_relief";
    case StimMode::kMassage:
      return "massage";
    case StimMode::kRelax:
      return "relax";
  }
  return "?";
}

const char* to_string(StimActivation a) {
  return a == StimActivation::kManual ? "manual" : "automatic";
}

const char* to_string(PainRobotAction a) {
  switch (a) {
    case PainRobotAction::kNone:
      return "none";
    case PainRobotAction::kReduceSpeed:
      return "reduce_speed";
    case PainRobotAction::kReduceRange:
      return "reduce_range";
    case PainRobotAction::kPause:
      return "pause";
  }
  return "?";
}

const char* to_string(EventKind k) {
  switch (k) {
    case EventKind::kSessionStarted:
      return "session_started";
    case EventKind::kRepetitionStarted:
      return "repetition_started";
    case EventKind::kStateTransition:
      return "state_transition";
    case EventKind::kPhaseChanged:
      return "phase_changed";
    case EventKind::kEmgTrigger:
      return "emg_trigger";
    case EventKind::kEmgTriggerIgnored:
      return "emg_trigger_ignored";
    case EventKind::kEndOfTrajectory:
      return "end_of_trajectory";
    case EventKind::kRepetitionCompleted:
      return "repetition_completed";
    case EventKind::kRepetitionInterrupted:
      return "repetition_interrupted";
    case EventKind::kSessionFinished:
      return "session_finished";
    case EventKind::kCommand:
      return "command";
    case EventKind::kCommandRejected:
      return "command_rejected";
    case EventKind::kParameterChanged:
      return "parameter_changed";
    case EventKind::kPainSupervision:
      return "pain_supervision";
    case EventKind::kEmergencyStop:
      return "emergency_stop";
    case EventKind::kFault:
      return "fault";
    case EventKind::kReset:
      return "reset";
    case EventKind::kCalibration:
      return "calibration";
    case EventKind::kCalibrationFailed:
      return "calibration_failed";
    case EventKind::kRestored:
      return "restored";
  }
  return "?";
}

const char* to_string(Interruption i) {
  switch (i) {
    case Interruption::kNone:
      return "none";
    case Interruption::kPause:
      return "pause";
    case Interruption::kPainPause:
      return "pain_pause";
    case Interruption::kStop:
      return "stop";
    case Interruption::kEmergencyStop:
      return "emergency_stop";
    case Interruption::kFault:
      return "fault";
  }
  return "?";
}

const char* to_string(CommandKind k) {
  switch (k) {
    case CommandKind::kStart:
      return "start";
    case CommandKind::kPause:
      return "pause";
    case CommandKind::kResume:
      return "resume";
    case CommandKind::kStop:
      return "stop";
    case CommandKind::kEmergencyStop:
      return "emergency_stop";
    case CommandKind::kResetEmergencyStop:
      return "reset_emergency_stop";
    case CommandKind::kSetVelocityThreshold:
      return "set_velocity_threshold";
    case CommandKind::kSetWaitLimit:
      return "set_wait_limit";
    case CommandKind::kSetEmgThresholdScale:
      return "set_emg_threshold_scale";
    case CommandKind::kSetPainThreshold:
      return "set_pain_threshold";
    case CommandKind::kSetManualStimMode:
      return "set_manual_stim_mode";
    case CommandKind::kCalibrate:
      return "calibrate";
    case CommandKind::kSetStimActivation:
      return "set_stim_activation";
  }
  return "?";
}

const char* to_string(TriggerVerdict v) {
  switch (v) {
    case TriggerVerdict::kAccepted:
      return "accepted";
    case TriggerVerdict::kRecorded:
      return "recorded";
    case TriggerVerdict::kNoRepetition:
      return "no_repetition";
    case TriggerVerdict::kBeforeRepetition:
      return "before_repetition";
    case TriggerVerdict::kInBlanking:
      return "in_blanking";
  }
  return "?";
}

std::optional<AanState> parse_aan_state(const std::string& name) {
  for (auto s : {AanState::kVol, AanState::kFesTrig, AanState::kFesAuto, AanState::kFesMech}) {
    if (name == to_string(s)) return s;
  }
  return std::nullopt;
}

std::optional<StimMode> parse_stim_mode(const std::string& name) {
  for (auto m : {StimMode::kOff, StimMode::kFes, StimMode::kPainRelief, StimMode::kMassage,
                 StimMode::kRelax}) {
    if (name == to_string(m)) return m;
  }
  return std::nullopt;
}

}  // namespace rehab::session
