#include "rehab/fuzzy/engine.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rehab::fuzzy {

const char* to_string(EvalStatus s) {
  switch (s) {
    case EvalStatus::kOk:
      return "ok";
    case EvalStatus::kWrongInputCount:
      return "wrong number of inputs";
    case EvalStatus::kNonFiniteInput:
      return "an input is NaN or infinite";
  }
  return "?";
}

Engine::Engine(FisSystem system, EngineOptions options)
    : system_(std::move(system)), resolution_(options.resolution) {
  if (resolution_ < kMinResolution || resolution_ > kMaxResolution) {
    throw FisError("resolution", "must be within [" + std::to_string(kMinResolution) + ", " +
                                     std::to_string(kMaxResolution) + "], got " +
                                     std::to_string(resolution_));
  }
  validate(system_, system_.name.empty() ? "<system>" : system_.name);
  std::size_t max_mfs = 0;
  if (system_.type == FisType::kMamdani) {
    for (const Variable& out : system_.outputs) {
      OutputTables t;
      // MATLAB samples linspace(min, max, n); computing each point from the index keeps the
      // ends exact.
      t.grid.resize(resolution_);
      for (int i = 0; i < resolution_; ++i) {
        t.grid[i] = out.min + (out.max - out.min) * static_cast<double>(i) / (resolution_ - 1);
      }
      t.mu.resize(resolution_, static_cast<Eigen::Index>(out.mfs.size()));
      for (std::size_t m = 0; m < out.mfs.size(); ++m) {
        for (int i = 0; i < resolution_; ++i) {
          t.mu(i, static_cast<Eigen::Index>(m)) = mf_value(out.mfs[m], t.grid[i]);
        }
      }
      t.not_mu = 1.0 - t.mu;
      tables_.push_back(std::move(t));
      max_mfs = std::max(max_mfs, out.mfs.size());
    }
    aggregate_.resize(resolution_);
  }
  term_strength_.resize(static_cast<Eigen::Index>(2 * max_mfs + 1));
}

Evaluation Engine::make_evaluation() const {
  Evaluation ev;
  ev.outputs.assign(system_.outputs.size(), 0.0);
  ev.rule_strengths.assign(system_.rules.size(), 0.0);
  std::size_t total = 0;
  for (const Variable& in : system_.inputs) {
    ev.mf_offsets.push_back(total);
    total += in.mfs.size();
  }
  ev.memberships.assign(total, 0.0);
  ev.inputs_used.assign(system_.inputs.size(), 0.0);
  ev.input_clipped.assign(system_.inputs.size(), 0);
  ev.output_defaulted.assign(system_.outputs.size(), 0);
  return ev;
}

EvalStatus Engine::evaluate(const double* inputs, std::size_t count, Evaluation& ev) {
  const std::size_t ni = system_.inputs.size();
  if (count != ni || ev.inputs_used.size() != ni ||
      ev.rule_strengths.size() != system_.rules.size() ||
      ev.outputs.size() != system_.outputs.size()) {
    return EvalStatus::kWrongInputCount;
  }
  for (std::size_t i = 0; i < ni; ++i) {
    if (!std::isfinite(inputs[i])) {
      std::fill(ev.outputs.begin(), ev.outputs.end(), std::numeric_limits<double>::quiet_NaN());
      return EvalStatus::kNonFiniteInput;
    }
  }
  // Fuzzify.
  ev.any_input_clipped = false;
  for (std::size_t i = 0; i < ni; ++i) {
    const Variable& in = system_.inputs[i];
    const double x = std::clamp(inputs[i], in.min, in.max);
    ev.input_clipped[i] = x != inputs[i];
    ev.any_input_clipped = ev.any_input_clipped || ev.input_clipped[i];
    ev.inputs_used[i] = x;
    double* mu = ev.memberships.data() + ev.mf_offsets[i];
    for (std::size_t m = 0; m < in.mfs.size(); ++m) mu[m] = mf_value(in.mfs[m], x);
  }
  // Rule strengths; "don't care" is neutral for the connective (1 for AND, 0 for OR).
  for (std::size_t r = 0; r < system_.rules.size(); ++r) {
    const Rule& rule = system_.rules[r];
    const bool is_and = rule.connective == Connective::kAnd;
    double s = is_and ? 1.0 : 0.0;
    for (std::size_t i = 0; i < ni; ++i) {
      const int idx = rule.antecedent[i];
      if (idx == 0) continue;
      double mu = ev.memberships[ev.mf_offsets[i] + static_cast<std::size_t>(std::abs(idx)) - 1];
      if (idx < 0) mu = 1.0 - mu;
      if (is_and) {
        s = system_.and_method == AndMethod::kMin ? std::min(s, mu) : s * mu;
      } else {
        s = system_.or_method == OrMethod::kMax ? std::max(s, mu) : s + mu - s * mu;
      }
    }
    ev.rule_strengths[r] = rule.weight * s;
  }
  // Outputs.
  for (std::size_t o = 0; o < system_.outputs.size(); ++o) {
    bool defaulted = false;
    ev.outputs[o] = system_.type == FisType::kSugeno ? evaluate_sugeno(o, ev, defaulted)
                                                     : evaluate_mamdani(o, ev, defaulted);
    ev.output_defaulted[o] = defaulted;
  }
  return EvalStatus::kOk;
}

