#include "rehab/fuzzy/generate.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace rehab::fuzzy {
namespace {

// Own uniform mapping: std::uniform_real_distribution differs between standard libraries, and
// the generated systems should be the same everywhere for a seed.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : gen_(seed) {}
  double uniform(double lo, double hi) {
    return lo + (hi - lo) * (static_cast<double>(gen_() >> 11) * 0x1.0p-53);
  }
  int integer(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(gen_() % static_cast<std::uint64_t>(hi - lo + 1));
  }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }

 private:
  std::mt19937_64 gen_;
};

Variable random_variable(Rng& rng, const std::string& name, int num_mfs) {
  Variable v;
  v.name = name;
  v.min = std::round(rng.uniform(-50.0, 50.0) * 100.0) / 100.0;
  v.max = v.min + std::round(rng.uniform(1.0, 100.0) * 100.0) / 100.0;
  const double span = v.max - v.min;
  const double step = span / (num_mfs - 1);
  for (int m = 0; m < num_mfs; ++m) {
    MembershipFunction mf;
    mf.name = "mf" + std::to_string(m + 1);
    const double centre =
        std::clamp(v.min + m * step + rng.uniform(-0.2, 0.2) * step, v.min, v.max);
    const double half = step * rng.uniform(0.6, 1.4);
    switch (rng.integer(0, 2)) {
      case 0:
        mf.type = MfType::kGaussmf;
        mf.params = {half * rng.uniform(0.4, 0.8), centre};
        break;
      case 1:
        mf.type = MfType::kTrimf;
        mf.params = {centre - half, centre, centre + half};
        break;
      default: {
        mf.type = MfType::kTrapmf;
        const double top = half * rng.uniform(0.05, 0.5);
        mf.params = {centre - half, centre - top, centre + top, centre + half};
        break;
      }
    }
    v.mfs.push_back(std::move(mf));
  }
  return v;
}

}  // namespace

FisSystem generate_random_fis(const RandomFisOptions& opt, std::uint64_t seed) {
  Rng rng(seed);
  FisSystem s;
  s.name = "random_" + std::to_string(seed);
  s.type = FisType::kMamdani;
  s.defuzz_method = opt.defuzz_method;
  if (opt.random_operators) {
    s.and_method = rng.chance(0.5) ? AndMethod::kMin : AndMethod::kProd;
    s.or_method = rng.chance(0.5) ? OrMethod::kMax : OrMethod::kProbor;
    s.imp_method = rng.chance(0.5) ? ImpMethod::kMin : ImpMethod::kProd;
    const int agg = rng.integer(0, 2);
    s.agg_method = agg == 0 ? AggMethod::kMax : agg == 1 ? AggMethod::kSum : AggMethod::kProbor;
  }
  for (int i = 0; i < opt.num_inputs; ++i) {
    s.inputs.push_back(
        random_variable(rng, "in" + std::to_string(i + 1), rng.integer(opt.min_mfs, opt.max_mfs)));
  }
  for (int o = 0; o < opt.num_outputs; ++o) {
    s.outputs.push_back(
        random_variable(rng, "out" + std::to_string(o + 1), rng.integer(opt.min_mfs, opt.max_mfs)));
  }
  for (int r = 0; r < opt.num_rules; ++r) {
    Rule rule;
    bool any = false;
    for (const Variable& in : s.inputs) {
      int idx = rng.chance(opt.dont_care_probability)
                    ? 0
                    : rng.integer(1, static_cast<int>(in.mfs.size()));
      if (idx != 0 && rng.chance(opt.negation_probability)) idx = -idx;
      any = any || idx != 0;
      rule.antecedent.push_back(idx);
    }
    if (!any) rule.antecedent[0] = rng.integer(1, static_cast<int>(s.inputs[0].mfs.size()));
    for (const Variable& out : s.outputs) {
      int idx = rng.integer(1, static_cast<int>(out.mfs.size()));
      if (opt.negate_consequents && rng.chance(opt.negation_probability)) idx = -idx;
      rule.consequent.push_back(idx);
    }
    rule.weight = opt.random_weights ? std::round(rng.uniform(0.2, 1.0) * 1000.0) / 1000.0 : 1.0;
    rule.connective = rng.chance(0.5) ? Connective::kAnd : Connective::kOr;
    s.rules.push_back(std::move(rule));
  }
  validate(s, s.name);
  return s;
}

}  // namespace rehab::fuzzy
