#include "rehab/plant/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rehab::plant {
namespace {

constexpr double kStep = 1e-3;            // physics integration step, s
constexpr double kActivationTau = 0.05;   // muscle activation time constant, s
constexpr double kFesTau = 0.08;          // FES force build-up, s
constexpr double kHoldStiffness = 4000;   // drive position loop, N/m
constexpr double kHoldDamping = 150;      // N·s/m
constexpr double kStopStiffness = 20000;  // mechanical end stops
constexpr double kStopDamping = 300;
constexpr double kArtefactTau = 1.5e-3;  // stimulation artefact decay, s

double clamp01(double v) { return std::clamp(v, 0.0, 1.0); }

}  // namespace

const std::vector<std::string>& behaviour_names() {
  static const std::vector<std::string> names{"voluntary", "trigger_then_relax", "relaxed", "weak"};
  return names;
}

Behaviour behaviour_from_string(const std::string& s) {
  if (s == "voluntary") return Behaviour::kVoluntary;
  if (s == "trigger_then_relax") return Behaviour::kTriggerThenRelax;
  if (s == "relaxed") return Behaviour::kRelaxed;
  if (s == "weak") return Behaviour::kWeak;
  throw std::invalid_argument("unknown behaviour '" + s + "'");
}

const char* to_string(Behaviour b) {
  switch (b) {
    case Behaviour::kVoluntary:
      return "voluntary";
    case Behaviour::kTriggerThenRelax:
      return "trigger_then_relax";
    case Behaviour::kRelaxed:
      return "relaxed";
    case Behaviour::kWeak:
      return "weak";
  }
  return "?";
}

std::vector<JointModel> device_preset(const std::string& name) {
  if (name == "lower_limb_end_effector") {
    JointModel j;
    j.name = "knee_extension_path";
    j.linear = true;
    j.min_position = -0.03;  // the limb can sag below the start of the path
    j.max_position = 0.30;
    return {j};
  }
  if (name == "upper_limb_exoskeleton") {
    JointModel elbow;
    elbow.name = "elbow_flexion";
    elbow.linear = false;
    elbow.min_position = 0.0;
    elbow.max_position = 130.0 * M_PI / 180.0;
    elbow.mass = 0.08;
    elbow.passive_damping = 1.5;
    elbow.limb_weight = 2.0;
    elbow.max_force = 65.0;
    elbow.motor_constant = 6.5;
    elbow.path_scale = 0.3;  // hand ~0.3 m from the elbow
    JointModel forearm;
    forearm.name = "forearm_pronation";
    forearm.linear = false;
    forearm.min_position = -M_PI / 2;
    forearm.max_position = M_PI / 2;
    forearm.mass = 0.01;
    forearm.passive_damping = 0.2;
    forearm.limb_weight = 0.0;
    forearm.max_force = 8.0;
    forearm.motor_constant = 1.6;
    forearm.path_scale = 0.03;
    return {elbow, forearm};
  }
  throw std::invalid_argument("unknown device preset '" + name + "'");
}

