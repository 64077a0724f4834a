#include "rehab/fuzzy/membership.hpp"

#include <cmath>
#include <sstream>

namespace rehab::fuzzy {
namespace {

struct MfInfo {
  MfType type;
  const char* name;
  std::size_t params;
  const char* signature;
};

constexpr MfInfo kMfInfo[] = {
    {MfType::kTrimf, "trimf", 3, "[a b c]"},
    {MfType::kTrapmf, "trapmf", 4, "[a b c d]"},
    {MfType::kGaussmf, "gaussmf", 2, "[sigma c]"},
    {MfType::kGauss2mf, "gauss2mf", 4, "[sigma1 c1 sigma2 c2]"},
    {MfType::kGbellmf, "gbellmf", 3, "[a b c]"},
    {MfType::kSigmf, "sigmf", 2, "[a c]"},
    {MfType::kDsigmf, "dsigmf", 4, "[a1 c1 a2 c2]"},
    {MfType::kPsigmf, "psigmf", 4, "[a1 c1 a2 c2]"},
    {MfType::kZmf, "zmf", 2, "[a b]"},
    {MfType::kSmf, "smf", 2, "[a b]"},
    {MfType::kPimf, "pimf", 4, "[a b c d]"},
    {MfType::kConstant, "constant", 1, "[c]"},
    {MfType::kLinear, "linear", 0, "[a1 ... an c]"},
};

const MfInfo& info(MfType type) {
  for (const auto& i : kMfInfo) {
    if (i.type == type) return i;
  }
  return kMfInfo[0];
}

double sig(double a, double c, double x) { return 1.0 / (1.0 + std::exp(-a * (x - c))); }

// Scaled before squaring so a tiny sigma cannot underflow to 0/0.
double gauss(double sigma, double c, double x) {
  const double z = (x - c) / sigma;
  return std::exp(-0.5 * z * z);
}

// MATLAB's smf/zmf collapse to a step at the midpoint when a >= b.
double smf(double a, double b, double x) {
  if (a >= b) return x >= (a + b) / 2.0 ? 1.0 : 0.0;
  if (x <= a) return 0.0;
  if (x >= b) return 1.0;
  const double mid = (a + b) / 2.0;
  if (x <= mid) {
    const double t = (x - a) / (b - a);
    return 2.0 * t * t;
  }
  const double t = (b - x) / (b - a);
  return 1.0 - 2.0 * t * t;
}

double zmf(double a, double b, double x) {
  if (a >= b) return x <= (a + b) / 2.0 ? 1.0 : 0.0;
  if (x <= a) return 1.0;
  if (x >= b) return 0.0;
  const double mid = (a + b) / 2.0;
  if (x <= mid) {
    const double t = (x - a) / (b - a);
    return 1.0 - 2.0 * t * t;
  }
  const double t = (b - x) / (b - a);
  return 2.0 * t * t;
}

}  // namespace

const char* mf_type_name(MfType type) { return info(type).name; }

std::optional<MfType> mf_type_from_name(std::string_view name) {
  for (const auto& i : kMfInfo) {
    if (name == i.name) return i.type;
  }
  return std::nullopt;
}

bool is_sugeno_output_type(MfType type) {
  return type == MfType::kConstant || type == MfType::kLinear;
}

std::size_t mf_param_count(MfType type, std::size_t num_inputs) {
  if (type == MfType::kLinear) return num_inputs + 1;
  return info(type).params;
}

std::string mf_param_signature(MfType type) { return info(type).signature; }

std::string check_mf_params(MfType type, const std::vector<double>& p, std::size_t num_inputs) {
  const std::size_t want = mf_param_count(type, num_inputs);
  if (p.size() != want) {
    std::ostringstream os;
    os << mf_type_name(type) << " needs " << want << " parameters " << mf_param_signature(type)
       << ", got " << p.size();
    return os.str();
  }
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!std::isfinite(p[i])) {
      std::ostringstream os;
      os << mf_type_name(type) << " parameter " << (i + 1) << " is not a finite number";
      return os.str();
    }
    if (std::fabs(p[i]) > kMaxMagnitude) {
      std::ostringstream os;
      os << mf_type_name(type) << " parameter " << (i + 1) << " exceeds " << kMaxMagnitude
         << " in magnitude";
      return os.str();
    }
  }
  switch (type) {
    case MfType::kTrimf:
      if (!(p[0] <= p[1] && p[1] <= p[2])) return "trimf needs a <= b <= c";
      break;
    case MfType::kTrapmf:
      if (!(p[0] <= p[1] && p[1] <= p[2] && p[2] <= p[3])) return "trapmf needs a <= b <= c <= d";
      break;
    case MfType::kGaussmf:
      if (p[0] == 0.0) return "gaussmf needs sigma != 0";
      break;
    case MfType::kGauss2mf:
      if (p[0] == 0.0 || p[2] == 0.0) return "gauss2mf needs sigma1 != 0 and sigma2 != 0";
      break;
    case MfType::kGbellmf:
      if (p[0] == 0.0) return "gbellmf needs a != 0 (width)";
      break;
    case MfType::kPimf:
      if (!(p[0] <= p[1] && p[2] <= p[3])) return "pimf needs a <= b and c <= d";
      break;
    default:
      break;
  }
  return {};
}

double mf_value(MfType type, const double* p, double x) {
  switch (type) {
    case MfType::kTrimf: {
      const double a = p[0], b = p[1], c = p[2];
      if (x == b) return 1.0;
      if (x <= a || x >= c) return 0.0;
      if (x < b) return (x - a) / (b - a);
      return (c - x) / (c - b);
    }
    case MfType::kTrapmf: {
      const double a = p[0], b = p[1], c = p[2], d = p[3];
      double left = 1.0;
      if (x < a) {
        left = 0.0;
      } else if (a != b && x <= b) {
        left = (x - a) / (b - a);
      }
      double right = 1.0;
      if (x > d) {
        right = 0.0;
      } else if (c != d && x >= c) {
        right = (d - x) / (d - c);
      }
      return left < right ? left : right;
    }
    case MfType::kGaussmf:
      return gauss(p[0], p[1], x);
    case MfType::kGauss2mf: {
      const double left = x <= p[1] ? gauss(p[0], p[1], x) : 1.0;
      const double right = x >= p[3] ? gauss(p[2], p[3], x) : 1.0;
      return left * right;
    }
    case MfType::kGbellmf: {
      const double t = (x - p[2]) / p[0];
      return 1.0 / (1.0 + std::pow(t * t, p[1]));
    }
    case MfType::kSigmf:
      return sig(p[0], p[1], x);
    case MfType::kDsigmf:
      return std::fabs(sig(p[0], p[1], x) - sig(p[2], p[3], x));
    case MfType::kPsigmf:
      return sig(p[0], p[1], x) * sig(p[2], p[3], x);
    case MfType::kZmf:
      return zmf(p[0], p[1], x);
    case MfType::kSmf:
      return smf(p[0], p[1], x);
    case MfType::kPimf:
      return smf(p[0], p[1], x) * zmf(p[2], p[3], x);
    case MfType::kConstant:
    case MfType::kLinear:
      break;
  }
  return 0.0;
}

}  // namespace rehab::fuzzy
