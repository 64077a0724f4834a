#include "rehab/session/calibration.hpp"

#include <algorithm>
#include <cmath>

#include "format.hpp"

namespace rehab::session {
namespace {

using detail::format;

constexpr double kEps = 1e-6;

}  // namespace

const char* to_string(CalibrationStatus s) {
  switch (s) {
    case CalibrationStatus::kNotRun:
      return "not_run";
    case CalibrationStatus::kRest:
      return "rest";
    case CalibrationStatus::kFes:
      return "fes";
    case CalibrationStatus::kSucceeded:
      return "succeeded";
    case CalibrationStatus::kFailed:
      return "failed";
  }
  return "?";
}

Calibration::Calibration(const SessionConfig& config)
    : cal_(config.calibration),
      path_(config.path),
      robot_(config.robot),
      k_sd_(config.emg_trigger.k_sd),
      fes_channel_count_(config.fes_channels.size()),
      eot_m_(config.path.length_m - config.path.eot_tolerance_m) {}

void Calibration::begin(double t_s) {
  const int number = record_.calibration + 1;
  const std::uint64_t revision = record_.revision;
  record_ = CalibrationRecord{};
  record_.calibration = number;
  record_.revision = revision;
  record_.status = CalibrationStatus::kRest;
  record_.ceiling_ma = cal_.fes_tolerance_ma;
  changed();
  step_ = Step::kToStart;
  step_start_t_s_ = t_s;
  at_start_since_s_ = kNoTime;
  result_received_ = false;
  amplitude_ma_ = 0.0;
  emit_(
      t_s, EventKind::kCalibration,
      format("calibration %d: robot brings the limb to the start for the %.1f s EMG rest segment, "
             "then FES from %.1f mA in steps of %.1f mA up to the tolerance %.1f mA at "
             "resistance level %.2f",
             number, cal_.rest_s, cal_.fes_amplitude_start_ma, cal_.fes_amplitude_step_ma,
             cal_.fes_tolerance_ma, robot_.resistance_level));
}

void Calibration::abort(double t_s, const std::string& why) {
  if (!active()) return;
  step_ = Step::kDone;
  amplitude_ma_ = 0.0;
  record_.status = CalibrationStatus::kFailed;
  record_.reason = "calibration interrupted: " + why;
  record_.ceiling_ma = 0.0;
  changed();
  emit_(t_s, EventKind::kCalibrationFailed, record_.reason);
}

bool Calibration::restore(const CalibrationRecord& record, std::string& why) {
  if (record.status != CalibrationStatus::kSucceeded) {
    why = std::string("calibration status ") + to_string(record.status) + ", not succeeded";
    return false;
  }
  const auto in_range = [&](double v) {
    return std::isfinite(v) && v > 0.0 && v <= cal_.fes_tolerance_ma;
  };
  if (!in_range(record.fes_amplitude_ma) || !in_range(record.ceiling_ma) ||
      record.fes_amplitude_ma > record.ceiling_ma) {
    why = format("calibrated amplitude %g mA / ceiling %g mA outside (0, %g] mA (the tolerance)",
                 record.fes_amplitude_ma, record.ceiling_ma, cal_.fes_tolerance_ma);
    return false;
  }
  if (record.calibration < 1) {
    why = format("calibration number %d", record.calibration);
    return false;
  }
  const std::uint64_t revision = record_.revision;
  record_ = record;
  record_.revision = revision;
  changed();
  step_ = Step::kDone;
  amplitude_ma_ = 0.0;
  return true;
}

Calibration::Progress Calibration::fail(double t_s, const std::string& reason) {
  step_ = Step::kDone;
  amplitude_ma_ = 0.0;
  record_.status = CalibrationStatus::kFailed;
  record_.reason = reason;
  record_.fes_amplitude_ma = 0.0;
  record_.ceiling_ma = 0.0;  // no FES amplitude is known to be right for this patient
  changed();
  emit_(t_s, EventKind::kCalibrationFailed,
        reason +
            "; no repetition starts until the therapist "
            "recalibrates or stops the session");
  return Progress::kFailed;
}

RobotMode Calibration::robot_mode() const {
  switch (step_) {
    case Step::kToStart:
    case Step::kFesToStart:
      return RobotMode::kReturnToStart;
    case Step::kFesAttempt:
      return RobotMode::kResist;
    default:
      return RobotMode::kHold;
  }
}

bool Calibration::on_rest_result(const RestResult& result) {
  if (segment_.request_id == 0 || result.request_id != segment_.request_id) return false;
  if (step_ != Step::kRest && step_ != Step::kAwaitResult) return false;
  if (result_received_) return false;
  pending_result_ = result;
  result_received_ = true;
  return true;
}

Calibration::Progress Calibration::check_rest_result(double t_s) {
  const RestResult& r = pending_result_;
  if (!r.valid) {
    return fail(t_s, "EMG rest segment refused by the feature service: " + r.reason);
  }
  const bool finite = std::isfinite(r.mean_uv) && std::isfinite(r.sd_uv) &&
                      std::isfinite(r.threshold_uv) && std::isfinite(r.duration_s);
  if (!finite || r.threshold_uv <= 0.0 || r.sd_uv < 0.0) {
    return fail(t_s, format("EMG rest result unusable: threshold %g uV, mean %g uV, SD %g uV",
                            r.threshold_uv, r.mean_uv, r.sd_uv));
  }
  const double announced = segment_.end_t_s - segment_.start_t_s;
  if (r.duration_s < kMinRestFraction * announced - kEps) {
    return fail(t_s,
                format("EMG rest segment too short: %.3f s of EMG (%llu samples) for the %.2f s "
                       "announced",
                       r.duration_s, static_cast<unsigned long long>(r.samples), announced));
  }
  record_.rest = r;
  record_.rest_valid = true;
  record_.rest_start_t_s = segment_.start_t_s;
  changed();
  emit_(t_s, EventKind::kCalibration,
        format("EMG trigger threshold %.2f uV = mean %.2f uV + %.1f x SD %.2f uV of the rectified "
               "filtered EMG over %.2f s of rest (%llu samples)",
               r.threshold_uv, r.mean_uv, r.k_sd, r.sd_uv, r.duration_s,
               static_cast<unsigned long long>(r.samples)));
  start_fes(t_s);
  return Progress::kContinue;
}

void Calibration::start_fes(double t_s) {
  record_.status = CalibrationStatus::kFes;
  changed();
  amplitude_ma_ = cal_.fes_amplitude_start_ma;
  step_ = Step::kFesToStart;
  step_start_t_s_ = t_s;
  at_start_since_s_ = kNoTime;
}

Calibration::Progress Calibration::update(const SessionInputs& in, double velocity_threshold_m_s) {
  const double t = in.t_s;
  const auto& cal = cal_;
  const bool at_start = in.robot_at_start || in.position_m <= path_.start_tolerance_m;
  switch (step_) {
    case Step::kIdle:
    case Step::kDone:
      return Progress::kContinue;
    case Step::kToStart:
    case Step::kFesToStart: {
      if (!at_start) {
        at_start_since_s_ = kNoTime;
        if (t - step_start_t_s_ > robot_.return_timeout_s + kEps) {
          return Progress::kReturnTimeout;
        }
        return Progress::kContinue;
      }
      if (std::isnan(at_start_since_s_)) at_start_since_s_ = t;
      if (step_ == Step::kToStart) {
        segment_.request_id += 1;
        segment_.start_t_s = t + kRestLeadS;
        segment_.end_t_s = segment_.start_t_s + cal.rest_s;
        segment_.k_sd = k_sd_;
        result_received_ = false;
        step_ = Step::kRest;
        step_start_t_s_ = t;
        changed();
        emit_(t, EventKind::kCalibration,
              format("EMG rest segment %u: patient relaxes, stimulator off, robot holds at the "
                     "start; threshold = mean + %.1f x SD of %.2f-%.2f s",
                     segment_.request_id, segment_.k_sd, segment_.start_t_s, segment_.end_t_s));
        return Progress::kContinue;
      }
      if (t - at_start_since_s_ + kEps < robot_.rest_s) return Progress::kContinue;
      step_ = Step::kFesAttempt;
      step_start_t_s_ = t;
      attempt_reached_m_ = in.position_m;
      emit_(t, EventKind::kCalibration,
            format("FES attempt %d: %.1f mA on %zu channel(s) while the robot resists at level "
                   "%.2f; completes at %.1f mm within %.1f s",
                   static_cast<int>(record_.attempts.size()) + 1, amplitude_ma_, fes_channel_count_,
                   robot_.resistance_level, eot_m_ * 1000.0, cal.fes_attempt_timeout_s));
      return Progress::kContinue;
    }
    case Step::kRest:
    case Step::kAwaitResult: {
      // The limb must stay still at the start from the announcement to the segment end.
      if (t <= segment_.end_t_s + kEps) {
        const bool moved = in.position_m > path_.start_tolerance_m ||
                           std::fabs(in.velocity_m_s) >= velocity_threshold_m_s;
        if (moved) {
          return fail(t,
                      format("movement during the EMG rest segment at %.2f s: position %.1f mm "
                             "(start tolerance %.1f mm), velocity %.1f mm/s (limit V_T %.1f mm/s)",
                             t, in.position_m * 1000.0, path_.start_tolerance_m * 1000.0,
                             in.velocity_m_s * 1000.0, velocity_threshold_m_s * 1000.0));
        }
        return Progress::kContinue;
      }
      step_ = Step::kAwaitResult;
      if (result_received_) return check_rest_result(t);
      if (t - segment_.end_t_s > kRestResultTimeoutS + kEps) {
        return fail(t, format("no EMG rest result from the feature service within %.1f s of the "
                              "segment end",
                              kRestResultTimeoutS));
      }
      return Progress::kContinue;
    }
    case Step::kFesAttempt: {
      attempt_reached_m_ = std::max(attempt_reached_m_, in.position_m);
      const double elapsed = t - step_start_t_s_;
      const bool completed = in.position_m >= eot_m_;
      if (!completed && elapsed + kEps < cal.fes_attempt_timeout_s) return Progress::kContinue;
      FesAttempt a;
      a.attempt = static_cast<int>(record_.attempts.size()) + 1;
      a.amplitude_ma = amplitude_ma_;
      a.reached_position_m = attempt_reached_m_;
      a.completed = completed;
      a.duration_s = elapsed;
      record_.attempts.push_back(a);
      changed();
      if (completed) {
        step_ = Step::kDone;
        record_.status = CalibrationStatus::kSucceeded;
        record_.fes_amplitude_ma = amplitude_ma_;
        record_.ceiling_ma = amplitude_ma_;
        record_.reason = format(
            "FES amplitude %.1f mA completed the movement in %.2f s against resistance level %.2f "
            "(attempt %d); it is the session's FES amplitude and the channels' ceiling",
            amplitude_ma_, elapsed, robot_.resistance_level, a.attempt);
        amplitude_ma_ = 0.0;
        emit_(t, EventKind::kCalibration, record_.reason);
        return Progress::kSucceeded;
      }
      emit_(t, EventKind::kCalibration,
            format("FES attempt %d: %.1f mA reached %.1f mm of %.1f mm in %.1f s: not completed",
                   a.attempt, a.amplitude_ma, a.reached_position_m * 1000.0, eot_m_ * 1000.0,
                   elapsed));
      if (amplitude_ma_ >= cal.fes_tolerance_ma - kEps) {
        double best = 0.0;
        for (const auto& x : record_.attempts) best = std::max(best, x.reached_position_m);
        return fail(t, format("the patient's tolerance %.1f mA was reached without completing the "
                              "movement (best %.1f mm of %.1f mm at resistance level %.2f); FES is "
                              "not used",
                              cal.fes_tolerance_ma, best * 1000.0, eot_m_ * 1000.0,
                              robot_.resistance_level));
      }
      amplitude_ma_ = std::min(amplitude_ma_ + cal.fes_amplitude_step_ma, cal.fes_tolerance_ma);
      step_ = Step::kFesToStart;
      step_start_t_s_ = t;
      at_start_since_s_ = kNoTime;
      return Progress::kContinue;
    }
  }
  return Progress::kContinue;
}

}  // namespace rehab::session
