#include "rehab/validation/rig.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "rehab/session/commands.hpp"

namespace rehab::validation {
namespace {

constexpr double kPlantStepS = 1e-3;
constexpr int kBridgeEveryMs = 10;  // the robot bridge's 100 Hz loop

plant::DriveMode to_drive_mode(msg::RobotMode m) {
  switch (m) {
    case msg::ROBOT_RESIST:
      return plant::DriveMode::kResist;
    case msg::ROBOT_ASSIST:
      return plant::DriveMode::kAssist;
    case msg::ROBOT_RETURN_TO_START:
      return plant::DriveMode::kReturnToStart;
    case msg::ROBOT_SAFE:
      return plant::DriveMode::kSafe;
    case msg::ROBOT_HOLD:
      break;
  }
  return plant::DriveMode::kHold;
}

}  // namespace

dsp::FilterChainConfig default_filter(const plant::PlantConfig& plant) {
  dsp::FilterChainConfig f;
  f.fs_hz = plant.emg.sample_rate_hz;
  f.channels = plant.emg.channels;
  f.band_enabled = true;
  f.band = dsp::BandType::kBandpass;
  f.band_order = 4;
  f.band_low_hz = 20.0;
  f.band_high_hz = std::min(450.0, 0.45 * plant.emg.sample_rate_hz);
  f.mains = dsp::MainsFilter::kNotch;
  f.notch_hz = plant.emg.mains_hz;
  return f;
}

VirtualRig::VirtualRig(RigConfig config)
    : cfg_(std::move(config)),
      plant_(cfg_.plant),
      filter_(cfg_.filter),
      bridge_(cfg_.robot),
      arm_window_(cfg_.arm_window_s) {
  const double fs = cfg_.plant.emg.sample_rate_hz;
  if (cfg_.filter.fs_hz != fs) {
    throw std::invalid_argument("rig: filter.fs_hz " + std::to_string(cfg_.filter.fs_hz) +
                                " differs from the plant's EMG rate " + std::to_string(fs));
  }
  if (cfg_.filter.channels != cfg_.plant.emg.channels) {
    throw std::invalid_argument("rig: filter.channels differs from the plant's EMG channels");
  }
  const double per_ms = fs * kPlantStepS;
  if (per_ms < 1.0 || std::fabs(per_ms - std::round(per_ms)) > 1e-9) {
    throw std::invalid_argument("rig: the EMG rate must be a whole number of samples per ms, got " +
                                std::to_string(fs) + " Hz");
  }
  samples_per_ms_ = static_cast<int>(std::lround(per_ms));
  if (!(cfg_.robot_max_speed > 0.0))
    throw std::invalid_argument("rig: robot_max_speed must be > 0");
  if (cfg_.robot.joints.size() != cfg_.plant.joints.size()) {
    throw std::invalid_argument("rig: the robot bridge and the plant have different joint counts");
  }
  if (cfg_.trigger.channel < 0 || cfg_.trigger.channel >= cfg_.plant.emg.channels) {
    throw std::invalid_argument("rig: trigger.channel outside the EMG channels");
  }
  const auto nch = static_cast<std::size_t>(cfg_.plant.emg.channels);
  emg_raw_.reserve(nch * static_cast<std::size_t>(samples_per_ms_) * 2);
  emg_frame_.resize(nch * static_cast<std::size_t>(samples_per_ms_) * 2);
  pending_triggers_.reserve(64);
  stim_.resize(session::kStimChannelCount);
}

double VirtualRig::calibrate_trigger(double k_sd) {
  if (session_ || detector_)
    throw std::logic_error("rig: calibrate_trigger runs once, before any session");
  const double total = cfg_.trigger.settle_s + cfg_.trigger.rest_s;
  const auto ticks = static_cast<std::uint64_t>(std::ceil(total / kTickS - 1e-9));
  for (std::uint64_t i = 0; i < ticks; ++i) tick(Hook{});
  dsp::TriggerConfig tc;
  tc.fs_hz = cfg_.plant.emg.sample_rate_hz;
  tc.threshold = std::max(rest_.threshold(k_sd), 1e-9);
  tc.rearm_ms = cfg_.trigger.rearm_ms;
  tc.channels = cfg_.plant.emg.channels;
  tc.channel = cfg_.trigger.channel;
  tc.threshold_scale = threshold_scale_;
  detector_ = std::make_unique<dsp::TriggerDetector>(tc);
  detector_origin_ = emg_index_;
  return detector_->threshold();
}

session::Session& VirtualRig::start_session(const session::SessionConfig& config) {
  session_ = std::make_unique<session::Session>(config);
  const bool aan_like = config.protocol != session::Protocol::kOscs;
  blanking_ms_ = aan_like ? config.emg_trigger.blanking_s * 1000.0 : 0.0;
  pending_triggers_.clear();
  const auto result = session_->command(time_s(), session::Command::start());
  if (result.accepted) arm_window_.on_accepted(session::CommandKind::kStart, time_s());
  if (!result.accepted) throw std::runtime_error("rig: session refused start: " + result.reason);
  return *session_;
}

bool VirtualRig::run_session(double max_s, const Hook& hook) {
  if (!session_) throw std::logic_error("rig: run_session without a session");
  const std::uint64_t end = tick_ + static_cast<std::uint64_t>(std::llround(max_s / kTickS));
  while (tick_ < end) {
    tick(hook);
    const auto phase = session_->outputs().phase;
    if (phase == session::Phase::kFinished || phase == session::Phase::kStopped ||
        phase == session::Phase::kEstopped || phase == session::Phase::kFaulted) {
      return true;
    }
  }
  return false;
}

void VirtualRig::run_for(double duration_s, const Hook& hook) {
  const std::uint64_t end = tick_ + static_cast<std::uint64_t>(std::llround(duration_s / kTickS));
  while (tick_ < end) tick(hook);
}

robot::DeviceReading VirtualRig::read_device() const {
  robot::DeviceReading r;
  for (const auto& j : plant_.joints()) {
    r.position.push_back(j.position);
    r.velocity.push_back(j.velocity);
    r.motor_current_a.push_back(j.motor_current_a);
  }
  return r;
}

void VirtualRig::apply_setpoint(const robot::DriveSetpoint& sp) {
  drive_.mode = to_drive_mode(sp.mode);
  drive_.target = sp.target;
  drive_.max_speed = sp.max_speed;
  drive_.resistance = sp.resistance;
  plant_.set_drive(drive_);
}

void VirtualRig::tick(const Hook& hook) {
  const double t = time_s();
  const robot::DeviceReading reading = read_device();
  const double ee = reading.position[0] * cfg_.robot.path_scale;
  const double v = velocity_.push(ee, kTickS);
  if (session_) {
    for (const double trigger_t : pending_triggers_) session_->emg_trigger(trigger_t);
    pending_triggers_.clear();
    session::SessionInputs in;
    in.t_s = t;
    in.position_m = ee;
    in.velocity_m_s = v;
    for (std::size_t j = 0; j < reading.position.size() && j < session::kJointCount; ++j) {
      in.joint_angle_rad[j] = reading.position[j];
    }
    in.robot_at_start = bridge_.at_start(reading);
    in.robot_holding = bridge_.mode() == msg::ROBOT_HOLD || bridge_.mode() == msg::ROBOT_SAFE;
    if (cfg_.feed_true_pain) {
      in.pain.present = true;
      in.pain.level = plant_.true_pain();
      in.pain.t_s = t;
    }
    session_->update(in);
    for (const auto& e : session_->events()) {
      // The feature service blanks from the repetition-start event on (the limb may drop now).
      if (e.kind == session::EventKind::kRepetitionStarted && cfg_.blanking && detector_ &&
          blanking_ms_ > 0.0) {
        detector_->start_blanking(emg_index_ - detector_origin_, blanking_ms_);
      }
    }
    if (hook) hook(*this, *session_);
    session_->clear_events();
    const double scale = session_->outputs().emg_threshold_scale;
    if (scale != threshold_scale_ && scale > 0.0) {
      threshold_scale_ = scale;
      if (detector_) detector_->set_threshold_scale(scale);
    }
    apply_demands(t);
  } else {
    pending_triggers_.clear();
    apply_setpoint(bridge_.update(t, reading));
  }
  advance_plant(kTickS);
  ++tick_;
}

void VirtualRig::apply_demands(double t_s) {
  const auto& out = session_->outputs();
  const auto& sc = session_->config();
  // The coordinator node's mapping (commands.hpp), with its arm window: what is validated here is
  // what the running node commands.
  const session::CommandMapping mapping{sc.uses_path, sc.uses_joints, cfg_.robot_max_speed,
                                        cfg_.robot.path_scale, cfg_.robot.joints.size()};
  const auto reading = read_device();
  std::array<double, session::kJointCount> measured{};
  for (std::size_t j = 0; j < measured.size() && j < reading.position.size(); ++j) {
    measured[j] = reading.position[j];
  }
  command_.sequence_number(++command_sequence_);
  session::fill_robot_command(out, mapping, measured, arm_window_.arm(t_s), command_);
  std::string why;
  bridge_.on_command(command_, t_s, why);
  apply_setpoint(bridge_.update(t_s, read_device()));

  session::fill_stim_command(out, arm_window_.arm(t_s), stim_command_);
  for (auto& o : stim_) o = plant::StimChannelOutput{};
  for (const auto& ch : stim_command_.channels()) {
    if (ch.channel() >= stim_.size()) continue;
    auto& o = stim_[ch.channel()];
    o.amplitude_ma = ch.amplitude();
    o.frequency_hz = ch.frequency_hz();
    o.pulse_width_us = ch.pulse_width_us();
  }
  plant_.set_stimulation(stim_);
}

void VirtualRig::advance_plant(double duration_s) {
  const auto steps = static_cast<int>(std::lround(duration_s / kPlantStepS));
  const auto nch = static_cast<std::size_t>(cfg_.plant.emg.channels);
  const double fs = cfg_.plant.emg.sample_rate_hz;
  const auto settle = static_cast<std::uint64_t>(std::llround(cfg_.trigger.settle_s * fs));
  const auto rest_end = settle + static_cast<std::uint64_t>(std::llround(cfg_.trigger.rest_s * fs));
  const auto ch = static_cast<std::size_t>(cfg_.trigger.channel);
  for (int s = 0; s < steps; ++s) {
    emg_raw_.clear();
    plant_.advance(kPlantStepS, emg_raw_);
    const std::size_t frames = std::min(emg_raw_.size() / nch, emg_frame_.size() / nch);
    for (std::size_t i = 0; i < frames * nch; ++i) emg_frame_[i] = emg_raw_[i];
    filter_.process(emg_frame_.data(), emg_frame_.data(), frames);
    if (!detector_) {
      for (std::size_t i = 0; i < frames; ++i) {
        const std::uint64_t idx = emg_index_ + i;
        if (idx >= settle && idx < rest_end) rest_.add(std::fabs(emg_frame_[i * nch + ch]));
      }
    } else {
      const std::uint64_t origin = detector_origin_;
      detector_->push(emg_frame_.data(), frames, [&](const dsp::TriggerEvent& e) {
        ++triggers_detected_;
        pending_triggers_.push_back(static_cast<double>(origin + e.start_sample) / fs);
      });
    }
    emg_index_ += frames;
    ++ms_;
    if (ms_ % kBridgeEveryMs == 0) {
      const double now = static_cast<double>(ms_) * kPlantStepS;
      apply_setpoint(bridge_.update(now, read_device()));
    }
  }
}

}  // namespace rehab::validation
