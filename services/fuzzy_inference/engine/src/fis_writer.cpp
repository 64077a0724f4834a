#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rehab/fuzzy/fis_io.hpp"

namespace rehab::fuzzy {

std::string format_number(double v) {
  char buf[40];
  // Plain notation for ordinary magnitudes ("10", not "1e+01"), exponents only where needed.
  const bool plain = v == 0.0 || (std::fabs(v) >= 1e-4 && std::fabs(v) < 1e15);
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) != v) continue;
    if (plain && std::strchr(buf, 'e') != nullptr && precision < 17) continue;
    break;
  }
  return buf;
}

namespace {

std::string num(double v) { return format_number(v); }

void write_variable(std::ostringstream& os, const char* kind, std::size_t i, const Variable& v) {
  os << "\n[" << kind << (i + 1) << "]\n";
  os << "Name='" << v.name << "'\n";
  os << "Range=[" << num(v.min) << " " << num(v.max) << "]\n";
  os << "NumMFs=" << v.mfs.size() << "\n";
  for (std::size_t m = 0; m < v.mfs.size(); ++m) {
    const auto& mf = v.mfs[m];
    os << "MF" << (m + 1) << "='" << mf.name << "':'" << mf_type_name(mf.type) << "',[";
    for (std::size_t p = 0; p < mf.params.size(); ++p) os << (p ? " " : "") << num(mf.params[p]);
    os << "]\n";
  }
}

}  // namespace

std::string write_fis(const FisSystem& s) {
  std::ostringstream os;
  os << "[System]\n";
  os << "Name='" << s.name << "'\n";
  os << "Type='" << to_string(s.type) << "'\n";
  os << "Version=" << s.version << "\n";
  os << "NumInputs=" << s.inputs.size() << "\n";
  os << "NumOutputs=" << s.outputs.size() << "\n";
  os << "NumRules=" << s.rules.size() << "\n";
  os << "AndMethod='" << to_string(s.and_method) << "'\n";
  os << "OrMethod='" << to_string(s.or_method) << "'\n";
  os << "ImpMethod='" << to_string(s.imp_method) << "'\n";
  os << "AggMethod='" << to_string(s.agg_method) << "'\n";
  os << "DefuzzMethod='" << to_string(s.defuzz_method) << "'\n";
  for (std::size_t i = 0; i < s.inputs.size(); ++i) write_variable(os, "Input", i, s.inputs[i]);
  for (std::size_t i = 0; i < s.outputs.size(); ++i) write_variable(os, "Output", i, s.outputs[i]);
  os << "\n[Rules]\n";
  for (const Rule& r : s.rules) {
    if (!r.rationale.empty()) {
      std::istringstream lines(r.rationale);
      std::string line;
      while (std::getline(lines, line)) os << "% " << line << "\n";
    }
    for (std::size_t i = 0; i < r.antecedent.size(); ++i) os << (i ? " " : "") << r.antecedent[i];
    os << ", ";
    for (std::size_t i = 0; i < r.consequent.size(); ++i) os << (i ? " " : "") << r.consequent[i];
    os << " (" << num(r.weight) << ") : " << static_cast<int>(r.connective) << "\n";
  }
  return os.str();
}

// ---------------------------------------------------------------------------------------------
// JSON form

namespace {

using nlohmann::json;

json variable_to_json(const Variable& v) {
  json mfs = json::array();
  for (const auto& mf : v.mfs) {
    mfs.push_back({{"name", mf.name}, {"type", mf_type_name(mf.type)}, {"params", mf.params}});
  }
  return {{"name", v.name}, {"range", {v.min, v.max}}, {"mfs", mfs}};
}

class JsonReader {
 public:
  explicit JsonReader(const std::string& source) : source_(source) {}

  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    throw FisError(source_ + ": " + (path.empty() ? "/" : path), msg);
  }

  void expect_object(const json& j, const std::string& path,
                     std::initializer_list<const char*> required,
                     std::initializer_list<const char*> optional = {}) const {
    if (!j.is_object()) fail(path, "expected an object");
    for (const char* k : required) {
      if (!j.contains(k)) fail(path, std::string("missing key '") + k + "'");
    }
    for (auto it = j.begin(); it != j.end(); ++it) {
      bool known = false;
      for (const char* k : required) known = known || it.key() == k;
      for (const char* k : optional) known = known || it.key() == k;
      if (!known) fail(path, "unknown key '" + it.key() + "'");
    }
  }

  std::string str(const json& j, const std::string& path) const {
    if (!j.is_string()) fail(path, "expected a string");
    return j.get<std::string>();
  }

