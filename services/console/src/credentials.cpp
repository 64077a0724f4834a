#include "rehab/console/credentials.hpp"

#include <fcntl.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rehab/common/cli.hpp"

namespace rehab::console {

const char* role_name(Role r) { return r == Role::kTherapist ? "therapist" : "observer"; }

std::optional<Role> role_from(const std::string& name) {
  if (name == "therapist") return Role::kTherapist;
  if (name == "observer") return Role::kObserver;
  return std::nullopt;
}

bool User::holds_bed(const std::string& bed) const {
  return beds.empty() || std::find(beds.begin(), beds.end(), bed) != beds.end();
}

void check_user_name(const std::string& name) {
  if (name.empty() || name.size() > 64)
    throw CredentialsError("user name must have 1-64 characters");
  for (const char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) {
      throw CredentialsError("user name '" + name + "': only letters, digits, '.', '_' and '-'");
    }
  }
}

namespace {

bool is_hex(const std::string& s, std::size_t n) {
  return s.size() == n && std::all_of(s.begin(), s.end(), [](char c) {
           return std::isxdigit(static_cast<unsigned char>(c)) != 0;
         });
}

std::vector<unsigned char> from_hex(const std::string& s) {
  std::vector<unsigned char> out;
  for (std::size_t i = 0; i + 1 < s.size(); i += 2)
    out.push_back(static_cast<unsigned char>(std::stoi(s.substr(i, 2), nullptr, 16)));
  return out;
}

std::string to_hex(const unsigned char* p, std::size_t n) {
  static const char* d = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < n; ++i) {
    out += d[p[i] >> 4];
    out += d[p[i] & 15];
  }
  return out;
}

nlohmann::json to_json(const User& u) {
  return {{"name", u.name},     {"role", role_name(u.role)},  {"beds", u.beds},
          {"salt", u.salt_hex}, {"iterations", u.iterations}, {"hash", u.hash_hex}};
}

}  // namespace

std::string random_hex(std::size_t bytes) {
  std::vector<unsigned char> b(bytes);
  if (RAND_bytes(b.data(), static_cast<int>(b.size())) != 1)
    throw std::runtime_error("no random bytes (RAND_bytes)");
  return to_hex(b.data(), b.size());
}

std::string pbkdf2_sha256_hex(const std::string& password, const std::string& salt_hex,
                              int iterations) {
  const auto salt = from_hex(salt_hex);
  unsigned char out[32];
  if (PKCS5_PBKDF2_HMAC(password.data(), static_cast<int>(password.size()), salt.data(),
                        static_cast<int>(salt.size()), iterations, EVP_sha256(), sizeof(out),
                        out) != 1) {
    throw std::runtime_error("PBKDF2 failed");
  }
  return to_hex(out, sizeof(out));
}

bool verify_password(const User& user, const std::string& password) {
  const auto h = pbkdf2_sha256_hex(password, user.salt_hex, user.iterations);
  return h.size() == user.hash_hex.size() &&
         CRYPTO_memcmp(h.data(), user.hash_hex.data(), h.size()) == 0;
}

std::vector<User> parse_credentials(const std::string& text, const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw CredentialsError(source + ": not JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("users") || !j["users"].is_array()) {
    throw CredentialsError(source + ": expected {\"version\": 1, \"users\": [...]}");
  }
  if (j.value("version", 0) != 1) throw CredentialsError(source + ": version must be 1");
  for (const auto& [k, v] : j.items()) {
    if (k != "version" && k != "users")
      throw CredentialsError(source + ": unknown key '" + k + "'");
  }
  std::vector<User> users;
  std::size_t i = 0;
  for (const auto& e : j["users"]) {
    const auto where = source + ": users[" + std::to_string(i++) + "]";
    if (!e.is_object()) throw CredentialsError(where + ": not an object");
    for (const auto& [k, v] : e.items()) {
      static const std::vector<std::string> known{"name", "role",       "beds",
                                                  "salt", "iterations", "hash"};
      if (std::find(known.begin(), known.end(), k) == known.end())
        throw CredentialsError(where + ": unknown key '" + k + "'");
    }
    User u;
    if (!e.contains("name") || !e["name"].is_string())
      throw CredentialsError(where + ": 'name' missing");
    u.name = e["name"].get<std::string>();
    try {
      check_user_name(u.name);
    } catch (const CredentialsError& err) {
      throw CredentialsError(where + ": " + err.what());
    }
    const auto role = role_from(e.value("role", std::string()));
    if (!role)
      throw CredentialsError(where + " (" + u.name + "): role must be 'therapist' or 'observer'");
    u.role = *role;
    if (e.contains("beds")) {
      if (!e["beds"].is_array())
        throw CredentialsError(where + " (" + u.name + "): 'beds' must be a list");
      for (const auto& b : e["beds"]) {
        if (!b.is_string())
          throw CredentialsError(where + " (" + u.name + "): a bed id must be a string");
        try {
          cli::check_bed_id(b.get<std::string>(), "beds");
        } catch (const std::exception& err) {
          throw CredentialsError(where + " (" + u.name + "): " + err.what());
        }
        u.beds.push_back(b.get<std::string>());
      }
    }
    u.salt_hex = e.value("salt", std::string());
    u.hash_hex = e.value("hash", std::string());
    if (!e.contains("iterations") || !e["iterations"].is_number_integer()) {
      throw CredentialsError(where + " (" + u.name + "): 'iterations' must be an integer");
    }
    u.iterations = e["iterations"].get<int>();
    if (u.salt_hex.size() < 16 || u.salt_hex.size() > 128 || u.salt_hex.size() % 2 != 0 ||
        !is_hex(u.salt_hex, u.salt_hex.size())) {
      throw CredentialsError(where + " (" + u.name + "): 'salt' must be 16-128 hex digits");
    }
    if (!is_hex(u.hash_hex, 64))
      throw CredentialsError(where + " (" + u.name + "): 'hash' must be 64 hex digits");
    if (u.iterations < 10000 || u.iterations > 10000000) {
      throw CredentialsError(where + " (" + u.name + "): 'iterations' must be 10000-10000000");
    }
    for (const auto& other : users) {
      if (other.name == u.name)
        throw CredentialsError(where + ": user '" + u.name + "' appears twice");
    }
    users.push_back(std::move(u));
  }
  return users;
}

