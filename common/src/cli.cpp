#include "rehab/common/cli.hpp"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "rehab/common/config.hpp"

namespace rehab::cli {

ArgParser::ArgParser(std::string program, std::string summary)
    : program_(std::move(program)), summary_(std::move(summary)) {
  flag("--help", "show this help and exit");
}

ArgParser& ArgParser::option(const std::string& name, const std::string& value_name,
                             const std::string& help, std::optional<std::string> default_value) {
  specs_[name] = Spec{value_name, help, false, false, std::move(default_value)};
  order_.push_back(name);
  return *this;
}

ArgParser& ArgParser::required(const std::string& name, const std::string& value_name,
                               const std::string& help) {
  specs_[name] = Spec{value_name, help, false, true, std::nullopt};
  order_.push_back(name);
  return *this;
}

ArgParser& ArgParser::flag(const std::string& name, const std::string& help) {
  specs_[name] = Spec{"", help, true, false, std::nullopt};
  order_.push_back(name);
  return *this;
}

ArgParser& ArgParser::positional(const std::string& name, const std::string& help, bool req) {
  positional_specs_.emplace_back(name, help);
  positional_required_.push_back(req);
  return *this;
}

std::string ArgParser::help() const {
  std::ostringstream os;
  os << "usage: " << program_;
  for (std::size_t i = 0; i < positional_specs_.size(); ++i) {
    os << (positional_required_[i] ? " " : " [") << positional_specs_[i].first
       << (positional_required_[i] ? "" : "]");
  }
  os << " [options]\n\n" << summary_ << "\n\n";
  if (!positional_specs_.empty()) {
    os << "arguments:\n";
    for (const auto& [n, h] : positional_specs_) os << "  " << n << "\n      " << h << "\n";
  }
  os << "options:\n";
  // A help text of several lines keeps its indentation on every line.
  const auto indented = [](const std::string& text) {
    std::string out;
    for (const char c : text) {
      out += c;
      if (c == '\n') out += "      ";
    }
    return out;
  };
  for (const auto& name : order_) {
    const auto& s = specs_.at(name);
    os << "  " << name << (s.is_flag ? "" : " " + s.value_name) << "\n      " << indented(s.help);
    if (s.required) os << " (required)";
    if (s.default_value) os << " (default: " << *s.default_value << ")";
    os << "\n";
  }
  return os.str();
}

bool ArgParser::parse(int argc, char** argv) {
  std::size_t next_positional = 0;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(help().c_str(), stdout);
      return false;
    }
    if (arg.rfind("--", 0) == 0) {
      std::string value;
      bool inline_value = false;
      if (const auto eq = arg.find('='); eq != std::string::npos) {
        value = arg.substr(eq + 1);
        arg = arg.substr(0, eq);
        inline_value = true;
      }
      auto it = specs_.find(arg);
      if (it == specs_.end()) {
        throw UsageError("unknown option '" + arg + "' (see '" + program_ + " --help')");
      }
      if (it->second.is_flag) {
        if (inline_value) throw UsageError("option '" + arg + "' takes no value");
        values_[arg] = "1";
        continue;
      }
      if (!inline_value) {
        // "--config --verbose" is a forgotten value, not a file named "--verbose"; a value that
        // really starts with "--" is written "--config=--odd".
        const bool next_is_option = i + 1 < argc && (std::string(argv[i + 1]).rfind("--", 0) == 0 ||
                                                     std::string(argv[i + 1]) == "-h");
        if (i + 1 >= argc || next_is_option) {
          throw UsageError("option '" + arg + "' needs a value (" + it->second.value_name + ")");
        }
        value = argv[++i];
      }
      values_[arg] = value;
      continue;
    }
    if (next_positional < positional_specs_.size()) {
      values_[positional_specs_[next_positional++].first] = arg;
    } else {
      throw UsageError("unexpected argument '" + arg + "' (see '" + program_ + " --help')");
    }
  }
  for (std::size_t i = next_positional; i < positional_specs_.size(); ++i) {
    if (positional_required_[i])
      throw UsageError("missing argument " + positional_specs_[i].first + " (see '" + program_ +
                       " --help')");
  }
  for (const auto& [name, s] : specs_) {
    if (s.required && values_.count(name) == 0)
      throw UsageError("missing required option " + name + " " + s.value_name);
    if (s.default_value && values_.count(name) == 0) values_[name] = *s.default_value;
  }
  return true;
}

bool ArgParser::has(const std::string& name) const { return values_.count(name) != 0; }

std::string ArgParser::get(const std::string& name) const {
  auto it = values_.find(name);
  return it == values_.end() ? std::string() : it->second;
}

bool ArgParser::get_flag(const std::string& name) const { return values_.count(name) != 0; }

int ArgParser::get_int(const std::string& name, int min, int max) const {
  const std::string v = get(name);
  std::size_t used = 0;
  long parsed = 0;
  try {
    parsed = std::stol(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size() || parsed < min || parsed > max) {
    throw UsageError("option " + name + ": '" + v + "' is not an integer in [" +
                     std::to_string(min) + ", " + std::to_string(max) + "]");
  }
  return static_cast<int>(parsed);
}

double ArgParser::get_double(const std::string& name, double min, double max) const {
  const std::string v = get(name);
  std::size_t used = 0;
  double parsed = 0;
  try {
    parsed = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size() || !std::isfinite(parsed) || parsed < min || parsed > max) {
    std::ostringstream os;
    os << "option " << name << ": '" << v << "' is not a number in [" << min << ", " << max << "]";
    throw UsageError(os.str());
  }
  return parsed;
}

namespace {
std::atomic<int> g_exit_status_override{0};
}  // namespace

std::string bed_id_problem(const std::string& bed) {
  if (bed.empty()) return "is empty";
  if (bed.size() > 64) return "is longer than 64 characters";
  if (bed.front() == '.' || bed.front() == '-') return "must not start with '.' or '-'";
  for (const char c : bed) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) {
      const std::string what = static_cast<unsigned char>(c) < 0x20 ? "a control character"
                                                                    : "'" + std::string(1, c) + "'";
      return "contains " + what +
             ": a bed id is 1-64 letters, digits, '_', '-' or '.' (no wildcard, path or quote)";
    }
  }
  if (bed.find("..") != std::string::npos) return "must not contain '..'";
  return "";
}

void check_bed_id(const std::string& bed, const std::string& option) {
  const auto problem = bed_id_problem(bed);
  if (!problem.empty()) throw UsageError(option + ": '" + bed + "' " + problem);
}

void set_exit_status(int status) { g_exit_status_override = status; }

int guarded_main(const std::string& program, const std::function<int()>& body) {
  try {
    const int rc = body();
    // E.g. a process that asked to be restarted (node::request_restart) says so in its status.
    const int override_status = g_exit_status_override.load();
    return override_status != 0 ? override_status : rc;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: %s\n", program.c_str(), e.what());
    return 2;
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "%s: configuration error: %s\n", program.c_str(), e.what());
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", program.c_str(), e.what());
    return 1;
  }
}

}  // namespace rehab::cli
