#include "rehab/fuzzy/fis.hpp"

#include <cmath>
#include <set>
#include <sstream>

namespace rehab::fuzzy {
namespace {

template <typename E>
struct Named {
  E value;
  const char* name;
};

constexpr Named<FisType> kFisTypes[] = {{FisType::kMamdani, "mamdani"},
                                        {FisType::kSugeno, "sugeno"}};
constexpr Named<AndMethod> kAndMethods[] = {{AndMethod::kMin, "min"}, {AndMethod::kProd, "prod"}};
constexpr Named<OrMethod> kOrMethods[] = {{OrMethod::kMax, "max"}, {OrMethod::kProbor, "probor"}};
constexpr Named<ImpMethod> kImpMethods[] = {{ImpMethod::kMin, "min"}, {ImpMethod::kProd, "prod"}};
constexpr Named<AggMethod> kAggMethods[] = {
    {AggMethod::kMax, "max"}, {AggMethod::kSum, "sum"}, {AggMethod::kProbor, "probor"}};
constexpr Named<DefuzzMethod> kDefuzzMethods[] = {
    {DefuzzMethod::kCentroid, "centroid"}, {DefuzzMethod::kBisector, "bisector"},
    {DefuzzMethod::kMom, "mom"},           {DefuzzMethod::kSom, "som"},
    {DefuzzMethod::kLom, "lom"},           {DefuzzMethod::kWtaver, "wtaver"},
    {DefuzzMethod::kWtsum, "wtsum"}};

template <typename E, std::size_t N>
const char* name_of(const Named<E> (&table)[N], E v) {
  for (const auto& t : table) {
    if (t.value == v) return t.name;
  }
  return "?";
}

template <typename E, std::size_t N>
std::optional<E> parse_named(const Named<E> (&table)[N], std::string_view s) {
  for (const auto& t : table) {
    if (s == t.name) return t.value;
  }
  return std::nullopt;
}

std::string at_line(const std::string& source, const std::vector<int>* lines, std::size_t i) {
  if (lines != nullptr && i < lines->size() && (*lines)[i] > 0) {
    return source + ":" + std::to_string((*lines)[i]);
  }
  return source;
}

// Names must survive a round trip through the quoted .fis form.
bool writable_name(const std::string& n) {
  for (char c : n) {
    if (c == '\'' || static_cast<unsigned char>(c) < 0x20) return false;
  }
  return true;
}

void validate_variable(const Variable& v, bool is_input, std::size_t index, const FisSystem& sys,
                       const std::string& source, const SourceLines* lines) {
  const std::string section =
      std::string(is_input ? "[Input" : "[Output") + std::to_string(index + 1) + "]";
  const std::vector<int>* var_lines =
      lines ? (is_input ? &lines->inputs : &lines->outputs) : nullptr;
  const std::vector<int>* mf_lines = nullptr;
  if (lines) {
    const auto& all = is_input ? lines->input_mfs : lines->output_mfs;
    if (index < all.size()) mf_lines = &all[index];
  }
  const std::string where = at_line(source, var_lines, index);
  if (v.name.empty()) throw FisError(where, section + " has an empty Name");
  if (!writable_name(v.name)) {
    throw FisError(where, section + " Name contains a quote or control character");
  }
  if (!std::isfinite(v.min) || !std::isfinite(v.max) || !(v.min < v.max) ||
      std::fabs(v.min) > kMaxMagnitude || std::fabs(v.max) > kMaxMagnitude) {
    std::ostringstream os;
    os << section << " '" << v.name << "' Range=[" << v.min << " " << v.max
       << "] must be finite with min < max (magnitude at most " << kMaxMagnitude << ")";
    throw FisError(where, os.str());
  }
  if (v.mfs.empty()) throw FisError(where, section + " '" + v.name + "' has no MFs");
  std::set<std::string> names;
  for (std::size_t m = 0; m < v.mfs.size(); ++m) {
    const auto& mf = v.mfs[m];
    const std::string mf_where = at_line(source, mf_lines, m);
    const std::string what = section + " MF" + std::to_string(m + 1) + " '" + mf.name + "'";
    if (mf.name.empty()) throw FisError(mf_where, what + ": empty MF name");
    if (!writable_name(mf.name)) {
      throw FisError(mf_where, what + ": MF name contains a quote or control character");
    }
    if (!names.insert(mf.name).second) {
      throw FisError(mf_where, what + ": MF name used twice in '" + v.name + "'");
    }
    const bool sugeno_kind = is_sugeno_output_type(mf.type);
    if (is_input && sugeno_kind) {
      throw FisError(mf_where, what + ": " + mf_type_name(mf.type) +
                                   " is only valid for Sugeno outputs, not inputs");
    }
    if (!is_input && sys.type == FisType::kSugeno && !sugeno_kind) {
      throw FisError(mf_where, what + ": Sugeno outputs must be constant or linear, not " +
                                   mf_type_name(mf.type));
    }
    if (!is_input && sys.type == FisType::kMamdani && sugeno_kind) {
      throw FisError(mf_where, what + ": Mamdani outputs need membership curves, not " +
                                   mf_type_name(mf.type));
    }
    const std::string bad = check_mf_params(mf.type, mf.params, sys.inputs.size());
    if (!bad.empty()) throw FisError(mf_where, what + ": " + bad);
  }
}

}  // namespace

const char* to_string(FisType v) { return name_of(kFisTypes, v); }
const char* to_string(AndMethod v) { return name_of(kAndMethods, v); }
const char* to_string(OrMethod v) { return name_of(kOrMethods, v); }
const char* to_string(ImpMethod v) { return name_of(kImpMethods, v); }
const char* to_string(AggMethod v) { return name_of(kAggMethods, v); }
const char* to_string(DefuzzMethod v) { return name_of(kDefuzzMethods, v); }
std::optional<FisType> fis_type_from_string(std::string_view s) {
  return parse_named(kFisTypes, s);
}
std::optional<AndMethod> and_method_from_string(std::string_view s) {
  return parse_named(kAndMethods, s);
}
std::optional<OrMethod> or_method_from_string(std::string_view s) {
  return parse_named(kOrMethods, s);
}
std::optional<ImpMethod> imp_method_from_string(std::string_view s) {
  return parse_named(kImpMethods, s);
}
std::optional<AggMethod> agg_method_from_string(std::string_view s) {
  return parse_named(kAggMethods, s);
}
std::optional<DefuzzMethod> defuzz_method_from_string(std::string_view s) {
  return parse_named(kDefuzzMethods, s);
}

std::size_t FisSystem::input_index(std::string_view n) const {
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    if (inputs[i].name == n) return i;
  }
  return inputs.size();
}

