// Helpers for the session tests: a configuration built in code from the deploy examples and a
// minimal limb/robot loop in virtual time (50 Hz) that obeys the robot demand.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "rehab/session/session.hpp"

namespace rehab::session::test {

inline SessionConfig load_example(const std::string& file) {
  return load_session_config(std::string(REHAB_SESSION_DEPLOY_DIR) + "/" + file);
}

// The deploy examples calibrate before the first repetition; the protocol tests start at the
// repetitions (calibration has its own tests, test_calibration.cpp).
inline SessionConfig without_calibration(SessionConfig c) {
  c.calibration.enabled = false;
  return c;
}

inline SessionConfig knee_config() {
  SessionConfig c = without_calibration(load_example("knee_extension_aan.json"));
  c.robot.rest_s = 0.0;
  return c;
}

inline bool has_event(const Session& s, EventKind kind, const std::string& text = "") {
  for (const auto& e : s.events()) {
    if (e.kind == kind && (text.empty() || e.reason.find(text) != std::string::npos)) return true;
  }
  return false;
}

inline int count_events(const Session& s, EventKind kind) {
  int n = 0;
  for (const auto& e : s.events()) n += e.kind == kind ? 1 : 0;
  return n;
}

// A limb on the exercise path. In resist mode the limb's own velocity comes from `patient`
// (time since the repetition start, stimulation mode → velocity m/s); assist and return move it
// at the demanded speed; hold and safe keep it still.
class PathLoop {
 public:
  using Patient = std::function<double(double since_start_s, StimMode stim)>;

  explicit PathLoop(Session& session, double dt_s = 0.02) : session_(session), dt_s_(dt_s) {}

  void set_patient(Patient p) { patient_ = std::move(p); }
  // Runs one sample: inputs from the limb, update, then the limb obeys the new demand.
  UpdateStatus step() {
    SessionInputs in;
    in.t_s = static_cast<double>(sample_) * dt_s_;
    in.position_m = position_m_;
    in.velocity_m_s = velocity_m_s_;
    in.robot_at_start = path_exercise && position_m_ <= 0.0005;
    in.robot_holding = holding;
    in.pain = pain;
    in.watchdog_fault = watchdog_fault;
    in.external_estop = external_estop;
    in.joint_angle_rad = joints_rad;
    const UpdateStatus status = session_.update(in);
    const SessionOutputs& o = session_.outputs();
    const RobotDemand& r = o.robot;
    switch (r.mode) {
      case RobotMode::kResist: {
        const double since = in.t_s - session_.current_repetition().start_t_s;
        velocity_m_s_ = patient_ ? patient_(since, o.stimulation.mode) : 0.0;
        break;
      }
      case RobotMode::kAssist:
        velocity_m_s_ = r.path_speed_m_s;
        break;
      case RobotMode::kReturnToStart:
        velocity_m_s_ = -r.path_speed_m_s;
        break;
      default:
        velocity_m_s_ = 0.0;
        break;
    }
    if (robot_frozen) velocity_m_s_ = 0.0;
    position_m_ = std::max(0.0, position_m_ + velocity_m_s_ * dt_s_);
    // oscs joints follow the demand at the demanded speed.
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (!r.joint_enabled[j]) continue;
      if (r.mode != RobotMode::kAssist && r.mode != RobotMode::kReturnToStart) continue;
      const double err = r.target_angle_rad[j] - joints_rad[j];
      const double stepmax = r.joint_speed_rad_s * dt_s_;
      joints_rad[j] += std::fabs(err) <= stepmax ? err : std::copysign(stepmax, err);
    }
    ++sample_;
    return status;
  }
  // Steps until `done` is true or `max_s` of session time passes; returns whether done.
  bool run_until(const std::function<bool()>& done, double max_s) {
    const long end = sample_ + static_cast<long>(std::lround(max_s / dt_s_));
    while (sample_ < end) {
      step();
      if (done()) return true;
    }
    return false;
  }
  double now_s() const { return static_cast<double>(sample_) * dt_s_; }  // time of next sample
  double last_s() const { return static_cast<double>(sample_ - 1) * dt_s_; }
  double position_m() const { return position_m_; }
  void set_position(double p) { position_m_ = p; }

  PainInput pain;
  bool holding = true;
  bool watchdog_fault = false;
  bool external_estop = false;
  bool robot_frozen = false;
  bool path_exercise = true;  // false (oscs): at-start is left to the session's angle check  // a
                              // robot that ignores its demands (return timeout tests)
  std::array<double, kJointCount> joints_rad{};

 private:
  Session& session_;
  double dt_s_;
  long sample_ = 0;
  double position_m_ = 0.0;
  double velocity_m_s_ = 0.0;
  Patient patient_;
};

// Fills the pain input with a fresh estimate at time t_s.
inline PainInput fresh_pain(double level, double t_s) {
  PainInput p;
  p.present = true;
  p.level = level;
  p.t_s = t_s;
  return p;
}

}  // namespace rehab::session::test
