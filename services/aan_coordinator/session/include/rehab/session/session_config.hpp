// Session configuration: one JSON file per exercise/protocol (deploy/sessions/*.json), read
// strictly through rehab::config::JsonObject: unknown and missing keys are errors, every number is
// range checked, and every error names the file and the JSON path. No safety parameter has a
// default.
//
// Top-level keys (all required unless noted):
//   name           string
//   protocol       "aan" | "oscs" | "hybrid"
//   repetitions    1..1000 (oscs calls them iterations)
//   exercise       { name, path{...} }            aan, hybrid: end-effector path
//                  { name, joints[...], speed_deg_s, return_speed_deg_s }   oscs: joint angles
//   aan            { velocity_threshold_mm_s, wait_limit_s, velocity_window_s, fes_window_s }
//                  aan, hybrid only
//   emg_trigger    { k_sd, blanking_s, threshold_scale }        aan, hybrid only
//   stimulation    { fes_channels[...] (aan, hybrid), programs{pain_relief,massage,relax}
//                    (oscs, hybrid) }
//   pain           { activation, manual_mode, pain_mode, threshold, hysteresis, max_age_s,
//                    robot_action, speed_scale, range_scale, relax_at_end_s }   oscs, hybrid only
//   robot          { resistance_level, tunnel_half_width_m, rest_s, return_timeout_s }
//   calibration    { enabled, rest_s, fes_amplitude_start_ma, fes_amplitude_step_ma,
//                    fes_tolerance_ma, fes_attempt_timeout_s }    aan, hybrid only
//                  (all keys required, also when disabled; see calibration.hpp)
// A section that the protocol does not use is rejected, so a file never carries dead settings.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"
#include "rehab/session/types.hpp"

namespace rehab::session {

struct PathExercise {
  double length_m = 0.0;           // start (0) to end of the trajectory along the path
  double eot_tolerance_m = 0.0;    // EOT when position >= length - tolerance
  double start_tolerance_m = 0.0;  // at start when position <= tolerance (or the robot says so)
  double assist_speed_m_s = 0.0;   // FES & Mech position control speed
  double return_speed_m_s = 0.0;   // return-to-start speed
};

struct JointRange {
  bool enabled = false;
  double start_rad = 0.0;  // extension / supination side: where every iteration starts
  double end_rad = 0.0;    // flexion / pronation side: where the robot moves to
  double tolerance_rad = 0.0;
};

struct JointExercise {
  std::array<JointRange, kJointCount> joints{};  // order of Joint
  double speed_rad_s = 0.0;
  double return_speed_rad_s = 0.0;
};

struct AanParameters {
  double velocity_threshold_m_s = 0.0;  // V_T
  double wait_limit_s = 0.0;            // t_T
  double velocity_window_s = 0.0;       // Vol → FES Trig window (2 s in [A])
  double fes_window_s = 0.0;            // FES Trig/Auto → FES & Mech window (2 s in [A])
};

struct EmgTriggerConfig {
  double k_sd = 0.0;             // threshold = mean + k·SD of rest (feature service)
  double blanking_s = 0.0;       // triggers this soon after a repetition start are ignored
  double threshold_scale = 1.0;  // therapist adjustment of the threshold (feature service)
};

struct StimChannelParameters {
  double amplitude_ma = 0.0;
  double frequency_hz = 0.0;
  double pulse_width_us = 0.0;
};

struct FesChannel {
  int channel = 1;  // 1..4
  std::string muscle;
  StimChannelParameters parameters;
};

struct StimProgram {
  std::array<bool, kStimChannelCount> channels{};
  StimChannelParameters parameters;
};

struct PainConfig {
  StimActivation activation = StimActivation::kAutomatic;
  StimMode manual_mode = StimMode::kOff;       // off, pain_relief, massage, relax
  StimMode pain_mode = StimMode::kPainRelief;  // automatic response: pain_relief or massage
  double threshold = 0.0;                      // pain becomes active at level >= threshold
  double hysteresis = 0.0;                     // and is released at level < threshold - hysteresis
  double max_age_s = 0.0;                      // an estimate older than this is stale and ignored
  PainRobotAction robot_action = PainRobotAction::kNone;
  double speed_scale = 1.0;     // kReduceSpeed: speeds multiplied by this
  double range_scale = 1.0;     // kReduceRange: exercise range multiplied by this
  double relax_at_end_s = 0.0;  // relax mode after the last repetition (0: none)
};

struct RobotConfig {
  double resistance_level = 0.0;     // resist mode, 0..1
  double tunnel_half_width_m = 0.0;  // resist mode virtual tunnel
  double rest_s = 0.0;               // at start → next repetition
  double return_timeout_s = 0.0;     // return to start not reported within this: fault
};

// Calibration before the first repetition (calibration.hpp): the EMG rest segment for the trigger
// threshold, then the FES amplitude raised until the movement completes at the set resistance.
struct CalibrationConfig {
  bool enabled = false;
  double rest_s = 0.0;                  // EMG rest segment ([A] 2.2: 3 s)
  double fes_amplitude_start_ma = 0.0;  // first attempt
  double fes_amplitude_step_ma = 0.0;   // raise per attempt
  double fes_tolerance_ma = 0.0;        // the patient's tolerance: no attempt above it
  double fes_attempt_timeout_s = 0.0;   // an attempt not reaching the end within this failed
};

struct SessionConfig {
  std::string source;  // file the configuration was read from (for messages)
  std::string name;
  Protocol protocol = Protocol::kAan;
  int repetitions = 0;
  std::string exercise_name;
  bool uses_path = false;  // aan, hybrid
  PathExercise path;
  bool uses_joints = false;  // oscs
  JointExercise joints;
  AanParameters aan;                     // aan, hybrid
  EmgTriggerConfig emg_trigger;          // aan, hybrid
  std::vector<FesChannel> fes_channels;  // aan, hybrid
  StimProgram pain_relief_program;       // oscs, hybrid
  StimProgram massage_program;
  StimProgram relax_program;
  bool uses_pain = false;  // oscs, hybrid
  PainConfig pain;
  RobotConfig robot;
  CalibrationConfig calibration;  // aan, hybrid
};

// Device and clinical limits the configuration and the set commands are checked against.
struct SessionLimits {
  static constexpr double kVelocityThresholdMinMmS = 0.1;
  static constexpr double kVelocityThresholdMaxMmS = 500.0;
  static constexpr double kWaitLimitMinS = 0.5;
  static constexpr double kWaitLimitMaxS = 120.0;
  static constexpr double kThresholdScaleMin = 0.1;
  static constexpr double kThresholdScaleMax = 10.0;
  static constexpr double kPainMin = 0.0;
  static constexpr double kPainMax = 10.0;
};

// Throws rehab::config::ConfigError naming file, JSON path and allowed range.
SessionConfig load_session_config(const std::string& path);
SessionConfig parse_session_config(const nlohmann::json& json, const std::string& origin);

}  // namespace rehab::session
