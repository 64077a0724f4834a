// Value types shared by the session library, the coordinator node and the validation harness.
// Units: times in seconds of session time (_s), end-effector positions in metres along the path
// from its start (_m), velocities in m/s (_m_s), joint angles in radians (_rad), stimulation
// amplitude in mA (_ma), frequency in Hz (_hz), pulse width in microseconds (_us), pain 0–10.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>

namespace rehab::session {

inline constexpr double kNoTime = std::numeric_limits<double>::quiet_NaN();

enum class Protocol { kAan, kOscs, kHybrid };

// Upper-limb joints of the exoskeleton [O] table 1, in this fixed order everywhere.
enum class Joint { kElbowFlexion = 0, kForearmPronation = 1 };
inline constexpr std::size_t kJointCount = 2;

// Stimulator channels [O] table 2.
inline constexpr std::size_t kStimChannelCount = 4;

enum class Phase {
  kIdle,         // no session started yet
  kRunning,      // a repetition is in progress
  kReturning,    // the robot brings the limb to the start (before a repetition, or oscs way back)
  kPaused,       // therapist pause or pain pause: robot holds, repetition abandoned
  kFinished,     // all repetitions done
  kStopped,      // therapist stop
  kEstopped,     // emergency stop, latched until reset
  kFaulted,      // watchdog fault, latched until reset
  kCalibrating,  // EMG rest segment and FES amplitude calibration before the repetitions
  kCalibrationFailed,  // calibration failed: robot holds, stimulation off, no repetition starts
};

// Assist-as-needed support level of the current repetition (SPEC §4.1).
enum class AanState { kVol, kFesTrig, kFesAuto, kFesMech };

enum class RobotMode {
  kHold,           // position hold where the limb is
  kResist,         // impedance: resistance, gravity compensation, virtual tunnel
  kAssist,         // position control towards the target at the demanded speed
  kReturnToStart,  // position control back to the start of the exercise
  kSafe,           // the robot's own safe mode (locks in its path, supports the limb)
};

enum class StimMode { kOff, kFes, kPainRelief, kMassage, kRelax };
enum class StimActivation { kManual, kAutomatic };
// What pain above the threshold does to the robot (oscs automatic mode and hybrid).
enum class PainRobotAction { kNone, kReduceSpeed, kReduceRange, kPause };

const char* to_string(Protocol p);
const char* to_string(Joint j);
const char* to_string(Phase p);
const char* to_string(AanState s);
const char* to_string(RobotMode m);
const char* to_string(StimMode m);
const char* to_string(StimActivation a);
const char* to_string(PainRobotAction a);
// Parse the names produced by to_string; nullopt for anything else.
std::optional<AanState> parse_aan_state(const std::string& name);
std::optional<StimMode> parse_stim_mode(const std::string& name);

// ---------------------------------------------------------------------------------------------
// Inputs of one update (called at the velocity sample rate, 50 Hz, but any period works).

struct PainInput {
  bool present = false;  // false: no estimate received yet
  double level = 0.0;    // 0–10, fuzzy pain estimate
  double t_s = kNoTime;  // session time the estimate refers to (its source timestamp)
};

struct SessionInputs {
  double t_s = 0.0;           // session time of this sample; must not decrease
  double position_m = 0.0;    // end effector along the exercise path, 0 = start
  double velocity_m_s = 0.0;  // SMOOTHED path velocity (moving average upstream)
  std::array<double, kJointCount> joint_angle_rad{};  // upper-limb joints, order of Joint
  bool robot_at_start = false;                        // the robot reports the limb is at the start
  bool robot_holding = false;   // the robot reports it holds position (hold mode active)
  PainInput pain;               // latest pain estimate; may be absent or stale
  bool watchdog_fault = false;  // system watchdog: a required service is lost
  bool external_estop = false;  // an emergency stop raised outside the session
};

// ---------------------------------------------------------------------------------------------
// Outputs.

struct RobotDemand {
  RobotMode mode = RobotMode::kHold;
  double target_position_m = 0.0;  // path exercises: where assist / return moves to
  std::array<double, kJointCount> target_angle_rad{};  // joint exercises (oscs)
  std::array<bool, kJointCount> joint_enabled{};
  double path_speed_m_s = 0.0;       // assist / return speed along the path (0 otherwise)
  double joint_speed_rad_s = 0.0;    // assist / return speed of the joints (0 otherwise)
  double resistance_level = 0.0;     // resist mode: 0 (transparent) .. 1 (full resistance)
  double tunnel_half_width_m = 0.0;  // resist mode: virtual tunnel around the path
};

struct StimChannelDemand {
  bool enabled = false;
  double amplitude_ma = 0.0;
  double frequency_hz = 0.0;
  double pulse_width_us = 0.0;
};

struct StimulationDemand {
  StimMode mode = StimMode::kOff;
  std::array<StimChannelDemand, kStimChannelCount> channels{};  // channel n at index n-1
};

struct SessionOutputs {
  double t_s = 0.0;
  Phase phase = Phase::kIdle;
  AanState aan_state = AanState::kVol;  // of the current (or last) repetition
  bool repetition_active = false;       // a repetition is in progress (phase running)
  int repetition = 0;                   // 1-based index of the current / last repetition
  int repetitions_total = 0;
  int repetitions_completed = 0;
  int repetitions_remaining = 0;  // oscs shows these as "remaining iterations"
  RobotDemand robot;
  StimulationDemand stimulation;
  // Parameters in force (the node forwards the EMG threshold scale to the feature service).
  double velocity_threshold_m_s = 0.0;
  double wait_limit_s = 0.0;
  double emg_threshold_scale = 1.0;
  double pain_threshold = 0.0;
  bool pain_active = false;       // pain supervision currently sees pain above its threshold
  double pain_level = kNoTime;    // latest fresh estimate, NaN when absent or stale
  std::uint64_t event_count = 0;  // events produced so far (sequence of the next one)
};

// ---------------------------------------------------------------------------------------------
// Audit trail.

enum class EventKind {
  kSessionStarted,
  kRepetitionStarted,  // the feature service starts its trigger blanking on this
  kStateTransition,    // AAN state change
  kPhaseChanged,
  kEmgTrigger,         // accepted trigger
  kEmgTriggerIgnored,  // trigger outside the repetition / inside blanking / after the decision
  kEndOfTrajectory,
  kRepetitionCompleted,
  kRepetitionInterrupted,
  kSessionFinished,
  kCommand,  // therapist command accepted
  kCommandRejected,
  kParameterChanged,
  kPainSupervision,  // pain above / below threshold, estimate stale
  kEmergencyStop,
  kFault,
  kReset,
  kCalibration,        // a calibration step or its result (rest segment, FES attempt)
  kCalibrationFailed,  // why the calibration failed
  kRestored,           // the session continues from a checkpoint (a restarted coordinator)
};
const char* to_string(EventKind k);

enum class CommandKind;  // below, with Command

struct Event {
  std::uint64_t sequence = 0;
  double t_s = 0.0;
  EventKind kind = EventKind::kPhaseChanged;
  int repetition = 0;  // 0 when outside any repetition
  std::string from;    // previous state / phase / value (empty when not applicable)
  std::string to;
  std::string reason;  // in words and numbers, readable by a clinician
  // Set on the answer to a therapist command (kCommand, kCommandRejected): which command, whether
  // it was accepted, and the sender's own identification of it (Command::sequence, origin).
  std::optional<CommandKind> command;
  bool command_accepted = false;
  // Set on kPhaseChanged.
  std::optional<Phase> from_phase, to_phase;
  std::uint64_t command_sequence = 0;
  std::string command_origin;
};

// ---------------------------------------------------------------------------------------------
// Per-repetition outcome.

enum class Interruption { kNone, kPause, kPainPause, kStop, kEmergencyStop, kFault };
const char* to_string(Interruption i);

struct StateChange {
  AanState from = AanState::kVol;
  AanState to = AanState::kVol;
  double t_s = kNoTime;
};

struct RepetitionOutcome {
  int repetition = 0;  // 1-based; an interrupted repetition is repeated with the same index
  double start_t_s = kNoTime;
  double end_t_s = kNoTime;  // EOT (aan/hybrid), back at start (oscs), or interruption
  bool completed = false;    // reached the end of the trajectory (oscs: full cycle)
  Interruption interruption = Interruption::kNone;
  AanState final_state = AanState::kVol;
  std::array<StateChange, 3> changes{};  // at most Vol→Trig/Auto→Mech
  int change_count = 0;
  std::array<double, 8> trigger_t_s{};    // accepted and later EMG trigger times (first 8)
  int trigger_count = 0;                  // all triggers received during the repetition
  double decisive_trigger_t_s = kNoTime;  // the trigger that opened the FES Trig window
  double fes_onset_t_s = kNoTime;
  // FES onset relative to the start of its window: FES Trig — the later of the trigger and the
  // first sub-threshold sample after it; FES Auto — the repetition start.
  double fes_onset_delay_s = kNoTime;
  double mech_onset_t_s = kNoTime;
  double mech_after_fes_s = kNoTime;
  double completion_s = kNoTime;              // repetition start to EOT (oscs: to back at start)
  std::optional<AanState> target_state;       // label supplied by the caller (validation harness)
  double peak_pain = kNoTime;                 // highest fresh pain estimate during the repetition
  double rom_m = 0.0;                         // furthest position reached along the path
  std::array<double, kJointCount> rom_rad{};  // largest excursion of each joint from its start
};

// ---------------------------------------------------------------------------------------------
// Therapist commands.

enum class CommandKind {
  kStart,
  kPause,
  kResume,
  kStop,
  kEmergencyStop,
  kResetEmergencyStop,    // clears an emergency stop or a watchdog fault
  kSetVelocityThreshold,  // value: m/s
  kSetWaitLimit,          // value: s
  kSetEmgThresholdScale,  // value: ratio (0.8 = threshold lowered by 20 %)
  kSetPainThreshold,      // value: 0–10
  kSetManualStimMode,     // mode
  kCalibrate,             // run the calibration again (after a failure or from a therapist pause)
  kSetStimActivation,  // activation: automatic (the pain estimate chooses) or manual (manual mode)
};
const char* to_string(CommandKind k);

struct Command {
  CommandKind kind = CommandKind::kStart;
  double value = 0.0;  // SI units as listed on CommandKind
  StimMode mode = StimMode::kOff;
  StimActivation activation = StimActivation::kAutomatic;  // for kSetStimActivation
  // Who sent it, as the sender identifies it (opaque here): copied into the answer's Event.
  std::uint64_t sequence = 0;
  std::string origin;

