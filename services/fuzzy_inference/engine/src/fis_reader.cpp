#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "rehab/fuzzy/fis_io.hpp"

namespace rehab::fuzzy {
namespace {

std::string_view trim(std::string_view s) {
  std::size_t b = 0;
  while (b < s.size() && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r' || s[b] == '\n')) ++b;
  std::size_t e = s.size();
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r' || s[e - 1] == '\n')) {
    --e;
  }
  return s.substr(b, e - b);
}

// Printable form of a fragment of the file for messages (bounded, control bytes escaped).
std::string quote(std::string_view s) {
  std::string out = "'";
  for (std::size_t i = 0; i < s.size() && i < 60; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c >= 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  if (s.size() > 60) out += "...";
  return out + "'";
}

struct Line {
  int number;
  std::string_view text;
};

class Parser {
 public:
  Parser(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  FisSystem parse() {
    split_lines();
    std::size_t i = 0;
    bool seen_system = false, seen_rules = false;
    std::size_t rules_begin = 0, rules_end = 0;
    while (i < lines_.size()) {
      const Line& l = lines_[i];
      if (l.text.front() != '[' || l.text.back() != ']') {
        fail(l.number, "expected a section header such as [System], found " + quote(l.text));
      }
      const std::string_view header = l.text.substr(1, l.text.size() - 2);
      const std::size_t body_begin = i + 1;
      std::size_t body_end = body_begin;
      while (body_end < lines_.size() && lines_[body_end].text.front() != '[') ++body_end;
      if (header == "System") {
        if (seen_system) fail(l.number, "[System] appears twice");
        seen_system = true;
        parse_system(l.number, body_begin, body_end);
      } else if (header.substr(0, 5) == "Input" || header.substr(0, 6) == "Output") {
        if (!seen_system) fail(l.number, "[System] must come before " + quote(l.text));
        const bool is_input = header.substr(0, 5) == "Input";
        const std::string_view num = header.substr(is_input ? 5 : 6);
        const int n = parse_index(num, l.number, "section number in " + std::string(l.text));
        const int count = is_input ? num_inputs_ : num_outputs_;
        if (n < 1 || n > count) {
          fail(l.number, std::string(l.text) + " is out of range: [System] declares " +
                             std::to_string(count) + (is_input ? " inputs" : " outputs"));
        }
        parse_variable(l.number, is_input, static_cast<std::size_t>(n - 1), body_begin, body_end);
      } else if (header == "Rules") {
        if (!seen_system) fail(l.number, "[System] must come before [Rules]");
        if (seen_rules) fail(l.number, "[Rules] appears twice");
        seen_rules = true;
        // Rules are read last so a missing variable section is reported as such.
        rules_begin = body_begin;
        rules_end = body_end;
      } else {
        fail(l.number, "unknown section " + quote(l.text));
      }
      i = body_end;
    }
    if (!seen_system) fail(0, "missing section [System]");
    for (std::size_t k = 0; k < sys_.inputs.size(); ++k) {
      if (lines_info_.inputs[k] == 0)
        fail(0, "missing section [Input" + std::to_string(k + 1) + "]");
    }
    for (std::size_t k = 0; k < sys_.outputs.size(); ++k) {
      if (lines_info_.outputs[k] == 0) {
        fail(0, "missing section [Output" + std::to_string(k + 1) + "]");
      }
    }
    if (!seen_rules) fail(0, "missing section [Rules]");
    parse_rules(rules_begin, rules_end);
    if (num_rules_ >= 0 && static_cast<std::size_t>(num_rules_) != sys_.rules.size()) {
      fail(num_rules_line_, "[System] NumRules=" + std::to_string(num_rules_) +
                                " but [Rules] has " + std::to_string(sys_.rules.size()) + " rules");
    }
    validate(sys_, source_, &lines_info_);
    return std::move(sys_);
  }

 private:
  [[noreturn]] void fail(int line, const std::string& msg) const {
    throw FisError(line > 0 ? source_ + ":" + std::to_string(line) : source_, msg);
  }

  void split_lines() {
    std::size_t pos = 0;
    int number = 0;
    std::string comment;
    while (pos <= text_.size()) {
      std::size_t end = text_.find('\n', pos);
      if (end == std::string_view::npos) end = text_.size();
      ++number;
      const std::string_view t = trim(text_.substr(pos, end - pos));
      pos = end + 1;
      if (t.empty()) {
        comment.clear();
        continue;
      }
      if (t.front() == '%' || t.front() == '#') {
        std::string_view c = trim(t.substr(1));
        if (!comment.empty()) comment += '\n';
        comment += std::string(c);
        continue;
      }
      if (t.find('\0') != std::string_view::npos) fail(number, "the line contains a NUL byte");
      lines_.push_back({number, t});
      // Empty comment lines at the end of a rationale say nothing (as those at its start, which
      // never enter it): dropped, so that writing and reading back gives the same rationale.
      while (!comment.empty() && comment.back() == '\n') comment.pop_back();
      comments_.push_back(std::move(comment));
      comment.clear();
      if (end == text_.size()) break;
    }
  }

  int parse_index(std::string_view s, int line, const std::string& what) const {
    s = trim(s);
    if (s.empty() || s.size() > 9) fail(line, "bad " + what + ": " + quote(s));
    int v = 0;
    for (char c : s) {
      if (c < '0' || c > '9') fail(line, "bad " + what + ": " + quote(s));
      v = v * 10 + (c - '0');
    }
    return v;
  }

  double parse_number(std::string_view s, int line, const std::string& what) const {
    s = trim(s);
    if (s.empty() || s.size() > 64) fail(line, "bad number for " + what + ": " + quote(s));
    const std::string buf(s);
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(buf.c_str(), &end);
    if (end != buf.c_str() + buf.size() || errno == ERANGE) {
      fail(line, "bad number for " + what + ": " + quote(s));
    }
    if (!std::isfinite(v)) fail(line, what + " must be a finite number, got " + quote(s));
    return v;
  }

  static std::string unquote(std::string_view v) {
    v = trim(v);
    if (v.size() >= 2 && v.front() == '\'' && v.back() == '\'') v = v.substr(1, v.size() - 2);
    return std::string(v);
  }

  static bool split_key_value(std::string_view line, std::string_view& key,
                              std::string_view& value) {
    const std::size_t eq = line.find('=');
    if (eq == std::string_view::npos) return false;
    key = trim(line.substr(0, eq));
    value = trim(line.substr(eq + 1));
    return !key.empty();
  }

  std::vector<double> parse_vector(std::string_view s, int line, const std::string& what) const {
    s = trim(s);
    if (s.size() < 2 || s.front() != '[' || s.back() != ']') {
      fail(line, what + " must be written [v1 v2 ...], got " + quote(s));
    }
    s = s.substr(1, s.size() - 2);
    std::vector<double> out;
    std::size_t p = 0;
    while (p < s.size()) {
      while (p < s.size() && (s[p] == ' ' || s[p] == '\t' || s[p] == ',')) ++p;
      if (p >= s.size()) break;
      std::size_t e = p;
      while (e < s.size() && s[e] != ' ' && s[e] != '\t' && s[e] != ',') ++e;
      if (out.size() >= 64) fail(line, what + " has too many values");
      out.push_back(parse_number(s.substr(p, e - p), line, what));
      p = e;
    }
    return out;
  }

  void parse_system(int header_line, std::size_t b, std::size_t e) {
    lines_info_.system = header_line;
    std::map<std::string, int> seen;
    for (std::size_t i = b; i < e; ++i) {
      const Line& l = lines_[i];
      std::string_view key, value;
      if (!split_key_value(l.text, key, value)) {
        fail(l.number, "[System] expected Key=value, found " + quote(l.text));
      }
      const std::string k(key);
      if (!seen.emplace(k, l.number).second) fail(l.number, "[System] " + k + " appears twice");
      const std::string v = unquote(value);
      if (k == "Name") {
        sys_.name = v;
      } else if (k == "Type") {
        auto t = fis_type_from_string(v);
        if (!t) fail(l.number, "[System] Type must be 'mamdani' or 'sugeno', got " + quote(v));
        sys_.type = *t;
      } else if (k == "Version") {
        sys_.version = v;
      } else if (k == "NumInputs" || k == "NumOutputs" || k == "NumRules") {
        const int n = parse_index(v, l.number, "[System] " + k);
        if (n > 10000) fail(l.number, "[System] " + k + "=" + v + " is too large");
        if (k == "NumInputs") num_inputs_ = n;
        if (k == "NumOutputs") num_outputs_ = n;
        if (k == "NumRules") {
          num_rules_ = n;
          num_rules_line_ = l.number;
        }
      } else if (k == "AndMethod") {
        auto m = and_method_from_string(v);
        if (!m) fail(l.number, "[System] AndMethod must be 'min' or 'prod', got " + quote(v));
        sys_.and_method = *m;
      } else if (k == "OrMethod") {
        auto m = or_method_from_string(v);
        if (!m) fail(l.number, "[System] OrMethod must be 'max' or 'probor', got " + quote(v));
        sys_.or_method = *m;
      } else if (k == "ImpMethod") {
        auto m = imp_method_from_string(v);
        if (!m) fail(l.number, "[System] ImpMethod must be 'min' or 'prod', got " + quote(v));
        sys_.imp_method = *m;
      } else if (k == "AggMethod") {
        auto m = agg_method_from_string(v);
        if (!m) {
          fail(l.number, "[System] AggMethod must be 'max', 'sum' or 'probor', got " + quote(v));
        }
        sys_.agg_method = *m;
      } else if (k == "DefuzzMethod") {
        auto m = defuzz_method_from_string(v);
        if (!m) {
          fail(l.number,
               "[System] DefuzzMethod must be one of centroid, bisector, mom, som, lom, wtaver, "
               "wtsum; got " +
                   quote(v));
        }
        sys_.defuzz_method = *m;
      } else {
        fail(l.number, "[System] unknown key " + quote(k));
      }
    }
    const char* required[] = {"Type",     "NumInputs", "NumOutputs", "AndMethod",
                              "OrMethod", "ImpMethod", "AggMethod",  "DefuzzMethod"};
    for (const char* r : required) {
      if (!seen.count(r)) fail(header_line, std::string("[System] missing ") + r);
    }
    if (num_inputs_ < 1) fail(seen["NumInputs"], "[System] NumInputs must be at least 1");
    if (num_outputs_ < 1) fail(seen["NumOutputs"], "[System] NumOutputs must be at least 1");
    sys_.inputs.resize(static_cast<std::size_t>(num_inputs_));
    sys_.outputs.resize(static_cast<std::size_t>(num_outputs_));
    lines_info_.inputs.assign(sys_.inputs.size(), 0);
    lines_info_.outputs.assign(sys_.outputs.size(), 0);
    lines_info_.input_mfs.assign(sys_.inputs.size(), {});
    lines_info_.output_mfs.assign(sys_.outputs.size(), {});
  }

  void parse_variable(int header_line, bool is_input, std::size_t index, std::size_t b,
                      std::size_t e) {
    const std::string section =
        std::string(is_input ? "[Input" : "[Output") + std::to_string(index + 1) + "]";
    int& var_line = is_input ? lines_info_.inputs[index] : lines_info_.outputs[index];
    if (var_line != 0) fail(header_line, section + " appears twice");
    var_line = header_line;
    Variable& var = is_input ? sys_.inputs[index] : sys_.outputs[index];
    std::vector<int>& mf_lines =
        is_input ? lines_info_.input_mfs[index] : lines_info_.output_mfs[index];
    std::map<std::string, int> seen;
    int num_mfs = -1;
    int num_mfs_line = header_line;
    std::vector<std::pair<int, MembershipFunction>> mfs;
    std::vector<int> mf_line_of;
    for (std::size_t i = b; i < e; ++i) {
      const Line& l = lines_[i];
      std::string_view key, value;
      if (!split_key_value(l.text, key, value)) {
        fail(l.number, section + " expected Key=value, found " + quote(l.text));
      }
      const std::string k(key);
      if (!seen.emplace(k, l.number).second) fail(l.number, section + " " + k + " appears twice");
      if (k == "Name") {
        var.name = unquote(value);
      } else if (k == "Range") {
        const auto r = parse_vector(value, l.number, section + " Range");
        if (r.size() != 2) fail(l.number, section + " Range needs 2 values [min max]");
        var.min = r[0];
        var.max = r[1];
      } else if (k == "NumMFs") {
        num_mfs = parse_index(value, l.number, section + " NumMFs");
        if (num_mfs > 1000) fail(l.number, section + " NumMFs is too large");
        num_mfs_line = l.number;
      } else if (k.size() > 2 && k.compare(0, 2, "MF") == 0) {
        const int n = parse_index(std::string_view(k).substr(2), l.number, section + " " + k);
        if (n < 1) fail(l.number, section + " MF numbers start at 1");
        mfs.emplace_back(n, parse_mf(value, l.number, section + " " + k));
        mf_line_of.push_back(l.number);
      } else {
        fail(l.number, section + " unknown key " + quote(k));
      }
    }
    if (!seen.count("Name")) fail(header_line, section + " missing Name");
    if (!seen.count("Range")) fail(header_line, section + " missing Range");
    if (num_mfs < 0) fail(header_line, section + " missing NumMFs");
    if (static_cast<std::size_t>(num_mfs) != mfs.size()) {
      fail(num_mfs_line, section + " NumMFs=" + std::to_string(num_mfs) + " but " +
                             std::to_string(mfs.size()) + " MF lines follow");
    }
    var.mfs.assign(mfs.size(), {});
    mf_lines.assign(mfs.size(), 0);
    for (std::size_t m = 0; m < mfs.size(); ++m) {
      const int n = mfs[m].first;
      if (n > num_mfs) {
        fail(mf_line_of[m],
             section + " MF" + std::to_string(n) + " exceeds NumMFs=" + std::to_string(num_mfs));
      }
      const std::size_t slot = static_cast<std::size_t>(n - 1);
      if (mf_lines[slot] != 0) {
        fail(mf_line_of[m], section + " MF" + std::to_string(n) + " appears twice");
      }
      mf_lines[slot] = mf_line_of[m];
      var.mfs[slot] = std::move(mfs[m].second);
    }
  }

  // 'name':'type',[p1 p2 ...]
  MembershipFunction parse_mf(std::string_view v, int line, const std::string& what) const {
    MembershipFunction mf;
    v = trim(v);
    if (v.empty() || v.front() != '\'') {
      fail(line, what + " must be written 'name':'type',[params], got " + quote(v));
    }
    const std::size_t name_end = v.find('\'', 1);
    if (name_end == std::string_view::npos) fail(line, what + " has an unterminated name");
    mf.name = std::string(v.substr(1, name_end - 1));
    std::string_view rest = trim(v.substr(name_end + 1));
    if (rest.empty() || rest.front() != ':') fail(line, what + " expected ':' after the MF name");
    rest = trim(rest.substr(1));
    if (rest.empty() || rest.front() != '\'') fail(line, what + " expected a quoted MF type");
    const std::size_t type_end = rest.find('\'', 1);
    if (type_end == std::string_view::npos) fail(line, what + " has an unterminated MF type");
    const std::string type_name(rest.substr(1, type_end - 1));
    const auto type = mf_type_from_name(type_name);
    if (!type) {
      fail(line, what + " unknown MF type " + quote(type_name) +
                     " (known: trimf trapmf gaussmf gauss2mf gbellmf sigmf dsigmf psigmf zmf smf "
                     "pimf constant linear)");
    }
    mf.type = *type;
    rest = trim(rest.substr(type_end + 1));
    if (rest.empty() || rest.front() != ',') fail(line, what + " expected ',' after the MF type");
    mf.params = parse_vector(rest.substr(1), line, what + " parameters");
    return mf;
  }

  // "a1 a2 ..., c1 c2 ... (w) : k"
  void parse_rules(std::size_t b, std::size_t e) {
    const std::size_t ni = sys_.inputs.size(), no = sys_.outputs.size();
    for (std::size_t i = b; i < e; ++i) {
      const Line& l = lines_[i];
      const std::string what = "[Rules] rule " + std::to_string(sys_.rules.size() + 1);
      const std::string_view t = l.text;
      const std::size_t comma = t.find(',');
      const std::size_t open = t.find('(');
      const std::size_t close = t.find(')');
      const std::size_t colon = t.find(':');
      if (comma == std::string_view::npos || open == std::string_view::npos ||
          close == std::string_view::npos || colon == std::string_view::npos ||
          !(comma < open && open < close && close < colon)) {
        fail(l.number,
             what + " must be written 'in1 in2 ..., out1 ... (weight) : 1|2', got " + quote(t));
      }
      Rule rule;
      rule.antecedent = parse_indices(t.substr(0, comma), l.number, what + " antecedent");
      rule.consequent =
          parse_indices(t.substr(comma + 1, open - comma - 1), l.number, what + " consequent");
      if (rule.antecedent.size() != ni) {
        fail(l.number, what + " has " + std::to_string(rule.antecedent.size()) +
                           " antecedent indices, the system has " + std::to_string(ni) + " inputs");
      }
      if (rule.consequent.size() != no) {
        fail(l.number, what + " has " + std::to_string(rule.consequent.size()) +
                           " consequent indices, the system has " + std::to_string(no) +
                           " outputs");
      }
      rule.weight = parse_number(t.substr(open + 1, close - open - 1), l.number, what + " weight");
      if (!trim(t.substr(close + 1, colon - close - 1)).empty()) {
        fail(l.number, what + " unexpected text between the weight and ':'");
      }
      const std::string_view conn = trim(t.substr(colon + 1));
      if (conn == "1") {
        rule.connective = Connective::kAnd;
      } else if (conn == "2") {
        rule.connective = Connective::kOr;
      } else {
        fail(l.number, what + " connective must be 1 (AND) or 2 (OR), got " + quote(conn));
      }
      rule.rationale = comments_[i];
      sys_.rules.push_back(std::move(rule));
      lines_info_.rules.push_back(l.number);
    }
  }

  std::vector<int> parse_indices(std::string_view s, int line, const std::string& what) const {
    std::vector<int> out;
    std::size_t p = 0;
    while (p < s.size()) {
      while (p < s.size() && (s[p] == ' ' || s[p] == '\t')) ++p;
      if (p >= s.size()) break;
      std::size_t e = p;
      while (e < s.size() && s[e] != ' ' && s[e] != '\t') ++e;
      const std::string_view tok = s.substr(p, e - p);
      const double v = parse_number(tok, line, what);
      if (v != std::floor(v)) {
        fail(line, what + " index " + quote(tok) +
                       " is not an integer (hedges such as 'very' are not part of the MATLAB "
                       "format)");
      }
      if (std::fabs(v) > 1e6) fail(line, what + " index " + quote(tok) + " is out of range");
      if (out.size() >= 10000) fail(line, what + " has too many indices");
      out.push_back(static_cast<int>(v));
      p = e;
    }
    return out;
  }

  std::string_view text_;
  const std::string& source_;
  std::vector<Line> lines_;
  std::vector<std::string> comments_;
  FisSystem sys_;
  SourceLines lines_info_;
  int num_inputs_ = -1, num_outputs_ = -1, num_rules_ = -1;
  int num_rules_line_ = 0;
};

std::string base_name(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

}  // namespace

FisSystem parse_fis(std::string_view text, const std::string& source) {
  Parser parser(text, source);
  return parser.parse();
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FisError(path, "cannot open the file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw FisError(path, "cannot read the file");
  return ss.str();
}

FisSystem load_fis_file(const std::string& path) {
  const std::string text = read_text_file(path);
  const std::string name = base_name(path);
  if (name.size() > 5 && name.compare(name.size() - 5, 5, ".json") == 0) {
    return parse_fis_json(text, path);
  }
  return parse_fis(text, path);
}

}  // namespace rehab::fuzzy