PlantConfig load_plant_config(config::JsonObject root) {
  PlantConfig c;
  c.seed = static_cast<std::uint64_t>(root.integer("seed", 0, std::int64_t(1) << 53));
  const auto device = root.choice("device", {"lower_limb_end_effector", "upper_limb_exoskeleton"});
  c.joints = device_preset(device);
  auto emg = root.object("emg");
  c.emg.sample_rate_hz = emg.number("sample_rate_hz", 200, 10000);
  c.emg.channels = static_cast<int>(emg.integer("channels", 1, 8));
  c.emg.adc_limit_uv = emg.number("adc_limit_uv", 100, 1e6);
  c.emg.mains_hz = emg.number("mains_hz", 50, 60);
  if (c.emg.mains_hz != 50 && c.emg.mains_hz != 60) emg.fail("mains_hz", "must be 50 or 60");
  c.emg.chunk_samples = static_cast<int>(emg.integer("chunk_samples", 1, 10000));
  emg.finish();
  auto p = root.object("patient");
  auto& pp = c.patient;
  pp.strength = p.number("strength", 0, 1000);
  pp.emg_amplitude_uv = p.number("emg_amplitude_uv", 0, 1e5);
  pp.rest_noise_uv = p.number("rest_noise_uv", 0, 1e4);
  pp.reaction_time_s = p.number("reaction_time_s", 0, 10);
  pp.voluntary_effort = p.number("voluntary_effort", 0, 1);
  pp.small_contraction = p.number("small_contraction", 0, 1);
  pp.small_contraction_s = p.number("small_contraction_s", 0, 10);
  pp.weak_effort = p.number("weak_effort", 0, 1);
  pp.weak_effort_s = p.number("weak_effort_s", 0, 30);
  pp.fes_force_per_ma = p.number("fes_force_per_ma", 0, 100);
  // Optional: absent means the linear response from 0 mA and no tolerance (the model before).
  pp.fes_motor_threshold_ma = p.optional_number("fes_motor_threshold_ma", 0, 200).value_or(0.0);
  pp.fes_tolerance_ma = p.optional_number("fes_tolerance_ma", 0, 200).value_or(0.0);
  pp.weak_fes_response = p.number("weak_fes_response", 0, 1);
  pp.goal_position = p.number("goal_position", -10, 10);
  pp.comfortable_limit = p.number("comfortable_limit", -10, 10);
  pp.pain_span = p.number("pain_span", 1e-6, 10);
  pp.drop_reflex_gain = p.number("drop_reflex_gain", 0, 1000);
  // Optional: absent means no trial-to-trial variability (the model before the key existed).
  pp.drop_reflex_variability = p.optional_number("drop_reflex_variability", 0, 3).value_or(0.0);
  pp.fes_artefact_uv_per_ma = p.number("fes_artefact_uv_per_ma", 0, 1e4);
  pp.mains_uv = p.number("mains_uv", 0, 1e4);
  p.finish();
  const auto& j0 = c.joints.front();
  if (pp.goal_position < j0.min_position || pp.goal_position > j0.max_position) {
    root.fail("patient.goal_position", "outside the device's range of joint 0");
  }
  for (const auto& s : root.strings("script", 1, 1000)) {
    try {
      c.script.push_back(behaviour_from_string(s));
    } catch (const std::invalid_argument&) {
      std::string allowed;
      for (const auto& n : behaviour_names()) allowed += (allowed.empty() ? "" : ", ") + n;
      root.fail("script", "unknown behaviour '" + s + "'; allowed: " + allowed);
    }
  }
  c.gravity_comp_ramp_s = root.number("gravity_comp_ramp_s", 0, 5);
  // Optional: absent means at every update of the simulator (200 Hz for 1 kHz EMG in chunks of 5).
  // Every 10 ms would do for the robot bridge's 100 Hz reads, but halves the margin of its 100 ms
  // encoder timeout on a loaded host (a 2-bed load run faulted on "no encoder data for 102 ms").
  const double update_rate_hz = c.emg.sample_rate_hz / c.emg.chunk_samples;
  // At least 50 Hz: the robot bridge faults a drive whose encoders are quiet for 100 ms.
  c.encoder_rate_hz = root.optional_number("encoder_rate_hz", 50, 10000).value_or(update_rate_hz);
  if (c.encoder_rate_hz > update_rate_hz * (1 + 1e-9)) {
    root.fail("encoder_rate_hz",
              "above the simulator's update rate, emg.sample_rate_hz / emg.chunk_samples = " +
                  std::to_string(update_rate_hz) + " Hz");
  }
  root.finish();
  return c;
}

Plant::Plant(PlantConfig config) : cfg_(std::move(config)), rng_(cfg_.seed) {
  if (cfg_.joints.empty()) throw std::invalid_argument("plant needs at least one joint");
  if (cfg_.script.empty()) cfg_.script.push_back(Behaviour::kRelaxed);
  const std::size_t n = cfg_.joints.size();
  pos_.assign(n, 0.0);
  vel_.assign(n, 0.0);
  force_robot_.assign(n, 0.0);
  hold_pos_.assign(n, 0.0);
  ref_pos_.assign(n, 0.0);
  drive_.target.assign(n, 0.0);
  artefact_.assign(static_cast<std::size_t>(cfg_.emg.channels), 0.0);
  behaviour_ = cfg_.script.front();
}

