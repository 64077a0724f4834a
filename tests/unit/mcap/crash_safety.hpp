// A recorder process killed with SIGKILL mid-session, shared by the crash test and the fixture
// the independent reader checks.
#pragma once

#include <cstdint>
#include <string>

namespace rehab::mcap::test {

struct CrashRun {
  uint64_t kill_time_ns = 0;           // CLOCK_REALTIME just before kill(SIGKILL)
  int64_t last_reported_durable = -1;  // newest sequence the child said was on disk
  uint64_t reports = 0;
};

// Forks a child that records rehab/test/sample at about 2 kHz through a RecordingQueue
// (log_time = CLOCK_REALTIME, flush interval 250 ms) and kills it after run_ms.
CrashRun run_and_kill_recorder(const std::string& path, int run_ms);

uint64_t realtime_ns();

}  // namespace rehab::mcap::test
