// The coupled patient/device model in virtual time: rest, voluntary movement, FES force and its
// artefact, pain past the comfortable range, the behaviour script, determinism and the config.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <functional>
#include <string>
#include <vector>

#include "rehab/plant/plant.hpp"

namespace {

using rehab::plant::Behaviour;
using rehab::plant::DriveCommand;
using rehab::plant::DriveMode;
using rehab::plant::Plant;
using rehab::plant::PlantConfig;
using rehab::plant::StimChannelOutput;

nlohmann::json patient_json() {
  return rehab::config::load_json_file(std::string(PLANT_TEST_DEPLOY_DIR) +
                                       "/sim/knee_extension_patient.json");
}

// deploy/sim/knee_extension_patient.json (1 kHz, 2 channels, one linear axis) with a script.
PlantConfig knee(const std::vector<std::string>& script) {
  auto j = patient_json();
  j["script"] = script;
  return rehab::plant::load_plant_config(
      rehab::config::JsonObject(j, "knee_extension_patient.json"));
}

DriveCommand drive(DriveMode mode, double target = 0.0, double max_speed = 0.1,
                   double resistance = 90.0) {
  DriveCommand d;
  d.mode = mode;
  d.target = {target};
  d.max_speed = max_speed;
  d.resistance = resistance;
  return d;
}

// Runs the plant for `seconds` in 20 ms steps, calling `each` after every step.
std::vector<float> run(Plant& plant, double seconds,
                       const std::function<void(const Plant&)>& each = nullptr) {
  std::vector<float> emg;
  const int steps = static_cast<int>(std::lround(seconds / 0.02));
  for (int i = 0; i < steps; ++i) {
    plant.advance(0.02, emg);
    if (each) each(plant);
  }
  return emg;
}

double rms(const std::vector<float>& emg, int channels, int channel, std::size_t from = 0) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i =
           from * static_cast<std::size_t>(channels) + static_cast<std::size_t>(channel);
       i < emg.size(); i += static_cast<std::size_t>(channels)) {
    sum += static_cast<double>(emg[i]) * emg[i];
    ++n;
  }
  return std::sqrt(sum / static_cast<double>(n));
}

// |DFT| of one channel at frequency f (normalised by the sample count).
double dft_magnitude(const std::vector<float>& emg, int channels, int channel, double fs,
                     double f) {
  std::complex<double> acc = 0;
  std::size_t n = 0;
  for (std::size_t i = static_cast<std::size_t>(channel); i < emg.size();
       i += static_cast<std::size_t>(channels)) {
    const double phase = -2.0 * M_PI * f * static_cast<double>(n) / fs;
    acc += static_cast<double>(emg[i]) * std::complex<double>(std::cos(phase), std::sin(phase));
    ++n;
  }
  return std::abs(acc) / static_cast<double>(n);
}

TEST(PlantConfig, LoadsTheDeployedPatient) {
  const auto c = knee({"voluntary", "weak"});
  EXPECT_EQ(c.seed, 7u);
  ASSERT_EQ(c.joints.size(), 1u);
  EXPECT_EQ(c.joints[0].name, "knee_extension_path");
  EXPECT_EQ(c.emg.sample_rate_hz, 1000.0);
  EXPECT_EQ(c.patient.comfortable_limit, 0.17);
  EXPECT_EQ(c.script, (std::vector<Behaviour>{Behaviour::kVoluntary, Behaviour::kWeak}));
}

