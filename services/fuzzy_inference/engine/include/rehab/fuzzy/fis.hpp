// A fuzzy inference system as the MATLAB .fis format describes it: variables with membership
// functions, rules by MF index, and the operator choices. Plain data; the Engine evaluates it.
#pragma once

#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "rehab/fuzzy/membership.hpp"

namespace rehab::fuzzy {

enum class FisType { kMamdani, kSugeno };
enum class AndMethod { kMin, kProd };
enum class OrMethod { kMax, kProbor };
enum class ImpMethod { kMin, kProd };
enum class AggMethod { kMax, kSum, kProbor };
enum class DefuzzMethod { kCentroid, kBisector, kMom, kSom, kLom, kWtaver, kWtsum };
enum class Connective { kAnd = 1, kOr = 2 };

const char* to_string(FisType v);
const char* to_string(AndMethod v);
const char* to_string(OrMethod v);
const char* to_string(ImpMethod v);
const char* to_string(AggMethod v);
const char* to_string(DefuzzMethod v);
std::optional<FisType> fis_type_from_string(std::string_view s);
std::optional<AndMethod> and_method_from_string(std::string_view s);
std::optional<OrMethod> or_method_from_string(std::string_view s);
std::optional<ImpMethod> imp_method_from_string(std::string_view s);
std::optional<AggMethod> agg_method_from_string(std::string_view s);
std::optional<DefuzzMethod> defuzz_method_from_string(std::string_view s);

struct Variable {
  std::string name;
  double min = 0.0;
  double max = 1.0;
  std::vector<MembershipFunction> mfs;
};

// Indices are 1-based as in the .fis format: 0 = "don't care" (input) / "no effect" (output),
// negative = negated ("not"): 1 - mu for an antecedent, 1 - mu(x) for a Mamdani consequent.
struct Rule {
  std::vector<int> antecedent;
  std::vector<int> consequent;
  double weight = 1.0;
  Connective connective = Connective::kAnd;
  // Why the rule exists; kept as '%' comment lines above the rule in .fis files.
  std::string rationale;
};

struct FisSystem {
  std::string name;
  FisType type = FisType::kMamdani;
  std::string version = "2.0";
  AndMethod and_method = AndMethod::kMin;
  OrMethod or_method = OrMethod::kMax;
  ImpMethod imp_method = ImpMethod::kMin;
  AggMethod agg_method = AggMethod::kMax;
  DefuzzMethod defuzz_method = DefuzzMethod::kCentroid;
  std::vector<Variable> inputs;
  std::vector<Variable> outputs;
  std::vector<Rule> rules;

  std::size_t input_index(std::string_view name) const;  // inputs.size() when absent
};

bool operator==(const MembershipFunction& a, const MembershipFunction& b);
bool operator==(const Variable& a, const Variable& b);
bool operator==(const Rule& a, const Rule& b);
bool operator==(const FisSystem& a, const FisSystem& b);
inline bool operator!=(const FisSystem& a, const FisSystem& b) { return !(a == b); }

// A load or validation error. what() = "<where>: <message>", where is e.g. "tipper.fis:17" or
// "tipper.fis: [Input2] MF1 'rancid'".
class FisError : public std::runtime_error {
 public:
  FisError(std::string where, std::string message);
  const std::string& where() const { return where_; }
  const std::string& message() const { return message_; }

 private:
  std::string where_;
  std::string message_;
};

// Source lines of the parts of a system, so validation errors can point into the file.
// Zero means unknown.
struct SourceLines {
  int system = 0;
  std::vector<int> inputs;
  std::vector<int> outputs;
  std::vector<std::vector<int>> input_mfs;
  std::vector<std::vector<int>> output_mfs;
  std::vector<int> rules;
};

// Refuses a system that cannot be evaluated (bad ranges, MF parameters, rule indices, operator
// combinations). `source` names the file in messages; `lines` adds line numbers when known.
void validate(const FisSystem& system, const std::string& source = "<system>",
              const SourceLines* lines = nullptr);

}  // namespace rehab::fuzzy
