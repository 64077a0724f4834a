// Defence in depth at the actuators: a bridge takes its commands from one writer only, the first
// that commanded it (under DDS Security only the bed's coordinator identity may write commands at
// all), until that writer is gone. A sample of any other writer is refused and reported as a
// security event, never applied, even if permissions were misconfigured. The same participant is
// the only one whose emergency-stop reset and calibration ceiling the bridge accepts.
#pragma once

#include <fastdds/rtps/common/Guid.h>

#include <algorithm>
#include <cstdint>
#include <optional>
#include <set>

namespace rehab::dds {

class WriterBinding {
 public:
  using Guid = eprosima::fastrtps::rtps::GUID_t;
  using Prefix = eprosima::fastrtps::rtps::GuidPrefix_t;
  enum class Verdict {
    kBound,     // no writer was bound: this one is now
    kAccepted,  // the bound writer
    kForeign,   // another writer while one is bound: refuse
  };

  Verdict check(const Guid& writer) {
    if (!bound_) {
      bound_ = writer;
      return Verdict::kBound;
    }
    if (*bound_ == writer) return Verdict::kAccepted;
    ++foreign_;
    return Verdict::kForeign;
  }
  // The bound writer is gone (liveliness lost, unmatched): the next writer may bind. True when
  // `writer` was the bound one.
  bool release(const Guid& writer) {
    if (!bound_ || !(*bound_ == writer)) return false;
    bound_.reset();
    return true;
  }
  bool bound() const { return bound_.has_value(); }
  const std::optional<Guid>& writer() const { return bound_; }
  // A sample of another stream (emergency-stop reset, calibration) from the bound writer's
  // participant.
  bool from_bound_participant(const Guid& writer) const {
    return bound_ && bound_->guidPrefix == writer.guidPrefix;
  }
  // Each foreign writer is reported once; foreign_samples() counts every refused sample.
  bool first_offence(const Guid& writer) { return offenders_.insert(writer).second; }
  void count_foreign() { ++foreign_; }
  std::uint32_t foreign_samples() const { return foreign_; }

 private:
  std::optional<Guid> bound_;
  std::set<Guid> offenders_;
  std::uint32_t foreign_ = 0;
};

// An emergency stop is engaged by any writer. It is reset only by the participant the bridge's
// command binding names, and only by a reset stamped after the latest stop it has seen (a delayed
// or replayed reset never releases a newer stop).
class EstopGate {
 public:
  enum class Verdict {
    kEngage,   // apply the stop
    kReset,    // apply the reset
    kForeign,  // a reset from any other participant: refuse, a security event
    kStale,    // a reset older than the latest stop: the stop stays
  };
  Verdict check(bool engaged, std::int64_t source_timestamp_ns, const WriterBinding::Guid& writer,
                const WriterBinding& binding) {
    if (engaged) {
      last_engaged_ns_ = std::max(last_engaged_ns_, source_timestamp_ns);
      return Verdict::kEngage;
    }
    if (!binding.from_bound_participant(writer)) return Verdict::kForeign;
    if (source_timestamp_ns <= last_engaged_ns_) return Verdict::kStale;
    return Verdict::kReset;
  }

 private:
  std::int64_t last_engaged_ns_ = 0;
};

}  // namespace rehab::dds
