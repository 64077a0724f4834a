// The console's users: a credentials file of salted PBKDF2-HMAC-SHA256 password hashes, the log-in
// sessions (random bearer tokens) and a lock-out after repeated failures. Pure: no DDS, no network.
#pragma once

#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace rehab::console {

enum class Role { kTherapist, kObserver };
const char* role_name(Role r);
std::optional<Role> role_from(const std::string& name);

struct User {
  std::string name;
  Role role = Role::kObserver;
  std::vector<std::string> beds;  // empty: every bed
  std::string salt_hex;
  int iterations = 0;
  std::string hash_hex;
  bool holds_bed(const std::string& bed) const;
};

class CredentialsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses a credentials file's text; `source` names it in errors. Throws CredentialsError naming the
// user and field that is wrong (unknown role, hash not 64 hex digits, iterations out of range, a
// duplicate name, a bed id that is not one).
std::vector<User> parse_credentials(const std::string& text, const std::string& source);
std::vector<User> load_credentials(const std::string& file);
inline constexpr int kDefaultIterations = 200000;
// Adds (or replaces) a user in `file` (created, mode 0600, when missing), with a fresh salt.
void add_user(const std::string& file, const std::string& name, Role role,
              const std::vector<std::string>& beds, const std::string& password,
              int iterations = kDefaultIterations);

std::string pbkdf2_sha256_hex(const std::string& password, const std::string& salt_hex,
                              int iterations);
bool verify_password(const User& user, const std::string& password);

// A user name: 1-64 of [A-Za-z0-9._-]. Throws CredentialsError.
void check_user_name(const std::string& name);

struct LoginSession {
  std::string token;
  std::string user;
  Role role;
  std::vector<std::string> beds;
  std::chrono::steady_clock::time_point expires;
};

class Authenticator {
 public:
  using Clock = std::chrono::steady_clock;
  explicit Authenticator(std::vector<User> users,
                         std::chrono::seconds session_lifetime = std::chrono::hours(12));

  enum class Result { kOk, kWrongCredentials, kLockedOut };
  // kLockedOut after kMaxFailures failures of one user name within kFailureWindow, until the
  // window has passed since the last failure.
  Result login(const std::string& user, const std::string& password, LoginSession& out,
               Clock::time_point now);
  std::optional<LoginSession> session(const std::string& token, Clock::time_point now) const;
  void logout(const std::string& token);
  std::size_t user_count() const { return users_.size(); }

  static constexpr int kMaxFailures = 5;
  static constexpr std::chrono::seconds kFailureWindow{60};

 private:
  std::vector<User> users_;
  std::chrono::seconds lifetime_;
  mutable std::mutex mutex_;
  std::map<std::string, LoginSession> sessions_;
  std::map<std::string, std::vector<Clock::time_point>> failures_;
};

std::string random_hex(std::size_t bytes);

}  // namespace rehab::console
