// The console's own audit file: every command and emergency stop a viewer sends, and what became of
// it (accepted by the coordinator, confirmed by the bridges, refused by the console and why), one
// JSON object per line, appended and flushed to disk before the viewer hears the answer. Refusals
// (an observer's command, a bed the user does not hold, a value out of range) never reach DDS, so
// this file is where they are recorded; accepted commands are also in the session's audit trail.
#pragma once

#include <cstdint>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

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
  // Appends one line and fsyncs it. False (and `error()` says why) when the write failed.
  bool append(const AuditRecord& r);
  std::string error() const;
  const std::string& file() const { return file_; }
  std::uint64_t written() const;

 private:
  std::string file_;
  int fd_ = -1;
  mutable std::mutex mutex_;
  std::string error_;
  std::uint64_t written_ = 0;
};

}  // namespace rehab::console
