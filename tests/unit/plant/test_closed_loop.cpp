// One AAN session in virtual time, composed from the libraries the DDS nodes run, at their rates:
//   plant (1 kHz EMG, 1 ms physics) → EMG band-pass 20–450 Hz + 50 Hz notch → trigger detector
//   (threshold = mean + k·SD of 3 s of rest) → session;
//   plant joint → robot bridge core (100 Hz) → end-effector velocity (50 Hz, 10-sample average)
//   → session (50 Hz) → robot and stimulator commands → bridge cores → plant drive and stimulation.
// The mapping between the session's demands and the bridge commands is the coordinator node's
// (services/aan_coordinator/src/main.cpp); the EMG wiring is the feature service's. The patient is
// scripted voluntary, trigger_then_relax, relaxed, weak, which must end in Vol, FES Trig, FES Auto
// and FES & Mech: the same session as the real-time DDS test (tests/integration/session_test.py).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "rehab/dsp/sos_filter.hpp"
#include "rehab/dsp/trigger.hpp"
#include "rehab/plant/plant.hpp"
#include "rehab/robot/robot_bridge.hpp"
#include "rehab/session/commands.hpp"
#include "rehab/session/session.hpp"
#include "rehab/stim/stim_bridge.hpp"

namespace {

namespace msg = rehab::msg;
namespace session = rehab::session;

std::string deploy(const std::string& file) {
  return std::string(PLANT_TEST_DEPLOY_DIR) + "/" + file;
}

template <class T, class Loader>
T load(const std::string& file, Loader loader) {
  const auto json = rehab::config::load_json_file(file);
  return loader(rehab::config::JsonObject(json, file));
}

rehab::plant::DriveMode to_drive(msg::RobotMode m) {
  switch (m) {
    case msg::ROBOT_RESIST:
      return rehab::plant::DriveMode::kResist;
    case msg::ROBOT_ASSIST:
      return rehab::plant::DriveMode::kAssist;
    case msg::ROBOT_RETURN_TO_START:
      return rehab::plant::DriveMode::kReturnToStart;
    case msg::ROBOT_SAFE:
      return rehab::plant::DriveMode::kSafe;
    case msg::ROBOT_HOLD:
      break;
  }
  return rehab::plant::DriveMode::kHold;
}

struct LoopResult {
  std::vector<session::RepetitionOutcome> outcomes;
  session::Phase phase = session::Phase::kIdle;
  double end_t_s = 0;
  double threshold_uv = 0;
  int triggers = 0;
  std::uint32_t robot_rejected = 0, stim_rejected = 0;
  bool robot_ever_unarmed_in_session = false;
  double max_stim_amplitude = 0;
};

LoopResult run_session(const std::vector<std::string>& script, std::uint64_t seed) {
  // Configurations: the deployed simulator, bridges and feature settings; the integration test's
  // short session (4 repetitions, t_T = 4 s).
  auto sim_json = rehab::config::load_json_file(deploy("sim/knee_extension_patient.json"));
  sim_json["script"] = script;
  sim_json["seed"] = seed;
  auto plant_cfg = rehab::plant::load_plant_config(rehab::config::JsonObject(sim_json, "sim.json"));
  const auto robot_cfg = load<rehab::robot::RobotBridgeConfig>(deploy("robot/lower_limb.json"),
                                                               rehab::robot::load_robot_config);
  const auto stim_cfg = load<rehab::stim::StimBridgeConfig>(deploy("stim/current_controlled.json"),
                                                            rehab::stim::load_stim_config);
  const auto session_cfg = session::load_session_config(PLANT_TEST_SESSION_FILE);
  const double robot_max_speed =
      robot_cfg.joints.front().max_speed;  // deploy/coordinator/main.json

  rehab::plant::Plant plant(plant_cfg);
  rehab::robot::RobotBridgeCore robot(robot_cfg);
  rehab::stim::StimBridgeCore stim(stim_cfg);
  rehab::robot::EndEffectorVelocity ee_velocity;
  session::Session sess(session_cfg);

  const int nch = plant_cfg.emg.channels;
  const double fs = plant_cfg.emg.sample_rate_hz;
  rehab::dsp::FilterChainConfig filter_cfg;  // deploy/features/emg_1khz.json
  filter_cfg.fs_hz = fs;
  filter_cfg.channels = nch;
  filter_cfg.band_order = 4;
  filter_cfg.band_low_hz = 20.0;
  filter_cfg.band_high_hz = 450.0;
  filter_cfg.mains = rehab::dsp::MainsFilter::kNotch;
  filter_cfg.notch_hz = 50.0;
  rehab::dsp::FilterChain filter(filter_cfg);
  rehab::dsp::RestStatistics rest;
  std::unique_ptr<rehab::dsp::TriggerDetector> trigger;
  const auto settle = static_cast<std::uint64_t>(0.5 * fs);
  const auto rest_end = settle + static_cast<std::uint64_t>(3.0 * fs);
  std::uint64_t stream_index = 0, trigger_origin = 0;

  LoopResult result;
  const double tick = 0.01;  // the robot bridge's 100 Hz loop; session and velocity every 2nd tick
  session::ArmWindow arm_window(0.2);  // deploy/coordinator/main.json's arm_window_ms
  const session::CommandMapping mapping{session_cfg.uses_path, session_cfg.uses_joints,
                                        robot_max_speed, robot_cfg.path_scale,
                                        robot_cfg.joints.size()};
  bool started = false;
  std::vector<float> emg;
  std::vector<double> filtered;
  std::vector<rehab::plant::StimChannelOutput> stim_out(
      static_cast<std::size_t>(stim_cfg.profile.channels));
  rehab::plant::DriveCommand drive;
  msg::RobotCommand rc;
  msg::StimulationCommand sc;
  sc.amplitude_unit(msg::AMPLITUDE_MA);
  std::uint64_t sequence = 0;
  rehab::robot::DeviceReading reading;

  for (long k = 1; k <= 200 * 100; ++k) {
    const double t = static_cast<double>(k) * tick;
    emg.clear();
    plant.advance(tick, emg);

    // Feature service: filter, then rest statistics, then the detector.
    const std::size_t n = emg.size() / static_cast<std::size_t>(nch);
    filtered.assign(emg.begin(), emg.end());
    EXPECT_TRUE(filter.process(filtered.data(), filtered.data(), n).ok());
    if (!trigger) {
      for (std::size_t i = 0; i < n; ++i) {
        const auto idx = stream_index + i;
        if (idx >= settle && idx < rest_end)
          rest.add(std::abs(filtered[i * static_cast<std::size_t>(nch)]));
      }
      if (stream_index + n >= rest_end) {
        rehab::dsp::TriggerConfig tc;
        tc.fs_hz = fs;
        tc.threshold = rest.threshold(session_cfg.emg_trigger.k_sd);
        tc.rearm_ms = 500;
        tc.channels = nch;
        tc.channel = 0;
        tc.threshold_scale = session_cfg.emg_trigger.threshold_scale;
        trigger = std::make_unique<rehab::dsp::TriggerDetector>(tc);
        trigger_origin = stream_index + n;
        result.threshold_uv = tc.threshold;
      }
    } else {
      trigger->push(filtered.data(), n, [&](const rehab::dsp::TriggerEvent& e) {
        ++result.triggers;
        sess.emg_trigger(static_cast<double>(trigger_origin + e.start_sample) / fs);
      });
    }
    stream_index += n;

    // Robot bridge: device reading.
    const auto joints = plant.joints();
    reading.position = {joints[0].position};
    reading.velocity = {joints[0].velocity};
    reading.motor_current_a = {joints[0].motor_current_a};

    if (k % 2 == 0) {
      // 50 Hz: end-effector velocity, then the coordinator's update and commands.
      const double ee = reading.position[0] * robot_cfg.path_scale;
      const double v = ee_velocity.push(ee, 2 * tick);
      if (!started && trigger) {
        // The therapist starts once the trigger threshold is calibrated.
        EXPECT_TRUE(sess.command(t, session::Command::start()).accepted);
        arm_window.on_accepted(session::CommandKind::kStart, t);
        started = true;
      }
      session::SessionInputs in;
      in.t_s = t;
      in.position_m = ee;
      in.velocity_m_s = v;
      in.robot_at_start = robot.at_start(reading);
      in.robot_holding = robot.mode() == msg::ROBOT_HOLD || robot.mode() == msg::ROBOT_SAFE;
      EXPECT_EQ(sess.update(in), session::UpdateStatus::kOk);
      for (const auto& e : sess.events()) {
        // The feature service blanks its detector at every repetition start.
        if (e.kind == session::EventKind::kRepetitionStarted && trigger) {
          trigger->start_blanking(stream_index - trigger_origin,
                                  session_cfg.emg_trigger.blanking_s * 1000.0);
        }
      }
      sess.clear_events();
      const auto& out = sess.outputs();
      // The coordinator node's own mapping (commands.hpp).
      const bool arm = arm_window.arm(t);
      std::array<double, session::kJointCount> measured{};
      measured[0] = reading.position[0];
      rc.sequence_number(++sequence);
      session::fill_robot_command(out, mapping, measured, arm, rc);
      std::string why;
      if (started) robot.on_command(rc, t, why);
      sc.sequence_number(sequence);
      session::fill_stim_command(out, arm, sc);
      if (started) stim.on_command(sc, t, why);
      if (started && out.phase == session::Phase::kRunning && !robot.armed())
        result.robot_ever_unarmed_in_session = true;
      if (out.phase == session::Phase::kFinished) {
        result.end_t_s = t;
        break;
      }
    }

    // Bridges apply to the devices (the plant).
    const auto sp = robot.update(t, reading);
    drive.mode = to_drive(sp.mode);
    drive.target = sp.target;
    drive.max_speed = sp.max_speed;
    drive.resistance = sp.resistance;
    plant.set_drive(drive);
    const auto& outputs = stim.update(t);
    for (std::size_t i = 0; i < outputs.size(); ++i) {
      stim_out[i].amplitude_ma = outputs[i].amplitude;
      stim_out[i].frequency_hz = outputs[i].frequency_hz;
      stim_out[i].pulse_width_us = outputs[i].pulse_width_us;
      result.max_stim_amplitude = std::max(result.max_stim_amplitude, outputs[i].amplitude);
    }
    plant.set_stimulation(stim_out);
  }
  result.outcomes = sess.outcomes();
  result.phase = sess.outputs().phase;
  result.robot_rejected = robot.rejected();
  result.stim_rejected = stim.rejected();
  return result;
}

TEST(ClosedLoop, ScriptedPatientReachesEachSupportLevel) {
  const auto r = run_session({"voluntary", "trigger_then_relax", "relaxed", "weak"}, 7);
  for (const auto& o : r.outcomes) {
    std::printf(
        "repetition %d: %s, start %.2f s, completion %.2f s, triggers %d (first %.2f s), FES %.2f "
        "s, Mech %.2f s\n",
        o.repetition, session::to_string(o.final_state), o.start_t_s, o.completion_s,
        o.trigger_count, o.trigger_count > 0 ? o.trigger_t_s[0] - o.start_t_s : -1.0,
        o.fes_onset_t_s - o.start_t_s, o.mech_onset_t_s - o.start_t_s);
  }
  std::printf(
      "session finished at %.2f s of virtual time; trigger threshold %.2f uV; %d triggers\n",
      r.end_t_s, r.threshold_uv, r.triggers);
  ASSERT_EQ(r.phase, session::Phase::kFinished)
      << "session did not finish within 200 s of virtual time";
  ASSERT_EQ(r.outcomes.size(), 4u);
  const session::AanState expected[] = {session::AanState::kVol, session::AanState::kFesTrig,
                                        session::AanState::kFesAuto, session::AanState::kFesMech};
  for (std::size_t i = 0; i < 4; ++i) {
    const auto& o = r.outcomes[i];
    EXPECT_TRUE(o.completed) << "repetition " << o.repetition;
    EXPECT_EQ(o.final_state, expected[i])
        << "repetition " << o.repetition << " ended in " << session::to_string(o.final_state);
  }
  // The timing the state machine promises, measured through the real filter, detector and
  // velocity smoothing (SPEC §4.1: 2 s windows, t_T = 4 s in this session).
  const auto& trig = r.outcomes[1];
  ASSERT_TRUE(std::isfinite(trig.fes_onset_delay_s));
  EXPECT_NEAR(trig.fes_onset_delay_s, 2.0, 0.021);
  const auto& autom = r.outcomes[2];
  // A relaxed patient does not trigger; once FES is on, its artefact may (recorded, no effect).
  for (int i = 0; i < std::min(autom.trigger_count, 8); ++i) {
    EXPECT_GE(autom.trigger_t_s[static_cast<std::size_t>(i)], autom.fes_onset_t_s)
        << "trigger before FES";
  }
  EXPECT_NEAR(autom.fes_onset_t_s - autom.start_t_s, 4.0, 0.021);
  const auto& mech = r.outcomes[3];
  ASSERT_TRUE(std::isfinite(mech.mech_after_fes_s));
  EXPECT_NEAR(mech.mech_after_fes_s, 2.0, 0.021);
  EXPECT_GE(r.outcomes[0].trigger_count, 1) << "a voluntary movement shows in the EMG";
  EXPECT_GE(trig.trigger_count, 1);
  // Everything went through the bridges' envelopes without a rejection, and FES was delivered.
  EXPECT_EQ(r.robot_rejected, 0u);
  EXPECT_EQ(r.stim_rejected, 0u);
  EXPECT_FALSE(r.robot_ever_unarmed_in_session);
  EXPECT_DOUBLE_EQ(r.max_stim_amplitude, 30.0);
  EXPECT_GT(r.threshold_uv, 0.0);
}

TEST(ClosedLoop, ReversedScriptAnotherSeedGivesTheReversedStates) {
  // The outcome follows the patient, not the repetition index or one lucky noise sequence.
  const auto r = run_session({"weak", "relaxed", "trigger_then_relax", "voluntary"}, 3);
  ASSERT_EQ(r.phase, session::Phase::kFinished);
  ASSERT_EQ(r.outcomes.size(), 4u);
  const session::AanState expected[] = {session::AanState::kFesMech, session::AanState::kFesAuto,
                                        session::AanState::kFesTrig, session::AanState::kVol};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r.outcomes[i].final_state, expected[i])
        << "repetition " << i + 1 << " ended in " << session::to_string(r.outcomes[i].final_state);
  }
}

}  // namespace
