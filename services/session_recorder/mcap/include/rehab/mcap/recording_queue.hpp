// A writer thread behind a bounded queue, for recording from DDS callbacks.
//
// try_push() copies the message into a preallocated buffer under a short lock and never waits for
// the disk; when the buffer is full the message is dropped and counted. The writer thread swaps the
// buffer out, writes it, and flushes the open chunk on time. Every loss (queue full, message too
// large, disk full, write error) is counted in RecordingStats and reported through the event
// callback from the writer thread. stop() writes everything queued, then closes the file.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rehab/mcap/writer.hpp"

namespace rehab::mcap {

struct RecordingQueueOptions {
  // Bytes of queued messages (each plus a 32-byte header) the queue holds; two such buffers are
  // allocated up front, one filling while the other is written.
  size_t capacity_bytes = 32 * 1024 * 1024;
  // How often the writer thread wakes to drain the queue (also bounded by the flush deadline).
  std::chrono::milliseconds drain_period{20};
};

enum class DropReason { kQueueFull, kMessageTooLarge, kDiskFull, kWriteError };
const char* drop_reason_name(DropReason r);

struct RecordingEvent {
  DropReason reason = DropReason::kQueueFull;
  uint64_t count = 0;       // messages lost in this event
  uint64_t total_lost = 0;  // all messages lost so far, any reason
  std::string detail;       // e.g. the system error
};

struct RecordingStats {
  uint64_t pushed = 0;  // accepted by try_push
  uint64_t dropped_queue_full = 0;
  uint64_t dropped_too_large = 0;
  uint64_t lost_disk_full = 0;
  uint64_t lost_write_error = 0;
  uint64_t write_error_events = 0;
  uint64_t messages_durable = 0;  // handed to the OS
  uint64_t bytes_written = 0;
  uint64_t queue_high_water_bytes = 0;
  uint64_t total_lost() const {
    return dropped_queue_full + dropped_too_large + lost_disk_full + lost_write_error;
  }
};

class RecordingQueue {
 public:
  using EventCallback = std::function<void(const RecordingEvent&)>;

  // Opens the file (throws like Writer::open) and starts the writer thread.
  RecordingQueue(const std::string& path, const WriterOptions& writer_options,
                 const RecordingQueueOptions& options, EventCallback on_event = {});
  ~RecordingQueue();  // stop()s if still running
  RecordingQueue(const RecordingQueue&) = delete;
  RecordingQueue& operator=(const RecordingQueue&) = delete;

  // Definitions are written by the writer under its lock; safe from any thread.
  uint16_t add_schema(const std::string& name, const std::string& encoding,
                      const std::string& data);
  uint16_t add_channel(const std::string& topic, const std::string& message_encoding,
                       uint16_t schema_id, const std::map<std::string, std::string>& metadata = {});
  WriteStatus write_metadata(const std::string& name,
                             const std::map<std::string, std::string>& entries);

  // Never blocks on I/O; false when the message was dropped (and counted).
  bool try_push(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns,
                uint64_t publish_time_ns, const uint8_t* data, size_t size);

  // Writes everything queued, writes the summary and closes the file. Returns the close status.
  WriteStatus stop();
  RecordingStats stats() const;
  // Sequence field of the newest message known to be on disk (handed to the OS).
  uint64_t last_durable_sequence() const;

 private:
  struct Entry {
    uint16_t channel_id;
    uint32_t sequence;
    uint32_t size;
    uint64_t log_time_ns;
    uint64_t publish_time_ns;
  };
  static_assert(sizeof(Entry) == 32, "entry header keeps payloads 8-byte aligned");

  void run();
  void drain(std::vector<uint8_t>& buf, size_t used);
  void note_write(WriteStatus st, uint64_t lost_before);
  void emit(DropReason reason, uint64_t count, const std::string& detail);

  // parameters
  RecordingQueueOptions options_;
  EventCallback on_event_;
  // queue (guarded by queue_mutex_)
  mutable std::mutex queue_mutex_;
  std::condition_variable wake_;
  std::vector<uint8_t> filling_;
  std::vector<uint8_t> draining_;
  size_t filling_used_ = 0;
  bool stopping_ = false;
  uint64_t pushed_ = 0;
  uint64_t high_water_ = 0;
  std::atomic<uint64_t> dropped_queue_full_{0};
  std::atomic<uint64_t> dropped_too_large_{0};
  // writer (guarded by writer_mutex_)
  mutable std::mutex writer_mutex_;
  Writer writer_;
  uint64_t reported_queue_full_ = 0;
  uint64_t reported_too_large_ = 0;
  // Messages lost since the last gap record, and why: written as a "recording_gap" metadata
  // record at the end of the drain that noticed them, retried until the file takes it.
  uint64_t gap_pending_ = 0;
  std::string gap_reasons_;
  uint64_t last_log_ns_ = 0;  // of the newest message drained
  uint64_t lost_disk_full_ = 0;
  uint64_t lost_write_error_ = 0;
  uint64_t write_error_events_ = 0;
  WriteStatus close_status_ = WriteStatus::kOk;
  bool closed_ = false;
  std::thread thread_;
};

}  // namespace rehab::mcap
