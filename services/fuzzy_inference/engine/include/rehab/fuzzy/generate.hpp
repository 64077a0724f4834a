// Random fuzzy systems for cross-checking against other engines, fuzzing seeds and benchmarks.
// Deterministic for a given seed.
#pragma once

#include <cstdint>

#include "rehab/fuzzy/fis.hpp"

namespace rehab::fuzzy {

struct RandomFisOptions {
  int num_inputs = 3;
  int num_outputs = 1;
  int min_mfs = 2;
  int max_mfs = 5;
  int num_rules = 10;
  // Probability that an antecedent index is 0 ("don't care") or negated.
  double dont_care_probability = 0.2;
  double negation_probability = 0.15;
  // Negated consequents (MATLAB: 1 - mu(x)); other engines may read them differently.
  bool negate_consequents = false;
  // Pick AND/OR/implication/aggregation operators at random instead of min/max/min/max.
  bool random_operators = true;
  // Rule weights uniform in [0.2, 1] instead of all 1.
  bool random_weights = true;
  DefuzzMethod defuzz_method = DefuzzMethod::kCentroid;
};

// A Mamdani system with Gaussian, triangular and trapezoidal MFs over random ranges. Every input
// range is covered by its MFs so some rule usually fires.
FisSystem generate_random_fis(const RandomFisOptions& options, std::uint64_t seed);

}  // namespace rehab::fuzzy
