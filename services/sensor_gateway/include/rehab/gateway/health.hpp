// The gateway's health verdict for its heartbeat: the counters every heartbeat carries in its
// detail (frames, gaps, rejected blocks, clipping, flat channels, the source's own counters such as
// skipped lines) and whether the stream is degraded. Pure; the node calls it once per heartbeat.
#pragma once

#include <cstdint>
#include <string>

#include "rehab/gateway/gateway.hpp"

namespace rehab::gateway {

struct GatewayHealth {
  bool degraded = false;
  std::string detail;  // reasons first when degraded, then the counters
};

class HealthMonitor {
 public:
  // A problem stays flagged for `hold_reports` reports after it was last seen, so one bad block
  // is visible to a monitor that samples the heartbeat more slowly than it is published.
  explicit HealthMonitor(int hold_reports);

  // `last_rejection`: Gateway::push's most recent non-empty answer ("" if none).
  GatewayHealth assess(const GatewayCounters& counters, const EmgSource& source,
                       const std::string& last_rejection = "");

 private:
  struct Tracked {
    std::uint64_t last = 0;
    int hold = 0;
  };
  // True while `value` grew within the last hold_ reports.
  bool grew(Tracked& t, std::uint64_t value) const;

  // parameters
  int hold_;
  // state
  Tracked rejected_, gaps_, clipped_, source_problems_;
};

}  // namespace rehab::gateway
