// The whole closed loop of one bed in virtual time, composed from the same pure libraries the DDS
// nodes run: the plant simulator's coupled patient/device model (rehab_plant), the feature
// service's EMG chain (rehab_dsp: filter chain, rest statistics, trigger detector), the robot
// bridge's core (rehab_robot: command envelope, drive setpoint, 50 Hz end-effector velocity) and
// the coordinator's session (rehab_session). No DDS, no threads, no clock: a run is repeatable bit
// for bit from the plant's seed.
//
// Cadence, as in the deployed system:
// - plant physics and EMG at 1 ms (1 kHz EMG), each frame filtered and fed to the trigger detector;
//   a trigger reaches the session before its next update, stamped with its own time (the start of
//   its first active window), as the feature service publishes it;
// - the robot bridge recomputes its drive setpoint every 10 ms (its 100 Hz loop) and on every
// command;
// - every 20 ms (50 Hz): end-effector position → differentiated → 10-sample moving average, then
//   Session::update, then the demands become commands through the coordinator node's own mapping
//   (rehab/session/commands.hpp: targets, speed and resistance fractions, arm window, stimulation
//   channel n → plant channel n-1);
// - trigger threshold = mean + k·SD (k from the session's emg_trigger.k_sd) of the rectified
// filtered
//   EMG of a rest segment (after a settling time) recorded with the robot holding the limb at the
//   start, before any session; blanking starts at every repetition-start event when enabled;
//   the session's EMG threshold scale is forwarded to the detector as the feature service does.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "rehab/dsp/sos_filter.hpp"
#include "rehab/dsp/trigger.hpp"
#include "rehab/plant/plant.hpp"
#include "rehab/robot/robot_bridge.hpp"
#include "rehab/session/commands.hpp"
#include "rehab/session/session.hpp"

namespace rehab::validation {

struct TriggerCalibration {
  double settle_s = 0.5;  // filter start-up transient skipped before the rest segment
  double rest_s = 3.0;    // rest segment for mean + k·SD
  double rearm_ms = 500.0;
  int channel = 0;  // the agonist's electrode
};

struct RigConfig {
  plant::PlantConfig plant;
  robot::RobotBridgeConfig robot;
  double robot_max_speed = 0.0;   // coordinator: path m/s (joint rad/s) at speed_fraction 1
  double arm_window_s = 0.2;      // coordinator: arm_window_ms (deploy/coordinator/main.json)
  dsp::FilterChainConfig filter;  // fs_hz and channels must match plant.emg
  TriggerCalibration trigger;
  bool blanking = true;         // detector blanking of emg_trigger.blanking_s at repetition starts
  bool feed_true_pain = false;  // the plant's true pain as the session's pain estimate (50 Hz)
};

// Band-pass 20–450 Hz order 4 + 50 Hz notch at the plant's EMG rate and channel count.
dsp::FilterChainConfig default_filter(const plant::PlantConfig& plant);

class VirtualRig {
 public:
  static constexpr double kTickS = 0.02;  // 50 Hz: velocity, session, commands
  using Hook = std::function<void(VirtualRig&, session::Session&)>;

  // Throws std::invalid_argument for an inconsistent configuration (rate, channels, speed).
  explicit VirtualRig(RigConfig config);

  // Rest segment with the robot holding; computes the trigger threshold from `k_sd`.
  // Must run before the first session; returns the threshold in µV.
  double calibrate_trigger(double k_sd);
  // A new session (the previous one is discarded), started at the current time by a therapist
  // start command. The plant, filters, detector and robot bridge keep their state.
  session::Session& start_session(const session::SessionConfig& config);
  // 50 Hz ticks until the session is finished / stopped / latched, or `max_s` have passed.
  // `hook` (may be empty) runs after every update with that update's events still available.
  // Returns false on the time limit.
  bool run_session(double max_s, const Hook& hook);
  // Ticks for `duration_s` whatever the phase (e.g. relax stimulation after the end).
  void run_for(double duration_s, const Hook& hook);

  double time_s() const { return static_cast<double>(tick_) * kTickS; }
  double threshold_uv() const { return detector_ ? detector_->threshold() : 0.0; }
  plant::Plant& plant() { return plant_; }
  const plant::Plant& plant() const { return plant_; }
  session::Session& session() { return *session_; }
  bool has_session() const { return session_ != nullptr; }
  std::uint64_t triggers_detected() const { return triggers_detected_; }
  std::uint32_t robot_rejected() const { return bridge_.rejected(); }
  double velocity_m_s() const { return velocity_.value(); }
  const RigConfig& config() const { return cfg_; }

 private:
  void tick(const Hook& hook);
  void advance_plant(double duration_s);  // 1 ms steps: EMG, triggers, bridge at 10 ms
  void apply_demands(double t_s);
  robot::DeviceReading read_device() const;
  void apply_setpoint(const robot::DriveSetpoint& sp);

  // parameters
  RigConfig cfg_;
  int samples_per_ms_ = 1;
  // parts
  plant::Plant plant_;
  dsp::FilterChain filter_;
  dsp::RestStatistics rest_;
  std::unique_ptr<dsp::TriggerDetector> detector_;
  robot::RobotBridgeCore bridge_;
  robot::EndEffectorVelocity velocity_;
  std::unique_ptr<session::Session> session_;
  // state
  std::uint64_t tick_ = 0;
  std::uint64_t ms_ = 0;               // plant steps done
  std::uint64_t emg_index_ = 0;        // EMG frames filtered so far
  std::uint64_t detector_origin_ = 0;  // stream index of the detector's sample 0
  std::uint64_t triggers_detected_ = 0;
  double threshold_scale_ = 1.0;
  double blanking_ms_ = 0.0;
  std::uint64_t command_sequence_ = 0;
  std::vector<double> pending_triggers_;  // trigger times found since the last update
  // buffers (reserved once: no allocation per sample)
  std::vector<float> emg_raw_;
  std::vector<double> emg_frame_;
  msg::RobotCommand command_;
  msg::StimulationCommand stim_command_;
  session::ArmWindow arm_window_;
  plant::DriveCommand drive_;
  std::vector<plant::StimChannelOutput> stim_;
};

}  // namespace rehab::validation
