#include "rehab/session/session_config.hpp"

#include <cmath>
#include <cstdio>

namespace rehab::session {
namespace {

using rehab::config::JsonObject;

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerDeg = kPi / 180.0;

// Device limits of the stimulator ([O] table 2; [A] 30 Hz, 300 µs) and exoskeleton ([O] table 1).
constexpr double kAmplitudeMaxMa = 130.0;
constexpr double kFrequencyMinHz = 1.0;
constexpr double kFrequencyMaxHz = 100.0;
constexpr double kPulseWidthMinUs = 20.0;
constexpr double kPulseWidthMaxUs = 300.0;
constexpr double kElbowMinDeg = 0.0;
constexpr double kElbowMaxDeg = 130.0;
constexpr double kForearmMinDeg = -90.0;
constexpr double kForearmMaxDeg = 90.0;
constexpr int kMaxCalibrationAttempts = 50;

void reject_unused(JsonObject& obj, const std::string& key, Protocol protocol) {
  if (obj.has(key)) {
    obj.fail(key, std::string("section not used by protocol \"") + to_string(protocol) +
                      "\"; remove it");
  }
}

StimChannelParameters read_parameters(JsonObject& o) {
  StimChannelParameters p;
  p.amplitude_ma = o.number("amplitude_ma", 0.0, kAmplitudeMaxMa);
  p.frequency_hz = o.number("frequency_hz", kFrequencyMinHz, kFrequencyMaxHz);
  p.pulse_width_us = o.number("pulse_width_us", kPulseWidthMinUs, kPulseWidthMaxUs);
  return p;
}

StimProgram read_program(JsonObject& programs, const std::string& key) {
  JsonObject o = programs.object(key);
  StimProgram program;
  const auto channels = o.numbers("channels", 1, kStimChannelCount, 1, kStimChannelCount);
  for (std::size_t i = 0; i < channels.size(); ++i) {
    const double c = channels[i];
    if (std::floor(c) != c) o.fail("channels[" + std::to_string(i) + "]", "channel must be 1..4");
    auto& slot = program.channels[static_cast<std::size_t>(c) - 1];
    if (slot) o.fail("channels[" + std::to_string(i) + "]", "channel listed twice");
    slot = true;
  }
  program.parameters = read_parameters(o);
  o.finish();
  return program;
}

StimMode mode_from(const std::string& s) { return *parse_stim_mode(s); }

void read_path(JsonObject& exercise, SessionConfig& c) {
  JsonObject p = exercise.object("path");
  c.path.length_m = p.number("length_m", 0.01, 2.0);
  c.path.eot_tolerance_m = p.number("eot_tolerance_m", 0.0005, 0.2);
  c.path.start_tolerance_m = p.number("start_tolerance_m", 0.0005, 0.2);
  c.path.assist_speed_m_s = p.number("assist_speed_m_s", 0.001, 0.5);
  c.path.return_speed_m_s = p.number("return_speed_m_s", 0.001, 0.5);
  p.finish();
  if (c.path.eot_tolerance_m + c.path.start_tolerance_m >= c.path.length_m) {
    p.fail("eot_tolerance_m", "eot_tolerance_m + start_tolerance_m must be below length_m (" +
                                  std::to_string(c.path.length_m) + " m)");
  }
  c.uses_path = true;
}

void read_joints(JsonObject& exercise, SessionConfig& c) {
  auto joints = exercise.objects("joints", 1, kJointCount);
  bool seen[kJointCount] = {false, false};
  for (auto& j : joints) {
    const auto name = j.choice("joint", {"elbow_flexion", "forearm_pronation"});
    const auto index = name == "elbow_flexion" ? std::size_t{0} : std::size_t{1};
    if (seen[index]) j.fail("joint", "joint \"" + name + "\" listed twice");
    seen[index] = true;
    const double lo = index == 0 ? kElbowMinDeg : kForearmMinDeg;
    const double hi = index == 0 ? kElbowMaxDeg : kForearmMaxDeg;
    JointRange& r = c.joints.joints[index];
    r.enabled = j.boolean("enabled");
    const double start_deg = j.number("start_deg", lo, hi);
    const double end_deg = j.number("end_deg", lo, hi);
    const double tol_deg = j.number("tolerance_deg", 0.1, 10.0);
    j.finish();
    if (std::fabs(end_deg - start_deg) <= 2.0 * tol_deg) {
      j.fail("end_deg", "end_deg must differ from start_deg by more than twice tolerance_deg");
    }
    r.start_rad = start_deg * kRadPerDeg;
    r.end_rad = end_deg * kRadPerDeg;
    r.tolerance_rad = tol_deg * kRadPerDeg;
  }
  if (!c.joints.joints[0].enabled && !c.joints.joints[1].enabled) {
    exercise.fail("joints", "at least one joint must be enabled");
  }
  c.joints.speed_rad_s = exercise.number("speed_deg_s", 1.0, 90.0) * kRadPerDeg;
  c.joints.return_speed_rad_s = exercise.number("return_speed_deg_s", 1.0, 90.0) * kRadPerDeg;
  c.uses_joints = true;
}

}  // namespace

SessionConfig parse_session_config(const nlohmann::json& json, const std::string& origin) {
  JsonObject top(json, origin);
  SessionConfig c;
  c.source = origin;
  c.name = top.string("name");
  const auto protocol = top.choice("protocol", {"aan", "oscs", "hybrid"});
  c.protocol = protocol == "aan"    ? Protocol::kAan
               : protocol == "oscs" ? Protocol::kOscs
                                    : Protocol::kHybrid;
  const bool aan_like = c.protocol != Protocol::kOscs;
  c.repetitions = static_cast<int>(top.integer("repetitions", 1, 1000));

  {
    JsonObject ex = top.object("exercise");
    c.exercise_name = ex.string("name");
    if (aan_like) {
      read_path(ex, c);
      reject_unused(ex, "joints", c.protocol);
    } else {
      read_joints(ex, c);
      reject_unused(ex, "path", c.protocol);
    }
    ex.finish();
  }

  if (aan_like) {
    JsonObject a = top.object("aan");
    c.aan.velocity_threshold_m_s =
        a.number("velocity_threshold_mm_s", SessionLimits::kVelocityThresholdMinMmS,
                 SessionLimits::kVelocityThresholdMaxMmS) /
        1000.0;
    c.aan.wait_limit_s =
        a.number("wait_limit_s", SessionLimits::kWaitLimitMinS, SessionLimits::kWaitLimitMaxS);
    c.aan.velocity_window_s = a.number("velocity_window_s", 0.1, 10.0);
    c.aan.fes_window_s = a.number("fes_window_s", 0.1, 10.0);
    a.finish();

    JsonObject e = top.object("emg_trigger");
    c.emg_trigger.k_sd = e.number("k_sd", 1.0, 5.0);
    c.emg_trigger.blanking_s = e.number("blanking_s", 0.0, 5.0);
    c.emg_trigger.threshold_scale = e.number("threshold_scale", SessionLimits::kThresholdScaleMin,
                                             SessionLimits::kThresholdScaleMax);
    e.finish();
    if (c.emg_trigger.blanking_s >= c.aan.wait_limit_s) {
      e.fail("blanking_s", "must be shorter than aan.wait_limit_s (" +
                               std::to_string(c.aan.wait_limit_s) + " s)");
    }
  } else {
    reject_unused(top, "aan", c.protocol);
    reject_unused(top, "emg_trigger", c.protocol);
  }

  {
    JsonObject s = top.object("stimulation");
    if (aan_like) {
      auto channels = s.objects("fes_channels", 1, kStimChannelCount);
      bool used[kStimChannelCount] = {false, false, false, false};
      for (auto& ch : channels) {
        FesChannel f;
        f.channel = static_cast<int>(ch.integer("channel", 1, kStimChannelCount));
        if (used[f.channel - 1]) ch.fail("channel", "channel listed twice");
        used[f.channel - 1] = true;
        f.muscle = ch.string("muscle");
        f.parameters = read_parameters(ch);
        ch.finish();
        c.fes_channels.push_back(f);
      }
    } else {
      reject_unused(s, "fes_channels", c.protocol);
    }
    if (c.protocol != Protocol::kAan) {
      JsonObject programs = s.object("programs");
      c.pain_relief_program = read_program(programs, "pain_relief");
      c.massage_program = read_program(programs, "massage");
      c.relax_program = read_program(programs, "relax");
      programs.finish();
    } else {
      reject_unused(s, "programs", c.protocol);
    }
    s.finish();
  }

  if (c.protocol != Protocol::kAan) {
    JsonObject p = top.object("pain");
    c.uses_pain = true;
    c.pain.activation = p.choice("activation", {"manual", "automatic"}) == "manual"
                            ? StimActivation::kManual
                            : StimActivation::kAutomatic;
    c.pain.manual_mode =
        mode_from(p.choice("manual_mode", {"off", "pain_relief", "massage", "relax"}));
    c.pain.pain_mode = mode_from(p.choice("pain_mode", {"pain_relief", "massage"}));
    c.pain.threshold = p.number("threshold", 0.5, SessionLimits::kPainMax);
    c.pain.hysteresis = p.number("hysteresis", 0.0, 5.0);
    c.pain.max_age_s = p.number("max_age_s", 0.05, 10.0);
    const auto action = p.choice("robot_action", {"none", "reduce_speed", "reduce_range", "pause"});
    c.pain.robot_action = action == "none"           ? PainRobotAction::kNone
                          : action == "reduce_speed" ? PainRobotAction::kReduceSpeed
                          : action == "reduce_range" ? PainRobotAction::kReduceRange
                                                     : PainRobotAction::kPause;
    c.pain.speed_scale = p.number("speed_scale", 0.05, 1.0);
    c.pain.range_scale = p.number("range_scale", 0.1, 1.0);
    c.pain.relax_at_end_s = p.number("relax_at_end_s", 0.0, 3600.0);
    p.finish();
    if (c.pain.hysteresis >= c.pain.threshold) {
      p.fail("hysteresis", "must be below threshold (" + std::to_string(c.pain.threshold) +
                               ") so that pain can be released");
    }
  } else {
    reject_unused(top, "pain", c.protocol);
  }

  {
    JsonObject r = top.object("robot");
    c.robot.resistance_level = r.number("resistance_level", 0.0, 1.0);
    c.robot.tunnel_half_width_m = r.number("tunnel_half_width_m", 0.001, 0.2);
    c.robot.rest_s = r.number("rest_s", 0.0, 600.0);
    c.robot.return_timeout_s = r.number("return_timeout_s", 1.0, 600.0);
    r.finish();
  }
  if (aan_like) {
    JsonObject k = top.object("calibration");
    auto& cal = c.calibration;
    cal.enabled = k.boolean("enabled");
    cal.rest_s = k.number("rest_s", 1.0, 30.0);
    cal.fes_amplitude_start_ma = k.number("fes_amplitude_start_ma", 0.5, kAmplitudeMaxMa);
    cal.fes_amplitude_step_ma = k.number("fes_amplitude_step_ma", 0.1, 50.0);
    cal.fes_tolerance_ma = k.number("fes_tolerance_ma", 0.5, kAmplitudeMaxMa);
    cal.fes_attempt_timeout_s = k.number("fes_attempt_timeout_s", 1.0, 120.0);
    k.finish();
    if (cal.fes_tolerance_ma < cal.fes_amplitude_start_ma) {
      k.fail("fes_tolerance_ma", "must be at least fes_amplitude_start_ma (" +
                                     std::to_string(cal.fes_amplitude_start_ma) + " mA)");
    }
    const double attempts =
        std::ceil((cal.fes_tolerance_ma - cal.fes_amplitude_start_ma) / cal.fes_amplitude_step_ma -
                  1e-9) +
        1.0;
    if (attempts > kMaxCalibrationAttempts) {
      k.fail("fes_amplitude_step_ma",
             "start to tolerance would take " + std::to_string(static_cast<int>(attempts)) +
                 " attempts; at most " + std::to_string(kMaxCalibrationAttempts) + " allowed");
    }
  } else {
    reject_unused(top, "calibration", c.protocol);
  }
  top.finish();
  return c;
}

SessionConfig load_session_config(const std::string& path) {
  return parse_session_config(rehab::config::load_json_file(path), path);
}

}  // namespace rehab::session