void Plant::set_drive(const DriveCommand& command) {
  const bool was_position_mode = drive_.mode != DriveMode::kResist;
  if (command.mode == DriveMode::kResist && drive_.mode != DriveMode::kResist && calibrating_) {
    resist_since_ = was_position_mode ? t_ : -1;  // an FES attempt, not a repetition
  } else if (command.mode == DriveMode::kResist && drive_.mode != DriveMode::kResist) {
    // A repetition begins when the drive hands the limb to the patient.
    ++repetition_;
    rep_start_ = t_;
    behaviour_ = cfg_.script[static_cast<std::size_t>(repetition_ - 1) % cfg_.script.size()];
    goal_reached_ = false;
    resist_since_ = was_position_mode ? t_ : -1;
    // Drawn only when asked for, so configs without variability keep their random sequence.
    const double sigma = cfg_.patient.drop_reflex_variability;
    reflex_scale_ = sigma > 0 ? std::exp(sigma * gauss_(rng_) - 0.5 * sigma * sigma) : 1.0;
  }
  if (command.mode != drive_.mode &&
      (command.mode == DriveMode::kHold || command.mode == DriveMode::kSafe)) {
    hold_pos_ = pos_;
  }
  if (command.mode != drive_.mode &&
      (command.mode == DriveMode::kAssist || command.mode == DriveMode::kReturnToStart)) {
    ref_pos_ = pos_;
  }
  drive_ = command;
  drive_.target.resize(cfg_.joints.size(), 0.0);
}

void Plant::set_stimulation(const std::vector<StimChannelOutput>& channels) {
  stim_ = channels;
  next_pulse_.resize(stim_.size(), t_);
}

void Plant::set_drive_link_lost(bool lost) {
  if (lost && !link_lost_) hold_pos_ = pos_;  // the drive holds where the limb is
  link_lost_ = lost;
}

std::vector<JointReading> Plant::joints() const {
  std::vector<JointReading> out(cfg_.joints.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i].position = pos_[i];
    out[i].velocity = vel_[i];
    out[i].motor_current_a = force_robot_[i] / cfg_.joints[i].motor_constant;
  }
  return out;
}

double Plant::behaviour_drive(double t_in_rep) const {
  const auto& p = cfg_.patient;
  const double t = t_in_rep - p.reaction_time_s;
  if (calibrating_) return 0.0;  // told to relax
  if (t < 0 || (drive_.mode != DriveMode::kResist && drive_.mode != DriveMode::kAssist)) return 0.0;
  switch (behaviour_) {
    case Behaviour::kVoluntary:
      return goal_reached_ ? 0.0 : p.voluntary_effort;
    case Behaviour::kTriggerThenRelax:
      return t < p.small_contraction_s ? p.small_contraction : 0.0;
    case Behaviour::kRelaxed:
      return 0.0;
    case Behaviour::kWeak:
      return t < p.weak_effort_s ? p.weak_effort : 0.0;
  }
  return 0.0;
}

