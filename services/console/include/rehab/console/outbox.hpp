// One viewer's outgoing messages: a bounded queue that drops the oldest display data when full and
// never drops what must arrive (answers, events, safety events, emergency stops); it says how many
// it dropped. Producers (DDS threads) only enqueue, under a short lock; the viewer's own sender
// takes from it. A viewer whose must-arrive messages overflow is stalled: the queue closes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>

namespace rehab::console {

struct OutMessage {
  std::shared_ptr<const std::string> data;
  bool binary = false;
  bool critical = false;         // never dropped
  std::int64_t received_ns = 0;  // steady clock: when the DDS sample it carries arrived (0: none)
};

struct OutboxLimits {
  std::size_t display_messages = 512;
  std::size_t display_bytes = 4u << 20;
  std::size_t critical_messages = 4096;
};

class Outbox {
 public:
  explicit Outbox(OutboxLimits limits = {}) : limits_(limits) {}
  // False when the queue is (or now becomes) closed: a must-arrive message found it full.
  bool push(OutMessage m);
  // The next message, oldest first; false when empty.
  bool pop(OutMessage& out);
  void close();
  bool closed() const;
  // Display messages dropped since the previous call.
  std::uint64_t take_dropped();
  std::uint64_t dropped_total() const;
  std::size_t size() const;
  std::size_t display_bytes() const;

 private:
  OutboxLimits limits_;
  mutable std::mutex mutex_;
  std::deque<OutMessage> queue_;
  std::size_t display_count_ = 0;
  std::size_t display_bytes_ = 0;
  std::size_t critical_count_ = 0;
  std::uint64_t dropped_since_ = 0;
  std::uint64_t dropped_total_ = 0;
  bool closed_ = false;
};

}  // namespace rehab::console
