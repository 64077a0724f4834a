// The clinical and OSCS scenarios.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "rehab/validation/clinical.hpp"
#include "rehab/validation/oscs.hpp"

namespace rehab::validation {
namespace {

using session::AanState;

const ClinicalResult& clinical() {
  static const ClinicalResult r = run_clinical(ClinicalOptions{});
  return r;
}

const ClinicalRun& find(int patient, Exercise e) {
  for (const auto& run : clinical().runs) {
    if (run.patient == patient && run.exercise == e) return run;
  }
  throw std::runtime_error("run missing");
}

TEST(Clinical, ProfilesLikeThePapersPatients) {
  const auto& r = clinical();
  ASSERT_EQ(r.runs.size(), 4u);
  ASSERT_EQ(r.repetitions.size(), 4u * 60u);
  // Patient 1: mostly voluntary in knee extension, mostly FES Trig in ankle dorsiflexion.
  const auto& p1ke = find(1, Exercise::kKneeExtension);
  const auto& p1adf = find(1, Exercise::kAnkleDorsiflexion);
  EXPECT_GE(p1ke.counts[0], 50);
  EXPECT_GE(p1adf.counts[1], 40);
  EXPECT_GT(p1adf.counts[1], p1adf.counts[0] + p1adf.counts[2] + p1adf.counts[3]);
  // Patient 2: knee extension voluntary throughout.
  EXPECT_EQ(find(2, Exercise::kKneeExtension).counts[0], 60);
}

TEST(Clinical, PatientTwoNeedsLessSupportAsTheSessionGoesOn) {
  int supported_first = 0, supported_last = 0;
  for (const auto& rep : clinical().repetitions) {
    if (rep.patient != 2 || rep.exercise != Exercise::kAnkleDorsiflexion) continue;
    const bool supported = rep.final_state != AanState::kVol;
    if (rep.index <= 20) supported_first += supported ? 1 : 0;
    if (rep.index > 40) supported_last += supported ? 1 : 0;
    EXPECT_DOUBLE_EQ(rep.threshold_scale, rep.index >= 10 ? 0.8 : 1.0);
  }
  EXPECT_GE(supported_first, 5);
  EXPECT_EQ(supported_last, 0);
}

TEST(Clinical, PlotIsAPng) {
  const std::string png = std::string(VALIDATION_TEST_WORK_DIR) + "/clinical_test.png";
  std::remove(png.c_str());
  const std::string why = plot_clinical(clinical(), png);
  if (why.find("gnuplot") != std::string::npos && why.find("exit 127") != std::string::npos) {
    GTEST_SKIP() << "gnuplot not installed";
  }
  ASSERT_EQ(why, "");
  std::ifstream in(png, std::ios::binary);
  char magic[4] = {};
  in.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

TEST(Oscs, PainReliefWhenPainPassesTheThresholdAndRelaxAtTheEnd) {
  OscsOptions o;
  o.iterations = 30;
  const auto r = run_oscs_scenario(o);
  ASSERT_EQ(r.iterations.size(), 30u);
  int with_relief = 0;
  for (const auto& it : r.iterations) {
    EXPECT_GT(it.rom_deg, 0.7 * (r.end_deg - r.start_deg));
    EXPECT_LE(it.rom_deg, r.end_deg - r.start_deg + 1.0);
    // Pain relief exactly where the pain reached the threshold.
    EXPECT_EQ(it.pain_active, it.peak_pain >= o.pain_threshold) << "iteration " << it.iteration;
    EXPECT_EQ(it.pain_active, it.pain_relief_s > 0.0) << "iteration " << it.iteration;
    with_relief += it.pain_active ? 1 : 0;
  }
  EXPECT_GT(with_relief, 0);
  EXPECT_LT(with_relief, 30);
  // The early iterations (comfortable range wider than the exercise) are pain free.
  EXPECT_FALSE(r.iterations[0].pain_active);
  EXPECT_NEAR(r.relax_s, r.relax_configured_s, 0.05);
  EXPECT_TRUE(r.off_after_relax);
}

TEST(Oscs, AHigherThresholdMeansLessPainRelief) {
  OscsOptions low, high;
  low.iterations = high.iterations = 12;
  low.pain_threshold = 3.0;
  high.pain_threshold = 9.5;
  int n_low = 0, n_high = 0;
  for (const auto& it : run_oscs_scenario(low).iterations) n_low += it.pain_active ? 1 : 0;
  for (const auto& it : run_oscs_scenario(high).iterations) n_high += it.pain_active ? 1 : 0;
  EXPECT_GT(n_low, n_high);
}

}  // namespace
}  // namespace rehab::validation