TEST(PlantConfig, EncoderRateIsOptionalAndAtMostTheUpdateRate) {
  auto j = patient_json();
  j["script"] = {"voluntary"};
  // 1 kHz in chunks of 5: the simulator updates at 200 Hz, the most (and by default) the drive
  // reports.
  EXPECT_EQ(
      rehab::plant::load_plant_config(rehab::config::JsonObject(j, "sim.json")).encoder_rate_hz,
      200.0);
  j["encoder_rate_hz"] = 100;
  EXPECT_EQ(
      rehab::plant::load_plant_config(rehab::config::JsonObject(j, "sim.json")).encoder_rate_hz,
      100.0);
  j["encoder_rate_hz"] = 200;
  EXPECT_EQ(
      rehab::plant::load_plant_config(rehab::config::JsonObject(j, "sim.json")).encoder_rate_hz,
      200.0);
  j["encoder_rate_hz"] = 49;
  try {
    rehab::plant::load_plant_config(rehab::config::JsonObject(j, "sim.json"));
    FAIL() << "accepted an encoder rate the robot bridge would fault on";
  } catch (const rehab::config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("at encoder_rate_hz:"), std::string::npos) << e.what();
  }
  j["encoder_rate_hz"] = 250;
  try {
    rehab::plant::load_plant_config(rehab::config::JsonObject(j, "sim.json"));
    FAIL() << "accepted an encoder rate above the update rate";
  } catch (const rehab::config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("at encoder_rate_hz: above the simulator's update rate"),
              std::string::npos)
        << e.what();
  }
}

TEST(PlantConfig, UnknownBehaviourIsNamed) {
  auto j = patient_json();
  j["script"] = {"voluntary", "jump"};
  try {
    rehab::plant::load_plant_config(rehab::config::JsonObject(j, "sim.json"));
    FAIL() << "accepted";
  } catch (const rehab::config::ConfigError& e) {
    EXPECT_EQ(std::string(e.what()),
              "sim.json: at script: unknown behaviour 'jump'; allowed: voluntary, "
              "trigger_then_relax, relaxed, weak");
  }
}

TEST(PlantConfig, OtherErrorsNameTheKey) {
  const auto error = [](const std::function<void(nlohmann::json&)>& edit) {
    auto j = patient_json();
    edit(j);
    try {
      rehab::plant::load_plant_config(rehab::config::JsonObject(j, "sim.json"));
    } catch (const rehab::config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(error([](auto& j) { j["emg"]["mains_hz"] = 55; }),
            "sim.json: at emg.mains_hz: must be 50 or 60");
  EXPECT_EQ(error([](auto& j) { j["patient"]["goal_position"] = 0.31; }),
            "sim.json: at patient.goal_position: outside the device's range of joint 0");
  EXPECT_NE(error([](auto& j) {
              j["patient"]["stiffness"] = 1;
            }).find("at patient.stiffness: unknown key"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j["emg"]["channels"] = 9;
            }).find("at emg.channels: value 9 is out of range"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j["script"] = nlohmann::json::array();
            }).find("at script: has 0 entries"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j["device"] = "ankle";
            }).find("at device: value \"ankle\" is not allowed"),
            std::string::npos);
  EXPECT_EQ(error([](auto&) {}), "accepted");
}

TEST(PlantBehaviour, NamesRoundTrip) {
  for (const auto& n : rehab::plant::behaviour_names()) {
    EXPECT_EQ(rehab::plant::to_string(rehab::plant::behaviour_from_string(n)), n);
  }
  EXPECT_THROW(rehab::plant::behaviour_from_string("Voluntary"), std::invalid_argument);
}

TEST(Plant, AtRestWithTheDriveHoldingTheLimbStaysAndEmgIsRestNoise) {
  auto cfg = knee({"voluntary"});
  cfg.patient.mains_uv = 0.0;
  Plant plant(cfg);
  plant.set_drive(drive(DriveMode::kHold));
  double max_excursion = 0;
  const auto emg = run(plant, 10.0, [&](const Plant& p) {
    max_excursion = std::max(max_excursion, std::abs(p.joints()[0].position));
  });
  EXPECT_LT(max_excursion, 1e-4);
  EXPECT_EQ(plant.emg_samples(), 10000u);
  ASSERT_EQ(emg.size(), 20000u);
  // 10 000 Gaussian samples: the RMS estimate is within ~0.7 % (1 SD) of the profile's 5 µV.
  EXPECT_NEAR(rms(emg, 2, 0), cfg.patient.rest_noise_uv, 0.03 * cfg.patient.rest_noise_uv);
  EXPECT_NEAR(rms(emg, 2, 1), cfg.patient.rest_noise_uv, 0.03 * cfg.patient.rest_noise_uv);
  EXPECT_EQ(plant.voluntary_activation(), 0.0);
  EXPECT_EQ(plant.true_pain(), 0.0);
  EXPECT_EQ(plant.repetition(), 0);
}