  static Command make(CommandKind kind, double value, StimMode mode) {
    Command c;
    c.kind = kind;
    c.value = value;
    c.mode = mode;
    return c;
  }

  static Command start() { return make(CommandKind::kStart, 0.0, StimMode::kOff); }
  static Command pause() { return make(CommandKind::kPause, 0.0, StimMode::kOff); }
  static Command resume() { return make(CommandKind::kResume, 0.0, StimMode::kOff); }
  static Command stop() { return make(CommandKind::kStop, 0.0, StimMode::kOff); }
  static Command emergency_stop() { return make(CommandKind::kEmergencyStop, 0.0, StimMode::kOff); }
  static Command reset_emergency_stop() {
    return make(CommandKind::kResetEmergencyStop, 0.0, StimMode::kOff);
  }
  static Command set_velocity_threshold_mm_s(double mm_s) {
    return make(CommandKind::kSetVelocityThreshold, mm_s / 1000.0, StimMode::kOff);
  }
  static Command set_wait_limit_s(double s) {
    return make(CommandKind::kSetWaitLimit, s, StimMode::kOff);
  }
  static Command set_emg_threshold_scale(double ratio) {
    return make(CommandKind::kSetEmgThresholdScale, ratio, StimMode::kOff);
  }
  static Command set_pain_threshold(double level) {
    return make(CommandKind::kSetPainThreshold, level, StimMode::kOff);
  }
  static Command set_manual_stim_mode(StimMode m) {
    return make(CommandKind::kSetManualStimMode, 0.0, m);
  }
  static Command calibrate() { return make(CommandKind::kCalibrate, 0.0, StimMode::kOff); }
  static Command set_stim_activation(StimActivation a) {
    Command c = make(CommandKind::kSetStimActivation, 0.0, StimMode::kOff);
    c.activation = a;
    return c;
  }
};

struct CommandResult {
  bool accepted = false;
  std::string reason;  // why it was rejected, or what it did
};

enum class TriggerVerdict {
  kAccepted,          // opened (or already had) the FES Trig condition of this repetition
  kRecorded,          // recorded in the outcome, no effect (a trigger was already seen, or FES on)
  kNoRepetition,      // no repetition in progress
  kBeforeRepetition,  // trigger time before the repetition started
  kInBlanking,        // inside the blanking interval after the repetition start
};
const char* to_string(TriggerVerdict v);

enum class UpdateStatus {
  kOk,
  kTimeWentBack,  // t_s earlier than the previous update: sample ignored
  kInvalidInput,  // a non-finite number: sample ignored
};

}  // namespace rehab::session