  double number(const json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, "expected a number");
    return j.get<double>();
  }

  int integer(const json& j, const std::string& path) const {
    if (!j.is_number_integer()) fail(path, "expected an integer");
    const auto v = j.get<long long>();
    if (v > 1000000 || v < -1000000) fail(path, "integer out of range");
    return static_cast<int>(v);
  }

  const json& array(const json& j, const std::string& path) const {
    if (!j.is_array()) fail(path, "expected an array");
    return j;
  }

  template <typename E>
  E method(const json& j, const std::string& path, std::optional<E> (*parse)(std::string_view),
           const char* allowed) const {
    const std::string s = str(j, path);
    const auto v = parse(s);
    if (!v) fail(path, "'" + s + "' is not one of " + allowed);
    return *v;
  }

  Variable variable(const json& j, const std::string& path, std::size_t num_inputs) const {
    expect_object(j, path, {"name", "range", "mfs"});
    Variable v;
    v.name = str(j["name"], path + "/name");
    const json& r = array(j["range"], path + "/range");
    if (r.size() != 2) fail(path + "/range", "expected [min, max]");
    v.min = number(r[0], path + "/range/0");
    v.max = number(r[1], path + "/range/1");
    const json& mfs = array(j["mfs"], path + "/mfs");
    for (std::size_t m = 0; m < mfs.size(); ++m) {
      const std::string mp = path + "/mfs/" + std::to_string(m);
      expect_object(mfs[m], mp, {"name", "type", "params"});
      MembershipFunction mf;
      mf.name = str(mfs[m]["name"], mp + "/name");
      const std::string type = str(mfs[m]["type"], mp + "/type");
      const auto t = mf_type_from_name(type);
      if (!t) fail(mp + "/type", "unknown MF type '" + type + "'");
      mf.type = *t;
      const json& params = array(mfs[m]["params"], mp + "/params");
      for (std::size_t p = 0; p < params.size(); ++p) {
        mf.params.push_back(number(params[p], mp + "/params/" + std::to_string(p)));
      }
      const std::string bad = check_mf_params(mf.type, mf.params, num_inputs);
      if (!bad.empty()) fail(mp + "/params", bad);
      v.mfs.push_back(std::move(mf));
    }
    return v;
  }

  FisSystem system(const json& j) const {
    expect_object(j, "",
                  {"name", "type", "and_method", "or_method", "imp_method", "agg_method",
                   "defuzz_method", "inputs", "outputs", "rules"},
                  {"version"});
    FisSystem s;
    s.name = str(j["name"], "/name");
    if (j.contains("version")) s.version = str(j["version"], "/version");
    s.type = method<FisType>(j["type"], "/type", fis_type_from_string, "mamdani, sugeno");
    s.and_method =
        method<AndMethod>(j["and_method"], "/and_method", and_method_from_string, "min, prod");
    s.or_method =
        method<OrMethod>(j["or_method"], "/or_method", or_method_from_string, "max, probor");
    s.imp_method =
        method<ImpMethod>(j["imp_method"], "/imp_method", imp_method_from_string, "min, prod");
    s.agg_method = method<AggMethod>(j["agg_method"], "/agg_method", agg_method_from_string,
                                     "max, sum, probor");
    s.defuzz_method =
        method<DefuzzMethod>(j["defuzz_method"], "/defuzz_method", defuzz_method_from_string,
                             "centroid, bisector, mom, som, lom, wtaver, wtsum");
    const json& inputs = array(j["inputs"], "/inputs");
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      s.inputs.push_back(variable(inputs[i], "/inputs/" + std::to_string(i), inputs.size()));
    }
    const json& outputs = array(j["outputs"], "/outputs");
    for (std::size_t i = 0; i < outputs.size(); ++i) {
      s.outputs.push_back(variable(outputs[i], "/outputs/" + std::to_string(i), inputs.size()));
    }
    const json& rules = array(j["rules"], "/rules");
    for (std::size_t r = 0; r < rules.size(); ++r) {
      const std::string rp = "/rules/" + std::to_string(r);
      expect_object(rules[r], rp, {"antecedent", "consequent", "weight", "connective"},
                    {"rationale"});
      Rule rule;
      const json& a = array(rules[r]["antecedent"], rp + "/antecedent");
      for (std::size_t k = 0; k < a.size(); ++k) {
        rule.antecedent.push_back(integer(a[k], rp + "/antecedent/" + std::to_string(k)));
      }
      const json& c = array(rules[r]["consequent"], rp + "/consequent");
      for (std::size_t k = 0; k < c.size(); ++k) {
        rule.consequent.push_back(integer(c[k], rp + "/consequent/" + std::to_string(k)));
      }
      rule.weight = number(rules[r]["weight"], rp + "/weight");
      const std::string conn = str(rules[r]["connective"], rp + "/connective");
      if (conn == "and") {
        rule.connective = Connective::kAnd;
      } else if (conn == "or") {
        rule.connective = Connective::kOr;
      } else {
        fail(rp + "/connective", "'" + conn + "' is not one of and, or");
      }
      if (rules[r].contains("rationale")) {
        rule.rationale = str(rules[r]["rationale"], rp + "/rationale");
      }
      s.rules.push_back(std::move(rule));
    }
    return s;
  }

 private:
  const std::string& source_;
};

}  // namespace

nlohmann::json to_json(const FisSystem& s) {
  json inputs = json::array(), outputs = json::array(), rules = json::array();
  for (const auto& v : s.inputs) inputs.push_back(variable_to_json(v));
  for (const auto& v : s.outputs) outputs.push_back(variable_to_json(v));
  for (const auto& r : s.rules) {
    json jr = {{"antecedent", r.antecedent},
               {"consequent", r.consequent},
               {"weight", r.weight},
               {"connective", r.connective == Connective::kAnd ? "and" : "or"}};
    if (!r.rationale.empty()) jr["rationale"] = r.rationale;
    rules.push_back(std::move(jr));
  }
  return {{"name", s.name},
          {"type", to_string(s.type)},
          {"version", s.version},
          {"and_method", to_string(s.and_method)},
          {"or_method", to_string(s.or_method)},
          {"imp_method", to_string(s.imp_method)},
          {"agg_method", to_string(s.agg_method)},
          {"defuzz_method", to_string(s.defuzz_method)},
          {"inputs", inputs},
          {"outputs", outputs},
          {"rules", rules}};
}

FisSystem fis_from_json(const nlohmann::json& j, const std::string& source) {
  FisSystem s = JsonReader(source).system(j);
  validate(s, source);
  return s;
}

FisSystem parse_fis_json(std::string_view text, const std::string& source) {
  json j;
  try {
    j = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    // A syntax error, and also a number beyond a double (out_of_range 406, found by fuzz_fis_json).
    throw FisError(source, std::string("invalid JSON: ") + e.what());
  }
  return fis_from_json(j, source);
}

}  // namespace rehab::fuzzy
