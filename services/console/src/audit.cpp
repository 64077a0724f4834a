#include "rehab/console/audit.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace rehab::console {

nlohmann::json to_json(const AuditRecord& r) {
  nlohmann::json j{{"wall_ns", r.wall_ns}, {"event", r.event},    {"user", r.user},
                   {"role", r.role},       {"remote", r.remote},  {"id", r.id},
                   {"bed", r.bed},         {"command", r.command}};
  if (r.value) j["value"] = *r.value;
  if (!r.detail.empty()) j["detail"] = r.detail;
  if (r.accepted) j["accepted"] = *r.accepted;
  if (!r.by.empty()) j["by"] = r.by;
  if (!r.text.empty()) j["text"] = r.text;
  return j;
}

AuditLog::AuditLog(const std::string& file) : file_(file) {
  fd_ = ::open(file.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0600);
  if (fd_ < 0) throw std::runtime_error("audit file " + file + ": " + std::strerror(errno));
}

AuditLog::~AuditLog() {
  if (fd_ >= 0) ::close(fd_);
}

bool AuditLog::append(const AuditRecord& r) {
  // Names and texts come from viewers: invalid UTF-8 is replaced, never a throw.
  const std::string line =
      to_json(r).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::lock_guard<std::mutex> lock(mutex_);
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error_ = file_ + ": write: " + std::strerror(n < 0 ? errno : EIO);
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd_) != 0) {
    error_ = file_ + ": fsync: " + std::strerror(errno);
    return false;
  }
  ++written_;
  return true;
}

std::string AuditLog::error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return error_;
}

std::uint64_t AuditLog::written() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return written_;
}

}  // namespace rehab::console
