// A direct, unoptimised evaluation of a system, point by point and rule by rule as MATLAB's
// evalfis describes it. It allocates and is slow; it is the baseline that the Engine's
// precomputed, vectorised evaluation is checked and benchmarked against.
#pragma once

#include <vector>

#include "rehab/fuzzy/fis.hpp"

namespace rehab::fuzzy {

// `system` must be valid; inputs must be finite and one per system input.
std::vector<double> evaluate_reference(const FisSystem& system, const std::vector<double>& inputs,
                                       int resolution = 101);

}  // namespace rehab::fuzzy
