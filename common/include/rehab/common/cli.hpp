// Command-line parsing shared by every executable: declared options, --help, and a clear error for
// an unknown flag or a missing value. No third-party parser: a dozen lines of rules we can test.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace rehab::cli {

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ArgParser {
 public:
  ArgParser(std::string program, std::string summary);

  // An option taking one value ("--bed ID"); `default_value` empty + required=false → absent.
  ArgParser& option(const std::string& name, const std::string& value_name, const std::string& help,
                    std::optional<std::string> default_value = std::nullopt);
  ArgParser& required(const std::string& name, const std::string& value_name,
                      const std::string& help);
  ArgParser& flag(const std::string& name, const std::string& help);
  // Positional arguments, in order.
  ArgParser& positional(const std::string& name, const std::string& help, bool required = true);

  // Returns false when --help was printed (exit 0). Throws UsageError on bad arguments. An option's
  // value is the next argument unless that one starts with "--" (then the value is missing); a
  // value starting with "--" is given as --name=value.
  bool parse(int argc, char** argv);

  bool has(const std::string& name) const;
  std::string get(const std::string& name) const;
  bool get_flag(const std::string& name) const;
  int get_int(const std::string& name, int min, int max) const;
  double get_double(const std::string& name, double min, double max) const;
  const std::vector<std::string>& rest() const { return rest_; }
  std::string help() const;

 private:
  struct Spec {
    std::string value_name;
    std::string help;
    bool is_flag = false;
    bool required = false;
    std::optional<std::string> default_value;
  };
  std::string program_;
  std::string summary_;
  std::vector<std::string> order_;
  std::map<std::string, Spec> specs_;
  std::vector<std::pair<std::string, std::string>> positional_specs_;
  std::vector<bool> positional_required_;
  std::map<std::string, std::string> values_;
  std::vector<std::string> rest_;
};

// A bed id names a DDS partition ("bed:<id>"), a security identity ("<service>.<id>") and files
// (recordings, checkpoints): 1-64 letters, digits, '_', '-' or '.', not starting with '.' or '-'.
// So no wildcard (a writer in partition "bed:*" would reach every bed), no path ("../x"), no quote
// or space. Returns "" or what is wrong with it.
std::string bed_id_problem(const std::string& bed);
// UsageError "<option>: '<bed>' <problem>" when bed_id_problem() finds one.
void check_bed_id(const std::string& bed, const std::string& option = "--bed");

// The status guarded_main returns instead of the body's own once the body has returned normally
// (0: none); e.g. node::request_restart.
void set_exit_status(int status);

// Runs `body`, turning exceptions into a message on stderr and an exit code:
// UsageError → 2, rehab::config::ConfigError → 3, anything else → 1.
int guarded_main(const std::string& program, const std::function<int()>& body);

}  // namespace rehab::cli
