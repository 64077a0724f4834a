#include <gtest/gtest.h>

#include <cmath>

#include "rehab/fuzzy/fis_io.hpp"
#include "rehab/fuzzy/pain_model.hpp"

namespace rehab::fuzzy {
namespace {

const std::string kBlock1 = REHAB_DEPLOY_FIS "/pain_block1_contraction.fis";
const std::string kBlock2 = REHAB_DEPLOY_FIS "/pain_block2_pain.fis";

PainInputs features(double level, double torque_nm, double rom_percent) {
  PainInputs in;
  in.rms = in.ssi = in.v_order = in.log_detector = level;
  in.torque_nm = torque_nm;
  in.rom_percent = rom_percent;
  return in;
}

class PainModelTest : public ::testing::Test {
 protected:
  PainModel model_{kBlock1, kBlock2};
  PainEstimate est_;

  PainEstimate run(const PainInputs& in) {
    EXPECT_EQ(model_.estimate(in, est_), EvalStatus::kOk);
    return est_;
  }
};

TEST_F(PainModelTest, AtRestPainIsLow) {
  const PainEstimate e = run(features(0.5, 2.0, 0.0));
  EXPECT_LT(e.contraction, 2.5);
  EXPECT_LT(e.pain, kMildPainFrom);
  EXPECT_EQ(e.pain_class, PainClass::kNone);
}

TEST_F(PainModelTest, TorquePeakWithoutContractionIsNotHigh) {
  for (double torque : {45.0, 55.0, 65.0}) {
    const PainEstimate e = run(features(0.5, torque, 40.0));
    EXPECT_LT(e.pain, kModeratePainFrom) << torque;
    EXPECT_LE(static_cast<int>(e.pain_class), static_cast<int>(PainClass::kMild)) << torque;
  }
}

TEST_F(PainModelTest, TorquePeakWithHighContractionIsHigh) {
  for (double torque : {50.0, 60.0, 65.0}) {
    const PainEstimate e = run(features(9.0, torque, 40.0));
    EXPECT_GT(e.contraction, 7.5);
    EXPECT_GE(e.pain, kSeverePainFrom) << torque;
    EXPECT_EQ(e.pain_class, PainClass::kSevere) << torque;
    // The strongest block-2 rule concludes "severe" (output MF 4).
    const int top = e.top_rules_block2[0].rule;
    ASSERT_GT(top, 0);
    EXPECT_EQ(model_.block2().system().rules[static_cast<std::size_t>(top - 1)].consequent[0], 4);
    EXPECT_GE(e.top_rules_block2[0].strength, e.top_rules_block2[1].strength);
  }
}

TEST_F(PainModelTest, ReachedRomGoalLowersThePain) {
  for (double torque : {50.0, 60.0}) {
    const double before = run(features(9.0, torque, 40.0)).pain;
    const PainEstimate after = run(features(9.0, torque, 100.0));
    EXPECT_LT(after.pain, before - 1.0) << torque;
    EXPECT_LT(static_cast<int>(after.pain_class), static_cast<int>(PainClass::kSevere));
  }
}

TEST_F(PainModelTest, ContractionRisesWithTheFeatures) {
  double previous = -1.0;
  for (double level = 0.0; level <= 10.0; level += 1.0) {
    const double c = run(features(level, 10.0, 50.0)).contraction;
    EXPECT_GT(c, previous) << level;
    previous = c;
  }
}

TEST_F(PainModelTest, RejectsNaNAndReportsClipping) {
  PainInputs in = features(5.0, 20.0, 50.0);
  in.torque_nm = std::nan("");
  EXPECT_EQ(model_.estimate(in, est_), EvalStatus::kNonFiniteInput);
  EXPECT_TRUE(std::isnan(est_.pain));
  in = features(5.0, 80.0, 120.0);
  ASSERT_EQ(model_.estimate(in, est_), EvalStatus::kOk);
  EXPECT_TRUE(est_.inputs_clipped);
  EXPECT_EQ(est_.inputs_used[4], 65.0);
  EXPECT_EQ(est_.inputs_used[5], 100.0);
  ASSERT_EQ(model_.estimate(features(5.0, 20.0, 50.0), est_), EvalStatus::kOk);
  EXPECT_FALSE(est_.inputs_clipped);
}

TEST_F(PainModelTest, HashIsFnv1aOfBothFiles) {
  EXPECT_EQ(to_hex(fnv1a64("")), "cbf29ce484222325");
  EXPECT_EQ(to_hex(fnv1a64("a")), "af63dc4c8601ec8c");
  EXPECT_EQ(to_hex(fnv1a64("foobar")), "85944171f73967e8");
  const std::string t1 = read_text_file(kBlock1), t2 = read_text_file(kBlock2);
  EXPECT_EQ(model_.content_hash(), to_hex(fnv1a64(t1 + t2)));
  std::string changed = t2;
  changed.replace(changed.find("R1 relaxed"), 10, "R1 RELAXED");
  EXPECT_NE(PainModel::from_text(t1, changed).content_hash(), model_.content_hash());
}

TEST(PainModel, RefusesBlocksOfTheWrongShape) {
  try {
    PainModel m(kBlock2, kBlock2);
    FAIL();
  } catch (const FisError& e) {
    EXPECT_NE(std::string(e.what()).find("expected 4 inputs and 1 output"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(PainModel(kBlock1, REHAB_SHARED_DATA "/fis/tipper.fis"), FisError);
}

TEST(PainModel, DeployedRulesAllHaveRationales) {
  for (const std::string& path : {kBlock1, kBlock2}) {
    const FisSystem s = load_fis_file(path);
    for (std::size_t r = 0; r < s.rules.size(); ++r) {
      EXPECT_FALSE(s.rules[r].rationale.empty()) << path << " rule " << (r + 1);
    }
    for (const Variable& v : s.inputs) {
      for (const auto& mf : v.mfs) EXPECT_EQ(mf.type, MfType::kGaussmf) << path;
    }
  }
  EXPECT_EQ(load_fis_file(kBlock1).inputs[0].mfs.size(), 5u);
  EXPECT_EQ(load_fis_file(kBlock2).inputs[2].mfs.size(), 4u);
  EXPECT_EQ(load_fis_file(kBlock2).outputs[0].mfs.size(), 4u);
}

}  // namespace
}  // namespace rehab::fuzzy
