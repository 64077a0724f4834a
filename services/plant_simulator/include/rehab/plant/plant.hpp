// The simulated patient and devices: one coupled, seeded model. The patient's effort produces both
// EMG and movement; FES produces muscle force and a stimulation artefact in the EMG; the robot's
// drive (hold, resist, assist, return, safe) acts on the same limb; pain rises when the joint is
// pushed past the patient's comfortable range. Pure: time is advanced by the caller, so the same
// model runs in the DDS simulator process (real time) and in harnesses (virtual time).
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"

namespace rehab::plant {

enum class DriveMode { kHold, kResist, kAssist, kReturnToStart, kSafe };

// What the patient does in one repetition (so that each AAN state can be provoked on purpose).
enum class Behaviour {
  kVoluntary,         // moves alone to the goal
  kTriggerThenRelax,  // small contraction (an EMG onset), then relaxes
  kRelaxed,           // stays relaxed
  kWeak,              // starts but cannot finish; responds weakly to FES
};
Behaviour behaviour_from_string(const std::string& s);  // throws std::invalid_argument
const char* to_string(Behaviour b);
const std::vector<std::string>& behaviour_names();

struct JointModel {
  std::string name;
  bool linear = true;       // linear path (m) or rotary (rad)
  double min_position = 0;  // mechanical stops
  double max_position = 0.25;
  double mass = 3.0;              // kg (or kg·m² for rotary)
  double passive_damping = 30.0;  // N·s/m (N·m·s/rad)
  double limb_weight = 20.0;      // N (N·m) pulling towards min_position
  double max_force = 200.0;       // drive's force (torque) limit
  double motor_constant = 20.0;   // true Kt, N/A (N·m/A); the bridge calibrates its own
  double path_scale = 1.0;        // end-effector metres per unit of position
};

struct PatientProfile {
  double strength = 40.0;           // N (N·m) at full voluntary activation of the agonist
  double emg_amplitude_uv = 600.0;  // EMG RMS at full activation
  double rest_noise_uv = 5.0;       // EMG RMS at rest (electrode + amplifier noise)
  double reaction_time_s = 0.6;     // from repetition start to the onset of effort
  double voluntary_effort = 0.30;   // activation used when moving voluntarily (0..1)
  double small_contraction = 0.06;  // activation of a "small contraction"
  double small_contraction_s = 0.4;
  double weak_effort = 0.12;  // activation of a weak attempt, before it fades
  double weak_effort_s = 1.5;
  double fes_force_per_ma = 0.25;  // N (N·m) per mA above the motor threshold, at 300 µs, 30 Hz
  // FES recruitment: below the motor threshold a channel produces no force (optional key, 0).
  double fes_motor_threshold_ma = 0.0;
  // The patient's tolerance: stimulation above it is painful (true pain >= 7, rising to 10 at
  // 1.5 x the tolerance). Optional key; 0 = not modelled.
  double fes_tolerance_ma = 0.0;
  double weak_fes_response = 0.3;   // fraction of FES force in a weak repetition
  double goal_position = 0.20;      // where the patient aims (m or rad)
  double comfortable_limit = 0.18;  // beyond this position pain rises
  double pain_span = 0.05;          // position past the limit at which pain reaches 10
  double drop_reflex_gain = 0.0;    // stretch-reflex activation per m/s of falling speed
  // Trial-to-trial variability of reflex excitability: at each repetition start the gain is scaled
  // by a log-normal factor of mean 1 and this log-SD (0: the same reflex every repetition).
  double drop_reflex_variability = 0.0;
  double fes_artefact_uv_per_ma = 40.0;
  double mains_uv = 3.0;  // mains interference amplitude
};

struct EmgSettings {
  double sample_rate_hz = 1000;
  int channels = 2;  // 0 = agonist, 1 = antagonist, further = quiet electrodes
  double adc_limit_uv = 5000;
  double mains_hz = 50;
  int chunk_samples = 5;  // samples per channel per published chunk (real-time node)
};

struct PlantConfig {
  std::uint64_t seed = 1;
  EmgSettings emg;
  std::vector<JointModel> joints;  // joint 0 is the exercised joint
  PatientProfile patient;
  std::vector<Behaviour> script;     // one per repetition, repeated cyclically
  double gravity_comp_ramp_s = 0.3;  // drive's gravity compensation ramp after a position mode
  double encoder_rate_hz = 200;      // the drive's sensor reports (encoders, currents) per second
};

// Loads a simulator config; errors name the file and key. Device presets: "lower_limb_end_effector"
// (one linear axis) and "upper_limb_exoskeleton" (elbow 0-130°, forearm ±90°).
PlantConfig load_plant_config(config::JsonObject root);
std::vector<JointModel> device_preset(const std::string& name);

struct DriveCommand {
  DriveMode mode = DriveMode::kHold;
  std::vector<double> target;  // per joint
  double max_speed = 0.1;      // of the position controller
  double resistance = 0;       // N·s/m (N·m·s/rad) viscous resistance in RESIST
};

struct StimChannelOutput {
  double amplitude_ma = 0;  // device unit; the plant treats 1 V as 1 mA of drive
  double frequency_hz = 0;
  double pulse_width_us = 0;
};

struct JointReading {
  double position = 0, velocity = 0, motor_current_a = 0;
};

class Plant {
 public:
  explicit Plant(PlantConfig config);

