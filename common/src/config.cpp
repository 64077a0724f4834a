#include "rehab/common/config.hpp"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

namespace rehab::config {
namespace {

std::string describe(const nlohmann::json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "a boolean";
  if (v.is_number()) return "the number " + v.dump();
  if (v.is_string()) return "the string " + v.dump();
  if (v.is_array()) return "an array";
  return "an object";
}

std::string range_text(double min, double max) {
  std::ostringstream os;
  os.precision(10);
  os << "[" << min << ", " << max << "]";
  return os.str();
}

}  // namespace

nlohmann::json parse_json_text(const std::string& text, const std::string& origin) {
  // Where the parser is (the keys down to the current value), and the keys of every object being
  // read, so that a duplicate key or a number out of range is named where it is.
  std::vector<std::set<std::string>> keys;  // per open object
  std::vector<std::string> path;       // names of the open containers ("[]": an array's element)
  std::vector<bool> pushed, in_array;  // per open container: added to path; is an array
  std::string last_key;
  const auto where = [&](const std::string& key) {
    std::string w;
    for (const auto& k : path) w += (w.empty() || k == "[]" ? "" : ".") + k;
    if (!key.empty()) w += (w.empty() ? "" : ".") + key;
    return w.empty() ? std::string("the top level") : w;
  };
  const nlohmann::json::parser_callback_t track = [&](int, nlohmann::json::parse_event_t event,
                                                      nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    switch (event) {
      case E::object_start:
      case E::array_start: {
        std::string name = last_key;
        if (name.empty() && !in_array.empty() && in_array.back()) name = "[]";
        pushed.push_back(!name.empty());
        if (!name.empty()) path.push_back(name);
        in_array.push_back(event == E::array_start);
        if (event == E::object_start) keys.emplace_back();
        last_key.clear();
        break;
      }
      case E::object_end:
      case E::array_end:
        if (!pushed.empty()) {
          if (pushed.back()) path.pop_back();
          pushed.pop_back();
          in_array.pop_back();
        }
        if (event == E::object_end && !keys.empty()) keys.pop_back();
        last_key.clear();
        break;
      case E::key: {
        const auto k = parsed.get<std::string>();
        if (!keys.empty() && !keys.back().insert(k).second) {
          throw ConfigError(
              origin + ": at " + where(k) + ": duplicate key '" + k +
              "' (each key once per object: a second one would silently replace the first)");
        }
        last_key = k;
        break;
      }
      case E::value:
        last_key.clear();
        break;
    }
    return true;
  };
  try {
    return nlohmann::json::parse(text, track);
  } catch (const nlohmann::json::parse_error& e) {
    // Translate the byte offset into a line and column a person can find.
    std::size_t line = 1, col = 1;
    const std::size_t end = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string what = e.what();
    const auto pos = what.find("syntax error");
    throw ConfigError(origin + ":" + std::to_string(line) + ":" + std::to_string(col) +
                      ": malformed JSON: " + (pos == std::string::npos ? what : what.substr(pos)));
  } catch (const nlohmann::json::exception& e) {
    // E.g. a number beyond a double (1e309): named by the key it is the value of.
    throw ConfigError(origin + ": at " + where(last_key) + ": " + e.what());
  }
}

std::string read_text_file(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (ec || !fs::exists(status))
    throw ConfigError(path + ": cannot open file (missing or unreadable)");
  // A device or a FIFO would be read without end; a configuration is a small regular file.
  if (!fs::is_regular_file(status)) throw ConfigError(path + ": not a regular file");
  const auto size = fs::file_size(path, ec);
  if (!ec && size > kMaxTextFileBytes) {
    throw ConfigError(path + ": " + std::to_string(size) +
                      " bytes, larger than a configuration may be (" +
                      std::to_string(kMaxTextFileBytes) + ")");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open file (missing or unreadable)");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string writable_folder_problem(const std::string& folder) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path existing = fs::absolute(folder, ec);
  if (ec) return folder + ": " + ec.message();
  const std::string wanted = existing.string();
  while (!fs::exists(existing, ec) && existing.has_parent_path() &&
         existing != existing.parent_path()) {
    existing = existing.parent_path();
  }
  if (!fs::is_directory(existing, ec)) {
    return existing == fs::path(wanted) ? wanted + " is not a folder"
                                        : wanted + ": " + existing.string() + " is not a folder";
  }
  std::string probe = (existing / ".rehab-write-probe-XXXXXX").string();
  const int fd = ::mkstemp(probe.data());
  if (fd < 0) {
    const std::string why = std::strerror(errno);
    return existing.string() == wanted
               ? "cannot write in " + wanted + ": " + why
               : "cannot create " + wanted + " in " + existing.string() + ": " + why;
  }
  ::close(fd);
  ::unlink(probe.c_str());
  return "";
}

std::string resolve_relative(const std::string& config_file, const std::string& path) {
  namespace fs = std::filesystem;
  if (fs::path(path).is_absolute()) return path;
  return (fs::absolute(fs::path(config_file)).parent_path() / path).lexically_normal().string();
}

nlohmann::json load_json_file(const std::string& path) {
  return parse_json_text(read_text_file(path), path);
}

JsonObject::JsonObject(const nlohmann::json& value, std::string file, std::string path)
    : value_(&value), file_(std::move(file)), path_(std::move(path)) {
  if (!value.is_object()) {
    throw ConfigError(file_ + ": at " + (path_.empty() ? std::string("the top level") : path_) +
                      ": expected an object, found " + describe(value));
  }
}

std::string JsonObject::where(const std::string& key) const {
  return file_ + ": at " + (path_.empty() ? key : path_ + "." + key);
}

void JsonObject::fail(const std::string& key, const std::string& message) const {
  throw ConfigError(where(key) + ": " + message);
}

bool JsonObject::has(const std::string& key) const { return value_->contains(key); }

const nlohmann::json& JsonObject::get(const std::string& key, const char* expected) {
  used_.insert(key);
  auto it = value_->find(key);
  if (it == value_->end())
    fail(key, std::string("missing required key (expected ") + expected + ")");
  return *it;
}

double JsonObject::number(const std::string& key, double min, double max) {
  const auto& v = get(key, ("a number in " + range_text(min, max)).c_str());
  if (!v.is_number())
    fail(key, "expected a number in " + range_text(min, max) + ", found " + describe(v));
  const double d = v.get<double>();
  if (!std::isfinite(d) || d < min || d > max) {
    fail(key, "value " + v.dump() + " is out of range; allowed " + range_text(min, max));
  }
  return d;
}

std::int64_t JsonObject::integer(const std::string& key, std::int64_t min, std::int64_t max) {
  const auto& v = get(key, "an integer");
  const std::string allowed =
      "allowed integers in " + range_text(static_cast<double>(min), static_cast<double>(max));
  // Checked as integers, not through double: beyond 2^53 a double cannot tell neighbouring
  // values apart, so a bound such as 2^53 would let 2^53 + 1 through.
  const auto checked = [&](std::int64_t i) {
    if (i < min || i > max) fail(key, "value " + v.dump() + " is out of range; " + allowed);
    return i;
  };
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      fail(key, "value " + v.dump() + " is out of range; " + allowed);
    }
    return checked(static_cast<std::int64_t>(u));
  }
  if (v.is_number_integer()) return checked(v.get<std::int64_t>());
  if (v.is_number_float() && std::floor(v.get<double>()) == v.get<double>() &&
      std::fabs(v.get<double>()) < 9e15) {
    // 3.0 is accepted as 3: JSON writers disagree on how to print whole numbers.
    return checked(static_cast<std::int64_t>(v.get<double>()));
  }
  fail(key, "expected an integer, found " + describe(v) + "; " + allowed);
}

