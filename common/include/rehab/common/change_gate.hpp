// When a status or a device link needs writing: when what it says changed, when the caller forces
// it, or when `refresh` has passed since the last write (so the readers' deadline keeps being
// met). A bridge that updates every 10 ms no longer repeats an unchanged sample every tick: each
// sample costs every reader a delivery, and on a small host with several beds those repeats were
// most of the status traffic.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

#include "rehab/common/time.hpp"

namespace rehab::dds {

// True when two samples say the same thing: equal in every field but the ones a Writer fills
// itself (bed, sequence number, source timestamp). `a` is taken by value and overwritten there.
template <class T>
bool same_payload(T a, const T& b) {
  a.bed_id(b.bed_id());
  a.sequence_number(b.sequence_number());
  a.source_timestamp_ns(b.source_timestamp_ns());
  return a == b;
}

template <class T>
class ChangeGate {
 public:
  explicit ChangeGate(SteadyClock::duration refresh) : refresh_(refresh) {}

  // True when `sample` is to be written now; it is then remembered as the last one written.
  bool should_write(const T& sample, SteadyClock::time_point now, bool force = false) {
    const bool due =
        !last_ || force || now - last_time_ >= refresh_ || !same_payload(sample, *last_);
    if (due) {
      last_ = sample;
      last_time_ = now;
      ++written_;
    } else {
      ++skipped_;
    }
    return due;
  }
  std::uint64_t written() const { return written_; }
  std::uint64_t skipped() const { return skipped_; }
  SteadyClock::duration refresh() const { return refresh_; }

 private:
  SteadyClock::duration refresh_;
  std::optional<T> last_;
  SteadyClock::time_point last_time_{};
  std::uint64_t written_ = 0, skipped_ = 0;
};

}  // namespace rehab::dds