bool operator==(const MembershipFunction& a, const MembershipFunction& b) {
  return a.name == b.name && a.type == b.type && a.params == b.params;
}
bool operator==(const Variable& a, const Variable& b) {
  return a.name == b.name && a.min == b.min && a.max == b.max && a.mfs == b.mfs;
}
bool operator==(const Rule& a, const Rule& b) {
  return a.antecedent == b.antecedent && a.consequent == b.consequent && a.weight == b.weight &&
         a.connective == b.connective && a.rationale == b.rationale;
}
bool operator==(const FisSystem& a, const FisSystem& b) {
  return a.name == b.name && a.type == b.type && a.version == b.version &&
         a.and_method == b.and_method && a.or_method == b.or_method &&
         a.imp_method == b.imp_method && a.agg_method == b.agg_method &&
         a.defuzz_method == b.defuzz_method && a.inputs == b.inputs && a.outputs == b.outputs &&
         a.rules == b.rules;
}

FisError::FisError(std::string where, std::string message)
    : std::runtime_error(where + ": " + message),
      where_(std::move(where)),
      message_(std::move(message)) {}

void validate(const FisSystem& sys, const std::string& source, const SourceLines* lines) {
  const std::string sys_where =
      lines && lines->system > 0 ? source + ":" + std::to_string(lines->system) : source;
  if (!writable_name(sys.name) || !writable_name(sys.version)) {
    throw FisError(sys_where, "[System] Name or Version contains a quote or control character");
  }
  if (sys.inputs.empty()) throw FisError(sys_where, "[System] the system has no inputs");
  if (sys.outputs.empty()) throw FisError(sys_where, "[System] the system has no outputs");
  const bool sugeno = sys.type == FisType::kSugeno;
  const bool sugeno_defuzz =
      sys.defuzz_method == DefuzzMethod::kWtaver || sys.defuzz_method == DefuzzMethod::kWtsum;
  if (sugeno && !sugeno_defuzz) {
    throw FisError(sys_where, std::string("[System] DefuzzMethod '") +
                                  to_string(sys.defuzz_method) +
                                  "' is not valid for a Sugeno system (use wtaver or wtsum)");
  }
  if (!sugeno && sugeno_defuzz) {
    throw FisError(sys_where, std::string("[System] DefuzzMethod '") +
                                  to_string(sys.defuzz_method) +
                                  "' is only valid for Sugeno systems (use centroid, bisector, "
                                  "mom, som or lom)");
  }
  for (std::size_t i = 0; i < sys.inputs.size(); ++i) {
    validate_variable(sys.inputs[i], true, i, sys, source, lines);
  }
  for (std::size_t i = 0; i < sys.outputs.size(); ++i) {
    validate_variable(sys.outputs[i], false, i, sys, source, lines);
  }
  std::set<std::string> names;
  for (const auto& v : sys.inputs) {
    if (!names.insert(v.name).second) {
      throw FisError(sys_where, "variable name '" + v.name + "' is used twice");
    }
  }
  for (const auto& v : sys.outputs) {
    if (!names.insert(v.name).second) {
      throw FisError(sys_where, "variable name '" + v.name + "' is used twice");
    }
  }
  if (sys.rules.empty()) throw FisError(sys_where, "[Rules] the system has no rules");
  for (std::size_t r = 0; r < sys.rules.size(); ++r) {
    const Rule& rule = sys.rules[r];
    const std::string where = at_line(source, lines ? &lines->rules : nullptr, r);
    const std::string what = "[Rules] rule " + std::to_string(r + 1);
    if (rule.antecedent.size() != sys.inputs.size()) {
      throw FisError(where, what + " has " + std::to_string(rule.antecedent.size()) +
                                " antecedent indices, the system has " +
                                std::to_string(sys.inputs.size()) + " inputs");
    }
    if (rule.consequent.size() != sys.outputs.size()) {
      throw FisError(where, what + " has " + std::to_string(rule.consequent.size()) +
                                " consequent indices, the system has " +
                                std::to_string(sys.outputs.size()) + " outputs");
    }
    bool any_input = false;
    for (std::size_t i = 0; i < rule.antecedent.size(); ++i) {
      const int idx = rule.antecedent[i];
      const int n = static_cast<int>(sys.inputs[i].mfs.size());
      if (idx != 0) any_input = true;
      if (idx > n || idx < -n) {
        throw FisError(where, what + ": input " + std::to_string(i + 1) + " ('" +
                                  sys.inputs[i].name + "') MF index " + std::to_string(idx) +
                                  " is out of range (the input has " + std::to_string(n) + " MFs)");
      }
    }
    if (!any_input) throw FisError(where, what + ": every antecedent is 0 (don't care)");
    bool any_output = false;
    for (std::size_t o = 0; o < rule.consequent.size(); ++o) {
      const int idx = rule.consequent[o];
      const int n = static_cast<int>(sys.outputs[o].mfs.size());
      if (idx != 0) any_output = true;
      if (idx > n || idx < -n) {
        throw FisError(where, what + ": output " + std::to_string(o + 1) + " ('" +
                                  sys.outputs[o].name + "') MF index " + std::to_string(idx) +
                                  " is out of range (the output has " + std::to_string(n) +
                                  " MFs)");
      }
      if (sugeno && idx < 0) {
        throw FisError(where, what + ": a Sugeno consequent cannot be negated");
      }
    }
    if (!any_output) throw FisError(where, what + ": every consequent is 0 (no effect)");
    if (!std::isfinite(rule.weight) || rule.weight < 0.0 || rule.weight > 1.0) {
      throw FisError(where, what + ": weight must be within [0, 1]");
    }
    if (rule.connective != Connective::kAnd && rule.connective != Connective::kOr) {
      throw FisError(where, what + ": connective must be 1 (AND) or 2 (OR)");
    }
  }
}

}  // namespace rehab::fuzzy