TEST(Plant, MainsInterferenceAddsItsPowerAtTheMainsFrequency) {
  auto cfg = knee({"relaxed"});  // mains_uv 3
  Plant plant(cfg);
  plant.set_drive(drive(DriveMode::kHold));
  const auto emg = run(plant, 10.0);
  const double expected = std::sqrt(cfg.patient.rest_noise_uv * cfg.patient.rest_noise_uv +
                                    cfg.patient.mains_uv * cfg.patient.mains_uv / 2.0);
  EXPECT_NEAR(rms(emg, 2, 0), expected, 0.03 * expected);
  // A sine of amplitude A has DFT magnitude A/2 at its frequency.
  EXPECT_NEAR(dft_magnitude(emg, 2, 0, 1000, 50.0), cfg.patient.mains_uv / 2.0, 0.3);
  EXPECT_LT(dft_magnitude(emg, 2, 0, 1000, 60.0), 0.3);
}

TEST(Plant, VoluntaryRepetitionInResistMovesTheLimbToTheGoal) {
  const auto cfg = knee({"voluntary"});
  Plant plant(cfg);
  plant.set_drive(drive(DriveMode::kHold));
  run(plant, 1.0);
  plant.set_drive(drive(DriveMode::kResist));
  EXPECT_EQ(plant.repetition(), 1);
  EXPECT_EQ(plant.behaviour(), Behaviour::kVoluntary);
  double before_reaction = 0, reached_at = -1, max_pos = -1;
  const double goal = cfg.patient.goal_position;
  const auto emg = run(plant, 6.0, [&](const Plant& p) {
    const double x = p.joints()[0].position;
    const double t = p.time_s() - 1.0;
    if (t < cfg.patient.reaction_time_s - 0.02) before_reaction = std::max(before_reaction, x);
    if (reached_at < 0 && x >= goal - 0.005) reached_at = t;
    max_pos = std::max(max_pos, x);
  });
  EXPECT_LT(before_reaction, 0.005) << "no movement before the reaction time";
  ASSERT_GT(reached_at, cfg.patient.reaction_time_s);
  EXPECT_LT(reached_at, 5.0);
  EXPECT_LT(max_pos, cfg.joints[0].max_position) << "stops near the goal, not at the end stop";
  // Past the comfortable limit pain makes the antagonist guard: the limb withdraws towards the
  // limit once the patient stops pushing, but does not fall back to the start.
  EXPECT_GT(plant.joints()[0].position, cfg.patient.comfortable_limit - 0.01);
  // The effort shows in the agonist's EMG: far above the 5 µV rest while moving.
  const std::size_t moving_from =
      static_cast<std::size_t>((cfg.patient.reaction_time_s + 0.2) * 1000);
  std::vector<float> moving(emg.begin() + static_cast<std::ptrdiff_t>(moving_from * 2),
                            emg.begin() + static_cast<std::ptrdiff_t>(moving_from * 2 + 1000));
  EXPECT_GT(rms(moving, 2, 0), 20 * cfg.patient.rest_noise_uv);
}

TEST(Plant, RelaxedAndWeakDoNotReachTheGoal) {
  for (const auto& [name, at_most] : {std::pair<std::string, double>{"relaxed", 0.01},
                                      std::pair<std::string, double>{"trigger_then_relax", 0.03},
                                      std::pair<std::string, double>{"weak", 0.15}}) {
    const auto cfg = knee({name});
    Plant plant(cfg);
    plant.set_drive(drive(DriveMode::kResist));
    double max_pos = -1;
    run(plant, 6.0, [&](const Plant& p) { max_pos = std::max(max_pos, p.joints()[0].position); });
    EXPECT_LT(max_pos, at_most) << name;
    EXPECT_GT(plant.joints()[0].position, cfg.joints[0].min_position - 0.005) << name;
  }
}

