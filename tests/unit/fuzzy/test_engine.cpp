#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "rehab/fuzzy/engine.hpp"
#include "rehab/fuzzy/fis_io.hpp"
#include "rehab/fuzzy/generate.hpp"
#include "rehab/fuzzy/reference.hpp"

// Counts heap allocations (operator new and Eigen both end in malloc) so a test can prove that
// evaluation does not allocate. glibc lets a program interpose malloc and reach the real one.
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t n);
void* malloc(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
}

namespace rehab::fuzzy {
namespace {

const std::string kTipper = REHAB_SHARED_DATA "/fis/tipper.fis";

struct Row {
  std::vector<double> values;
};

std::vector<Row> read_reference_csv(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  std::vector<Row> rows;
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (header) {
      header = false;
      continue;
    }
    Row r;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) r.values.push_back(std::stod(cell));
    rows.push_back(r);
  }
  return rows;
}

// One input x in [0, 10] (lo, hi triangles); one output; rules given as .fis lines.
FisSystem one_input_system(const std::string& output_mfs, const std::string& rules,
                           const std::string& defuzz = "centroid",
                           const std::string& out_range = "[0 10]", int num_rules = 1) {
  const std::string num_mfs =
      std::to_string(std::count(output_mfs.begin(), output_mfs.end(), '\n'));
  const std::string text =
      "[System]\nName='one'\nType='mamdani'\nNumInputs=1\nNumOutputs=1\n"
      "NumRules=" +
      std::to_string(num_rules) +
      "\nAndMethod='min'\nOrMethod='max'\nImpMethod='min'\n"
      "AggMethod='max'\nDefuzzMethod='" +
      defuzz +
      "'\n"
      "[Input1]\nName='x'\nRange=[0 10]\nNumMFs=2\n"
      "MF1='lo':'trimf',[0 0 10]\nMF2='hi':'trimf',[0 10 10]\n"
      "[Output1]\nName='y'\nRange=" +
      out_range + "\nNumMFs=" + num_mfs + "\n" + output_mfs + "[Rules]\n" + rules;
  return parse_fis(text, "one");
}

TEST(Engine, TipperMatchesMatlabReference) {
  Engine engine(load_fis_file(kTipper));
  Evaluation ev = engine.make_evaluation();
  const auto rows = read_reference_csv(REHAB_SHARED_DATA "/fis/tipper_reference.csv");
  ASSERT_EQ(rows.size(), 4u);
  for (const Row& r : rows) {
    ASSERT_EQ(engine.evaluate({r.values[0], r.values[1]}, ev), EvalStatus::kOk);
    EXPECT_NEAR(ev.outputs[0], r.values[2], 1e-4) << r.values[0] << "," << r.values[1];
  }
}

TEST(Engine, ExplainsRuleStrengthsAndMemberships) {
  Engine engine(load_fis_file(kTipper));
  Evaluation ev = engine.make_evaluation();
  ASSERT_EQ(engine.evaluate({2.0, 1.0}, ev), EvalStatus::kOk);
  const double poor = std::exp(-4.0 / 4.5), good = std::exp(-9.0 / 4.5),
               excellent = std::exp(-64.0 / 4.5);
  EXPECT_NEAR(ev.membership(0, 0), poor, 1e-15);
  EXPECT_NEAR(ev.membership(0, 1), good, 1e-15);
  EXPECT_NEAR(ev.membership(0, 2), excellent, 1e-15);
  EXPECT_DOUBLE_EQ(ev.membership(1, 0), 1.0);  // rancid plateau
  EXPECT_DOUBLE_EQ(ev.membership(1, 1), 0.0);
  EXPECT_DOUBLE_EQ(ev.rule_strengths[0], 1.0);  // poor OR rancid
  EXPECT_NEAR(ev.rule_strengths[1], good, 1e-15);
  EXPECT_NEAR(ev.rule_strengths[2], excellent, 1e-15);
  EXPECT_FALSE(ev.any_input_clipped);
}

TEST(Engine, MatchesDirectEvaluationForEveryOperatorAndDefuzzifier) {
  const DefuzzMethod methods[] = {DefuzzMethod::kCentroid, DefuzzMethod::kBisector,
                                  DefuzzMethod::kMom, DefuzzMethod::kSom, DefuzzMethod::kLom};
  int compared = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    RandomFisOptions opt;
    opt.negate_consequents = true;
    opt.num_rules = 4 + static_cast<int>(seed % 12);
    opt.defuzz_method = methods[seed % 5];
    const FisSystem s = generate_random_fis(opt, seed);
    Engine engine(s, EngineOptions{201});
    Evaluation ev = engine.make_evaluation();
    for (int k = 0; k < 25; ++k) {
      std::vector<double> in;
      for (const auto& v : s.inputs) {
        in.push_back(v.min + (v.max - v.min) * std::fmod(0.37 * k + 0.11 * seed, 1.0));
      }
      ASSERT_EQ(engine.evaluate(in, ev), EvalStatus::kOk);
      const auto ref = evaluate_reference(s, in, 201);
      const double tol = 1e-9 * (s.outputs[0].max - s.outputs[0].min);
      EXPECT_NEAR(ev.outputs[0], ref[0], tol)
          << "seed " << seed << " agg " << to_string(s.agg_method) << " defuzz "
          << to_string(s.defuzz_method) << "\n"
          << write_fis(s);
      ++compared;
    }
  }
  EXPECT_EQ(compared, 1000);
}

