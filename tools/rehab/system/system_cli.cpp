// rehab launch | session | estop | monitor — the system-level subcommands.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <filesystem>
#include <functional>
#include <optional>
#include <set>
#include <thread>

#include "../security/pki.hpp"
#include "deployment.hpp"
#include "pairs.hpp"
#include "rehab/common/access.hpp"
#include "rehab/common/cli.hpp"
#include "rehab/common/node.hpp"
#include "rehab/common/security.hpp"
#include "supervisor.hpp"
#include "watcher.hpp"

namespace rehab::system_cli {
namespace {
namespace fs = std::filesystem;
using launch::print_line;

std::string bin_dir() {
  std::error_code ec;
  const auto exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : exe.parent_path().string();
}

std::string host_name() {
  char host[256] = {0};
  ::gethostname(host, sizeof(host) - 1);
  return host;
}

// Runs `body` in a child process whose stdout and stderr go to a pipe; returns "" when the child
// exits 0, else its output (or `fallback` when it printed nothing). `body` must not return.
std::string run_in_child(const std::function<void()>& body, const std::string& fallback) {
  int fds[2];
  if (::pipe(fds) != 0) return "pipe failed";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    ::close(fds[0]);
    body();
    ::_exit(127);
  }
  ::close(fds[1]);
  std::string out;
  char buf[1024];
  ssize_t n;
  while ((n = ::read(fds[0], buf, sizeof(buf))) > 0) out.append(buf, static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return "";
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out.empty() ? fallback : out;
}

// Runs `argv --check-config`; returns "" or its error output.
std::string check_config(const std::vector<std::string>& argv) {
  return run_in_child(
      [&] {
        std::vector<char*> cargv;
        for (const auto& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
        cargv.push_back(const_cast<char*>("--check-config"));
        cargv.push_back(nullptr);
        ::execv(cargv[0], cargv.data());
        std::fprintf(stderr, "cannot run %s\n", cargv[0]);
        ::_exit(127);
      },
      "configuration check failed");
}

// Fast DDS profiles checked in a child process, so this process's profile registry stays clean
// for the participant it creates later. Returns "" or what is wrong. Fast DDS's own XML parser
// messages (on stderr) are dropped: the error names the file.
std::string check_dds_profiles(const std::string& file, const std::set<std::string>& profiles) {
  const auto out = run_in_child(
      [&] {
        std::string err;
        auto* factory = dds::fdds::DomainParticipantFactory::get_instance();
        if (!fs::exists(file)) {
          err = "DDS profiles file not found: " + file;
        } else if (factory->load_XML_profiles_file(file) != ReturnCode_t::RETCODE_OK) {
          err = file + ": Fast DDS cannot load these profiles (malformed XML or a bad value)";
        } else {
          for (const auto& name : profiles) {
            dds::fdds::DomainParticipantQos qos;
            if (factory->get_participant_qos_from_profile(name, qos) != ReturnCode_t::RETCODE_OK) {
              err += (err.empty() ? "" : "; ") + file + ": no participant profile '" + name + "'";
            }
          }
        }
        std::fflush(stdout);
        std::fflush(stderr);
        // The verdict follows a marker; the rest is Fast DDS's own log (written by its thread).
        const auto line = "\nverdict: " + err + "\n";
        if (!err.empty() && ::write(2, line.data(), line.size()) < 0) ::_exit(2);
        ::_exit(err.empty() ? 0 : 1);
      },
      "cannot check the DDS profiles of " + file);
  const auto at = out.rfind("verdict: ");
  if (at == std::string::npos) return out;
  const auto verdict = out.substr(at + 9);
  return verdict.substr(0, verdict.find('\n'));
}

void add_target_options(cli::ArgParser& args) {
  args.option("--bed", "ID", "bed (session) id", std::string("bed1"));
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles (default: deploy/dds/profiles.xml)");
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
  node::add_security_options(args);
}

// The tools' participants: security from the options, else from the environment a launcher gives
// its commands (REHAB_IDENTITY, REHAB_INSECURE), else the default identity `role`(.<bed>).
dds::ParticipantOptions target_options(const cli::ArgParser& args, const std::string& who,
                                       const std::string& role, bool all_beds = false) {
  dds::ParticipantOptions o;
  o.domain_id = args.get_int("--domain", 0, 232);
  o.bed_id = args.get("--bed");
  cli::check_bed_id(o.bed_id);
  o.profiles_file = args.get("--dds-profiles");
  o.profile = args.get("--dds-profile");
  o.name = who;
  const auto* r = access::find_role(role);
  std::string identity = r == nullptr ? role : access::identity_name(*r, o.bed_id);
  if (const char* env = std::getenv("REHAB_IDENTITY"); env != nullptr && *env != '\0')
    identity = env;
  if (all_beds && identity == access::identity_name(*access::find_role("observer"), o.bed_id))
    identity = "monitor";
  node::apply_security_options(args, o, identity);
  if (!args.get_flag("--insecure") && !args.has("--security") && !args.has("--identity")) {
    if (const char* env = std::getenv("REHAB_INSECURE");
        env != nullptr && std::string(env) == "1") {
      o.insecure = true;
      o.identity.clear();
      std::fprintf(stderr, "%s: %s\n", who.c_str(), security::kInsecureWarning);
    }
  }
  // A short-lived tool never takes a shared-memory port: Fast DDS picks the lowest free participant
  // id on the host, i.e. that of a process that died by a signal, and by recreating its dead port
  // it would be unreachable from every peer that wrote to that process (node.cpp,
  // --no-shared-memory). Over UDPv4 the same id is harmless.
  o.no_shared_memory = true;
  return o;
}

// A program name as execvp finds it ("" if not found).
std::string find_program(const std::string& name) {
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : "";
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  std::size_t pos = 0;
  while (pos <= dirs.size()) {
    const auto end = std::min(dirs.find(':', pos), dirs.size());
    const auto candidate =
        (end > pos ? dirs.substr(pos, end - pos) : std::string(".")) + "/" + name;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    pos = end + 1;
  }
  return "";
}

// A private folder removed when the launcher ends (generated profiles live there).
class TempFolder {
 public:
  TempFolder() {
    std::string pattern = (fs::temp_directory_path() / "rehab-launch-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw std::runtime_error("cannot create a folder in " + pattern);
    path_ = pattern;
  }
  ~TempFolder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// What one host of a deployment runs: its services with every ${NAME} expanded, its bed and the
// DDS profiles file (generated from the deployment's when that has variables).
struct HostPlan {
  const launch::HostEntry* host = nullptr;
  std::vector<launch::ServiceEntry> services;
  launch::ChildOptions child;
  std::string launcher_profile;  // the launcher's own participant (session driving)
  std::string profiles_origin;   // the template a generated profiles file came from
};

struct LaunchSettings {
  std::optional<int> domain;
  std::optional<std::string> bed;
  std::string profiles_override;  // --dds-profiles
  std::string security_dir;  // the identity store or host bundle (--security, else the default)
  bool insecure = false;     // --insecure
};

// The participant profiles of a program that is not ours (a command with a "role") running as
// `identity`: every <participant> profile of `xml` with the identity's DDS Security properties.
std::string with_security_properties(const std::string& xml, const security::IdentityFiles& f,
                                     const std::string& where) {
  dds::fdds::DomainParticipantQos qos;
  security::apply(qos, f);
  std::string props = "        <propertiesPolicy>\n          <properties>\n";
  for (const auto& p : qos.properties().properties()) {
    // Only ours: a default participant also carries fastdds.physical_data.* with empty values,
    // which Fast DDS's XML parser refuses.
    if (p.name().rfind("dds.sec.", 0) != 0) continue;
    props += "            <property><name>" + p.name() + "</name><value>" + p.value() +
             "</value></property>\n";
  }
  props += "          </properties>\n        </propertiesPolicy>\n";
  std::string out;
  std::size_t pos = 0;
  int profiles = 0;
  for (;;) {
    const auto start = xml.find("<participant ", pos);
    if (start == std::string::npos) break;
    const auto end = xml.find("</participant>", start);
    const auto rtps_end = xml.find("</rtps>", start);
    if (end == std::string::npos || rtps_end == std::string::npos || rtps_end > end) {
      throw config::ConfigError(
          where + ": a <participant> profile without <rtps>: cannot add DDS Security to it");
    }
    if (xml.substr(start, end - start).find("<propertiesPolicy>") != std::string::npos) {
      throw config::ConfigError(where +
                                ": a <participant> profile has properties of its own; remove them, "
                                "DDS Security is added by the launcher");
    }
    out.append(xml, pos, rtps_end - pos).append(props);
    pos = rtps_end;
    ++profiles;
  }
  if (profiles == 0)
    throw config::ConfigError(where + ": no <participant> profile to add DDS Security to");
  return out.append(xml, pos, std::string::npos);
}

void write_text(const std::string& file, const std::string& text) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (f == nullptr || std::fwrite(text.data(), 1, text.size(), f) != text.size() ||
      std::fclose(f) != 0) {
    throw std::runtime_error("cannot write " + file);
  }
}

// Every identity this host needs is in the store: created (a new clinic CA, identities) where the
// store holds the CA's key, else a clear error naming what is missing. `check`: only report.
bool ensure_identities(const std::string& dir, const std::vector<std::string>& ids, bool check) {
  pki::Store store(dir);
  if (!store.exists()) {
    if (check) {
      std::printf(
          "security: no identity store at %s yet; rehab launch creates the clinic CA there\n",
          dir.c_str());
      return true;
    }
    if (store.init_if_missing(pki::StoreSettings{})) {
      print_line("security", "created the clinic CA and identity store in " + dir +
                                 " (ca/ca.key is the CA's private key: keep it on this host only)");
    }
  }
  // A store an older version wrote follows the access table of this one.
  if (!check) {
    if (const auto changed = store.refresh(ids); !changed.empty()) {
      print_line("security", "updated in " + dir + " from the access table: " + changed);
    }
  }
  bool ok = true;
  std::string missing;
  for (const auto& id : ids) {
    bool usable = true;
    try {
      security::locate(dir, id);
    } catch (const security::SecurityError& e) {
      usable = false;
      if (!store.has_ca_key() || check) {
        if (!store.has_ca_key()) ok = false;
        missing += std::string(missing.empty() ? "" : "; ") + e.what();
      }
    }
    if (usable || check || !store.has_ca_key()) continue;
    store.issue(id, 365, true);
    security::locate(dir, id);
    print_line("security", "issued identity " + id + " (valid 365 days) in " + dir);
  }
  if (!missing.empty()) {
    if (ok) {
      std::printf("security: rehab launch will issue in %s: %s\n", dir.c_str(), missing.c_str());
    } else {
      std::fprintf(
          stderr,
          "rehab launch: DDS Security: %s (this store has no CA key: issue them on the CA's host "
          "with "
          "`rehab security issue`, then copy this host's bundle: `rehab security bundle`)\n",
          missing.c_str());
    }
  }
  return ok;
}

HostPlan plan_host(const launch::Deployment& d, const launch::HostEntry& h,
                   const LaunchSettings& settings, const std::string& work_dir) {
  HostPlan plan;
  plan.host = &h;
  const std::string bed = settings.bed ? *settings.bed : (h.bed.empty() ? d.bed : h.bed);
  const int domain = settings.domain ? *settings.domain : d.domain;
  const std::string profile = h.dds_profile.empty() ? d.dds_profile : h.dds_profile;
  launch::Variables builtin{{"REHAB_BIN", bin_dir()},
                            {"REHAB_DOMAIN", std::to_string(domain)},
                            {"REHAB_BED", bed},
                            {"REHAB_HOST", h.name},
                            {"REHAB_DEPLOY_DIR", fs::absolute(d.file).parent_path().string()}};
  auto vars = launch::host_variables(d, h, builtin);
  const std::string where = d.file + ": host " + h.name;
  std::string profiles_file;
  std::string profiles_text;  // of the file in use
  if (!settings.profiles_override.empty()) {
    profiles_file = settings.profiles_override;
  } else if (!d.dds_profiles.empty()) {
    profiles_text =
        launch::expand(config::read_text_file(d.dds_profiles), vars, where + ": " + d.dds_profiles);
    profiles_file = work_dir + "/" + h.name + "-profiles.xml";
    plan.profiles_origin = d.dds_profiles;
    write_text(profiles_file, profiles_text);
  }
  const auto profiles_used = profiles_file.empty() ? dds::default_profiles_file() : profiles_file;
  if (profiles_text.empty()) profiles_text = config::read_text_file(profiles_used);
  vars["REHAB_DDS_PROFILES"] = profiles_used;
  plan.child.bin_dir = bin_dir();
  plan.child.bed = bed;
  plan.child.domain = domain;
  plan.child.dds_profile = profile;
  plan.child.dds_profiles_file = profiles_file;
  // Every participant is an identity of the clinic CA: a service runs as its own role of the bed,
  // a command as its "role", the launcher as the bed's therapist station.
  plan.child.security_dir = settings.security_dir;
  plan.child.insecure = settings.insecure;
  plan.launcher_profile = profile;
  for (auto e : h.services) {
    vars["REHAB_DDS_PROFILE"] = e.dds_profile.empty() ? profile : e.dds_profile;
    const auto swhere = where + ": service " + e.name;
    e.bed = launch::service_bed(d, h, e, bed);
    const auto identity = launch::identity_of(e, bed);
    if (!e.command.empty() && !settings.insecure && !identity.empty() &&
        fs::exists(settings.security_dir)) {
      // A program that is not ours reads its identity from its profiles.
      const auto file = work_dir + "/" + h.name + "-" + e.name + "-secure-profiles.xml";
      try {
        write_text(file, with_security_properties(profiles_text,
                                                  security::locate(settings.security_dir, identity),
                                                  profiles_used));
        vars["REHAB_DDS_PROFILES"] = file;
      } catch (const security::SecurityError&) {
        // Missing identity: ensure_identities() reports it (or issues it before the real plan).
      }
    }
    for (auto& a : e.command) a = launch::expand(a, vars, swhere);
    for (auto& a : e.args) a = launch::expand(a, vars, swhere);
    vars["REHAB_DDS_PROFILES"] = profiles_used;
    plan.services.push_back(std::move(e));
  }
  return plan;
}

// Every executable, program, configuration and DDS profile of one host; true when all are fine.
bool check_host(const HostPlan& plan, const std::string& file, bool drives_session) {
  bool ok = true;
  launch::Supervisor probe(plan.services, plan.child);
  std::set<std::string> profiles;
  if (drives_session) profiles.insert(plan.launcher_profile);
  for (const auto& s : plan.services) {
    if (!s.command.empty()) {
      if (find_program(s.command[0]).empty()) {
        std::fprintf(stderr, "rehab launch: %s: host %s: service %s: program '%s' not found\n",
                     file.c_str(), plan.host->name.c_str(), s.name.c_str(), s.command[0].c_str());
        ok = false;
      }
      continue;
    }
    profiles.insert(s.dds_profile.empty() ? plan.child.dds_profile : s.dds_profile);
    const auto exe = plan.child.bin_dir + "/" + s.executable;
    if (!fs::exists(exe)) {
      std::fprintf(stderr,
                   "rehab launch: %s: service %s: executable %s not found (build the project)\n",
                   file.c_str(), s.name.c_str(), exe.c_str());
      ok = false;
      continue;
    }
    const auto err = check_config(probe.argv_for(s, false));
    if (!err.empty()) {
      std::fprintf(stderr, "rehab launch: host %s: service %s: %s\n", plan.host->name.c_str(),
                   s.name.c_str(), err.c_str());
      ok = false;
    }
  }
  if (!profiles.empty()) {
    const auto file_used = plan.child.dds_profiles_file.empty() ? dds::default_profiles_file()
                                                                : plan.child.dds_profiles_file;
    const auto err = check_dds_profiles(file_used, profiles);
    if (!err.empty()) {
      const auto origin =
          plan.profiles_origin.empty()
              ? std::string()
              : " (generated from " + plan.profiles_origin + " with this host's variables)";
      std::fprintf(stderr, "rehab launch: %s: host %s: %s%s\n", file.c_str(),
                   plan.host->name.c_str(), err.c_str(), origin.c_str());
      ok = false;
    }
  }
  return ok;
}

bool runs_coordinator(const launch::HostEntry& h) {
  for (const auto& s : h.services) {
    if (s.executable == "aan_coordinator") return true;
  }
  return false;
}

int cmd_launch(int argc, char** argv) {
  cli::ArgParser args(
      "rehab launch",
      "Start the services of a deployment that belong to this host, supervise them,\n"
      "and stop them in order on Ctrl-C / SIGTERM (actuator bridges last, after they\n"
      "commanded their safe state). With a session in the deployment, start it, show\n"
      "progress and a per-repetition summary at the end. ${NAME} in commands, args and\n"
      "the deployment's DDS profiles is replaced by the deployment's or host's\n"
      "\"variables\" (an environment variable of the same name overrides them) or by\n"
      "REHAB_BIN, REHAB_DOMAIN, REHAB_BED, REHAB_HOST, REHAB_DEPLOY_DIR,\n"
      "REHAB_DDS_PROFILES, REHAB_DDS_PROFILE.");
  args.positional("DEPLOYMENT", "deployment file (JSON), e.g. deploy/single_host.json");
  args.option("--host", "NAME", "the deployment host to run (default: matched by host name)");
  args.option("--domain", "N", "override the deployment's DDS domain");
  args.option("--bed", "ID", "override the host's bed id");
  args.option("--dds-profiles", "FILE",
              "Fast DDS XML profiles for every service (instead of the deployment's)");
  args.option(
      "--security", "DIR",
      "DDS Security identity store or this host's bundle (default: $REHAB_SECURITY_DIR, else the\n"
      "checkout's security/). Created on the first run, with a clinic CA; every service runs as "
      "its\n"
      "own identity of the bed, issued here when the store holds the CA's key");
  args.flag(
      "--insecure",
      "development only: no DDS Security; every participant stays on this host (shared memory,\n"
      "UDP on 127.0.0.1) and warns at start and in every heartbeat");
  args.flag("--no-session", "only run the services: do not start or wait for a session");
  args.flag("--check",
            "validate the deployment, every service configuration and DDS profile of every host\n"
            "(of --host only, when given), then exit");
  if (!args.parse(argc, argv)) return 0;
  auto d = launch::load_deployment(args.get("DEPLOYMENT"));
  LaunchSettings settings;
  if (args.has("--domain")) d.domain = args.get_int("--domain", 0, 232);
  if (args.has("--bed")) {
    settings.bed = args.get("--bed");
    cli::check_bed_id(*settings.bed);
  }
  settings.profiles_override = args.get("--dds-profiles");
  settings.insecure = args.get_flag("--insecure");
  if (settings.insecure && args.has("--security"))
    throw cli::UsageError("--insecure excludes --security");
  settings.security_dir =
      fs::absolute(args.has("--security") ? args.get("--security") : security::default_store())
          .string();
  if (settings.insecure)
    print_line("launch", std::string("WARNING: ") + security::kInsecureWarning);
  TempFolder work;
  const auto host_bed = [&](const launch::HostEntry& h) {
    return launch::bed_of(d, h, settings.bed.value_or(""));
  };
  if (args.get_flag("--check") && !args.has("--host")) {
    bool ok = true;
    for (const auto& h : d.hosts) {
      if (!settings.insecure) {
        ok = ensure_identities(settings.security_dir,
                               launch::identities_for(d, h, host_bed(h),
                                                      runs_coordinator(h) && d.autostart_session),
                               true) &&
             ok;
      }
      const auto plan = plan_host(d, h, settings, work.path());
      const bool host_ok = check_host(plan, d.file, runs_coordinator(h) && d.autostart_session);
      if (host_ok) {
        std::printf("%s: host %s ok (%zu services, bed %s, profile %s)\n", d.file.c_str(),
                    h.name.c_str(), h.services.size(), plan.child.bed.c_str(),
                    plan.child.dds_profile.c_str());
      }
      ok = ok && host_ok;
    }
    return ok ? 0 : 3;
  }
  const std::string host = args.has("--host") ? args.get("--host") : host_name();
  const auto* h = launch::select_host(d, host);
  if (h == nullptr) {
    throw cli::UsageError(d.file + ": no host entry named or matching '" + host + "' (use --host)");
  }
  const bool drives = runs_coordinator(*h) && d.autostart_session;
  if (!settings.insecure &&
      !ensure_identities(
          settings.security_dir,
          launch::identities_for(d, *h, host_bed(*h), drives && !args.get_flag("--no-session")),
          args.get_flag("--check"))) {
    return 3;
  }
  const auto plan = plan_host(d, *h, settings, work.path());
  const auto& opts = plan.child;
  // Every configuration is validated before any process starts.
  if (!check_host(plan, d.file, drives)) return 3;
  if (args.get_flag("--check")) {
    std::printf("%s: ok (host %s, %zu services)\n", d.file.c_str(), h->name.c_str(),
                h->services.size());
    return 0;
  }
  launch::Supervisor supervisor(plan.services, opts);
  std::set<std::string> required;
  for (const auto& s : h->services) {
    if (s.required && !s.executable.empty()) required.insert(s.executable);
  }
  // The pairs that must match before therapy: between the services of every host of this bed (a
  // service the launcher may lose without stopping is still one the session needs while it runs).
  std::vector<std::string> bed_services;
  for (const auto& other : d.hosts) {
    if (launch::bed_of(d, other) != launch::bed_of(d, *h)) continue;
    for (const auto& s : other.services) {
      if (!s.executable.empty()) bed_services.push_back(s.executable);
    }
  }
  const auto pairs = access::required_pairs(bed_services);
  const bool drive_session =
      runs_coordinator(*h) && d.autostart_session && !args.get_flag("--no-session");

  node::install_signal_handlers();
  // Identifies this launch to its children (before any thread starts): a coordinator restarted
  // within it continues the session from its checkpoint; one of another launch does not.
  const std::string launch_id =
      h->name + ":" + std::to_string(::getpid()) + ":" + std::to_string(now_ns());
  ::setenv("REHAB_LAUNCH_ID", launch_id.c_str(), 1);
  print_line("launch", "deployment '" + d.name + "', host " + h->name + ", bed " + opts.bed +
                           ", domain " + std::to_string(opts.domain));
  std::unique_ptr<launch::SessionWatcher> watcher;
  if (drive_session) {
    dds::ParticipantOptions po;
    po.domain_id = opts.domain;
    po.bed_id = opts.bed;
    po.profiles_file = opts.dds_profiles_file;
    po.profile = plan.launcher_profile;
    po.name = "rehab-launch@" + opts.bed;
    po.insecure = settings.insecure;
    po.security_dir = settings.security_dir;
    po.identity =
        settings.insecure ? "" : access::identity_name(*access::find_role("therapist"), opts.bed);
    watcher = std::make_unique<launch::SessionWatcher>(po, false, true);
  }
  supervisor.start_all();
  int rc = 0;
  bool started = false;
  std::string failed;
  const auto startup_deadline =
      SteadyClock::now() + std::chrono::duration<double>(d.startup_timeout_s);
  constexpr auto kSettle = std::chrono::seconds(2);
  // A pair still unmatched this long after every service is healthy is recovered once (a fresh
  // participant of one side: Fast DDS 2.9 authenticates a peer only when it first discovers it);
  // still unmatched as long again after that, the start is refused with the pairs named.
  constexpr auto kPairBound = std::chrono::seconds(6);
  constexpr int kPairRecoveries = 3;
  auto healthy_since = SteadyClock::time_point::max();
  auto pairs_waiting_since = SteadyClock::time_point::max();
  int pair_recoveries = 0;
  bool pairs_reported = false;
  std::string start_refusal;  // the coordinator's last answer to a start it did not accept
  while (!node::shutdown_requested()) {
    supervisor.poll(50);
    if (supervisor.required_service_failed(failed)) {
      print_line("launch", "required service " + failed + " failed; stopping");
      rc = 1;
      break;
    }
    if (!watcher) continue;
    if (!started) {
      std::string missing;
      // Healthy for a while, not once: discovery (with DDS Security, the handshakes of every pair
      // of participants, which load the CPU) settles before therapy starts.
      const bool healthy =
          watcher->wait_for_services(required, std::chrono::milliseconds(0), missing);
      if (!healthy)
        healthy_since = SteadyClock::time_point::max();
      else if (healthy_since == SteadyClock::time_point::max())
        healthy_since = SteadyClock::now();
      std::vector<launch::PairStatus> pair_status;
      bool pairs_ok = true;
      if (healthy) {
        const auto reports = watcher->endpoint_reports();
        pair_status = launch::check_pairs(pairs, reports);
        pairs_ok = std::all_of(pair_status.begin(), pair_status.end(),
                               [](const auto& p) { return p.matched(); });
        // The bound runs once every service of the bed has reported (another host's may start
        // later).
        const bool all_reported =
            std::all_of(bed_services.begin(), bed_services.end(),
                        [&](const std::string& s) { return reports.count(s) != 0; });
        if (pairs_ok || !all_reported) {
          pairs_waiting_since = SteadyClock::time_point::max();
        } else if (pairs_waiting_since == SteadyClock::time_point::max()) {
          pairs_waiting_since = SteadyClock::now();
        }
      }
      if (healthy && !pairs_ok && SteadyClock::now() - pairs_waiting_since >= kPairBound) {
        const auto unmatched = launch::describe_unmatched(pair_status);
        if (pair_recoveries >= kPairRecoveries) {
          print_line("launch", "start refused: writer-reader pairs still unmatched after " +
                                   std::to_string(kPairRecoveries) +
                                   " fresh participants: " + unmatched);
          rc = 1;
          break;
        }
        // A fresh participant for one side of each pair (the fewest services, of this host).
        std::vector<std::string> local;
        for (const auto& s : bed_services) {
          if (supervisor.runs(s)) local.push_back(s);
        }
        std::vector<access::Pair> remote_only;
        const auto restart = launch::choose_restarts(pair_status, local, &remote_only);
        if (!remote_only.empty()) {
          print_line(
              "launch",
              "start refused: writer-reader pairs unmatched between services of other hosts: " +
                  unmatched);
          rc = 1;
          break;
        }
        for (const auto& name : restart) {
          supervisor.restart_service(
              name, "writer-reader pairs unmatched " +
                        std::to_string(
                            std::chrono::duration_cast<std::chrono::seconds>(kPairBound).count()) +
                        " s after every service was healthy: " + unmatched);
        }
        ++pair_recoveries;
        pairs_waiting_since = SteadyClock::time_point::max();
        healthy_since = SteadyClock::time_point::max();
        continue;
      }
      if (healthy && pairs_ok && !pairs_reported) {
        print_line("launch", "all " + std::to_string(pairs.size()) +
                                 " required writer-reader pairs matched" +
                                 (settings.insecure ? "" : " (every participant authenticated)"));
        pairs_reported = true;
      }
      if (healthy && pairs_ok && SteadyClock::now() - healthy_since >= kSettle) {
        // The coordinator's answer decides: it refuses a start while it has not heard every
        // required service itself, and then we try again (until the startup deadline).
        const auto answer =
            watcher->send_confirmed(msg::CMD_START, 0, msg::STIM_OFF, 3, std::chrono::seconds(2));
        if (answer.accepted) {
          print_line("launch", "all services healthy; starting the session");
          started = true;
        } else {
          start_refusal = !answer.answered ? std::string("the coordinator did not answer the start")
                                           : answer.text;
          print_line("launch", start_refusal + "; trying again");
          healthy_since = SteadyClock::time_point::max();
        }
      } else if (SteadyClock::now() > startup_deadline) {
        std::string why = missing.empty() ? start_refusal : missing;
        if (missing.empty() && !pairs_ok)
          why = "writer-reader pairs unmatched: " + launch::describe_unmatched(pair_status);
        print_line("launch", "services not healthy after " +
                                 std::to_string(static_cast<int>(d.startup_timeout_s)) +
                                 " s: " + why);
        rc = 1;
        break;
      }
      continue;
    }
    const auto phase = watcher->phase();
    if (d.exit_when_session_ends && (phase == msg::PHASE_FAULTED || phase == msg::PHASE_ESTOPPED ||
                                     phase == msg::PHASE_CALIBRATION_FAILED)) {
      // Unattended run: nobody will reset it, so report and stop (a therapist station would not).
      print_line("launch", std::string("session ") + launch::phase_name(phase) + ": " +
                               watcher->state().reason() + "; stopping the services");
      rc = 1;
      for (int i = 0; i < 10; ++i) supervisor.poll(50);
      break;
    }
    if (d.exit_when_session_ends && (phase == msg::PHASE_FINISHED || phase == msg::PHASE_STOPPED)) {
      print_line("launch",
                 std::string("session ") + launch::phase_name(phase) + "; stopping the services");
      // Let the recorder take the last outcome and state before it is stopped.
      for (int i = 0; i < 10; ++i) supervisor.poll(50);
      break;
    }
  }
  if (node::shutdown_requested())
    print_line("launch", "stop requested; stopping the services in order");
  // No DDS entity of the launcher stays alive while the services leave (watcher.hpp, close()).
  if (watcher) watcher->close();
  supervisor.stop_all();
  if (watcher) {
    watcher->print_summary();
    const auto path = watcher->recording_path();
    if (!path.empty()) std::printf("Session recording: %s\n", path.c_str());
    const auto phase = watcher->phase();
    if (started && d.exit_when_session_ends && phase != msg::PHASE_FINISHED && rc == 0 &&
        !node::shutdown_requested()) {
      rc = 1;
    }
  }
  return rc;
}

int cmd_session(int argc, char** argv) {
  cli::ArgParser args(
      "rehab session",
      "Send a therapist command to a bed's coordinator and print its answer (from the\n"
      "audit trail). Exit 0 when accepted, 1 when rejected or unanswered.\n"
      "ACTION: start | pause | resume | stop | reset | calibrate | set-vt MM_S | set-tt S |\n"
      "        set-emg-scale X | set-pain-threshold P | set-stim-mode "
      "off|pain_relief|massage|relax |\n"
      "        set-stim-activation automatic|manual");
  args.positional("ACTION", "what to do");
  args.positional("VALUE", "value for the set-* actions", false);
  add_target_options(args);
  if (!args.parse(argc, argv)) return 0;
  const auto action = args.get("ACTION");
  // event: the command's name in the coordinator's audit trail (its answer).
  struct Entry {
    const char* name;
    msg::ControlCommand cmd;
    bool needs_value;
  };
  const Entry table[] = {{"start", msg::CMD_START, false},
                         {"pause", msg::CMD_PAUSE, false},
                         {"resume", msg::CMD_RESUME, false},
                         {"stop", msg::CMD_STOP, false},
                         {"reset", msg::CMD_RESET_ESTOP, false},
                         {"calibrate", msg::CMD_CALIBRATE, false},
                         {"set-vt", msg::CMD_SET_VELOCITY_THRESHOLD_MM_S, true},
                         {"set-tt", msg::CMD_SET_WAIT_LIMIT_S, true},
                         {"set-emg-scale", msg::CMD_SET_EMG_THRESHOLD_SCALE, true},
                         {"set-pain-threshold", msg::CMD_SET_PAIN_THRESHOLD, true},
                         {"set-stim-mode", msg::CMD_SET_MANUAL_STIM_MODE, true},
                         {"set-stim-activation", msg::CMD_SET_STIM_ACTIVATION, true}};
  for (const auto& e : table) {
    if (action != e.name) continue;
    double value = 0;
    msg::StimMode mode = msg::STIM_OFF;
    msg::StimActivation activation = msg::STIM_ACTIVATION_AUTOMATIC;
    if (e.needs_value) {
      if (!args.has("VALUE")) throw cli::UsageError(action + " needs a VALUE");
      if (e.cmd == msg::CMD_SET_MANUAL_STIM_MODE) {
        const auto v = args.get("VALUE");
        if (v == "off")
          mode = msg::STIM_OFF;
        else if (v == "pain_relief")
          mode = msg::STIM_PAIN_RELIEF;
        else if (v == "massage")
          mode = msg::STIM_MASSAGE;
        else if (v == "relax")
          mode = msg::STIM_RELAX;
        else
          throw cli::UsageError("set-stim-mode: '" + v +
                                "' is not one of off, pain_relief, massage, relax");
      } else if (e.cmd == msg::CMD_SET_STIM_ACTIVATION) {
        const auto v = args.get("VALUE");
        if (v == "automatic")
          activation = msg::STIM_ACTIVATION_AUTOMATIC;
        else if (v == "manual")
          activation = msg::STIM_ACTIVATION_MANUAL;
        else
          throw cli::UsageError("set-stim-activation: '" + v + "' is not automatic or manual");
      } else {
        value = args.get_double("VALUE", -1e9, 1e9);
      }
    }
    launch::SessionWatcher w(target_options(args, "rehab-session", "therapist"), false, false);
    const auto answer =
        w.send_confirmed(e.cmd, value, mode, 3, std::chrono::seconds(3), activation);
    if (!answer.answered) {
      std::fprintf(stderr,
                   "rehab session: %s: no answer from a coordinator of bed %s on domain %s (sent 3 "
                   "times, 3 s apart)\n",
                   action.c_str(), args.get("--bed").c_str(), args.get("--domain").c_str());
      return 1;
    }
    // Accepted or refused: the answer's typed verdict; its text is the coordinator's words.
    std::fprintf(answer.accepted ? stdout : stderr, "bed %s: %s\n", args.get("--bed").c_str(),
                 answer.text.c_str());
    return answer.accepted ? 0 : 1;
  }
  throw cli::UsageError("unknown action '" + action + "' (see 'rehab session --help')");
}

int cmd_estop(int argc, char** argv) {
  cli::ArgParser args(
      "rehab estop",
      "Engage the emergency stop of a bed: every actuator goes to its safe state\n"
      "(stimulator off, robot safe) and stays there, latched, until --reset. Exits 0\n"
      "only when both actuators reported their safe state (within 3 s).");
  args.flag("--reset", "release the latched emergency stop (actuators stay disarmed until armed)");
  args.option("--reason", "TEXT", "why (recorded)", std::string("operator request"));
  add_target_options(args);
  if (!args.parse(argc, argv)) return 0;
  launch::SessionWatcher w(target_options(args, "rehab-estop", "therapist"), false, false);
  const bool engage = !args.get_flag("--reset");
  std::string report;
  if (!w.send_estop(engage, args.get("--reason"), report)) {
    std::fprintf(stderr, "rehab estop: bed %s, domain %s: %s %s\n", args.get("--bed").c_str(),
                 args.get("--domain").c_str(), engage ? "emergency stop sent but" : "reset sent;",
                 report.c_str());
    return 1;
  }
  std::printf("emergency stop %s for bed %s: %s\n", engage ? "ENGAGED" : "reset",
              args.get("--bed").c_str(), report.c_str());
  return 0;
}

// A handshake takes well under a second on a quiet host and a few seconds on a loaded one; Fast
// DDS resends a handshake request with growing intervals meanwhile.
constexpr std::chrono::milliseconds kHandshakeStall{15000};

int cmd_monitor(int argc, char** argv) {
  cli::ArgParser args("rehab monitor",
                      "Watch session state, events, safety events and health (read-only).");
  add_target_options(args);
  args.flag("--all", "watch every bed of the domain");
  args.flag("--replay", "watch a replayed recording (partition replay:<bed>, `rehab replay`)");
  args.option("--duration", "S", "stop after S seconds (default: until Ctrl-C)");
  if (!args.parse(argc, argv)) return 0;
  node::install_signal_handlers();
  auto o = target_options(args, "rehab-monitor", args.get_flag("--replay") ? "monitor" : "observer",
                          args.get_flag("--all"));
  if (args.get_flag("--replay")) o.partition_kind = "replay";
  launch::SessionWatcher w(o, args.get_flag("--all"), true);
  const auto end = args.has("--duration")
                       ? SteadyClock::now() +
                             std::chrono::duration<double>(args.get_double("--duration", 0, 1e6))
                       : SteadyClock::time_point::max();
  auto next_check = SteadyClock::now();
  while (!node::shutdown_requested() && SteadyClock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (SteadyClock::now() < next_check) continue;
    next_check = SteadyClock::now() + std::chrono::seconds(1);
    // A handshake that never ends would hide that peer's bed or service for the whole run.
    if (const auto stuck = w.renew_if_unauthenticated(kHandshakeStall); !stuck.empty()) {
      print_line("monitor", "DDS Security handshake with " + stuck + " never ended (" +
                                std::to_string(kHandshakeStall.count() / 1000) +
                                " s): joined again with a fresh participant");
    }
  }
  w.print_summary();
  return 0;
}

}  // namespace

#ifdef REHAB_HAVE_REPLAY
int cmd_replay(int argc, char** argv);
#endif

int cli_main(int argc, char** argv) {
  const std::string name = argc > 0 ? argv[0] : "";
  const std::string program = "rehab " + name;
  return cli::guarded_main(program, [&] {
    if (name == "launch") return cmd_launch(argc, argv);
    if (name == "session") return cmd_session(argc, argv);
    if (name == "estop") return cmd_estop(argc, argv);
    if (name == "monitor") return cmd_monitor(argc, argv);
#ifdef REHAB_HAVE_REPLAY
    if (name == "replay") return cmd_replay(argc, argv);
#endif
    throw cli::UsageError("unknown command");
  });
}

}  // namespace rehab::system_cli
