// What every service process shares: standard options, logger, shutdown flag, a periodic loop
// with timing counters, and the heartbeat it publishes.
#pragma once

#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"

namespace rehab::node {

// Adds --config, --bed, --domain, --dds-profiles, --dds-profile, --log-level, --check-config,
// --rt-priority and --fault-hook (fault_hook.hpp; installed by participant_options()).
void add_service_options(cli::ArgParser& args, bool config_required);
// True when --check-config was given: the caller has loaded and validated its config and exits 0.
// First validates the service options as the run would (check_service_options), with or without
// --check-config: a bad value is a cli::UsageError naming the option.
bool check_only(const cli::ArgParser& args, const std::string& config_file);
// --bed, --domain, --rt-priority, --cpus (against this host's CPUs), --fault-hook, --log-level,
// --insecure with --security/--identity.
void check_service_options(const cli::ArgParser& args);
// --security DIR, --identity NAME, --insecure (also for the rehab tools' participants).
void add_security_options(cli::ArgParser& args);
// Fills the options' security from them; `identity` is the default identity (--identity overrides).
void apply_security_options(const cli::ArgParser& args, dds::ParticipantOptions& o,
                            const std::string& identity);
// Also installs the fault hook when --fault-hook was given (before any writer exists).
dds::ParticipantOptions participant_options(const cli::ArgParser& args, const std::string& service);

// One named logger per service, to stdout; the launcher prefixes lines with the service name.
std::shared_ptr<spdlog::logger> make_logger(const std::string& service, const std::string& level);

// Best effort: lock memory (unless `lock_memory` is false) and run the calling thread, and the
// threads it creates later, at SCHED_FIFO `priority`. Returns "" or why it could not (the caller
// logs a warning and goes on). A process that keeps allocating large buffers (the recorder's
// compression) should not lock memory: every new page would be faulted in at once, in the kernel,
// where it can hold a CPU from the real-time control processes.
std::string setup_realtime(int priority, bool lock_memory = true);
// --cpus LIST (e.g. "0,2-3"): the CPUs it names, sorted, each once; cli::UsageError naming what is
// wrong for a malformed item, a backwards range or a CPU at or beyond `cpu_count`.
std::vector<int> parse_cpu_list(const std::string& list, int cpu_count);
// Restricts the calling thread, and the threads it creates later, to the CPUs of `list`
// (parse_cpu_list against this host's CPUs). Returns "" or why the system refused.
std::string set_cpu_affinity(const std::string& list);
// Before the participant exists (so the DDS threads inherit both): --cpus LIST restricts the
// process to those CPUs (a malformed list is a cli::UsageError); --rt-priority N > 0 calls
// setup_realtime(N, lock_memory). What the system refuses is logged as a warning.
void apply_rt_priority(const cli::ArgParser& args, spdlog::logger& log, bool lock_memory = true);

// SIGINT/SIGTERM only set a flag; loops poll it.
void install_signal_handlers();
bool shutdown_requested();
void request_shutdown();
// Stops the process like a shutdown, after which it exits with kExitRestart (cli::guarded_main), so
// that a supervisor with a restart policy starts it afresh. `why` is logged as an error.
constexpr int kExitRestart = 75;  // EX_TEMPFAIL
void request_restart(const std::string& why);
bool restart_requested();

// Fixed-rate loop: sleeps to absolute deadlines and counts overruns.
class PeriodicLoop {
 public:
  explicit PeriodicLoop(std::chrono::nanoseconds period);
  // Sleeps until the next deadline; returns the measured period since the previous wake-up (s).
  // Deadlines are construction + k * period; after an overrun the missed ones are skipped (counted
  // in overruns()), so the loop keeps its phase.
  double wait();
  std::uint64_t count() const { return count_; }
  // The deadline the next wait() sleeps until.
  SteadyClock::time_point next_deadline() const { return next_; }
  std::uint32_t overruns() const { return overruns_; }
  // Worst period since the last call of this function (ms), then resets it.
  double take_max_period_ms();

 private:
  std::chrono::nanoseconds period_;
  SteadyClock::time_point next_;
  SteadyClock::time_point last_;
  std::uint64_t count_ = 0;
  std::uint32_t overruns_ = 0;
  double max_period_ms_ = 0;
};

// Publishes this process's heartbeat (MANUAL_BY_TOPIC liveliness: each write asserts it).
class HealthReporter {
 public:
  HealthReporter(dds::Participant& participant, std::string service);
  // A service that ends in order says so: one last heartbeat in HEALTH_STOPPING (the coordinator's
  // watchdog then counts it lost at once, not after the heartbeat timeout).
  ~HealthReporter();
  HealthReporter(const HealthReporter&) = delete;
  HealthReporter& operator=(const HealthReporter&) = delete;
  void set_state(msg::HealthState state, const std::string& detail = "");
  // The recorder's file, in every heartbeat's own field (a tool reads it there, not in detail).
  void set_recording(const std::string& path);
  msg::HealthState state() const { return state_; }
  // Publishes one heartbeat with the given counters and the deadline misses of every stream the
  // participant reads or writes; samples_lost also counts the samples its readers refused for a
  // resource limit. Call every topics::kHeartbeatPeriod.
  void publish(std::uint64_t loop_count, double loop_period_max_ms, std::uint32_t loop_overruns,
               std::uint64_t samples_lost);
  // A SAFETY_SECURITY_VIOLATION safety event from this service (a second writer of a bound stream,
  // a participant refused): `offender` is the GUID of the writer or participant.
  void report_security_event(const std::string& subject, const std::string& offender,
                             const std::string& reason);

 private:
  void publish_endpoints();
  dds::Participant& participant_;
  std::unique_ptr<dds::Writer<msg::Heartbeat>> writer_;
  std::unique_ptr<dds::Writer<msg::EndpointReport>> endpoint_writer_;
  std::unique_ptr<dds::Writer<msg::SafetyEvent>> safety_writer_;
  std::mutex safety_mutex_;
  msg::EndpointReport report_;
  bool endpoints_written_ = false;
  std::mutex refusal_mutex_;
  std::vector<dds::Participant::Refusal> pending_refusals_;
  std::map<std::string, SteadyClock::time_point> refusal_reported_;
  // Freeze detection: heartbeats are due every 100 ms; a gap longer than the participant lease
  // means peers may have dropped this process, and Fast DDS 2.9 may never send them this side's
  // endpoints again (see Participant::reannounce_endpoints). With --restart-after-freeze (given by
  // the launcher to services it restarts) the process then stops and exits with kExitRestart: a
  // fresh participant is discovered normally. Without it, the endpoints are re-announced.
  SteadyClock::time_point last_publish_{};
  std::vector<SteadyClock::time_point> reannounce_at_;
  msg::Heartbeat sample_;
  std::uint32_t rejected_reported_ = 0;
  SteadyClock::time_point rejected_logged_{};
  std::atomic<msg::HealthState> state_{msg::HEALTH_STARTING};
  std::mutex detail_mutex_;
  std::string detail_;
  std::string recording_;
};

}  // namespace rehab::node