TEST(Plant, AssistMovesTheLimbAtTheDemandedSpeedAndReturnBringsItBack) {
  Plant plant(knee({"relaxed"}));
  plant.set_drive(drive(DriveMode::kAssist, 0.2, 0.05));
  run(plant, 2.0);
  // Half-way after 2 s at 50 mm/s (the position loop lags by a few mm at most).
  EXPECT_NEAR(plant.joints()[0].position, 0.1, 0.005);
  EXPECT_NEAR(plant.joints()[0].velocity, 0.05, 0.005);
  run(plant, 3.0);
  EXPECT_NEAR(plant.joints()[0].position, 0.2, 0.002);
  plant.set_drive(drive(DriveMode::kReturnToStart, 0.0, 0.1));
  run(plant, 3.0);
  EXPECT_NEAR(plant.joints()[0].position, 0.0, 0.002);
}

TEST(Plant, FesCurrentProducesForce) {
  const auto cfg = knee({"relaxed"});
  Plant without(cfg), with(cfg);
  without.set_drive(drive(DriveMode::kResist));
  with.set_drive(drive(DriveMode::kResist));
  with.set_stimulation({{20.0, 30.0, 300.0}});
  run(without, 3.0);
  run(with, 3.0);
  // 20 mA at 300 µs / 30 Hz, motor threshold 6 mA → 0.25 N/mA · 14 mA = 3.5 N once built up.
  const double recruited = 20.0 - cfg.patient.fes_motor_threshold_ma;
  ASSERT_DOUBLE_EQ(recruited, 14.0);
  EXPECT_NEAR(with.fes_activation(), cfg.patient.fes_force_per_ma * recruited, 0.01);
  EXPECT_EQ(without.fes_activation(), 0.0);
  // 3.5 N against 30 + 90 N·s/m of damping and resistance: about 29 mm/s.
  EXPECT_NEAR(with.joints()[0].velocity, 3.5 / 120.0, 0.004);
  EXPECT_GT(with.joints()[0].position, without.joints()[0].position + 0.06);
  // Shorter pulses and lower frequency give proportionally less force.
  Plant half(cfg);
  half.set_drive(drive(DriveMode::kResist));
  half.set_stimulation({{20.0, 15.0, 150.0}});
  run(half, 3.0);
  EXPECT_NEAR(half.fes_activation(), cfg.patient.fes_force_per_ma * recruited * 0.5 * 0.5, 0.01);
}

// Calibration needs a response that depends on the amplitude: nothing below the motor threshold,
// too slow to finish within an attempt at low amplitudes, the end of the path at higher ones.
TEST(Plant, FesBelowTheMotorThresholdMovesNothingAndLowAmplitudesDoNotCompleteTheMovement) {
  auto cfg = knee({"voluntary"});  // the instruction to relax overrides the script
  const auto reached_in = [&](double amplitude_ma, double seconds) {
    Plant plant(cfg);
    plant.set_calibrating(true);
    plant.set_drive(drive(DriveMode::kResist));  // resistance 90 N·s/m: level 0.3 of 300
    plant.set_stimulation({{amplitude_ma, 30.0, 300.0}});
    run(plant, seconds);
    EXPECT_EQ(plant.repetition(), 0);              // an FES attempt is not a repetition
    EXPECT_EQ(plant.voluntary_activation(), 0.0);  // relaxed
    return plant.joints()[0].position;
  };
  EXPECT_LT(reached_in(5.0, 6.0), 0.002);  // below threshold: the limb stays
  EXPECT_LT(reached_in(12.0, 6.0), 0.10);  // 1.5 N: ~12 mm/s
  EXPECT_LT(reached_in(20.0, 6.0), 0.19);  // 3.5 N: ~29 mm/s, short of the end (0.19 m)
  EXPECT_GT(reached_in(28.0, 6.0), 0.19);  // 5.5 N: ~46 mm/s
  // Monotonic in the amplitude.
  double last = -1.0;
  for (double a = 8.0; a <= 36.0; a += 4.0) {
    const double p = reached_in(a, 3.0);
    EXPECT_GT(p, last) << a;
    last = p;
  }
}