std::vector<User> load_credentials(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw CredentialsError(file + ": cannot read the credentials file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_credentials(ss.str(), file);
}

void add_user(const std::string& file, const std::string& name, Role role,
              const std::vector<std::string>& beds, const std::string& password, int iterations) {
  check_user_name(name);
  if (password.size() < 8) throw CredentialsError("the password must have at least 8 characters");
  for (const auto& b : beds) cli::check_bed_id(b, "--beds");
  std::vector<User> users;
  if (::access(file.c_str(), F_OK) == 0) users = load_credentials(file);
  users.erase(
      std::remove_if(users.begin(), users.end(), [&](const User& u) { return u.name == name; }),
      users.end());
  User u;
  u.name = name;
  u.role = role;
  u.beds = beds;
  u.salt_hex = random_hex(16);
  u.iterations = iterations;
  u.hash_hex = pbkdf2_sha256_hex(password, u.salt_hex, iterations);
  users.push_back(u);
  nlohmann::json j{{"version", 1}, {"users", nlohmann::json::array()}};
  for (const auto& x : users) j["users"].push_back(to_json(x));
  const auto text = j.dump(2) + "\n";
  const auto tmp = file + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  if (fd < 0) throw CredentialsError(tmp + ": cannot write");
  const bool ok = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) &&
                  ::fsync(fd) == 0;
  ::close(fd);
  if (!ok || std::rename(tmp.c_str(), file.c_str()) != 0)
    throw CredentialsError(file + ": cannot write");
}

Authenticator::Authenticator(std::vector<User> users, std::chrono::seconds session_lifetime)
    : users_(std::move(users)), lifetime_(session_lifetime) {}

Authenticator::Result Authenticator::login(const std::string& user, const std::string& password,
                                           LoginSession& out, Clock::time_point now) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& f = failures_[user.substr(0, 64)];
    f.erase(std::remove_if(f.begin(), f.end(),
                           [&](Clock::time_point t) { return now - t > kFailureWindow; }),
            f.end());
    if (static_cast<int>(f.size()) >= kMaxFailures) return Result::kLockedOut;
  }
  const auto it =
      std::find_if(users_.begin(), users_.end(), [&](const User& u) { return u.name == user; });
  // An unknown user costs the same hash as a known one.
  const bool ok =
      it != users_.end()
          ? verify_password(*it, password)
          : (pbkdf2_sha256_hex(password, "00000000000000000000000000000000", kDefaultIterations),
             false);
  std::lock_guard<std::mutex> lock(mutex_);
  if (!ok) {
    failures_[user.substr(0, 64)].push_back(now);
    return Result::kWrongCredentials;
  }
  failures_.erase(user);
  for (auto s = sessions_.begin(); s != sessions_.end();)
    s = s->second.expires < now ? sessions_.erase(s) : std::next(s);
  LoginSession s{random_hex(32), it->name, it->role, it->beds, now + lifetime_};
  sessions_[s.token] = s;
  out = s;
  return Result::kOk;
}

std::optional<LoginSession> Authenticator::session(const std::string& token,
                                                   Clock::time_point now) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = sessions_.find(token);
  if (it == sessions_.end() || it->second.expires < now) return std::nullopt;
  return it->second;
}

void Authenticator::logout(const std::string& token) {
  std::lock_guard<std::mutex> lock(mutex_);
  sessions_.erase(token);
}

}  // namespace rehab::console
