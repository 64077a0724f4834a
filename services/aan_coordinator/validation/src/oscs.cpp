#include "rehab/validation/oscs.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>

#include "rehab/session/session_config.hpp"
#include "rehab/validation/rig.hpp"

namespace rehab::validation {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr double kStartDeg = 0.0;  // the exoskeleton's start (its return-to-start position)
constexpr double kEndDeg = 100.0;
constexpr double kRangeScale = 0.85;  // pain above threshold: range x0.85
constexpr double kRelaxAtEndS = 10.0;
constexpr double kLimitFirstDeg = 100.0;  // comfortable elbow flexion in the first iteration
constexpr double kLimitLastDeg = 80.0;    // … and in the last (soreness builds up)
constexpr double kLimitScatterDeg = 3.0;
constexpr double kPainSpanDeg = 10.0;  // pain 10 this far past the comfortable limit

session::SessionConfig oscs_config(const OscsOptions& o) {
  const nlohmann::json j = {
      {"name", "validate oscs: elbow flexion-extension, automatic stimulation"},
      {"protocol", "oscs"},
      {"repetitions", o.iterations},
      {"exercise",
       {{"name", "elbow_flexion_extension"},
        {"joints",
         {{{"joint", "elbow_flexion"},
           {"enabled", true},
           {"start_deg", kStartDeg},
           {"end_deg", kEndDeg},
           {"tolerance_deg", 2.0}},
          {{"joint", "forearm_pronation"},
           {"enabled", false},
           {"start_deg", -45.0},
           {"end_deg", 45.0},
           {"tolerance_deg", 2.0}}}},
        {"speed_deg_s", 30.0},
        {"return_speed_deg_s", 30.0}}},
      {"stimulation",
       {{"programs",
         {{"pain_relief",
           {{"channels", {1, 2}},
            {"amplitude_ma", 15.0},
            {"frequency_hz", 100.0},
            {"pulse_width_us", 100.0}}},
          {"massage",
           {{"channels", {1, 2}},
            {"amplitude_ma", 20.0},
            {"frequency_hz", 5.0},
            {"pulse_width_us", 200.0}}},
          {"relax",
           {{"channels", {1, 2}},
            {"amplitude_ma", 10.0},
            {"frequency_hz", 2.0},
            {"pulse_width_us", 150.0}}}}}}},
      {"pain",
       {{"activation", "automatic"},
        {"manual_mode", "off"},
        {"pain_mode", "pain_relief"},
        {"threshold", o.pain_threshold},
        {"hysteresis", 1.0},
        {"max_age_s", 1.0},
        {"robot_action", "reduce_range"},
        {"speed_scale", 1.0},
        {"range_scale", kRangeScale},
        {"relax_at_end_s", kRelaxAtEndS}}},
      {"robot",
       {{"resistance_level", 0.0},
        {"tunnel_half_width_m", 0.02},
        {"rest_s", 0.5},
        {"return_timeout_s", 30.0}}}};
  return session::parse_session_config(j, "validate oscs");
}

RigConfig oscs_rig(std::uint64_t seed) {
  RigConfig c;
  c.plant.seed = seed;
  c.plant.emg.sample_rate_hz = 1000.0;
  c.plant.emg.channels = 2;
  c.plant.emg.adc_limit_uv = 5000.0;
  c.plant.emg.mains_hz = 50.0;
  c.plant.emg.chunk_samples = 5;
  c.plant.joints = plant::device_preset("upper_limb_exoskeleton");
  c.plant.script = {plant::Behaviour::kRelaxed};  // the exoskeleton moves a passive arm
  c.plant.gravity_comp_ramp_s = 0.3;
  auto& p = c.plant.patient;
  p.strength = 8.0;  // N·m: a patient's elbow; also sets how hard pain-driven guarding resists
  p.goal_position = 0.0;
  p.comfortable_limit = kLimitFirstDeg / kDegPerRad;
  p.pain_span = kPainSpanDeg / kDegPerRad;
  c.robot.device = "upper_limb_exoskeleton";
  for (const auto& j : c.plant.joints) {
    robot::JointLimits l;
    l.name = j.name;
    l.min_position = j.min_position;
    l.max_position = j.max_position;
    l.max_speed = 1.0;  // rad/s at speed_fraction 1
    l.kt_calibration = j.motor_constant;
    l.safe_torque = 0.9 * j.max_force;
    c.robot.joints.push_back(l);
  }
  c.robot.path_scale = c.plant.joints.front().path_scale;
  c.robot.max_resistance = 5.0;
  c.robot.at_target_tolerance = 0.02;
  c.robot.command_timeout_s = 0.05;
  c.robot.joint_state_rate_hz = 100.0;
  c.robot_max_speed = 1.0;
  c.filter = default_filter(c.plant);
  c.feed_true_pain = true;
  return c;
}

}  // namespace