TEST(Plant, StimulationAboveTheToleranceHurts) {
  const auto cfg = knee({"relaxed"});
  ASSERT_DOUBLE_EQ(cfg.patient.fes_tolerance_ma, 36.0);
  Plant ok(cfg), over(cfg);
  for (Plant* p : {&ok, &over}) p->set_drive(drive(DriveMode::kHold));
  ok.set_stimulation({{36.0, 30.0, 300.0}});
  over.set_stimulation({{45.0, 30.0, 300.0}});
  run(ok, 2.0);
  run(over, 2.0);
  EXPECT_LT(ok.true_pain(), 0.5);
  EXPECT_GT(over.true_pain(), 8.0);  // 7 + 6 x 9/36 = 8.5
}

TEST(Plant, DriveLinkLossHoldsTheLimbWithoutStartingARepetition) {
  Plant plant(knee({"voluntary", "relaxed"}));
  plant.set_drive(drive(DriveMode::kResist));
  run(plant, 1.0);
  ASSERT_EQ(plant.repetition(), 1);
  plant.set_drive_link_lost(true);
  const double held = plant.joints()[0].position;
  run(plant, 0.3);
  // Held (the 12 N push deflects the stiff hold by ~3 mm), although the patient pushes.
  EXPECT_NEAR(plant.joints()[0].position, held, 0.005);
  plant.set_drive_link_lost(false);
  plant.set_drive(drive(DriveMode::kResist));  // the same command again once the link is back
  run(plant, 0.5);
  EXPECT_EQ(plant.repetition(), 1);
  EXPECT_EQ(plant.behaviour(), Behaviour::kVoluntary);
  EXPECT_GT(plant.joints()[0].position, held + 0.005);  // moving again
}

TEST(Plant, CalibrationAttemptsDoNotAdvanceTheScript) {
  Plant plant(knee({"voluntary", "relaxed"}));
  plant.set_calibrating(true);
  for (int k = 0; k < 3; ++k) {
    plant.set_drive(drive(DriveMode::kReturnToStart));
    run(plant, 0.5);
    plant.set_drive(drive(DriveMode::kResist));
    run(plant, 0.5);
  }
  EXPECT_EQ(plant.repetition(), 0);
  plant.set_calibrating(false);
  plant.set_drive(drive(DriveMode::kReturnToStart));
  run(plant, 0.5);
  plant.set_drive(drive(DriveMode::kResist));
  run(plant, 0.1);
  EXPECT_EQ(plant.repetition(), 1);
  EXPECT_EQ(plant.behaviour(), Behaviour::kVoluntary);  // the script starts at its first entry
}

TEST(Plant, WeakRepetitionRespondsWeaklyToFes) {
  const auto cfg = knee({"weak"});
  Plant plant(cfg);
  plant.set_drive(drive(DriveMode::kResist));
  plant.set_stimulation({{20.0, 30.0, 300.0}});
  run(plant, 3.0);
  EXPECT_NEAR(plant.fes_activation(),
              cfg.patient.fes_force_per_ma * (20.0 - cfg.patient.fes_motor_threshold_ma) *
                  cfg.patient.weak_fes_response,
              0.01);
}

TEST(Plant, StimulationArtefactIsAtTheStimulationFrequencyInChannel0) {
  auto cfg = knee({"relaxed"});
  Plant plant(cfg);
  plant.set_drive(drive(DriveMode::kHold));
  plant.set_stimulation({{20.0, 30.0, 300.0}});
  const auto emg = run(plant, 10.0);
  // Each pulse adds 40 µV/mA · 20 mA = 800 µV to channel 0, decaying in ~1.5 ms: count the pulses
  // as upward crossings of 500 µV.
  std::vector<std::size_t> pulses;
  for (std::size_t i = 0; i < emg.size() / 2; ++i) {
    if (emg[2 * i] >= 500.0f && (i == 0 || emg[2 * (i - 1)] < 500.0f)) pulses.push_back(i);
  }
  ASSERT_GE(pulses.size(), 2u);
  EXPECT_EQ(pulses.size(), 300u) << "30 Hz for 10 s";
  const double mean_interval_s = static_cast<double>(pulses.back() - pulses.front()) / 1000.0 /
                                 static_cast<double>(pulses.size() - 1);
  EXPECT_NEAR(1.0 / mean_interval_s, 30.0, 0.05);
  // The spectrum peaks at the stimulation frequency, not next to it.
  const double at_30 = dft_magnitude(emg, 2, 0, 1000, 30.0);
  EXPECT_GT(at_30, 10.0 * dft_magnitude(emg, 2, 0, 1000, 29.4));
  EXPECT_GT(at_30, 10.0 * dft_magnitude(emg, 2, 0, 1000, 45.0));
  // The other electrode sees it weaker (coupling 0.3), still at 30 Hz.
  const double ch1_at_30 = dft_magnitude(emg, 2, 1, 1000, 30.0);
  EXPECT_NEAR(ch1_at_30 / at_30, 0.3, 0.02);
  EXPECT_EQ(plant.clipped_samples(), 0u);
}

