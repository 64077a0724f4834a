// Evaluates a FisSystem the way MATLAB's evalfis does: inputs clipped to their ranges, rule
// strengths from the AND/OR operators and rule weights, Mamdani outputs sampled at `resolution`
// evenly spaced points over the output range (101 by default, as evalfis) and defuzzified;
// Sugeno outputs as the weighted average (or sum) of the rule outputs. When no rule fires an
// output, the output is the middle of its range (as MATLAB) and the evaluation says so.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "rehab/fuzzy/fis.hpp"

namespace rehab::fuzzy {

struct EngineOptions {
  // Points of the output range sampled for Mamdani defuzzification (MATLAB: NumSamplePoints).
  int resolution = 101;
};

constexpr int kMinResolution = 3;
constexpr int kMaxResolution = 10'000'000;

enum class EvalStatus {
  kOk,
  kWrongInputCount,  // the number of inputs differs from the system's
  kNonFiniteInput,   // an input is NaN or infinite: nothing evaluated, outputs NaN
};
const char* to_string(EvalStatus s);

// Everything an evaluation produces; make it once with Engine::make_evaluation() and reuse it, so
// evaluating never allocates.
struct Evaluation {
  std::vector<double> outputs;
  // Per rule: the firing strength after the rule weight.
  std::vector<double> rule_strengths;
  // Membership of each input in each of its MFs: memberships[mf_offsets[input] + mf].
  std::vector<double> memberships;
  std::vector<std::size_t> mf_offsets;
  // The inputs after clipping to their ranges, and which were clipped.
  std::vector<double> inputs_used;
  std::vector<std::uint8_t> input_clipped;
  bool any_input_clipped = false;
  // Per output: 1 when no rule fired it and the output is the middle of its range.
  std::vector<std::uint8_t> output_defaulted;

  double membership(std::size_t input, std::size_t mf) const {
    return memberships[mf_offsets[input] + mf];
  }
};

class Engine {
 public:
  // Validates the system and precomputes the sampled output MFs. Throws FisError.
  explicit Engine(FisSystem system, EngineOptions options = {});

  const FisSystem& system() const { return system_; }
  int resolution() const { return resolution_; }
  std::size_t num_inputs() const { return system_.inputs.size(); }
  std::size_t num_outputs() const { return system_.outputs.size(); }

  Evaluation make_evaluation() const;
  // Allocation-free when `out` came from make_evaluation() of this engine. Not thread-safe (the
  // engine keeps its work buffers); use one engine per thread.
  EvalStatus evaluate(const double* inputs, std::size_t count, Evaluation& out);
  EvalStatus evaluate(const std::vector<double>& inputs, Evaluation& out) {
    return evaluate(inputs.data(), inputs.size(), out);
  }

 private:
  struct OutputTables {
    Eigen::ArrayXd grid;     // sample points over the output range
    Eigen::ArrayXXd mu;      // column m: MF m sampled on the grid
    Eigen::ArrayXXd not_mu;  // 1 - mu, for negated consequents
  };

  double evaluate_mamdani(std::size_t output, const Evaluation& ev, bool& defaulted);
  double defuzzify(std::size_t output, bool& defaulted) const;
  double evaluate_sugeno(std::size_t output, const Evaluation& ev, bool& defaulted) const;

  FisSystem system_;
  int resolution_;
  std::vector<OutputTables> tables_;
  // Work buffers (sized at construction).
  Eigen::ArrayXd aggregate_;
  Eigen::ArrayXd term_strength_;  // per signed consequent MF, for max aggregation
};

}  // namespace rehab::fuzzy
