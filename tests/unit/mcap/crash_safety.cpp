#include "crash_safety.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <stdexcept>
#include <thread>

#include "rehab/mcap/recording_queue.hpp"
#include "test_messages.hpp"

namespace rehab::mcap::test {

uint64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

namespace {

[[noreturn]] void child(const std::string& path, int report_fd) {
  WriterOptions wo;
  wo.compression = Compression::kZstd;
  wo.flush_interval = std::chrono::milliseconds(250);
  wo.chunk_size_bytes = 4 * 1024 * 1024;  // never full: only the interval flushes
  RecordingQueueOptions qo;
  RecordingQueue q(path, wo, qo);
  const uint16_t s = q.add_schema(kSampleType, "omgidl", kTestIdl);
  const uint16_t ch = q.add_channel("rehab/test/sample", "cdr", s);
  q.write_metadata("session", {{"patient", "P-crash"}});
  auto next = std::chrono::steady_clock::now();
  int64_t reported = -1;
  for (uint32_t seq = 0;; ++seq) {
    const auto bytes = encode(make_sample(seq));
    const uint64_t t = realtime_ns();
    if (!q.try_push(ch, seq, t, t, bytes.data(), bytes.size())) _exit(3);
    const uint64_t durable = q.stats().messages_durable;
    if (durable > 0 && static_cast<int64_t>(q.last_durable_sequence()) != reported) {
      reported = static_cast<int64_t>(q.last_durable_sequence());
      if (::write(report_fd, &reported, sizeof reported) != sizeof reported) _exit(4);
    }
    next += std::chrono::microseconds(500);
    std::this_thread::sleep_until(next);
  }
}

}  // namespace

CrashRun run_and_kill_recorder(const std::string& path, int run_ms) {
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error("pipe failed");
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    ::close(fds[0]);
    child(path, fds[1]);
  }
  ::close(fds[1]);
  CrashRun run;
  // Run at least run_ms and until the child has reported a few flushes: on a loaded machine the
  // child may be scheduled late, and killing it before it flushed would test nothing. Bounded.
  const auto start = std::chrono::steady_clock::now();
  const auto until = start + std::chrono::milliseconds(run_ms);
  const auto give_up = start + std::chrono::milliseconds(run_ms) + std::chrono::seconds(30);
  constexpr std::uint64_t kMinReports = 4;
  while ((std::chrono::steady_clock::now() < until || run.reports < kMinReports) &&
         std::chrono::steady_clock::now() < give_up) {
    pollfd p{fds[0], POLLIN, 0};
    if (::poll(&p, 1, 10) > 0) {
      int64_t v = 0;
      if (::read(fds[0], &v, sizeof v) == sizeof v) {
        run.last_reported_durable = v;
        ++run.reports;
      } else {
        break;  // child died on its own
      }
    }
  }
  run.kill_time_ns = realtime_ns();
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  // Reports written before the kill but not yet read still describe durable data.
  int64_t v = 0;
  while (::read(fds[0], &v, sizeof v) == sizeof v) {
    run.last_reported_durable = v;
    ++run.reports;
  }
  ::close(fds[0]);
  if (!WIFSIGNALED(status) || WTERMSIG(status) != SIGKILL) {
    throw std::runtime_error("recorder child ended before the kill (status " +
                             std::to_string(status) + ")");
  }
  return run;
}

}  // namespace rehab::mcap::test