bool JsonObject::boolean(const std::string& key) {
  const auto& v = get(key, "true or false");
  if (!v.is_boolean()) fail(key, "expected true or false, found " + describe(v));
  return v.get<bool>();
}

std::string JsonObject::string(const std::string& key) {
  const auto& v = get(key, "a string");
  if (!v.is_string()) fail(key, "expected a string, found " + describe(v));
  return v.get<std::string>();
}

std::string JsonObject::choice(const std::string& key, const std::vector<std::string>& allowed) {
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + ("\"" + a + "\"");
  const auto& v = get(key, ("one of " + list).c_str());
  if (!v.is_string()) fail(key, "expected one of " + list + ", found " + describe(v));
  const auto s = v.get<std::string>();
  for (const auto& a : allowed) {
    if (a == s) return s;
  }
  fail(key, "value \"" + s + "\" is not allowed; allowed: " + list);
}

JsonObject JsonObject::object(const std::string& key) {
  const auto& v = get(key, "an object");
  if (!v.is_object()) fail(key, "expected an object, found " + describe(v));
  return JsonObject(v, file_, path_.empty() ? key : path_ + "." + key);
}

std::vector<JsonObject> JsonObject::objects(const std::string& key, std::size_t min_count,
                                            std::size_t max_count) {
  const auto& v = get(key, "an array of objects");
  if (!v.is_array()) fail(key, "expected an array of objects, found " + describe(v));
  if (v.size() < min_count || v.size() > max_count) {
    fail(key, "has " + std::to_string(v.size()) + " entries; allowed " + std::to_string(min_count) +
                  " to " + std::to_string(max_count));
  }
  std::vector<JsonObject> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string p = (path_.empty() ? key : path_ + "." + key) + "[" + std::to_string(i) + "]";
    out.emplace_back(v[i], file_, p);
  }
  return out;
}