TEST(Engine, RejectsNonFiniteInputsAndWrongCounts) {
  Engine engine(load_fis_file(kTipper));
  Evaluation ev = engine.make_evaluation();
  EXPECT_EQ(engine.evaluate({std::nan(""), 1.0}, ev), EvalStatus::kNonFiniteInput);
  EXPECT_TRUE(std::isnan(ev.outputs[0]));
  EXPECT_EQ(engine.evaluate({1.0, INFINITY}, ev), EvalStatus::kNonFiniteInput);
  EXPECT_EQ(engine.evaluate({1.0}, ev), EvalStatus::kWrongInputCount);
  EXPECT_EQ(engine.evaluate({1.0, 2.0, 3.0}, ev), EvalStatus::kWrongInputCount);
  EXPECT_EQ(engine.evaluate({1.0, 2.0}, ev), EvalStatus::kOk);
  EXPECT_TRUE(std::isfinite(ev.outputs[0]));
}

TEST(Engine, ClipsInputsToTheirRangeAndSaysSo) {
  Engine engine(load_fis_file(kTipper));
  Evaluation ev = engine.make_evaluation();
  ASSERT_EQ(engine.evaluate({10.0, 10.0}, ev), EvalStatus::kOk);
  const double at_edge = ev.outputs[0];
  EXPECT_FALSE(ev.any_input_clipped);
  ASSERT_EQ(engine.evaluate({14.0, -3.0}, ev), EvalStatus::kOk);
  EXPECT_TRUE(ev.any_input_clipped);
  EXPECT_EQ(ev.input_clipped[0], 1);
  EXPECT_EQ(ev.input_clipped[1], 1);
  EXPECT_EQ(ev.inputs_used[0], 10.0);
  EXPECT_EQ(ev.inputs_used[1], 0.0);
  ASSERT_EQ(engine.evaluate({14.0, 10.0}, ev), EvalStatus::kOk);
  EXPECT_DOUBLE_EQ(ev.outputs[0], at_edge);
}

TEST(Engine, NoRuleFiredGivesMiddleOfRange) {
  // Only "x is hi" has a rule; at x = 0 it has zero strength.
  const FisSystem s =
      one_input_system("MF1='a':'trimf',[2 4 6]\n", "2, 1 (1) : 1\n", "centroid", "[-6 34]");
  Engine engine(s);
  Evaluation ev = engine.make_evaluation();
  ASSERT_EQ(engine.evaluate({0.0}, ev), EvalStatus::kOk);
  EXPECT_EQ(ev.output_defaulted[0], 1);
  EXPECT_DOUBLE_EQ(ev.outputs[0], 14.0);
  ASSERT_EQ(engine.evaluate({5.0}, ev), EvalStatus::kOk);
  EXPECT_EQ(ev.output_defaulted[0], 0);
  EXPECT_NEAR(ev.outputs[0], 4.0, 1e-12);
}

TEST(Engine, NegatedConsequentUsesOneMinusTheOutputMf) {
  // MATLAB: the implied set of "y is not a" is min(w, 1 - mu_a(y)). With a = trimf [0 0 10] and
  // w = 1 it is y/10, whose discrete centroid on 101 points is sum(i^2)/sum(i)/10 = 6.7.
  const FisSystem s = one_input_system("MF1='a':'trimf',[0 0 10]\n", "1, -1 (1) : 1\n");
  Engine engine(s);
  Evaluation ev = engine.make_evaluation();
  ASSERT_EQ(engine.evaluate({0.0}, ev), EvalStatus::kOk);
  EXPECT_NEAR(ev.outputs[0], 6.7, 1e-12);
}

TEST(Engine, NegatedAntecedentIsOneMinusMembership) {
  const FisSystem s = one_input_system("MF1='a':'trimf',[0 0 10]\n", "-1, 1 (1) : 1\n");
  Engine engine(s);
  Evaluation ev = engine.make_evaluation();
  ASSERT_EQ(engine.evaluate({3.0}, ev), EvalStatus::kOk);
  EXPECT_NEAR(ev.rule_strengths[0], 0.3, 1e-15);  // lo(3) = 0.7
}

