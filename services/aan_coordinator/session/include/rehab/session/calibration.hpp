// Calibration before the first repetition (aan, hybrid), [A] 2.2. Pure logic driven by Session:
// session time and inputs in, robot / stimulation demands and a record out.
//
// 1. Robot returns the limb to the start (return speed; return_timeout_s is a fault, as for any
//    return). The EMG rest segment is then announced: the patient is told to relax, the stimulator
//    is off and the robot holds at the start. The segment begins kRestLeadS after the announcement
//    (time for the announcement to reach the feature service and for the patient to relax) and
//    lasts calibration.rest_s. The feature service computes mean, SD and mean + k·SD of the
//    rectified filtered EMG over exactly that segment (EmgRestCalibration) and uses the threshold.
//    The segment is refused — and the calibration fails — when:
//      - the limb moves during it: position beyond the start tolerance, or |velocity| >= V_T;
//      - the feature service says the segment is invalid (too few samples, an EMG gap, a rejected
//        frame with NaN/Inf, a flat channel), or its numbers are not finite / the threshold not >
//        0, or it measured less than 98 % of the announced duration;
//      - no result arrives within kRestResultTimeoutS of the segment end (no feature service).
// 2. FES amplitude: attempt k stimulates the FES channels at A_k (30 Hz, 300 µs from the session's
//    fes_channels) while the robot resists at the session's resistance level and tunnel, exactly as
//    in a repetition. A_1 = fes_amplitude_start_ma, A_k+1 = min(A_k + step, fes_tolerance_ma). An
//    attempt completes when the limb reaches the end of the trajectory (length - eot_tolerance)
//    within fes_attempt_timeout_s; the first completing amplitude is the calibrated amplitude:
//    FES of the session uses it on every FES channel and it becomes those channels' per-patient
//    ceiling. Before every attempt the robot returns the limb to the start and robot.rest_s passes.
//    An attempt at the tolerance that does not complete fails the calibration: no amplitude that
//    never worked is used.
// Every attempt is recorded (amplitude, furthest position, completed, duration).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rehab/session/session_config.hpp"
#include "rehab/session/types.hpp"

namespace rehab::session {

// The rest segment announced to the feature service.
struct RestSegment {
  std::uint32_t request_id = 0;  // 0: none announced yet
  double start_t_s = kNoTime;    // session time
  double end_t_s = kNoTime;
  double k_sd = 0.0;
};

// The feature service's answer (EmgRestCalibration).
struct RestResult {
  std::uint32_t request_id = 0;
  bool valid = false;
  std::string reason;  // why it is not valid
  double mean_uv = kNoTime;
  double sd_uv = kNoTime;
  double threshold_uv = kNoTime;
  double k_sd = kNoTime;
  double duration_s = 0.0;
  std::uint64_t samples = 0;
  std::uint64_t expected_samples = 0;
};

struct FesAttempt {
  int attempt = 0;  // 1-based
  double amplitude_ma = 0.0;
  double reached_position_m = 0.0;  // furthest position during the attempt
  bool completed = false;
  double duration_s = 0.0;  // FES on to completion or to the time limit
};

enum class CalibrationStatus { kNotRun, kRest, kFes, kSucceeded, kFailed };
const char* to_string(CalibrationStatus s);

struct CalibrationRecord {
  int calibration = 0;  // 1-based count in this session
  CalibrationStatus status = CalibrationStatus::kNotRun;
  std::string reason;
  bool rest_valid = false;
  double rest_start_t_s = kNoTime;
  RestResult rest;
  std::vector<FesAttempt> attempts;
  double fes_amplitude_ma = 0.0;  // the calibrated amplitude (0 unless succeeded)
  double ceiling_ma = 0.0;        // per-patient ceiling of the FES channels now
  std::uint64_t revision = 0;     // +1 on every change: the node publishes on change
};

class Calibration {
 public:
  static constexpr double kRestLeadS = 0.5;
  static constexpr double kRestResultTimeoutS = 2.0;
  static constexpr double kMinRestFraction = 0.98;

  enum class Step { kIdle, kToStart, kRest, kAwaitResult, kFesToStart, kFesAttempt, kDone };
  enum class Progress { kContinue, kSucceeded, kFailed, kReturnTimeout };
  // An audit-trail entry; Session turns them into events (take_notes after every call).
  struct Note {
    double t_s = 0.0;
    EventKind kind = EventKind::kCalibration;
    std::string reason;
  };

  explicit Calibration(const SessionConfig& config);

  // Starts the next calibration at t_s (the limb is first returned to the start).
  void begin(double t_s);
  // One sample (positions along the path). `velocity_threshold_m_s` is V_T in force.
  Progress update(const SessionInputs& in, double velocity_threshold_m_s);
  // The feature service's result; one for another request is ignored (returns false).
  bool on_rest_result(const RestResult& result);
  // Interrupted (pause, stop, emergency stop, fault): FES off, nothing more happens.
  void abort(double t_s, const std::string& why);
  // A succeeded calibration of this session, from a checkpoint (a restarted coordinator): its
  // record is taken as it is (a new revision, so it is published again) and nothing runs. False,
  // with the reason, when it is not a succeeded calibration whose amplitude and ceiling this
  // session's tolerance allows.
  bool restore(const CalibrationRecord& record, std::string& why);

  Step step() const { return step_; }
  bool active() const { return step_ != Step::kIdle && step_ != Step::kDone; }
  const CalibrationRecord& record() const { return record_; }
  const RestSegment& segment() const { return segment_; }
  bool succeeded() const { return record_.status == CalibrationStatus::kSucceeded; }
  std::vector<Note> take_notes() { return std::move(notes_); }

  // Demands of the current step.
  RobotMode robot_mode() const;
  bool fes_on() const { return step_ == Step::kFesAttempt; }
  double amplitude_ma() const { return amplitude_ma_; }

 private:
  Progress fail(double t_s, const std::string& reason);
  Progress check_rest_result(double t_s);
  void start_fes(double t_s);
  void changed() { ++record_.revision; }
  void emit_(double t_s, EventKind kind, std::string reason) {
    notes_.push_back({t_s, kind, std::move(reason)});
  }

  // parameters (copies: a Session holding this stays copyable)
  CalibrationConfig cal_;
  PathExercise path_;
  RobotConfig robot_;
  double k_sd_;
  std::size_t fes_channel_count_;
  double eot_m_;

  // state
  Step step_ = Step::kIdle;
  double step_start_t_s_ = 0.0;
  double at_start_since_s_ = kNoTime;
  RestSegment segment_;
  bool result_received_ = false;
  RestResult pending_result_;
  double amplitude_ma_ = 0.0;
  double attempt_reached_m_ = 0.0;

  // outputs
  CalibrationRecord record_;
  std::vector<Note> notes_;
};

}  // namespace rehab::session
