#include "rehab/console/outbox.hpp"

namespace rehab::console {

bool Outbox::push(OutMessage m) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return false;
  const std::size_t size = m.data ? m.data->size() : 0;
  if (m.critical) {
    if (critical_count_ >= limits_.critical_messages) {
      closed_ = true;
      queue_.clear();
      return false;
    }
    ++critical_count_;
    queue_.push_back(std::move(m));
    return true;
  }
  // Make room by dropping the oldest display messages (a message larger than the whole budget
  // is dropped itself).
  if (size > limits_.display_bytes) {
    ++dropped_since_;
    ++dropped_total_;
    return true;
  }
  while (display_count_ > 0 && (display_count_ + 1 > limits_.display_messages ||
                                display_bytes_ + size > limits_.display_bytes)) {
    for (auto it = queue_.begin(); it != queue_.end(); ++it) {
      if (it->critical) continue;
      display_bytes_ -= it->data ? it->data->size() : 0;
      --display_count_;
      queue_.erase(it);
      ++dropped_since_;
      ++dropped_total_;
      break;
    }
  }
  ++display_count_;
  display_bytes_ += size;
  queue_.push_back(std::move(m));
  return true;
}

bool Outbox::pop(OutMessage& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (queue_.empty()) return false;
  out = std::move(queue_.front());
  queue_.pop_front();
  if (out.critical) {
    --critical_count_;
  } else {
    --display_count_;
    display_bytes_ -= out.data ? out.data->size() : 0;
  }
  return true;
}

void Outbox::close() {
  std::lock_guard<std::mutex> lock(mutex_);
  closed_ = true;
  queue_.clear();
  display_count_ = display_bytes_ = critical_count_ = 0;
}

bool Outbox::closed() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return closed_;
}

std::uint64_t Outbox::take_dropped() {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto n = dropped_since_;
  dropped_since_ = 0;
  return n;
}

std::uint64_t Outbox::dropped_total() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return dropped_total_;
}

std::size_t Outbox::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size();
}

std::size_t Outbox::display_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return display_bytes_;
}

}  // namespace rehab::console