TEST(Engine, CentroidConvergesWithResolution) {
  // Full-strength trimf [0 0 10]: the continuous centroid is 10/3. MATLAB's plain sum over
  // samples is first order in the step (the set is 1 at the range's end), so 1000 times more
  // points give about 1000 times less error.
  const FisSystem s = one_input_system("MF1='a':'trimf',[0 0 10]\n", "1, 1 (1) : 1\n");
  Engine coarse(s);
  Engine fine(s, EngineOptions{100001});
  Evaluation ev = coarse.make_evaluation();
  ASSERT_EQ(coarse.evaluate({0.0}, ev), EvalStatus::kOk);
  const double coarse_error = std::fabs(ev.outputs[0] - 10.0 / 3.0);
  ASSERT_EQ(fine.evaluate({0.0}, ev), EvalStatus::kOk);
  const double fine_error = std::fabs(ev.outputs[0] - 10.0 / 3.0);
  EXPECT_GT(coarse_error, 1e-2);  // 101 points are visibly coarse: the option matters
  EXPECT_LT(fine_error, 1e-4);
  EXPECT_LT(fine_error, coarse_error / 500.0);
  EXPECT_THROW(Engine(s, EngineOptions{2}), FisError);
}

TEST(Engine, MaximumDefuzzifiersFollowMatlab) {
  const std::string plateau = "MF1='a':'trapmf',[-8 -6 -4 -2]\nMF2='b':'trapmf',[2 4 6 8]\n";
  auto eval = [&](const std::string& method, const std::string& rules, int n) {
    Engine e(one_input_system(plateau, rules, method, "[-10 10]", n));
    Evaluation ev = e.make_evaluation();
    EXPECT_EQ(e.evaluate({0.0}, ev), EvalStatus::kOk);
    return ev.outputs[0];
  };
  EXPECT_NEAR(eval("mom", "1, 2 (1) : 1\n", 1), 5.0, 1e-12);
  EXPECT_NEAR(eval("som", "1, 2 (1) : 1\n", 1), 4.0, 1e-12);
  EXPECT_NEAR(eval("lom", "1, 2 (1) : 1\n", 1), 6.0, 1e-12);
  EXPECT_NEAR(eval("bisector", "1, 2 (1) : 1\n", 1), 5.0, 1e-12);
  // som/lom pick by magnitude, as MATLAB does: on the negative side som is the right edge.
  EXPECT_NEAR(eval("som", "1, 1 (1) : 1\n", 1), -4.0, 1e-12);
  EXPECT_NEAR(eval("lom", "1, 1 (1) : 1\n", 1), -6.0, 1e-12);
  EXPECT_NEAR(eval("mom", "1, 1 (1) : 1\n1, 2 (1) : 1\n", 2), 0.0, 1e-12);
}

TEST(Engine, SugenoWeightedAverageAndSum) {
  const std::string base =
      "[System]\nName='s'\nType='sugeno'\nNumInputs=1\nNumOutputs=1\nNumRules=2\n"
      "AndMethod='prod'\nOrMethod='probor'\nImpMethod='prod'\nAggMethod='sum'\n"
      "DefuzzMethod='METHOD'\n[Input1]\nName='x'\nRange=[0 10]\nNumMFs=2\n"
      "MF1='lo':'trimf',[0 0 10]\nMF2='hi':'trimf',[0 10 10]\n"
      "[Output1]\nName='y'\nRange=[0 10]\nNumMFs=2\nMF1='c':'constant',[2]\n"
      "MF2='l':'linear',[0.5 1]\n[Rules]\n1, 1 (1) : 1\n2, 2 (0.5) : 1\n";
  auto make = [&](const std::string& m) {
    std::string t = base;
    t.replace(t.find("METHOD"), 6, m);
    return Engine(parse_fis(t));
  };
  // x = 4: w1 = 0.6, w2 = 0.5 * 0.4 = 0.2; z1 = 2, z2 = 0.5 * 4 + 1 = 3.
  Engine avg = make("wtaver");
  Evaluation ev = avg.make_evaluation();
  ASSERT_EQ(avg.evaluate({4.0}, ev), EvalStatus::kOk);
  EXPECT_NEAR(ev.outputs[0], (0.6 * 2 + 0.2 * 3) / 0.8, 1e-12);
  Engine sum = make("wtsum");
  ASSERT_EQ(sum.evaluate({4.0}, ev), EvalStatus::kOk);
  EXPECT_NEAR(ev.outputs[0], 0.6 * 2 + 0.2 * 3, 1e-12);
  EXPECT_NEAR(evaluate_reference(sum.system(), {4.0})[0], 1.8, 1e-12);
}

TEST(Engine, EvaluationDoesNotAllocate) {
  RandomFisOptions opt;
  opt.num_rules = 30;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    Engine engine(generate_random_fis(opt, seed));
    Evaluation ev = engine.make_evaluation();
    const std::vector<double> in(engine.num_inputs(), 0.0);
    const long before = g_allocations.load();
    for (int k = 0; k < 100; ++k) engine.evaluate(in.data(), in.size(), ev);
    EXPECT_EQ(g_allocations.load() - before, 0) << "seed " << seed;
  }
}

}  // namespace
}  // namespace rehab::fuzzy
