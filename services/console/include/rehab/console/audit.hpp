// The console's own audit file: every command and emergency stop a viewer sends, and what became of
// it (accepted by the coordinator, confirmed by the bridges, refused by the console and why), one
// JSON object per line. Each line is written to the file at once (into the kernel: a crash of the
// console loses nothing) and made durable by a thread of its own that fsyncs after every write: the
// caller — a viewer's connection, a DDS listener, an emergency stop — never waits for the disk (an
// fsync behind a recorder's writes took tens of milliseconds, during which the connection of the
// viewer who pressed E-STOP sent nothing). A power loss loses at most the lines of the last fsync's
// duration. Refusals
// (an observer's command, a bed the user does not hold, a value out of range) never reach DDS, so
// this file is where they are recorded; accepted commands are also in the session's audit trail.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

namespace rehab::console {

struct AuditRecord {
  std::int64_t wall_ns = 0;  // CLOCK_REALTIME
  std::string event;         // "request" or "answer"
  std::string user;
  std::string role;     // "therapist" or "observer"
  std::string remote;   // the viewer's address
  std::int64_t id = 0;  // the viewer's id of the command
  std::string bed;
  std::string command;  // as the viewer named it ("estop" for the emergency stop)
  std::optional<double> value;
  std::string detail;            // the mode or activation of a command that has one
  std::optional<bool> accepted;  // answers only
  std::string by;                // answers: "console", "coordinator" or "bridges"
  std::string text;              // answers: the words of the answer
};

nlohmann::json to_json(const AuditRecord& r);

class AuditLog {
 public:
  // Opens `file` for appending (created 0600 when missing); throws std::runtime_error naming the
  // file and the reason when it cannot.
  explicit AuditLog(const std::string& file);
  ~AuditLog();
  AuditLog(const AuditLog&) = delete;
  AuditLog& operator=(const AuditLog&) = delete;
  // Appends one line (the fsync follows on the syncing thread). False (and `error()` says why) when
  // the write failed, or when an fsync since the last append failed.
  bool append(const AuditRecord& r);
  // Returns once every line appended before the call is on disk (or an fsync failed: false).
  bool sync();
  std::string error() const;
  const std::string& file() const { return file_; }
  std::uint64_t written() const;
  std::uint64_t synced() const;  // lines known to be on disk

 private:
  void sync_loop();

  std::string file_;
  int fd_ = -1;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::string error_;
  bool sync_failed_ = false;         // since the last append said so
  std::uint64_t sync_failures_ = 0;  // every failed fsync
  bool stopping_ = false;
  std::uint64_t written_ = 0;
  std::uint64_t synced_ = 0;
  std::thread syncer_;
};

}  // namespace rehab::console