void Plant::physics_step(double h) {
  const auto& p = cfg_.patient;
  const double t_in_rep = t_ - rep_start_;
  const auto& j0 = cfg_.joints.front();

  // Muscle activations: voluntary (scripted), stretch reflex when the limb falls, FES.
  const double falling = std::max(0.0, -vel_[0] - 0.01);
  const double reflex_target = clamp01(p.drop_reflex_gain * reflex_scale_ * falling);
  act_reflex_ += (reflex_target - act_reflex_) * h / 0.02;
  act_vol_ += (behaviour_drive(t_in_rep) - act_vol_) * h / kActivationTau;
  double fes_drive = 0;
  double over_tolerance = 0;  // the largest amplitude above the patient's tolerance, mA
  for (std::size_t c = 0; c < stim_.size(); ++c) {
    const auto& s = stim_[c];
    if (s.amplitude_ma <= 0 || s.frequency_hz <= 0) continue;
    if (p.fes_tolerance_ma > 0)
      over_tolerance = std::max(over_tolerance, s.amplitude_ma - p.fes_tolerance_ma);
    if (c % 2 != 0) continue;  // odd channels: the antagonist, no force along the path
    // Force grows with the charge per pulse above the motor threshold and fuses above ~20 Hz.
    const double recruited = std::max(0.0, s.amplitude_ma - p.fes_motor_threshold_ma);
    fes_drive += recruited * (s.pulse_width_us / 300.0) * std::min(1.0, s.frequency_hz / 30.0);
  }
  const double fes_response =
      behaviour_ == Behaviour::kWeak && !calibrating_ ? p.weak_fes_response : 1.0;
  const double fes_force_target = p.fes_force_per_ma * fes_drive * fes_response;
  act_fes_ += (fes_force_target - act_fes_) * h / kFesTau;
  // Guarding: pain brings co-contraction of the antagonist.
  act_antagonist_ = clamp01(0.1 * act_vol_ + 0.04 * pain_);

  for (std::size_t i = 0; i < cfg_.joints.size(); ++i) {
    const auto& j = cfg_.joints[i];
    double f_patient = 0;
    if (i == 0)
      f_patient = p.strength * (act_vol_ + act_reflex_ - 0.5 * act_antagonist_) + act_fes_;
    const double gravity = -j.limb_weight;
    // The drive's own controller.
    double f_robot = 0;
    const double gravity_comp = j.limb_weight;
    // A drive whose host link is quiet holds on its own; the command it had is kept.
    const DriveMode mode = link_lost_ ? DriveMode::kHold : drive_.mode;
    switch (mode) {
      case DriveMode::kHold:
      case DriveMode::kSafe:
        f_robot = kHoldStiffness * (hold_pos_[i] - pos_[i]) - kHoldDamping * vel_[i] + gravity_comp;
        break;
      case DriveMode::kResist: {
        double ramp = 1.0;
        if (resist_since_ >= 0 && cfg_.gravity_comp_ramp_s > 0) {
          ramp = std::min(1.0, (t_ - resist_since_) / cfg_.gravity_comp_ramp_s);
        }
        f_robot = gravity_comp * ramp - drive_.resistance * vel_[i];
        break;
      }
      case DriveMode::kAssist:
      case DriveMode::kReturnToStart: {
        const double target = drive_.mode == DriveMode::kReturnToStart ? 0.0 : drive_.target[i];
        const double step = drive_.max_speed * h;
        const double ref_vel = std::abs(target - ref_pos_[i]) > step
                                   ? std::copysign(drive_.max_speed, target - ref_pos_[i])
                                   : 0.0;
        ref_pos_[i] = std::abs(target - ref_pos_[i]) > step ? ref_pos_[i] + ref_vel * h : target;
        f_robot = kHoldStiffness * (ref_pos_[i] - pos_[i]) + kHoldDamping * (ref_vel - vel_[i]) +
                  gravity_comp;
        break;
      }
    }
    const double scale = j.linear ? 1.0 : 0.01;  // rotary joints: N·m-sized gains
    if (mode != DriveMode::kResist) f_robot = gravity_comp + (f_robot - gravity_comp) * scale;
    f_robot = std::clamp(f_robot, -j.max_force, j.max_force);
    force_robot_[i] = f_robot;
    double f_stop = 0;
    if (pos_[i] < j.min_position)
      f_stop = kStopStiffness * scale * (j.min_position - pos_[i]) - kStopDamping * scale * vel_[i];
    if (pos_[i] > j.max_position)
      f_stop = kStopStiffness * scale * (j.max_position - pos_[i]) - kStopDamping * scale * vel_[i];
    const double f_total = f_patient + gravity + f_robot + f_stop - j.passive_damping * vel_[i];
    // Semi-implicit Euler with the damping treated implicitly for stability at 1 ms.
    vel_[i] = (vel_[i] + h * (f_total + j.passive_damping * vel_[i]) / j.mass) /
              (1.0 + h * j.passive_damping / j.mass);
    pos_[i] += h * vel_[i];
  }
  // The patient stops pushing within 5 mm (or 0.02 rad) of the goal.
  if (pos_[0] >= p.goal_position - (j0.linear ? 0.005 : 0.02)) goal_reached_ = true;
  // Pain: past the comfortable limit, and from forcing against a tense muscle.
  const double over = std::max(0.0, pos_[0] - p.comfortable_limit) / p.pain_span;
  const double forcing =
      std::max(0.0, std::abs(force_robot_[0] - j0.limb_weight) - 0.3 * j0.max_force) /
      (0.7 * j0.max_force);
  double target_pain = std::min(10.0, 10.0 * over + 4.0 * forcing);
  if (over_tolerance > 0) {
    target_pain =
        std::max(target_pain, std::min(10.0, 7.0 + 6.0 * over_tolerance / p.fes_tolerance_ma));
  }
  pain_ += (target_pain - pain_) * h / 0.3;
  t_ += h;
}

