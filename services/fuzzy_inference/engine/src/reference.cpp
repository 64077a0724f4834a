#include "rehab/fuzzy/reference.hpp"

#include <algorithm>
#include <cmath>

namespace rehab::fuzzy {

std::vector<double> evaluate_reference(const FisSystem& s, const std::vector<double>& raw,
                                       int resolution) {
  std::vector<double> x(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) {
    x[i] = std::clamp(raw[i], s.inputs[i].min, s.inputs[i].max);
  }
  std::vector<double> w(s.rules.size());
  for (std::size_t r = 0; r < s.rules.size(); ++r) {
    const Rule& rule = s.rules[r];
    const bool is_and = rule.connective == Connective::kAnd;
    double acc = is_and ? 1.0 : 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const int idx = rule.antecedent[i];
      if (idx == 0) continue;
      double mu = mf_value(s.inputs[i].mfs[static_cast<std::size_t>(std::abs(idx) - 1)], x[i]);
      if (idx < 0) mu = 1.0 - mu;
      if (is_and) {
        acc = s.and_method == AndMethod::kMin ? std::min(acc, mu) : acc * mu;
      } else {
        acc = s.or_method == OrMethod::kMax ? std::max(acc, mu) : acc + mu - acc * mu;
      }
    }
    w[r] = rule.weight * acc;
  }
  std::vector<double> result;
  for (std::size_t o = 0; o < s.outputs.size(); ++o) {
    const Variable& out = s.outputs[o];
    const double middle = (out.min + out.max) / 2.0;
    if (s.type == FisType::kSugeno) {
      double num = 0.0, den = 0.0;
      for (std::size_t r = 0; r < s.rules.size(); ++r) {
        const int idx = s.rules[r].consequent[o];
        if (idx == 0) continue;
        const auto& mf = out.mfs[static_cast<std::size_t>(idx - 1)];
        double z = mf.params.back();
        if (mf.type == MfType::kLinear) {
          for (std::size_t i = 0; i < x.size(); ++i) z += mf.params[i] * x[i];
        }
        num += w[r] * z;
        den += w[r];
      }
      if (den == 0.0) {
        result.push_back(middle);
      } else {
        result.push_back(s.defuzz_method == DefuzzMethod::kWtsum ? num : num / den);
      }
      continue;
    }
    std::vector<double> grid(static_cast<std::size_t>(resolution));
    std::vector<double> agg(grid.size(), 0.0);
    for (std::size_t k = 0; k < grid.size(); ++k) {
      grid[k] = out.min + (out.max - out.min) * static_cast<double>(k) / (resolution - 1);
      for (std::size_t r = 0; r < s.rules.size(); ++r) {
        const int idx = s.rules[r].consequent[o];
        if (idx == 0) continue;
        double mu = mf_value(out.mfs[static_cast<std::size_t>(std::abs(idx) - 1)], grid[k]);
        if (idx < 0) mu = 1.0 - mu;
        const double implied = s.imp_method == ImpMethod::kMin ? std::min(w[r], mu) : w[r] * mu;
        double& a = agg[k];
        if (s.agg_method == AggMethod::kMax) {
          a = std::max(a, implied);
        } else if (s.agg_method == AggMethod::kSum) {
          a += implied;
        } else {
          a = a + implied - a * implied;
        }
      }
    }
    double area = 0.0, moment = 0.0, peak = 0.0;
    for (std::size_t k = 0; k < grid.size(); ++k) {
      area += agg[k];
      moment += agg[k] * grid[k];
      peak = std::max(peak, agg[k]);
    }
    if (area <= 0.0) {
      result.push_back(middle);
      continue;
    }
    double value = middle;
    switch (s.defuzz_method) {
      case DefuzzMethod::kCentroid:
        value = moment / area;
        break;
      case DefuzzMethod::kBisector: {
        double acc = 0.0;
        for (std::size_t k = 0; k < grid.size(); ++k) {
          acc += agg[k];
          if (acc >= area / 2.0) {
            value = grid[k];
            break;
          }
        }
        break;
      }
      default: {
        std::vector<double> at_peak;
        for (std::size_t k = 0; k < grid.size(); ++k) {
          if (agg[k] == peak) at_peak.push_back(grid[k]);
        }
        if (s.defuzz_method == DefuzzMethod::kMom) {
          double sum = 0.0;
          for (double v : at_peak) sum += v;
          value = sum / static_cast<double>(at_peak.size());
        } else {
          value = at_peak.front();
          for (double v : at_peak) {
            const bool better = s.defuzz_method == DefuzzMethod::kSom
                                    ? std::fabs(v) < std::fabs(value)
                                    : std::fabs(v) > std::fabs(value);
            if (better) value = v;
          }
        }
        break;
      }
    }
    result.push_back(value);
  }
  return result;
}

}  // namespace rehab::fuzzy
