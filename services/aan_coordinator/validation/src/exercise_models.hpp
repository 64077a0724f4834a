// Device and exercise numbers of the two lower-limb exercises, shared by the technical validation
// and the clinical scenario (documented in ../README.md).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "rehab/plant/plant.hpp"
#include "rehab/robot/robot_bridge.hpp"
#include "rehab/session/session_config.hpp"
#include "rehab/validation/aan_validation.hpp"
#include "rehab/validation/rig.hpp"

namespace rehab::validation::detail {

struct ExerciseModel {
  std::string name;         // session exercise name
  plant::JointModel joint;  // the end-effector path as one linear axis (m)
  double gravity_comp_ramp_s = 0.0;
  double length_m = 0.0;
  double eot_tolerance_m = 0.0;
  double start_tolerance_m = 0.0;
  double assist_speed_m_s = 0.0;
  double return_speed_m_s = 0.0;
  double max_resistance = 0.0;    // N·s/m at resistance_fraction 1 (robot profile)
  double resistance_level = 0.0;  // session: fraction of max_resistance in Vol/Trig/Auto
  double robot_max_speed = 0.0;   // m/s at speed_fraction 1
  double rest_s = 0.0;
  double fes_amplitude_ma = 0.0;  // calibrated amplitude, 30 Hz, 300 µs
  // Total viscous opposition in RESIST: passive tissue damping + robot resistance.
  double resist_damping() const {
    return joint.passive_damping + resistance_level * max_resistance;
  }
};

ExerciseModel exercise_model(Exercise e);

struct AanSessionSettings {
  int repetitions = 20;
  double velocity_threshold_mm_s = 20.0;
  double wait_limit_s = 10.0;
  double k_sd = 3.0;
  double blanking_s = 0.5;
  double resistance_level = -1.0;  // < 0: the exercise's own
  double threshold_scale = 1.0;
};

// A strict session configuration (parsed and validated by rehab_session like a file would be).
session::SessionConfig aan_session_config(const ExerciseModel& m, const AanSessionSettings& s,
                                          const std::string& origin);

// Plant + robot + filter for one participant on one exercise.
RigConfig aan_rig_config(const ExerciseModel& m, const plant::PatientProfile& patient,
                         std::uint64_t seed, bool blanking);

// Mean and sample SD of finite values (NaN when none; SD 0 for one value).
MeanSd mean_sd(const std::vector<double>& values);

}  // namespace rehab::validation::detail
