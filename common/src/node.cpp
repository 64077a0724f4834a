#include "rehab/common/node.hpp"

#include <sched.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <thread>

#include "rehab/common/access.hpp"
#include "rehab/common/fault_hook.hpp"
#include "rehab/common/security.hpp"

namespace rehab::node {
namespace {
volatile std::sig_atomic_t g_shutdown = 0;
std::atomic<bool> g_restart{false};               // request_restart() was called
std::atomic<bool> g_restart_after_freeze{false};  // --restart-after-freeze
extern "C" void on_signal(int) { g_shutdown = 1; }
}  // namespace

void add_service_options(cli::ArgParser& args, bool config_required) {
  if (config_required) {
    args.required("--config", "FILE", "service configuration (JSON)");
  } else {
    args.option("--config", "FILE", "service configuration (JSON)");
  }
  args.option("--bed", "ID", "bed (session) id; every topic sample carries it",
              std::string("bed1"));
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles (default: deploy/dds/profiles.xml)");
  args.option("--dds-profile", "NAME", "participant profile in the XML file",
              std::string("rehab_participant"));
  args.option("--log-level", "LEVEL", "trace, debug, info, warn, error", std::string("info"));
  args.flag("--check-config", "validate the configuration, print the result and exit (no DDS)");
  args.option("--rt-priority", "N", "SCHED_FIFO priority for time-critical processes (0: off)",
              std::string("0"));
  args.option(
      "--cpus", "LIST",
      "run on these CPUs only, e.g. 0 or 0,2-3 (default: any); the\n"
      "DDS threads inherit it. For cores set aside for real-time work: on a shared 2-core host,\n"
      "pinning the EMG path to one core made its tail worse (docs/latency.md)");
  args.flag(
      "--restart-after-freeze",
      "after a freeze longer than the participant lease (SIGSTOP, a stalled host) stop and exit\n"
      "with status 75 to be restarted (the launcher gives it to services it restarts)");
  args.flag(
      "--no-shared-memory",
      "UDPv4 only, no shared-memory transport (the launcher gives it to every service it\n"
      "restarts: peers could otherwise keep writing into the previous process's shared-memory\n"
      "port, and never reach the new one)");
  add_security_options(args);
  args.flag(
      "--replay",
      "join the replay partition replay:<bed> (a replayed recording, `rehab replay`) instead\n"
      "of the live bed's");
#if REHAB_FAULT_INJECTION
  args.option("--fault-hook", "SPEC",
              "fault tests only (fault_hook.hpp): delay_ms=N|corrupt=nan|range|device_fault"
              "[,topics=T1+T2][,armed]; SIGUSR1 arms, SIGUSR2 disarms");
#endif
}

void add_security_options(cli::ArgParser& args) {
  args.option("--security", "DIR",
              "DDS Security identity store or host bundle (`rehab security`; default: "
              "$REHAB_SECURITY_DIR,\n"
              "else the checkout's security/)");
  args.option("--identity", "NAME", "DDS Security identity to run as (default: <service>.<bed>)");
  args.flag(
      "--insecure",
      "development only: no DDS Security; shared memory and UDP on 127.0.0.1 only, with a warning\n"
      "at start and in every heartbeat");
}

void apply_security_options(const cli::ArgParser& args, dds::ParticipantOptions& o,
                            const std::string& identity) {
  o.insecure = args.get_flag("--insecure");
  if (o.insecure && (args.has("--security") || args.has("--identity"))) {
    throw cli::UsageError("--insecure excludes --security and --identity");
  }
  o.security_dir = args.get("--security");
  o.identity = args.has("--identity") ? args.get("--identity") : identity;
  if (o.insecure) spdlog::warn("{}", security::kInsecureWarning);
}

void check_service_options(const cli::ArgParser& args) {
  // A bed id names a partition, an identity and files: refused here already, before any check
  // passes.
  cli::check_bed_id(args.get("--bed"));
  args.get_int("--domain", 0, 232);
  args.get_int("--rt-priority", 0, 99);
  if (const auto list = args.get("--cpus"); !list.empty()) {
    parse_cpu_list(list, static_cast<int>(std::max(1L, ::sysconf(_SC_NPROCESSORS_CONF))));
  }
#if REHAB_FAULT_INJECTION
  if (const auto hook = args.get("--fault-hook"); !hook.empty()) fault::parse_spec(hook);
#endif
  if (args.get_flag("--insecure") && (args.has("--security") || args.has("--identity"))) {
    throw cli::UsageError("--insecure excludes --security and --identity");
  }
  const auto level = args.get("--log-level");
  if (spdlog::level::from_str(level) == spdlog::level::off && level != "off") {
    throw cli::UsageError("--log-level: unknown level '" + level + "'");
  }
}

bool check_only(const cli::ArgParser& args, const std::string& file) {
  // What the service would refuse on its way to DDS is refused here already, so that
  // `--check-config` (and `rehab launch --check`) passes only what would start.
  check_service_options(args);
  if (!args.get_flag("--check-config")) return false;
  std::printf("%s: ok\n", file.c_str());
  return true;
}

dds::ParticipantOptions participant_options(const cli::ArgParser& args,
                                            const std::string& service) {
  // Every service builds its participant here: the place to take its freeze policy too.
  g_restart_after_freeze = args.get_flag("--restart-after-freeze");
  dds::ParticipantOptions o;
  o.domain_id = args.get_int("--domain", 0, 232);
  o.bed_id = args.get("--bed");
  cli::check_bed_id(o.bed_id);
  o.profiles_file = args.get("--dds-profiles");
  apply_security_options(args, o, service + "." + o.bed_id);
  if (args.get_flag("--replay")) o.partition_kind = "replay";
  o.profile = args.get("--dds-profile");
  o.name = service + "@" + o.bed_id;
  o.no_shared_memory = args.get_flag("--no-shared-memory");
#if REHAB_FAULT_INJECTION
  if (const auto hook = args.get("--fault-hook"); !hook.empty()) {
    const auto spec = fault::parse_spec(hook);
    fault::install(spec);
    spdlog::warn("{}: fault hook installed: {} ({})", service, hook,
                 spec.armed ? "armed" : "disarmed until SIGUSR1");
  }
#endif
  return o;
}

std::shared_ptr<spdlog::logger> make_logger(const std::string& service, const std::string& level) {
  auto logger = spdlog::get(service);
  if (!logger)
    logger = std::make_shared<spdlog::logger>(service,
                                              std::make_shared<spdlog::sinks::stdout_sink_mt>());
  logger->set_pattern("%H:%M:%S.%e %^%l%$ %v");
  const auto lvl = spdlog::level::from_str(level);
  if (lvl == spdlog::level::off && level != "off") {
    throw cli::UsageError("--log-level: unknown level '" + level + "'");
  }
  logger->set_level(lvl);
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
  return logger;
}

std::string setup_realtime(int priority, bool lock_memory) {
  std::string why;
  if (lock_memory && ::mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
    why = std::string("mlockall: ") + std::strerror(errno);
  sched_param sp{};
  sp.sched_priority = priority;
  if (::sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
    why += (why.empty() ? "" : "; ") + std::string("SCHED_FIFO: ") + std::strerror(errno);
  }
  return why;
}

std::vector<int> parse_cpu_list(const std::string& list, int cpu_count) {
  const auto bad = [&](const std::string& why) {
    return cli::UsageError("--cpus: '" + list + "': " + why);
  };
  const auto number = [&](const std::string& s) {
    if (s.empty() || s.size() > 4 || s.find_first_not_of("0123456789") != std::string::npos) {
      throw bad("'" + s + "' is not a CPU number");
    }
    const int n = std::stoi(s);
    if (n >= cpu_count) {
      throw bad("CPU " + s + " does not exist (this host has CPUs 0-" +
                std::to_string(cpu_count - 1) + ")");
    }
    return n;
  };
  std::vector<int> cpus;
  std::size_t start = 0;
  while (start <= list.size()) {
    const auto end = std::min(list.find(',', start), list.size());
    const auto item = list.substr(start, end - start);
    const auto dash = item.find('-');
    const int first = number(item.substr(0, dash));
    const int last = dash == std::string::npos ? first : number(item.substr(dash + 1));
    if (last < first) throw bad("range '" + item + "' is backwards");
    for (int c = first; c <= last; ++c) {
      if (std::find(cpus.begin(), cpus.end(), c) == cpus.end()) cpus.push_back(c);
    }
    start = end + 1;
  }
  std::sort(cpus.begin(), cpus.end());
  return cpus;
}

std::string set_cpu_affinity(const std::string& list) {
  const int count = static_cast<int>(std::max(1L, ::sysconf(_SC_NPROCESSORS_CONF)));
  cpu_set_t set;
  CPU_ZERO(&set);
  for (const int c : parse_cpu_list(list, count)) CPU_SET(c, &set);
  if (::sched_setaffinity(0, sizeof(set), &set) != 0) return std::strerror(errno);
  return "";
}

void apply_rt_priority(const cli::ArgParser& args, spdlog::logger& log, bool lock_memory) {
  if (const auto list = args.get("--cpus"); !list.empty()) {
    if (const auto why = set_cpu_affinity(list); !why.empty())
      log.warn("--cpus {}: not applied: {}", list, why);
  }
  const int prio = args.get_int("--rt-priority", 0, 99);
  if (prio <= 0) return;
  if (const auto why = setup_realtime(prio, lock_memory); !why.empty())
    log.warn("real-time setup incomplete: {}", why);
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool shutdown_requested() { return g_shutdown != 0; }
void request_shutdown() { g_shutdown = 1; }

void request_restart(const std::string& why) {
  spdlog::error("{}; stopping, to be restarted (exit status {})", why, kExitRestart);
  g_restart = true;
  cli::set_exit_status(kExitRestart);
  g_shutdown = 1;
}
bool restart_requested() { return g_restart.load(); }

PeriodicLoop::PeriodicLoop(std::chrono::nanoseconds period)
    : period_(period), next_(SteadyClock::now() + period), last_(SteadyClock::now()) {}

double PeriodicLoop::wait() {
  std::this_thread::sleep_until(next_);
  const auto now = SteadyClock::now();
  if (now - next_ > period_) {
    ++overruns_;
    // Do not try to catch up with a burst of iterations, but keep the phase: the deadlines stay
    // on the grid start + k * period (the plant's sample clock is aligned to it).
    next_ += ((now - next_) / period_) * period_;
  }
  next_ += period_;
  const double dt = std::chrono::duration<double>(now - last_).count();
  last_ = now;
  ++count_;
  max_period_ms_ = std::max(max_period_ms_, dt * 1e3);
  return dt;
}

double PeriodicLoop::take_max_period_ms() {
  const double m = max_period_ms_;
  max_period_ms_ = 0;
  return m;
}

HealthReporter::HealthReporter(dds::Participant& participant, std::string service)
    : participant_(participant) {
  writer_ = participant.make_writer<msg::Heartbeat>(topics::kHeartbeat);
  endpoint_writer_ = participant.make_writer<msg::EndpointReport>(topics::kEndpointReport);
  safety_writer_ = participant.make_writer<msg::SafetyEvent>(topics::kSafetyEvents);
  sample_.service(std::move(service));
  sample_.pid(static_cast<std::uint32_t>(::getpid()));
  char host[256] = {0};
  ::gethostname(host, sizeof(host) - 1);
  sample_.host(host);
  sample_.security(participant.secure() ? msg::SECURITY_ON : msg::SECURITY_OFF_DEVELOPMENT);
  sample_.identity(participant.identity());
  report_.service(sample_.service());
  report_.participant(dds::to_hex(participant.guid_prefix()));
  report_.identity(participant.identity());
  report_.pid(sample_.pid());
  report_.host(sample_.host());
  // A participant refused by DDS Security is a safety event in the recording (once per peer and
  // minute: Fast DDS repeats a failed handshake every second).
  participant.on_security_refusal([this](const dds::Participant::Refusal& r) {
    std::lock_guard<std::mutex> lock(refusal_mutex_);
    pending_refusals_.push_back(r);
  });
}

namespace {
msg::SafetyEvent security_event(const std::string& source, const std::string& subject,
                                const std::string& offender, const std::string& reason) {
  msg::SafetyEvent ev;
  ev.kind(msg::SAFETY_SECURITY_VIOLATION);
  ev.source(source);
  ev.subject(subject);
  ev.offender(offender);
  ev.reason(reason);
  return ev;
}
}  // namespace

void HealthReporter::report_security_event(const std::string& subject, const std::string& offender,
                                           const std::string& reason) {
  auto ev = security_event(sample_.service(), subject, offender, reason);
  std::lock_guard<std::mutex> lock(safety_mutex_);
  safety_writer_->write(ev);
}

void HealthReporter::publish_endpoints() {
  auto endpoints = participant_.endpoints();
  std::vector<msg::EndpointMatch> list;
  for (const auto& e : endpoints) {
    if (e.topic == std::string(topics::kEndpointReport.name)) continue;
    msg::EndpointMatch m;
    m.topic(e.topic);
    m.writer(e.writer);
    for (const auto& p : e.matched) m.matched().push_back(dds::to_hex(p));
    std::sort(m.matched().begin(), m.matched().end());
    list.push_back(std::move(m));
  }
  std::sort(list.begin(), list.end(), [](const msg::EndpointMatch& a, const msg::EndpointMatch& b) {
    return std::make_pair(a.topic(), a.writer()) < std::make_pair(b.topic(), b.writer());
  });
  if (list == report_.endpoints() && endpoints_written_) return;
  report_.endpoints(std::move(list));
  report_.source_timestamp_ns(0);
  endpoints_written_ = endpoint_writer_->write(report_);
}

void HealthReporter::set_state(msg::HealthState state, const std::string& detail) {
  std::lock_guard<std::mutex> lock(detail_mutex_);
  state_ = state;
  detail_ = detail;
}

HealthReporter::~HealthReporter() {
  try {
    if (!writer_) return;
    {
      std::lock_guard<std::mutex> lock(detail_mutex_);
      sample_.state(msg::HEALTH_STOPPING);
      sample_.detail("stopping");
      sample_.recording(recording_);
    }
    sample_.source_timestamp_ns(0);
    writer_->write(sample_);
    writer_->wait_for_acks(std::chrono::milliseconds(200));
  } catch (...) {
    // Leaving anyway: the heartbeat timeout is the second line.
  }
}

void HealthReporter::set_recording(const std::string& path) {
  std::lock_guard<std::mutex> lock(detail_mutex_);
  recording_ = path;
}

void HealthReporter::publish(std::uint64_t loop_count, double loop_period_max_ms,
                             std::uint32_t loop_overruns, std::uint64_t samples_lost) {
  {
    std::lock_guard<std::mutex> lock(detail_mutex_);
    sample_.state(state_.load());
    sample_.detail(detail_);
    sample_.recording(recording_);
  }
  sample_.source_timestamp_ns(0);
  sample_.loop_count(loop_count);
  sample_.loop_period_max_ms(loop_period_max_ms);
  sample_.loop_overruns(loop_overruns);
  sample_.deadline_misses(participant_.deadline_misses());
  // A sample a reader refused for a resource limit is lost as surely as one that never arrived.
  const auto rejected = participant_.rejected_samples();
  const auto now = SteadyClock::now();
  if (rejected > rejected_reported_ && now - rejected_logged_ >= std::chrono::seconds(10)) {
    spdlog::warn("{}: {} samples refused by a reader's resource limits so far (counted as lost)",
                 sample_.service(), rejected);
    rejected_reported_ = rejected;
    rejected_logged_ = now;
  }
  sample_.samples_lost(samples_lost + rejected);
  sample_.security_refusals(participant_.security_refusals());
  // Every heartbeat says whether DDS Security is on (security: SECURITY_OFF_DEVELOPMENT otherwise),
  // where a monitor, the launcher and the recording see it.
  writer_->write(sample_);
  publish_endpoints();
  std::vector<dds::Participant::Refusal> refusals;
  {
    std::lock_guard<std::mutex> lock(refusal_mutex_);
    refusals.swap(pending_refusals_);
  }
  for (const auto& r : refusals) {
    const auto key = dds::to_hex(r.participant);
    auto& last = refusal_reported_[key];
    if (last != SteadyClock::time_point{} && now - last < std::chrono::seconds(60)) continue;
    last = now;
    spdlog::warn("{}: DDS Security refused participant {}: {}", sample_.service(), key, r.what);
    report_security_event("participant " + key, key, r.what);
  }
  if (last_publish_ != SteadyClock::time_point{} &&
      now - last_publish_ > participant_.participant_lease() && g_restart_after_freeze.load()) {
    request_restart(
        sample_.service() + ": no heartbeat for " +
        std::to_string(
            std::chrono::duration_cast<std::chrono::milliseconds>(now - last_publish_).count()) +
        " ms (frozen longer than the participant lease, " +
        std::to_string(participant_.participant_lease().count()) +
        " ms): peers may have dropped this process");
  } else if (last_publish_ != SteadyClock::time_point{} &&
             now - last_publish_ > participant_.participant_lease()) {
    // Peers rediscover us from our next announcements (every 250 ms); probe after that, twice.
    spdlog::warn(
        "{}: no heartbeat for {} ms (process frozen?): re-announcing endpoints", sample_.service(),
        std::chrono::duration_cast<std::chrono::milliseconds>(now - last_publish_).count());
    reannounce_at_ = {now + std::chrono::milliseconds(500), now + std::chrono::milliseconds(1500)};
  }
  last_publish_ = now;
  while (!reannounce_at_.empty() && now >= reannounce_at_.front()) {
    participant_.reannounce_endpoints();
    reannounce_at_.erase(reannounce_at_.begin());
  }
}

}  // namespace rehab::node
