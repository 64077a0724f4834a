#include "rehab/mcap/recording_queue.hpp"

#include <algorithm>
#include <cstring>

namespace rehab::mcap {

const char* drop_reason_name(DropReason r) {
  switch (r) {
    case DropReason::kQueueFull:
      return "queue full";
    case DropReason::kMessageTooLarge:
      return "message too large for the queue";
    case DropReason::kDiskFull:
      return "disk full";
    case DropReason::kWriteError:
      return "write error";
  }
  return "?";
}

RecordingQueue::RecordingQueue(const std::string& path, const WriterOptions& writer_options,
                               const RecordingQueueOptions& options, EventCallback on_event)
    : options_(options), on_event_(std::move(on_event)) {
  if (options.capacity_bytes < 4096) {
    throw std::invalid_argument(path + ": queue capacity_bytes must be at least 4096");
  }
  writer_.open(path, writer_options);
  filling_.resize(options.capacity_bytes);
  draining_.resize(options.capacity_bytes);
  thread_ = std::thread([this] { run(); });
}

RecordingQueue::~RecordingQueue() { stop(); }

uint16_t RecordingQueue::add_schema(const std::string& name, const std::string& encoding,
                                    const std::string& data) {
  std::lock_guard<std::mutex> lock(writer_mutex_);
  return writer_.add_schema(name, encoding, data);
}

uint16_t RecordingQueue::add_channel(const std::string& topic, const std::string& message_encoding,
                                     uint16_t schema_id,
                                     const std::map<std::string, std::string>& metadata) {
  std::lock_guard<std::mutex> lock(writer_mutex_);
  return writer_.add_channel(topic, message_encoding, schema_id, metadata);
}

WriteStatus RecordingQueue::write_metadata(const std::string& name,
                                           const std::map<std::string, std::string>& entries) {
  std::lock_guard<std::mutex> lock(writer_mutex_);
  const uint64_t lost_before = writer_.stats().messages_lost;
  const WriteStatus st = writer_.write_metadata(name, entries);
  note_write(st, lost_before);
  return st;
}

bool RecordingQueue::try_push(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns,
                              uint64_t publish_time_ns, const uint8_t* data, size_t size) {
  const size_t need = sizeof(Entry) + ((size + 7) & ~size_t{7});
  if (need > options_.capacity_bytes) {
    dropped_too_large_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    if (stopping_ || filling_used_ + need > filling_.size()) {
      dropped_queue_full_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    const Entry e{channel_id, sequence, static_cast<uint32_t>(size), log_time_ns, publish_time_ns};
    std::memcpy(filling_.data() + filling_used_, &e, sizeof e);
    std::memcpy(filling_.data() + filling_used_ + sizeof e, data, size);
    filling_used_ += need;
    ++pushed_;
    high_water_ = std::max<uint64_t>(high_water_, filling_used_);
  }
  return true;
}

void RecordingQueue::emit(DropReason reason, uint64_t count, const std::string& detail) {
  if (count == 0) return;
  gap_pending_ += count;
  const std::string name = drop_reason_name(reason);
  if (gap_reasons_.find(name) == std::string::npos)
    gap_reasons_ += (gap_reasons_.empty() ? "" : ", ") + name;
  if (!on_event_) return;
  RecordingEvent ev;
  ev.reason = reason;
  ev.count = count;
  ev.detail = detail;
  ev.total_lost =
      dropped_queue_full_.load() + dropped_too_large_.load() + lost_disk_full_ + lost_write_error_;
  on_event_(ev);
}

// Called with writer_mutex_ held.
void RecordingQueue::note_write(WriteStatus st, uint64_t lost_before) {
  if (st == WriteStatus::kOk || st == WriteStatus::kUnknownChannel) return;
  const uint64_t lost = writer_.stats().messages_lost - lost_before;
  ++write_error_events_;
  if (st == WriteStatus::kDiskFull) {
    lost_disk_full_ += lost;
    emit(DropReason::kDiskFull, lost, writer_.last_error());
  } else {
    lost_write_error_ += lost;
    emit(DropReason::kWriteError, lost, writer_.last_error());
  }
}

void RecordingQueue::drain(std::vector<uint8_t>& buf, size_t used) {
  std::lock_guard<std::mutex> lock(writer_mutex_);
  size_t pos = 0;
  while (pos < used) {
    Entry e;
    std::memcpy(&e, buf.data() + pos, sizeof e);
    const uint64_t lost_before = writer_.stats().messages_lost;
    const WriteStatus st =
        writer_.write_message(e.channel_id, e.sequence, e.log_time_ns, e.publish_time_ns,
                              buf.data() + pos + sizeof e, e.size);
    if (st == WriteStatus::kUnknownChannel) {
      ++lost_write_error_;
      emit(DropReason::kWriteError, 1,
           "message for unknown channel id " + std::to_string(e.channel_id));
    }
    note_write(st, lost_before);
    last_log_ns_ = std::max(last_log_ns_, e.log_time_ns);
    pos += sizeof e + ((e.size + 7u) & ~size_t{7});
  }
  const uint64_t lost_before = writer_.stats().messages_lost;
  note_write(writer_.poll(std::chrono::steady_clock::now()), lost_before);
  const uint64_t qf = dropped_queue_full_.load();
  if (qf != reported_queue_full_) {
    emit(DropReason::kQueueFull, qf - reported_queue_full_, "writer could not keep up");
    reported_queue_full_ = qf;
  }
  const uint64_t tl = dropped_too_large_.load();
  if (tl != reported_too_large_) {
    emit(DropReason::kMessageTooLarge, tl - reported_too_large_,
         "message larger than queue capacity of " + std::to_string(options_.capacity_bytes));
    reported_too_large_ = tl;
  }
  // The gap, in the file where it happened (as soon as the file takes a record again).
  if (gap_pending_ > 0 &&
      writer_.write_metadata("recording_gap",
                             {{"messages_lost", std::to_string(gap_pending_)},
                              {"reasons", gap_reasons_},
                              {"before_log_time_ns", std::to_string(last_log_ns_)}}) ==
          WriteStatus::kOk) {
    gap_pending_ = 0;
    gap_reasons_.clear();
  }
}

void RecordingQueue::run() {
  while (true) {
    size_t used = 0;
    bool stopping = false;
    auto deadline = std::chrono::steady_clock::now() + options_.drain_period;
    {
      std::lock_guard<std::mutex> wlock(writer_mutex_);
      deadline = std::min(deadline, writer_.flush_deadline());
    }
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      wake_.wait_until(lock, deadline, [this] { return stopping_; });
      std::swap(filling_, draining_);
      used = filling_used_;
      filling_used_ = 0;
      stopping = stopping_;
    }
    drain(draining_, used);
    if (stopping) break;
  }
  // Anything pushed between the last swap and stopping_ was refused, so the queue is empty here.
  std::lock_guard<std::mutex> wlock(writer_mutex_);
  const uint64_t lost_before = writer_.stats().messages_lost;
  close_status_ = writer_.close();
  note_write(close_status_, lost_before);
  closed_ = true;
}

WriteStatus RecordingQueue::stop() {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  std::lock_guard<std::mutex> wlock(writer_mutex_);
  return close_status_;
}

RecordingStats RecordingQueue::stats() const {
  RecordingStats s;
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    s.pushed = pushed_;
    s.queue_high_water_bytes = high_water_;
  }
  s.dropped_queue_full = dropped_queue_full_.load();
  s.dropped_too_large = dropped_too_large_.load();
  std::lock_guard<std::mutex> wlock(writer_mutex_);
  s.lost_disk_full = lost_disk_full_;
  s.lost_write_error = lost_write_error_;
  s.write_error_events = write_error_events_;
  s.messages_durable = writer_.stats().messages_durable;
  s.bytes_written = writer_.stats().bytes_written;
  return s;
}

uint64_t RecordingQueue::last_durable_sequence() const {
  std::lock_guard<std::mutex> wlock(writer_mutex_);
  return writer_.stats().last_durable_sequence;
}

}  // namespace rehab::mcap
