// The closed loop (VirtualRig) and the two small plant additions it relies on.
#include <gtest/gtest.h>

#include <cmath>

#include "../../../services/aan_coordinator/validation/src/exercise_models.hpp"
#include "rehab/common/config.hpp"
#include "rehab/plant/plant.hpp"
#include "rehab/validation/rig.hpp"

namespace rehab::validation {
namespace {

nlohmann::json deploy_sim() { return config::load_json_file(VALIDATION_TEST_DEPLOY_SIM); }

TEST(PlantAdditions, ExistingConfigLoadsWithoutReflexVariability) {
  auto j = deploy_sim();
  const auto c = plant::load_plant_config(config::JsonObject(j, VALIDATION_TEST_DEPLOY_SIM));
  EXPECT_EQ(c.patient.drop_reflex_variability, 0.0);
  j["patient"]["drop_reflex_variability"] = 0.4;
  EXPECT_EQ(
      plant::load_plant_config(config::JsonObject(j, "x.json")).patient.drop_reflex_variability,
      0.4);
  j["patient"]["drop_reflex_variability"] = 7.0;
  try {
    plant::load_plant_config(config::JsonObject(j, "x.json"));
    FAIL() << "out-of-range variability accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("drop_reflex_variability"), std::string::npos) << e.what();
  }
}

// Peak reflex activation during the drop at the first resist onset after a position mode.
double drop_reflex_peak(plant::PlantConfig c) {
  plant::Plant p(c);
  std::vector<float> emg;
  plant::DriveCommand d;
  d.mode = plant::DriveMode::kResist;
  d.resistance = 100;
  p.set_drive(d);
  double peak_force = 0;
  for (int i = 0; i < 500; ++i) {
    p.advance(1e-3, emg);
    // The reflex shows as agonist EMG on channel 0 while the relaxed limb falls.
    peak_force = std::max(peak_force, static_cast<double>(std::fabs(emg[emg.size() - 2])));
  }
  return peak_force;
}

TEST(PlantAdditions, VariabilityZeroKeepsTheRandomSequence) {
  auto j = deploy_sim();
  auto c = plant::load_plant_config(config::JsonObject(j, "x.json"));
  c.patient.drop_reflex_gain = 0.5;
  c.script = {plant::Behaviour::kRelaxed};
  // Without variability no extra random draw happens: two plants give identical EMG.
  EXPECT_EQ(drop_reflex_peak(c), drop_reflex_peak(c));
  auto varied = c;
  varied.patient.drop_reflex_variability = 0.5;
  EXPECT_NE(drop_reflex_peak(c), drop_reflex_peak(varied));
}

TEST(PlantAdditions, SetPatientChangesTheCapabilityFromNowOn) {
  auto j = deploy_sim();
  auto c = plant::load_plant_config(config::JsonObject(j, "x.json"));
  c.script = {plant::Behaviour::kVoluntary};
  c.patient.reaction_time_s = 0.0;
  plant::Plant p(c);
  std::vector<float> emg;
  plant::DriveCommand d;
  d.mode = plant::DriveMode::kResist;
  d.resistance = 100;
  p.set_drive(d);
  p.advance(0.5, emg);
  EXPECT_NEAR(p.voluntary_activation(), c.patient.voluntary_effort, 0.01);
  auto weaker = c.patient;
  weaker.voluntary_effort = 0.05;
  p.set_patient(weaker);
  p.advance(0.5, emg);
  EXPECT_NEAR(p.voluntary_activation(), 0.05, 0.01);
}

RigConfig knee_rig(const plant::PatientProfile& patient, plant::Behaviour behaviour,
                   bool blanking) {
  const auto m = detail::exercise_model(Exercise::kKneeExtension);
  auto c = detail::aan_rig_config(m, patient, 3, blanking);
  c.plant.script = {behaviour};
  return c;
}

session::SessionConfig knee_session(double blanking_s, int repetitions) {
  detail::AanSessionSettings s;
  s.repetitions = repetitions;
  s.blanking_s = blanking_s;
  return detail::aan_session_config(detail::exercise_model(Exercise::kKneeExtension), s, "test");
}

TEST(VirtualRig, RejectsInconsistentConfiguration) {
  const auto p = make_participants(Exercise::kKneeExtension, 1, 1)[0].profile;
  auto c = knee_rig(p, plant::Behaviour::kRelaxed, true);
  c.filter.fs_hz = 2000;
  EXPECT_THROW(VirtualRig{c}, std::invalid_argument);
  c = knee_rig(p, plant::Behaviour::kRelaxed, true);
  c.robot_max_speed = 0;
  EXPECT_THROW(VirtualRig{c}, std::invalid_argument);
}

TEST(VirtualRig, ThresholdFromRestAndAVoluntaryRepetitionEndsInVol) {
  const auto p = make_participants(Exercise::kKneeExtension, 1, 1)[0].profile;
  VirtualRig rig(knee_rig(p, plant::Behaviour::kVoluntary, true));
  const double threshold = rig.calibrate_trigger(3.0);
  // Rectified band-passed rest noise: mean + 3 SD lies a few times above the noise RMS.
  EXPECT_GT(threshold, 1.0 * p.rest_noise_uv);
  EXPECT_LT(threshold, 5.0 * p.rest_noise_uv);
  EXPECT_NEAR(rig.time_s(), 3.5, 1e-9);
  rig.start_session(knee_session(0.5, 2));
  ASSERT_TRUE(rig.run_session(60.0, {}));
  const auto& out = rig.session().outcomes();
  ASSERT_EQ(out.size(), 2u);
  for (const auto& o : out) {
    EXPECT_TRUE(o.completed);
    EXPECT_EQ(o.final_state, session::AanState::kVol);
    EXPECT_GT(o.trigger_count, 0);  // the voluntary contraction shows in the EMG
    EXPECT_GE(o.rom_m, 0.29);
  }
  EXPECT_EQ(rig.robot_rejected(), 0u);
}

TEST(VirtualRig, BlankingSuppressesTheDropReflexTrigger) {
  auto p = make_participants(Exercise::kKneeExtension, 1, 1)[0].profile;
  p.drop_reflex_gain = 0.3;  // a brisk reflex: every drop shows in the EMG
  p.drop_reflex_variability = 0.0;
  for (const bool blanking : {true, false}) {
    VirtualRig rig(knee_rig(p, plant::Behaviour::kRelaxed, blanking));
    rig.calibrate_trigger(3.0);
    rig.start_session(knee_session(blanking ? 0.5 : 0.0, 1));
    ASSERT_TRUE(rig.run_session(60.0, {}));
    const auto& o = rig.session().outcomes().at(0);
    if (blanking) {
      EXPECT_EQ(o.final_state, session::AanState::kFesAuto);
    } else {
      EXPECT_EQ(o.final_state, session::AanState::kFesTrig);
      ASSERT_TRUE(std::isfinite(o.decisive_trigger_t_s));
      EXPECT_LT(o.decisive_trigger_t_s - o.start_t_s, 0.4);  // during the drop
    }
  }
}

}  // namespace
}  // namespace rehab::validation