double Engine::evaluate_mamdani(std::size_t o, const Evaluation& ev, bool& defaulted) {
  const OutputTables& t = tables_[o];
  const auto n_mfs = static_cast<Eigen::Index>(system_.outputs[o].mfs.size());
  const bool imp_min = system_.imp_method == ImpMethod::kMin;
  aggregate_.setZero();
  if (system_.agg_method == AggMethod::kMax) {
    // max over rules commutes with min/prod implication, so rules sharing a consequent MF
    // collapse to their strongest one: the cost no longer grows with the number of rules.
    term_strength_.head(2 * n_mfs + 1).setZero();
    for (std::size_t r = 0; r < system_.rules.size(); ++r) {
      const int idx = system_.rules[r].consequent[o];
      if (idx == 0) continue;
      double& s = term_strength_[n_mfs + idx];
      s = std::max(s, ev.rule_strengths[r]);
    }
    for (Eigen::Index k = -n_mfs; k <= n_mfs; ++k) {
      const double w = term_strength_[n_mfs + k];
      if (k == 0 || w <= 0.0) continue;
      const auto col = k > 0 ? t.mu.col(k - 1) : t.not_mu.col(-k - 1);
      if (imp_min) {
        aggregate_ = aggregate_.max(col.min(w));
      } else {
        aggregate_ = aggregate_.max(col * w);
      }
    }
  } else {
    const bool sum = system_.agg_method == AggMethod::kSum;
    for (std::size_t r = 0; r < system_.rules.size(); ++r) {
      const int idx = system_.rules[r].consequent[o];
      const double w = ev.rule_strengths[r];
      if (idx == 0 || w <= 0.0) continue;
      const auto col = idx > 0 ? t.mu.col(idx - 1) : t.not_mu.col(-idx - 1);
      if (sum) {
        if (imp_min) {
          aggregate_ += col.min(w);
        } else {
          aggregate_ += col * w;
        }
      } else if (imp_min) {
        aggregate_ = aggregate_ + col.min(w) - aggregate_ * col.min(w);
      } else {
        aggregate_ = aggregate_ + col * w - aggregate_ * (col * w);
      }
    }
  }
  return defuzzify(o, defaulted);
}

double Engine::defuzzify(std::size_t o, bool& defaulted) const {
  const Variable& out = system_.outputs[o];
  const Eigen::ArrayXd& x = tables_[o].grid;
  const double middle = (out.min + out.max) / 2.0;
  const double area = aggregate_.sum();
  defaulted = !(area > 0.0);
  if (defaulted) return middle;
  switch (system_.defuzz_method) {
    case DefuzzMethod::kCentroid:
      return (aggregate_ * x).sum() / area;
    case DefuzzMethod::kBisector: {
      // MATLAB: the first sample at which the running sum reaches half the area.
      double acc = 0.0;
      for (Eigen::Index i = 0; i < aggregate_.size(); ++i) {
        acc += aggregate_[i];
        if (acc >= area / 2.0) return x[i];
      }
      return x[x.size() - 1];
    }
    case DefuzzMethod::kMom:
    case DefuzzMethod::kSom:
    case DefuzzMethod::kLom: {
      const double peak = aggregate_.maxCoeff();
      double sum = 0.0, count = 0.0;
      double som = 0.0, lom = 0.0;
      bool first = true;
      for (Eigen::Index i = 0; i < aggregate_.size(); ++i) {
        if (aggregate_[i] != peak) continue;
        sum += x[i];
        count += 1.0;
        // MATLAB's som/lom pick the smallest/largest magnitude, first occurrence on ties.
        if (first || std::fabs(x[i]) < std::fabs(som)) som = x[i];
        if (first || std::fabs(x[i]) > std::fabs(lom)) lom = x[i];
        first = false;
      }
      if (system_.defuzz_method == DefuzzMethod::kMom) return sum / count;
      return system_.defuzz_method == DefuzzMethod::kSom ? som : lom;
    }
    default:
      break;
  }
  return middle;
}

double Engine::evaluate_sugeno(std::size_t o, const Evaluation& ev, bool& defaulted) const {
  const Variable& out = system_.outputs[o];
  double weighted = 0.0, total = 0.0;
  for (std::size_t r = 0; r < system_.rules.size(); ++r) {
    const int idx = system_.rules[r].consequent[o];
    const double w = ev.rule_strengths[r];
    if (idx == 0 || w <= 0.0) continue;
    const MembershipFunction& mf = out.mfs[static_cast<std::size_t>(idx) - 1];
    double z = mf.params.back();
    if (mf.type == MfType::kLinear) {
      for (std::size_t i = 0; i < ev.inputs_used.size(); ++i) z += mf.params[i] * ev.inputs_used[i];
    }
    weighted += w * z;
    total += w;
  }
  defaulted = !(total > 0.0);
  if (defaulted) return (out.min + out.max) / 2.0;
  return system_.defuzz_method == DefuzzMethod::kWtsum ? weighted : weighted / total;
}

}  // namespace rehab::fuzzy
