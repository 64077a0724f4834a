#include "exercise_models.hpp"

#include <cmath>
#include <stdexcept>

#include "rehab/session/session_config.hpp"

namespace rehab::validation::detail {

ExerciseModel exercise_model(Exercise e) {
  ExerciseModel m;
  if (e == Exercise::kKneeExtension) {
    // Foot plate path from ~90° knee flexion to full extension; the lower leg's weight at the
    // end effector; the robot's gravity compensation ramps in over 0.4 s after position control,
    // which lets the leg sag ~4–5 cm ([A] §4: "approximately 5 cm").
    m.name = "knee_extension";
    m.joint.name = "knee_extension_path";
    m.joint.linear = true;
    m.joint.min_position = -0.10;
    m.joint.max_position = 0.36;
    m.joint.mass = 4.0;
    m.joint.passive_damping = 30.0;
    m.joint.limb_weight = 40.0;
    m.joint.max_force = 300.0;
    m.joint.motor_constant = 20.0;
    m.joint.path_scale = 1.0;
    m.gravity_comp_ramp_s = 0.4;
    m.length_m = 0.30;
    m.eot_tolerance_m = 0.01;
    m.start_tolerance_m = 0.01;
    m.assist_speed_m_s = 0.05;
    m.return_speed_m_s = 0.15;
    m.max_resistance = 300.0;
    m.resistance_level = 0.5;
    m.robot_max_speed = 0.25;
    m.rest_s = 1.0;
    m.fes_amplitude_ma = 30.0;
  } else {
    // Foot plate at the toes, ankle from plantar- to dorsiflexion (~10 cm of travel); the foot's
    // weight is small, so the drop at the hand-over is ~2 cm and slower.
    m.name = "ankle_dorsiflexion";
    m.joint.name = "ankle_dorsiflexion_path";
    m.joint.linear = true;
    m.joint.min_position = -0.05;
    m.joint.max_position = 0.15;
    m.joint.mass = 1.5;
    m.joint.passive_damping = 15.0;
    m.joint.limb_weight = 10.0;
    m.joint.max_force = 150.0;
    m.joint.motor_constant = 10.0;
    m.joint.path_scale = 1.0;
    m.gravity_comp_ramp_s = 0.4;
    m.length_m = 0.10;
    m.eot_tolerance_m = 0.005;
    m.start_tolerance_m = 0.005;
    m.assist_speed_m_s = 0.03;
    m.return_speed_m_s = 0.10;
    m.max_resistance = 150.0;
    m.resistance_level = 0.5;
    m.robot_max_speed = 0.25;
    m.rest_s = 1.0;
    m.fes_amplitude_ma = 25.0;
  }
  return m;
}

session::SessionConfig aan_session_config(const ExerciseModel& m, const AanSessionSettings& s,
                                          const std::string& origin) {
  const double level = s.resistance_level >= 0.0 ? s.resistance_level : m.resistance_level;
  const nlohmann::json j = {
      {"name", origin},
      {"protocol", "aan"},
      {"repetitions", s.repetitions},
      {"exercise",
       {{"name", m.name},
        {"path",
         {{"length_m", m.length_m},
          {"eot_tolerance_m", m.eot_tolerance_m},
          {"start_tolerance_m", m.start_tolerance_m},
          {"assist_speed_m_s", m.assist_speed_m_s},
          {"return_speed_m_s", m.return_speed_m_s}}}}},
      {"aan",
       {{"velocity_threshold_mm_s", s.velocity_threshold_mm_s},
        {"wait_limit_s", s.wait_limit_s},
        {"velocity_window_s", 2.0},
        {"fes_window_s", 2.0}}},
      {"emg_trigger",
       {{"k_sd", s.k_sd}, {"blanking_s", s.blanking_s}, {"threshold_scale", s.threshold_scale}}},
      {"stimulation",
       {{"fes_channels",
         {{{"channel", 1},
           {"muscle", m.name == "knee_extension" ? "quadriceps" : "tibialis_anterior"},
           {"amplitude_ma", m.fes_amplitude_ma},
           {"frequency_hz", 30.0},
           {"pulse_width_us", 300.0}}}}}},
      {"robot",
       {{"resistance_level", level},
        {"tunnel_half_width_m", 0.02},
        {"rest_s", m.rest_s},
        {"return_timeout_s", 30.0}}},
      // The harness reproduces the paper's repetitions with the amplitude of the exercise model;
      // calibration has its own tests (tests/unit/session/test_calibration.cpp).
      {"calibration",
       {{"enabled", false},
        {"rest_s", 3.0},
        {"fes_amplitude_start_ma", m.fes_amplitude_ma},
        {"fes_amplitude_step_ma", 1.0},
        {"fes_tolerance_ma", m.fes_amplitude_ma},
        {"fes_attempt_timeout_s", 10.0}}}};
  return session::parse_session_config(j, origin);
}

RigConfig aan_rig_config(const ExerciseModel& m, const plant::PatientProfile& patient,
                         std::uint64_t seed, bool blanking) {
  RigConfig c;
  c.plant.seed = seed;
  c.plant.emg.sample_rate_hz = 1000.0;
  c.plant.emg.channels = 2;
  c.plant.emg.adc_limit_uv = 5000.0;
  c.plant.emg.mains_hz = 50.0;
  c.plant.emg.chunk_samples = 5;
  c.plant.joints = {m.joint};
  c.plant.patient = patient;
  c.plant.gravity_comp_ramp_s = m.gravity_comp_ramp_s;
  c.robot.device = "lower_limb_end_effector";
  robot::JointLimits limits;
  limits.name = m.joint.name;
  limits.min_position = m.joint.min_position;
  limits.max_position = m.joint.max_position;
  limits.max_speed = m.robot_max_speed;
  limits.kt_calibration = m.joint.motor_constant;
  limits.safe_torque = 0.9 * m.joint.max_force;
  c.robot.joints = {limits};
  c.robot.path_scale = m.joint.path_scale;
  c.robot.max_resistance = m.max_resistance;
  c.robot.at_target_tolerance = 0.005;
  c.robot.command_timeout_s = 0.05;
  c.robot.joint_state_rate_hz = 100.0;
  c.robot_max_speed = m.robot_max_speed;
  c.filter = default_filter(c.plant);
  c.blanking = blanking;
  return c;
}

MeanSd mean_sd(const std::vector<double>& values) {
  MeanSd r;
  double sum = 0.0;
  int n = 0;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    sum += v;
    ++n;
  }
  r.n = n;
  if (n == 0) return r;
  r.mean = sum / n;
  double ss = 0.0;
  for (double v : values) {
    if (std::isfinite(v)) ss += (v - r.mean) * (v - r.mean);
  }
  r.sd = n > 1 ? std::sqrt(ss / (n - 1)) : 0.0;
  return r;
}

}  // namespace rehab::validation::detail