  void set_drive(const DriveCommand& command);
  // The drive's host link went quiet (or came back): the drive holds on its own meanwhile, and the
  // command it had is kept, so a short loss inside a repetition does not start a new one.
  void set_drive_link_lost(bool lost);
  // Channel c stimulates the agonist of joint 0 when c is even, the antagonist when odd.
  void set_stimulation(const std::vector<StimChannelOutput>& channels);
  // Replaces the patient profile from the next step on: a capability that changes during a
  // session (fatigue, recovery). The limb's state and the random sequence are kept.
  void set_patient(const PatientProfile& patient) { cfg_.patient = patient; }
  // The therapist's instruction during calibration: the patient relaxes and lets the stimulation
  // move the limb; the robot's resist phases of the FES attempts are not repetitions of the script.
  void set_calibrating(bool calibrating) { calibrating_ = calibrating; }
  bool calibrating() const { return calibrating_; }
  // Advances the model by dt (any length; integrated in 1 ms steps) and appends the EMG samples
  // of that time (interleaved, µV) to `emg_out`.
  void advance(double dt_s, std::vector<float>& emg_out);

  double time_s() const { return t_; }
  std::vector<JointReading> joints() const;
  double true_pain() const { return pain_; }
  double voluntary_activation() const { return act_vol_; }
  double fes_activation() const { return act_fes_; }
  std::uint64_t emg_samples() const { return emg_index_; }
  std::uint32_t clipped_samples() const { return clipped_; }
  int repetition() const { return repetition_; }  // counted from RESIST onsets, 1-based
  Behaviour behaviour() const { return behaviour_; }
  const PlantConfig& config() const { return cfg_; }
  DriveMode drive_mode() const { return drive_.mode; }

 private:
  void physics_step(double h);
  void emg_sample();
  double behaviour_drive(double t_in_rep) const;

  PlantConfig cfg_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> gauss_{0.0, 1.0};
  DriveCommand drive_;
  std::vector<StimChannelOutput> stim_;
  std::vector<double> pos_, vel_, force_robot_, hold_pos_, ref_pos_;
  double t_ = 0;
  double emg_clock_ = 0;  // time of the next EMG sample
  std::uint64_t emg_index_ = 0;
  std::uint32_t clipped_ = 0;
  double act_vol_ = 0, act_fes_ = 0, act_reflex_ = 0, act_antagonist_ = 0;
  double reflex_scale_ = 1.0;  // this repetition's reflex excitability (drop_reflex_variability)
  double pain_ = 0;
  bool calibrating_ = false;
  bool link_lost_ = false;
  double resist_since_ = -1;  // time RESIST began (gravity compensation ramp)
  double rep_start_ = 0;
  int repetition_ = 0;
  Behaviour behaviour_ = Behaviour::kRelaxed;
  bool goal_reached_ = false;
  std::vector<double> artefact_;    // per channel: decaying stimulation artefact
  std::vector<double> next_pulse_;  // per stim channel: time of the next pulse
  double shaped_noise_[8] = {0};    // per channel: low-pass state giving EMG its spectrum
  std::vector<float> emg_last_;     // samples produced by the current advance()
};

}  // namespace rehab::plant
