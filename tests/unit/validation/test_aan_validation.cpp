// The technical validation with a reduced panel: onset targets and accuracy with blanking, and the
// Trig-instead-of-Auto error without it.
#include <gtest/gtest.h>

#include <cmath>

#include "rehab/validation/aan_validation.hpp"

namespace rehab::validation {
namespace {

using session::AanState;

struct Run {
  AanValidationResult result;
  AanSummary summary;
};

Run run(Exercise exercise, int participants, bool blanking, std::uint64_t seed = 1) {
  AanValidationOptions o;
  o.exercise = exercise;
  o.participants = participants;
  o.seed = seed;
  o.blanking = blanking;
  Run r;
  r.result = run_aan_validation(o);
  r.summary = summarise(r.result);
  return r;
}

// One run per setting, shared by the tests below (each takes a few seconds).
const Run& knee_on() {
  static const Run r = run(Exercise::kKneeExtension, 3, true);
  return r;
}
const Run& knee_off() {
  static const Run r = run(Exercise::kKneeExtension, 3, false);
  return r;
}
const Run& ankle_on() {
  static const Run r = run(Exercise::kAnkleDorsiflexion, 2, true);
  return r;
}

void expect_onsets(const Run& r) {
  // Pooled over repetitions: the targets of the issue.
  EXPECT_NEAR(r.summary.fes_onset_trig_after_trigger_s.mean, 2.00, 0.02);
  EXPECT_NEAR(r.summary.fes_onset_auto_s.mean, 10.00, 0.02);
  EXPECT_NEAR(r.summary.mech_onset_s.mean, 2.00, 0.02);
  EXPECT_GT(r.summary.fes_onset_trig_after_trigger_s.n, 0);
  // Every single repetition: FES at the first 50 Hz sample at or after trigger + 2 s.
  for (const auto& rep : r.result.repetitions) {
    if (rep.target == AanState::kFesTrig && rep.through_trig) {
      EXPECT_GE(rep.fes_after_trigger_s, 2.0 - 1e-6);
      EXPECT_LE(rep.fes_after_trigger_s, 2.02 + 1e-6);
    }
    if (rep.through_auto) {
      EXPECT_NEAR(rep.fes_onset_delay_s, 10.0, 1e-6);
    }
    if (rep.final_state == AanState::kFesMech) {
      EXPECT_NEAR(rep.mech_after_fes_s, 2.0, 0.02 + 1e-6);
    }
  }
}

TEST(AanValidation, KneeExtensionWithBlankingIsAccurateAndOnTime) {
  const auto& r = knee_on();
  ASSERT_EQ(r.summary.total, 3 * 80);
  EXPECT_GE(100.0 * r.summary.correct / r.summary.total, 99.0);
  EXPECT_EQ(r.summary.trig_instead_of_auto, 0);
  expect_onsets(r);
  // Every state was exercised 20 times per participant.
  for (int t = 0; t < 4; ++t) {
    int row = 0;
    for (int f = 0; f < 4; ++f)
      row += r.summary.confusion[static_cast<std::size_t>(t)][static_cast<std::size_t>(f)];
    EXPECT_EQ(row, 60) << "target " << t;
  }
}

TEST(AanValidation, AnkleDorsiflexionWithBlankingIsAccurateAndOnTime) {
  const auto& r = ankle_on();
  ASSERT_EQ(r.summary.total, 2 * 80);
  EXPECT_GE(100.0 * r.summary.correct / r.summary.total, 99.0);
  expect_onsets(r);
}

TEST(AanValidation, WithoutBlankingTheLimbDropGivesTrigInsteadOfAuto) {
  const auto& off = knee_off();
  const auto& on = knee_on();
  EXPECT_GT(off.summary.trig_instead_of_auto, 0);
  // Errors come from false triggers at the repetition start: the accepted trigger of each wrong
  // Auto repetition lies inside what the blanking interval would have covered.
  int wrong = 0;
  for (const auto& rep : off.result.repetitions) {
    if (rep.target != AanState::kFesAuto || rep.final_state != AanState::kFesTrig) continue;
    ++wrong;
    EXPECT_TRUE(rep.trigger_before_fes);
    EXPECT_NEAR(rep.fes_after_trigger_s, 2.0, 0.021);
  }
  EXPECT_EQ(wrong, off.summary.trig_instead_of_auto);
  // A rate of the paper's order (9.0 % KE), not all or nothing.
  EXPECT_GT(off.summary.trig_instead_of_auto_pct, 1.0);
  EXPECT_LT(off.summary.trig_instead_of_auto_pct, 30.0);
  // The other targets are unaffected, and the same people with blanking make no such error.
  EXPECT_EQ(off.summary.confusion[0][0], 60);
  EXPECT_EQ(off.summary.confusion[1][1], 60);
  EXPECT_EQ(off.summary.confusion[3][3], 60);
  EXPECT_LT(on.summary.trig_instead_of_auto, off.summary.trig_instead_of_auto);
}

TEST(AanValidation, SameSeedSameResultOtherSeedOtherPeople) {
  const auto a = run(Exercise::kAnkleDorsiflexion, 1, false, 5);
  const auto b = run(Exercise::kAnkleDorsiflexion, 1, false, 5);
  ASSERT_EQ(a.result.repetitions.size(), b.result.repetitions.size());
  for (std::size_t i = 0; i < a.result.repetitions.size(); ++i) {
    EXPECT_EQ(a.result.repetitions[i].final_state, b.result.repetitions[i].final_state);
    EXPECT_EQ(a.result.repetitions[i].eot_s, b.result.repetitions[i].eot_s);
  }
  const auto p5 = make_participants(Exercise::kAnkleDorsiflexion, 2, 5);
  const auto p6 = make_participants(Exercise::kAnkleDorsiflexion, 2, 6);
  EXPECT_NE(p5[0].profile.strength, p6[0].profile.strength);
  EXPECT_NE(p5[0].profile.strength, p5[1].profile.strength);
}

TEST(AanValidation, ReportAndJsonCarryOursAndThePapersFigures) {
  const auto& r = knee_on();
  const std::string text = format_aan_report(r.result, r.summary);
  EXPECT_NE(text.find("Confusion matrix"), std::string::npos);
  EXPECT_NE(text.find("97.2 ± 2.2"), std::string::npos);  // paper's KE accuracy
  EXPECT_NE(text.find("10.02 ± 0.00"), std::string::npos);
  const auto j = aan_report_json(r.result, r.summary);
  EXPECT_EQ(j["exercise"], "knee-extension");
  EXPECT_EQ(j["states"]["Auto"]["paper"]["onset_s"]["mean"], 10.02);
  EXPECT_NEAR(j["onsets_pooled_s"]["fes_auto"]["mean"].get<double>(), 10.0, 1e-6);
  EXPECT_EQ(j["repetitions"].size(), 240u);
  EXPECT_EQ(j["confusion"][2][2].get<int>(), r.summary.confusion[2][2]);
}

}  // namespace
}  // namespace rehab::validation