TEST(Plant, ArtefactScalesWithAmplitudeAndStopsWithStimulation) {
  Plant plant(knee({"relaxed"}));
  plant.set_drive(drive(DriveMode::kHold));
  plant.set_stimulation({{10.0, 20.0, 300.0}});
  std::vector<float> on;
  plant.advance(2.0, on);
  double peak = 0;
  for (std::size_t i = 0; i < on.size(); i += 2) peak = std::max(peak, static_cast<double>(on[i]));
  EXPECT_NEAR(peak, 400.0, 40.0) << "40 µV/mA · 10 mA plus noise";
  plant.set_stimulation({});
  std::vector<float> off;
  plant.advance(0.1, off);  // let the last artefact decay
  off.clear();
  plant.advance(2.0, off);
  double off_peak = 0;
  for (std::size_t i = 0; i < off.size(); i += 2)
    off_peak = std::max(off_peak, std::abs(static_cast<double>(off[i])));
  EXPECT_LT(off_peak, 40.0);
}

TEST(Plant, PainRisesOnlyPastTheComfortableLimit) {
  const auto cfg = knee({"relaxed"});  // comfortable_limit 0.17 m, pain_span 0.05 m
  Plant plant(cfg);
  plant.set_drive(drive(DriveMode::kAssist, 0.165, 0.05));
  double max_pain = 0;
  run(plant, 6.0, [&](const Plant& p) { max_pain = std::max(max_pain, p.true_pain()); });
  ASSERT_NEAR(plant.joints()[0].position, 0.165, 0.002);
  EXPECT_EQ(max_pain, 0.0) << "below the comfortable limit: no pain at all";
  plant.set_drive(drive(DriveMode::kHold));
  run(plant, 2.0, [&](const Plant& p) { max_pain = std::max(max_pain, p.true_pain()); });
  EXPECT_EQ(max_pain, 0.0);

  for (const double target : {0.18, 0.20}) {
    plant.set_drive(drive(DriveMode::kAssist, target, 0.05));
    run(plant, 4.0);
    plant.set_drive(drive(DriveMode::kHold));
    run(plant, 3.0);  // 10 time constants of the 0.3 s pain lag
    const double x = plant.joints()[0].position;
    ASSERT_GT(x, cfg.patient.comfortable_limit);
    EXPECT_NEAR(plant.true_pain(),
                10.0 * (x - cfg.patient.comfortable_limit) / cfg.patient.pain_span, 0.05)
        << "at " << x << " m";
  }
  EXPECT_GT(plant.true_pain(), 5.0);
  // Back inside the range the pain fades.
  plant.set_drive(drive(DriveMode::kReturnToStart, 0.0, 0.1));
  run(plant, 4.0);
  EXPECT_LT(plant.true_pain(), 0.01);
}

