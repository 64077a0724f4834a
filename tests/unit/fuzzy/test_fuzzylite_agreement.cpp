// Agreement with an independent engine: fuzzylite (Debian libfuzzylite-dev) imports the same
// .fis text through fl::FisImporter and both engines evaluate it at a high output resolution.
//
// Resolution: MATLAB (and this engine) sample N points including both ends of the output range
// and take a plain sum, whose error is first order in the step (about span/N when the set is
// non-zero at an end of the range); fuzzylite's integral defuzzifiers sum the midpoints of N
// equal intervals, which is second order. Both converge to the continuous centroid, so this
// engine runs at 400001 points and fuzzylite at 20000 intervals, where each is well within
// 1e-3 of the continuous value for output spans up to 100.
// Negation: both read a negative antecedent index as 1 - mu. A negated *consequent* means
// 1 - mu(y) in MATLAB but fuzzylite applies its "not" hedge to the rule's activation degree
// (1 - w), so systems here negate antecedents only (the engine's consequent negation is checked
// against MATLAB's definition in test_engine.cpp).
#include <fl/Headers.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "rehab/fuzzy/engine.hpp"
#include "rehab/fuzzy/fis_io.hpp"
#include "rehab/fuzzy/generate.hpp"

namespace rehab::fuzzy {
namespace {

constexpr int kResolution = 400001;   // this engine: points including the ends
constexpr int kFlResolution = 20000;  // fuzzylite: interval midpoints

struct Both {
  std::unique_ptr<fl::Engine> fl;
  std::unique_ptr<Engine> ours;
};

Both load_both(const std::string& fis_text, int resolution, int fl_resolution) {
  Both b;
  b.fl.reset(fl::FisImporter().fromString(fis_text));
  std::string status;
  EXPECT_TRUE(b.fl->isReady(&status)) << status;
  for (std::size_t o = 0; o < b.fl->numberOfOutputVariables(); ++o) {
    auto* d = dynamic_cast<fl::IntegralDefuzzifier*>(b.fl->getOutputVariable(o)->getDefuzzifier());
    if (d != nullptr) d->setResolution(fl_resolution);
  }
  b.ours = std::make_unique<Engine>(parse_fis(fis_text), EngineOptions{resolution});
  return b;
}

double fl_eval(fl::Engine& e, const std::vector<double>& in) {
  for (std::size_t i = 0; i < in.size(); ++i) e.getInputVariable(i)->setValue(in[i]);
  e.process();
  return e.getOutputVariable(0)->getValue();
}

TEST(FuzzyliteAgreement, Tipper) {
  const std::string text = read_text_file(REHAB_SHARED_DATA "/fis/tipper.fis");
  Both b = load_both(text, kResolution, kFlResolution);
  Evaluation ev = b.ours->make_evaluation();
  for (double service = 0.0; service <= 10.0; service += 0.5) {
    for (double food = 0.0; food <= 10.0; food += 0.5) {
      ASSERT_EQ(b.ours->evaluate({service, food}, ev), EvalStatus::kOk);
      EXPECT_NEAR(ev.outputs[0], fl_eval(*b.fl, {service, food}), 1e-3) << service << "," << food;
    }
  }
}

TEST(FuzzyliteAgreement, PainBlocks) {
  for (const char* name : {"/pain_block1_contraction.fis", "/pain_block2_pain.fis"}) {
    const std::string text = read_text_file(std::string(REHAB_DEPLOY_FIS) + name);
    Both b = load_both(text, kResolution, kFlResolution);
    Evaluation ev = b.ours->make_evaluation();
    for (int k = 0; k < 60; ++k) {
      std::vector<double> in;
      for (const auto& v : b.ours->system().inputs) {
        in.push_back(v.min +
                     (v.max - v.min) * std::fmod(0.618034 * (k + 1) * (in.size() + 1), 1.0));
      }
      ASSERT_EQ(b.ours->evaluate(in, ev), EvalStatus::kOk);
      EXPECT_NEAR(ev.outputs[0], fl_eval(*b.fl, in), 1e-3) << name << " point " << k;
    }
  }
}

// Random systems: Gaussian/triangular/trapezoidal MFs, random rules with don't-care and negated
// antecedents, AND/OR connectives, rule weights, random AND/OR/implication/aggregation methods.
TEST(FuzzyliteAgreement, RandomSystemsCentroid) {
  int compared = 0, nothing_fired = 0;
  for (std::uint64_t seed = 100; seed < 140; ++seed) {
    RandomFisOptions opt;
    opt.num_inputs = 1 + static_cast<int>(seed % 4);
    opt.num_rules = 3 + static_cast<int>(seed % 10);
    const std::string text = write_fis(generate_random_fis(opt, seed));
    Both b = load_both(text, kResolution, kFlResolution);
    Evaluation ev = b.ours->make_evaluation();
    const Variable& out = b.ours->system().outputs[0];
    for (int k = 0; k < 25; ++k) {
      std::vector<double> in;
      for (const auto& v : b.ours->system().inputs) {
        in.push_back(v.min +
                     (v.max - v.min) *
                         std::fmod(0.7548777 * (k + 1) + 0.569840 * (in.size() + 1) * seed, 1.0));
      }
      ASSERT_EQ(b.ours->evaluate(in, ev), EvalStatus::kOk);
      const double theirs = fl_eval(*b.fl, in);
      if (std::isnan(theirs)) {
        // fuzzylite has no value when no rule fires; MATLAB (and this engine) give mid-range.
        EXPECT_EQ(ev.output_defaulted[0], 1) << text;
        EXPECT_DOUBLE_EQ(ev.outputs[0], (out.min + out.max) / 2.0);
        ++nothing_fired;
        continue;
      }
      EXPECT_NEAR(ev.outputs[0], theirs, 1e-3) << "seed " << seed << " point " << k << "\n" << text;
      ++compared;
    }
  }
  EXPECT_GT(compared, 900);
  EXPECT_LT(nothing_fired, 100);
}

// Bisector and mean of maximum converge more slowly (first order in the sampling step); compare
// them at a finer sampling on narrower output ranges.
TEST(FuzzyliteAgreement, RandomSystemsBisectorAndMom) {
  int compared = 0;
  for (std::uint64_t seed = 200; seed < 220; ++seed) {
    RandomFisOptions opt;
    opt.num_inputs = 2;
    opt.num_rules = 6;
    opt.defuzz_method = seed % 2 ? DefuzzMethod::kBisector : DefuzzMethod::kMom;
    FisSystem s = generate_random_fis(opt, seed);
    // mom is only comparable where the maximum is a plateau or a single peak: min implication
    // with max aggregation (two rules clipped at the same height are then the same plateau).
    s.imp_method = ImpMethod::kMin;
    s.agg_method = AggMethod::kMax;
    const std::string text = write_fis(s);
    Both b = load_both(text, 400001, 200000);
    Evaluation ev = b.ours->make_evaluation();
    const double span = s.outputs[0].max - s.outputs[0].min;
    for (int k = 0; k < 8; ++k) {
      std::vector<double> in;
      for (const auto& v : s.inputs) {
        in.push_back(v.min +
                     (v.max - v.min) * std::fmod(0.41421356 * (k + 1) * (in.size() + 2), 1.0));
      }
      ASSERT_EQ(b.ours->evaluate(in, ev), EvalStatus::kOk);
      const double theirs = fl_eval(*b.fl, in);
      if (std::isnan(theirs)) continue;
      EXPECT_NEAR(ev.outputs[0], theirs, std::max(1e-3, 2e-5 * span))
          << to_string(s.defuzz_method) << " seed " << seed << " point " << k << "\n"
          << text;
      ++compared;
    }
  }
  EXPECT_GT(compared, 100);
}

}  // namespace
}  // namespace rehab::fuzzy