std::vector<double> JsonObject::numbers(const std::string& key, std::size_t min_count,
                                        std::size_t max_count, double min, double max) {
  const auto& v = get(key, "an array of numbers");
  if (!v.is_array()) fail(key, "expected an array of numbers, found " + describe(v));
  if (v.size() < min_count || v.size() > max_count) {
    fail(key, "has " + std::to_string(v.size()) + " entries; allowed " + std::to_string(min_count) +
                  " to " + std::to_string(max_count));
  }
  std::vector<double> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string k = key + "[" + std::to_string(i) + "]";
    if (!v[i].is_number()) fail(k, "expected a number, found " + describe(v[i]));
    const double d = v[i].get<double>();
    if (!std::isfinite(d) || d < min || d > max) {
      fail(k, "value " + v[i].dump() + " is out of range; allowed " + range_text(min, max));
    }
    out.push_back(d);
  }
  return out;
}

std::vector<std::string> JsonObject::strings(const std::string& key, std::size_t min_count,
                                             std::size_t max_count) {
  const auto& v = get(key, "an array of strings");
  if (!v.is_array()) fail(key, "expected an array of strings, found " + describe(v));
  if (v.size() < min_count || v.size() > max_count) {
    fail(key, "has " + std::to_string(v.size()) + " entries; allowed " + std::to_string(min_count) +
                  " to " + std::to_string(max_count));
  }
  std::vector<std::string> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_string())
      fail(key + "[" + std::to_string(i) + "]", "expected a string, found " + describe(v[i]));
    out.push_back(v[i].get<std::string>());
  }
  return out;
}

const nlohmann::json& JsonObject::raw(const std::string& key) { return get(key, "a value"); }

std::optional<double> JsonObject::optional_number(const std::string& key, double min, double max) {
  if (!has(key)) {
    used_.insert(key);
    return std::nullopt;
  }
  return number(key, min, max);
}

std::optional<std::int64_t> JsonObject::optional_integer(const std::string& key, std::int64_t min,
                                                         std::int64_t max) {
  if (!has(key)) {
    used_.insert(key);
    return std::nullopt;
  }
  return integer(key, min, max);
}

std::optional<std::string> JsonObject::optional_string(const std::string& key) {
  if (!has(key)) {
    used_.insert(key);
    return std::nullopt;
  }
  return string(key);
}

std::optional<bool> JsonObject::optional_boolean(const std::string& key) {
  if (!has(key)) {
    used_.insert(key);
    return std::nullopt;
  }
  return boolean(key);
}

void JsonObject::finish() const {
  std::vector<std::string> known(used_.begin(), used_.end());
  for (auto it = value_->begin(); it != value_->end(); ++it) {
    if (used_.count(it.key()) == 0) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw ConfigError(where(it.key()) +
                        ": unknown key; allowed keys here: " + (list.empty() ? "(none)" : list));
    }
  }
}

}  // namespace rehab::config
