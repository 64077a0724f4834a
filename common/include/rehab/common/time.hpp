#pragma once

#include <chrono>
#include <cstdint>

namespace rehab {

// Source timestamps: CLOCK_REALTIME in ns, comparable across hosts with synchronised clocks.
inline std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Loop timing: a monotonic clock.
using SteadyClock = std::chrono::steady_clock;

}  // namespace rehab