TEST(Plant, ScriptAdvancesOneBehaviourPerResistOnset) {
  Plant plant(knee({"voluntary", "relaxed", "weak"}));
  EXPECT_EQ(plant.repetition(), 0);
  plant.set_drive(drive(DriveMode::kResist));
  EXPECT_EQ(plant.repetition(), 1);
  EXPECT_EQ(plant.behaviour(), Behaviour::kVoluntary);
  plant.set_drive(drive(DriveMode::kResist));  // refreshed command: same repetition
  EXPECT_EQ(plant.repetition(), 1);
  const std::vector<std::pair<DriveMode, Behaviour>> sequence{
      {DriveMode::kHold, Behaviour::kRelaxed},
      {DriveMode::kAssist, Behaviour::kWeak},
      {DriveMode::kReturnToStart, Behaviour::kVoluntary},  // cyclic
      {DriveMode::kSafe, Behaviour::kRelaxed}};
  int expected = 1;
  for (const auto& [between, behaviour] : sequence) {
    plant.set_drive(drive(between));
    std::vector<float> emg;
    plant.advance(0.1, emg);
    EXPECT_EQ(plant.repetition(), expected) << "only a RESIST onset starts a repetition";
    plant.set_drive(drive(DriveMode::kResist));
    EXPECT_EQ(plant.repetition(), ++expected);
    EXPECT_EQ(plant.behaviour(), behaviour) << "repetition " << expected;
  }
}

TEST(Plant, SameSeedGivesBitIdenticalEmg) {
  const auto cfg = knee({"voluntary", "trigger_then_relax"});
  const auto session = [&](std::uint64_t seed) {
    auto c = cfg;
    c.seed = seed;
    Plant plant(c);
    std::vector<float> all;
    plant.set_drive(drive(DriveMode::kResist));
    plant.advance(2.0, all);
    plant.set_stimulation({{15.0, 30.0, 300.0}});
    plant.advance(1.0, all);
    plant.set_drive(drive(DriveMode::kReturnToStart));
    plant.set_stimulation({});
    plant.advance(1.0, all);
    plant.set_drive(drive(DriveMode::kResist));
    plant.advance(1.5, all);
    return all;
  };
  const auto a = session(7), b = session(7), c = session(8);
  ASSERT_EQ(a.size(), 2u * 5500u);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_TRUE(a == b) << "same seed, same inputs: bit-identical";
  ASSERT_EQ(a.size(), c.size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) differ += a[i] != c[i] ? 1 : 0;
  EXPECT_GT(differ, a.size() * 9 / 10) << "another seed is another noise";
}

TEST(Plant, AdvanceInAnyStepSizeGivesTheSameSamples) {
  const auto cfg = knee({"voluntary"});
  Plant one(cfg), many(cfg);
  one.set_drive(drive(DriveMode::kResist));
  many.set_drive(drive(DriveMode::kResist));
  std::vector<float> a, b;
  one.advance(2.0, a);
  for (int i = 0; i < 400; ++i) many.advance(0.005, b);  // the node's 5-sample chunks
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(one.emg_samples(), many.emg_samples());
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(a[i]) - b[i]));
  EXPECT_LT(worst, 0.01) << "µV";
  EXPECT_NEAR(one.joints()[0].position, many.joints()[0].position, 1e-6);
}

TEST(Plant, ClippingAtTheAdcLimitIsCountedAndBounded) {
  auto cfg = knee({"voluntary"});
  cfg.emg.adc_limit_uv = 100.0;
  Plant plant(cfg);
  plant.set_drive(drive(DriveMode::kResist));
  const auto emg = run(plant, 3.0);
  EXPECT_GT(plant.clipped_samples(), 100u);
  std::uint32_t at_limit = 0;
  for (const float v : emg) {
    ASSERT_LE(std::abs(v), 100.0f);
    at_limit += std::abs(v) == 100.0f ? 1u : 0u;
  }
  EXPECT_EQ(at_limit, plant.clipped_samples());
}

TEST(Plant, UpperLimbPresetHasThePaperRanges) {
  const auto joints = rehab::plant::device_preset("upper_limb_exoskeleton");
  ASSERT_EQ(joints.size(), 2u);
  EXPECT_NEAR(joints[0].max_position * 180.0 / M_PI, 130.0, 1e-9);
  EXPECT_EQ(joints[0].max_force, 65.0);
  EXPECT_NEAR(joints[1].min_position * 180.0 / M_PI, -90.0, 1e-9);
  EXPECT_NEAR(joints[1].max_position * 180.0 / M_PI, 90.0, 1e-9);
  EXPECT_EQ(joints[1].max_force, 8.0);
  EXPECT_THROW(rehab::plant::device_preset("ankle"), std::invalid_argument);
}

}  // namespace
