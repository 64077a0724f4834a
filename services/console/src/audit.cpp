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
  syncer_ = std::thread([this] { sync_loop(); });
}

AuditLog::~AuditLog() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  syncer_.join();  // its last round fsyncs every line appended before
  ::close(fd_);
}

void AuditLog::sync_loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    cv_.wait(lock, [&] { return stopping_ || synced_ < written_; });
    if (synced_ == written_ && stopping_) return;
    const auto upto = written_;
    lock.unlock();
    // Outside the lock: appends go on while the disk works; one fsync covers all lines before it.
    const int rc = ::fsync(fd_);
    const int err = errno;
    lock.lock();
    if (rc != 0) {
      error_ = file_ + ": fsync: " + std::strerror(err);
      sync_failed_ = true;
      ++sync_failures_;
      if (stopping_) return;
    } else {
      synced_ = upto;
    }
    cv_.notify_all();
    if (rc != 0)
      cv_.wait_for(lock, std::chrono::milliseconds(200));  // not a busy loop on a failing disk
  }
}

bool AuditLog::sync() {
  std::unique_lock<std::mutex> lock(mutex_);
  const auto want = written_;
  const auto failures_before = sync_failures_;
  // Until the lines are on disk, or the next fsync fails (a failing disk is retried every 200 ms).
  cv_.wait(lock, [&] { return synced_ >= want || sync_failures_ != failures_before || stopping_; });
  return synced_ >= want;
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
  ++written_;
  cv_.notify_all();
  if (sync_failed_) {
    sync_failed_ = false;  // said once per failure
    return false;
  }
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

std::uint64_t AuditLog::synced() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return synced_;
}

}  // namespace rehab::console