OscsResult run_oscs_scenario(const OscsOptions& options) {
  if (options.iterations < 1) throw std::invalid_argument("oscs: iterations must be >= 1");
  OscsResult result;
  result.options = options;
  result.start_deg = kStartDeg;
  result.end_deg = kEndDeg;
  result.reduced_end_deg = kStartDeg + (kEndDeg - kStartDeg) * kRangeScale;
  result.relax_configured_s = kRelaxAtEndS;
  const auto config = oscs_config(options);
  VirtualRig rig(oscs_rig(options.seed));
  std::mt19937_64 rng(options.seed * 4242ULL + 17ULL);
  std::normal_distribution<double> scatter(0.0, kLimitScatterDeg);
  std::vector<double> limit_deg;
  for (int i = 0; i < options.iterations; ++i) {
    const double f =
        options.iterations > 1 ? static_cast<double>(i) / (options.iterations - 1) : 0.0;
    limit_deg.push_back(kLimitFirstDeg + (kLimitLastDeg - kLimitFirstDeg) * f + scatter(rng));
  }
  std::vector<OscsIteration> its(static_cast<std::size_t>(options.iterations));
  for (int i = 0; i < options.iterations; ++i) {
    its[static_cast<std::size_t>(i)].iteration = i + 1;
    its[static_cast<std::size_t>(i)].comfortable_limit_deg = limit_deg[static_cast<std::size_t>(i)];
  }
  rig.start_session(config);
  int current = 0;
  const auto hook = [&](VirtualRig& r, session::Session& s) {
    for (const auto& e : s.events()) {
      if (e.kind == session::EventKind::kRepetitionStarted) {
        current = e.repetition;
        auto p = r.plant().config().patient;
        p.comfortable_limit = limit_deg[static_cast<std::size_t>(current - 1)] / kDegPerRad;
        r.plant().set_patient(p);
      }
      if (e.kind == session::EventKind::kPainSupervision && !e.from.empty()) {
        ++result.pain_events;
        if (e.to == "above" && current > 0)
          its[static_cast<std::size_t>(current - 1)].pain_active = true;
      }
    }
    if (current > 0 && s.outputs().repetitions_completed < current) {
      auto& it = its[static_cast<std::size_t>(current - 1)];
      it.peak_pain = std::max(it.peak_pain, r.plant().true_pain());
      if (s.outputs().stimulation.mode == session::StimMode::kPainRelief)
        it.pain_relief_s += VirtualRig::kTickS;
    }
  };
  if (!rig.run_session(options.iterations * 60.0, hook)) {
    throw std::runtime_error("oscs: the iterations did not finish");
  }
  result.finished_t_s = rig.time_s();
  for (const auto& o : rig.session().outcomes()) {
    if (!o.completed || o.repetition < 1 || o.repetition > options.iterations) continue;
    auto& it = its[static_cast<std::size_t>(o.repetition - 1)];
    it.rom_deg = o.rom_rad[0] * kDegPerRad;
    it.duration_s = o.completion_s;
  }
  result.iterations = its;
  // After the last iteration: relax for the configured time, then off.
  double relax = 0.0;
  bool off_after = true;
  rig.run_for(kRelaxAtEndS + 2.0, [&](VirtualRig& r, session::Session& s) {
    const auto mode = s.outputs().stimulation.mode;
    if (mode == session::StimMode::kRelax) relax += VirtualRig::kTickS;
    if (r.time_s() > result.finished_t_s + kRelaxAtEndS + 0.5 && mode != session::StimMode::kOff) {
      off_after = false;
    }
  });
  result.relax_s = relax;
  result.off_after_relax = off_after;
  return result;
}

std::string format_oscs_report(const OscsResult& r) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line,
                "OSCS scenario: elbow %.0f -> %.0f deg, %d iterations, automatic stimulation, pain "
                "threshold %.1f (true plant pain)\n",
                r.start_deg, r.end_deg, r.options.iterations, r.options.pain_threshold);
  out += line;
  std::snprintf(line, sizeof line,
                "Pain above threshold: pain-relief stimulation, range reduced to %.0f deg; "
                "released below threshold - 1\n\n",
                r.reduced_end_deg);
  out += line;
  out += "iter  limit(deg)  RoM(deg)  peak pain  pain relief(s)  duration(s)\n";
  int with_pain = 0;
  for (const auto& it : r.iterations) {
    with_pain += it.pain_active ? 1 : 0;
    std::snprintf(line, sizeof line, "%4d  %10.1f  %8.1f  %9.1f  %14.2f  %11.2f%s\n", it.iteration,
                  it.comfortable_limit_deg, it.rom_deg, it.peak_pain, it.pain_relief_s,
                  it.duration_s, it.pain_active ? "  pain relief on" : "");
    out += line;
  }
  std::snprintf(line, sizeof line,
                "\nIterations with pain relief: %d of %zu; pain supervision transitions: %d\n"
                "After the last iteration (t = %.2f s): relax stimulation for %.2f s (configured "
                "%.0f s), then %s\n",
                with_pain, r.iterations.size(), r.pain_events, r.finished_t_s, r.relax_s,
                r.relax_configured_s, r.off_after_relax ? "off" : "NOT off");
  out += line;
  return out;
}

nlohmann::json oscs_json(const OscsResult& r) {
  nlohmann::json its = nlohmann::json::array();
  for (const auto& it : r.iterations) {
    its.push_back({{"iteration", it.iteration},
                   {"comfortable_limit_deg", it.comfortable_limit_deg},
                   {"rom_deg", it.rom_deg},
                   {"peak_pain", it.peak_pain},
                   {"pain_relief_s", it.pain_relief_s},
                   {"pain_active", it.pain_active},
                   {"duration_s", it.duration_s}});
  }
  return {{"seed", r.options.seed},
          {"pain_threshold", r.options.pain_threshold},
          {"pain_source", "plant true pain"},
          {"start_deg", r.start_deg},
          {"end_deg", r.end_deg},
          {"reduced_end_deg", r.reduced_end_deg},
          {"iterations", its},
          {"finished_t_s", r.finished_t_s},
          {"relax_s", r.relax_s},
          {"relax_configured_s", r.relax_configured_s},
          {"off_after_relax", r.off_after_relax},
          {"pain_events", r.pain_events}};
}

}  // namespace rehab::validation
