// Typed, strict configuration loading. Every config in the project is JSON read through JsonObject:
// each key is read with its type and allowed range, unknown keys are rejected by finish(), and
// every error names the file, the JSON path and what was allowed. No safety parameter has a hidden
// default: optional keys are only those whose absence has an obvious meaning (documented at the
// call site).
#pragma once

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace rehab::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads and parses a JSON file; a parse error names the file, line and column.
nlohmann::json load_json_file(const std::string& path);
// The whole content of a file; ConfigError naming it when it cannot be read.
// Refuses what is not a regular file (a device, a FIFO) and files above kMaxTextFileBytes.
constexpr std::uintmax_t kMaxTextFileBytes = 16u << 20;
std::string read_text_file(const std::string& path);
// "" when `folder` exists and this process can create a file in it, or when it does not exist
// yet and can be created under its nearest existing ancestor; else what stands in the way (not a
// folder, a read-only file system, no permission). Tested by creating and removing a probe file,
// which holds for root as well (whom permission bits do not stop).
std::string writable_folder_problem(const std::string& folder);
// A path written in a config file, resolved against that file's folder when relative.
std::string resolve_relative(const std::string& config_file, const std::string& path);
// Parses JSON text; `origin` names the text in errors (a file name or "<stdin>").
nlohmann::json parse_json_text(const std::string& text, const std::string& origin);

// A view of one JSON object at a known path inside a known file. Cheap to copy.
class JsonObject {
 public:
  JsonObject(const nlohmann::json& value, std::string file, std::string path = "");

  // Required values, range-checked (inclusive). Integers must be whole numbers.
  double number(const std::string& key, double min, double max);
  std::int64_t integer(const std::string& key, std::int64_t min, std::int64_t max);
  bool boolean(const std::string& key);
  std::string string(const std::string& key);
  // A string that must be one of `allowed`.
  std::string choice(const std::string& key, const std::vector<std::string>& allowed);
  JsonObject object(const std::string& key);
  std::vector<JsonObject> objects(const std::string& key, std::size_t min_count,
                                  std::size_t max_count);
  std::vector<double> numbers(const std::string& key, std::size_t min_count, std::size_t max_count,
                              double min, double max);
  std::vector<std::string> strings(const std::string& key, std::size_t min_count,
                                   std::size_t max_count);
  // The raw JSON of a key (for free-form maps such as per-service arguments).
  const nlohmann::json& raw(const std::string& key);

  bool has(const std::string& key) const;
  // Optional forms: nullopt when the key is absent; range-checked when present.
  std::optional<double> optional_number(const std::string& key, double min, double max);
  std::optional<std::int64_t> optional_integer(const std::string& key, std::int64_t min,
                                               std::int64_t max);
  std::optional<std::string> optional_string(const std::string& key);
  std::optional<bool> optional_boolean(const std::string& key);

  // Rejects every key that was not read: a misspelt key is an error, not a silent default.
  void finish() const;

  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }
  const nlohmann::json& json() const { return *value_; }
  // "file: at path.key: message" — for errors raised by callers on cross-field checks.
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

 private:
  const nlohmann::json& get(const std::string& key, const char* expected);
  std::string where(const std::string& key) const;

  const nlohmann::json* value_;
  std::string file_;
  std::string path_;
  std::set<std::string> used_;
};

}  // namespace rehab::config