void Plant::emg_sample() {
  const auto& p = cfg_.patient;
  const double ts = emg_clock_;
  const int nch = cfg_.emg.channels;
  // Stimulation pulses put a decaying artefact on every electrode (strongest on the stimulated
  // muscle's own channel).
  for (std::size_t c = 0; c < stim_.size(); ++c) {
    const auto& s = stim_[c];
    if (s.amplitude_ma <= 0 || s.frequency_hz <= 0) continue;
    if (ts >= next_pulse_[c]) {
      // Keep the pulse train's own phase: restarting the period from the sample time would round
      // every period up to whole samples (30 Hz at 1 kHz would pulse every 34 ms, 29.4 Hz).
      const double period = 1.0 / s.frequency_hz;
      next_pulse_[c] += period;
      if (next_pulse_[c] <= ts) next_pulse_[c] = ts + period;  // switched on or fell behind
      for (int k = 0; k < nch; ++k) {
        const double coupling = (static_cast<int>(c % 2) == k) ? 1.0 : 0.3;
        artefact_[static_cast<std::size_t>(k)] +=
            coupling * p.fes_artefact_uv_per_ma * s.amplitude_ma;
      }
    }
  }
  const double decay = std::exp(-1.0 / (cfg_.emg.sample_rate_hz * kArtefactTau));
  const double mains = p.mains_uv * std::sin(2 * M_PI * cfg_.emg.mains_hz * ts);
  for (int k = 0; k < nch; ++k) {
    double activation = 0;
    if (k == 0)
      activation =
          act_vol_ + act_reflex_ + 0.3 * std::min(1.0, act_fes_ / std::max(1e-9, p.strength));
    if (k == 1) activation = act_antagonist_;
    // Muscle EMG: noise whose amplitude follows activation, low-passed (~150 Hz corner at 1 kHz)
    // and rescaled so its RMS matches the profile.
    const double white = gauss_(rng_);
    const double alpha = std::min(1.0, 2 * M_PI * 150.0 / cfg_.emg.sample_rate_hz);
    shaped_noise_[k] += alpha * (white - shaped_noise_[k]);
    const double shaped = shaped_noise_[k] * std::sqrt((2.0 - alpha) / alpha);
    const double muscle = p.emg_amplitude_uv * activation * shaped;
    const double noise = p.rest_noise_uv * gauss_(rng_);
    double v = muscle + noise + mains + artefact_[static_cast<std::size_t>(k)];
    artefact_[static_cast<std::size_t>(k)] *= decay;
    if (v >= cfg_.emg.adc_limit_uv || v <= -cfg_.emg.adc_limit_uv) {
      v = std::clamp(v, -cfg_.emg.adc_limit_uv, cfg_.emg.adc_limit_uv);
      ++clipped_;
    }
    emg_last_.push_back(static_cast<float>(v));
  }
  ++emg_index_;
  emg_clock_ += 1.0 / cfg_.emg.sample_rate_hz;
}

void Plant::advance(double dt_s, std::vector<float>& emg_out) {
  const double end = t_ + dt_s;
  emg_last_.clear();
  while (t_ < end - 1e-12) {
    const double h = std::min(kStep, end - t_);
    physics_step(h);
    while (emg_clock_ < t_ - 1e-12) emg_sample();
  }
  emg_out.insert(emg_out.end(), emg_last_.begin(), emg_last_.end());
}

}  // namespace rehab::plant
