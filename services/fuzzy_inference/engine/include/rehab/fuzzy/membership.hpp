// Membership functions with MATLAB Fuzzy Logic Toolbox semantics (same names, parameter order and
// edge cases as gaussmf, trimf, ... so that .fis files designed in MATLAB evaluate identically).
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rehab::fuzzy {

enum class MfType {
  kTrimf,     // [a b c]
  kTrapmf,    // [a b c d]
  kGaussmf,   // [sigma c]
  kGauss2mf,  // [sigma1 c1 sigma2 c2]
  kGbellmf,   // [a b c]
  kSigmf,     // [a c]
  kDsigmf,    // [a1 c1 a2 c2], |sig1 - sig2|
  kPsigmf,    // [a1 c1 a2 c2], sig1 * sig2
  kZmf,       // [a b]
  kSmf,       // [a b]
  kPimf,      // [a b c d]
  kConstant,  // Sugeno output [c]
  kLinear,    // Sugeno output [a1 ... an c]
};

// MATLAB name of the type ("gaussmf", "constant", ...).
const char* mf_type_name(MfType type);
std::optional<MfType> mf_type_from_name(std::string_view name);
// True for the Sugeno output kinds (constant, linear), which have no membership curve.
bool is_sugeno_output_type(MfType type);
// Number of parameters the type needs; linear needs num_inputs + 1.
std::size_t mf_param_count(MfType type, std::size_t num_inputs);
// Parameter names for messages, e.g. "[sigma c]".
std::string mf_param_signature(MfType type);

// Larger parameters and ranges are refused: differences of such numbers could overflow.
constexpr double kMaxMagnitude = 1e100;

struct MembershipFunction {
  std::string name;
  MfType type = MfType::kTrimf;
  std::vector<double> params;
};

// Empty when the parameters can be evaluated; otherwise what is wrong with them.
std::string check_mf_params(MfType type, const std::vector<double>& params, std::size_t num_inputs);

// Membership degree at x. Parameters must have passed check_mf_params. Not for constant/linear.
double mf_value(MfType type, const double* params, double x);
inline double mf_value(const MembershipFunction& mf, double x) {
  return mf_value(mf.type, mf.params.data(), x);
}

}  // namespace rehab::fuzzy
