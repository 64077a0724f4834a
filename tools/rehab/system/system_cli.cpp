// rehab launch | session | estop | monitor — the system-level subcommands.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <set>
#include <thread>

#include "deployment.hpp"
#include "rehab/common/cli.hpp"
#include "rehab/common/node.hpp"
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

// Runs `argv --check-config`; returns "" or its error output.
std::string check_config(const std::vector<std::string>& argv) {
  int fds[2];
  if (::pipe(fds) != 0) return "pipe failed";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    ::close(fds[0]);
    std::vector<char*> cargv;
    for (const auto& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
    cargv.push_back(const_cast<char*>("--check-config"));
    cargv.push_back(nullptr);
    ::execv(cargv[0], cargv.data());
    std::fprintf(stderr, "cannot run %s\n", cargv[0]);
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
  return out.empty() ? "configuration check failed" : out;
}

void add_target_options(cli::ArgParser& args) {
  args.option("--bed", "ID", "bed (session) id", std::string("bed1"));
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles (default: deploy/dds/profiles.xml)");
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
}

dds::ParticipantOptions target_options(const cli::ArgParser& args, const std::string& who) {
  dds::ParticipantOptions o;
  o.domain_id = args.get_int("--domain", 0, 232);
  o.bed_id = args.get("--bed");
  o.profiles_file = args.get("--dds-profiles");
  o.profile = args.get("--dds-profile");
  o.name = who;
  return o;
}

int cmd_launch(int argc, char** argv) {
  cli::ArgParser args("rehab launch",
                      "Start the services of a deployment that belong to this host, supervise them,\n"
                      "and stop them in order on Ctrl-C / SIGTERM (actuator bridges last, after they\n"
                      "commanded their safe state). With a session in the deployment, start it, show\n"
                      "progress and a per-repetition summary at the end.");
  args.positional("DEPLOYMENT", "deployment file (JSON), e.g. deploy/single_host.json");
  args.option("--host", "NAME", "the deployment host to run (default: matched by host name)");
  args.option("--domain", "N", "override the deployment's DDS domain");
  args.option("--bed", "ID", "override the deployment's bed id");
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles for every service");
  args.flag("--no-session", "only run the services: do not start or wait for a session");
  args.flag("--check", "validate the deployment and every service configuration, then exit");
  if (!args.parse(argc, argv)) return 0;
  auto d = launch::load_deployment(args.get("DEPLOYMENT"));
  if (args.has("--domain")) d.domain = args.get_int("--domain", 0, 232);
  if (args.has("--bed")) d.bed = args.get("--bed");
  const std::string host = args.has("--host") ? args.get("--host") : host_name();
  const auto* h = launch::select_host(d, host);
  if (h == nullptr) {
    throw cli::UsageError(d.file + ": no host entry named or matching '" + host + "' (use --host)");
  }
  launch::ChildOptions opts{bin_dir(), d.bed, d.domain, d.dds_profile, args.get("--dds-profiles")};
  launch::Supervisor supervisor(h->services, opts);
  // Every configuration is validated before any process starts.
  bool config_ok = true;
  for (const auto& s : h->services) {
    const auto exe = opts.bin_dir + "/" + s.executable;
    if (!fs::exists(exe)) {
      std::fprintf(stderr, "rehab launch: %s: service %s: executable %s not found (build the project)\n",
                   d.file.c_str(), s.name.c_str(), exe.c_str());
      config_ok = false;
      continue;
    }
    const auto err = check_config(supervisor.argv_for(s));
    if (!err.empty()) {
      std::fprintf(stderr, "rehab launch: service %s: %s\n", s.name.c_str(), err.c_str());
      config_ok = false;
    }
  }
  if (!config_ok) return 3;
  if (args.get_flag("--check")) {
    std::printf("%s: ok (host %s, %zu services)\n", d.file.c_str(), h->name.c_str(), h->services.size());
    return 0;
  }
  bool runs_coordinator = false;
  std::set<std::string> required;
  for (const auto& s : h->services) {
    if (s.executable == "aan_coordinator") runs_coordinator = true;
    if (s.required) required.insert(s.executable);
  }
  const bool drive_session = runs_coordinator && d.autostart_session && !args.get_flag("--no-session");

  node::install_signal_handlers();
  print_line("launch", "deployment '" + d.name + "', host " + h->name + ", bed " + d.bed + ", domain " +
                           std::to_string(d.domain));
  std::unique_ptr<launch::SessionWatcher> watcher;
  if (drive_session) {
    dds::ParticipantOptions po;
    po.domain_id = d.domain;
    po.bed_id = d.bed;
    po.profiles_file = args.get("--dds-profiles");
    po.profile = d.dds_profile;
    po.name = "rehab-launch@" + d.bed;
    watcher = std::make_unique<launch::SessionWatcher>(po, false, true);
  }
  supervisor.start_all();
  int rc = 0;
  bool started = false;
  std::string failed;
  const auto startup_deadline = SteadyClock::now() + std::chrono::duration<double>(d.startup_timeout_s);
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
      if (watcher->wait_for_services(required, std::chrono::milliseconds(0), missing)) {
        print_line("launch", "all services healthy; starting the session");
        if (!watcher->send(msg::CMD_START)) print_line("launch", "warning: START not acknowledged");
        started = true;
      } else if (SteadyClock::now() > startup_deadline) {
        print_line("launch", "services not healthy after " + std::to_string(static_cast<int>(d.startup_timeout_s)) +
                                 " s: " + missing);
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
      print_line("launch", std::string("session ") + launch::phase_name(phase) + "; stopping the services");
      // Let the recorder take the last outcome and state before it is stopped.
      for (int i = 0; i < 10; ++i) supervisor.poll(50);
      break;
    }
  }
  if (node::shutdown_requested()) print_line("launch", "stop requested; stopping the services in order");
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
  cli::ArgParser args("rehab session",
                      "Send a therapist command to a bed's coordinator.\n"
                      "ACTION: start | pause | resume | stop | reset | calibrate | set-vt MM_S | set-tt S |\n"
                      "        set-emg-scale X | set-pain-threshold P | set-stim-mode off|pain_relief|massage|relax");
  args.positional("ACTION", "what to do");
  args.positional("VALUE", "value for the set-* actions", false);
  add_target_options(args);
  if (!args.parse(argc, argv)) return 0;
  const auto action = args.get("ACTION");
  struct Entry { const char* name; msg::ControlCommand cmd; bool needs_value; };
  const Entry table[] = {{"start", msg::CMD_START, false}, {"pause", msg::CMD_PAUSE, false},
                         {"resume", msg::CMD_RESUME, false}, {"stop", msg::CMD_STOP, false},
                         {"reset", msg::CMD_RESET_ESTOP, false},
                         {"calibrate", msg::CMD_CALIBRATE, false},
                         {"set-vt", msg::CMD_SET_VELOCITY_THRESHOLD_MM_S, true},
                         {"set-tt", msg::CMD_SET_WAIT_LIMIT_S, true},
                         {"set-emg-scale", msg::CMD_SET_EMG_THRESHOLD_SCALE, true},
                         {"set-pain-threshold", msg::CMD_SET_PAIN_THRESHOLD, true},
                         {"set-stim-mode", msg::CMD_SET_MANUAL_STIM_MODE, true}};
  for (const auto& e : table) {
    if (action != e.name) continue;
    double value = 0;
    msg::StimMode mode = msg::STIM_OFF;
    if (e.needs_value) {
      if (!args.has("VALUE")) throw cli::UsageError(action + " needs a VALUE");
      if (e.cmd == msg::CMD_SET_MANUAL_STIM_MODE) {
        const auto v = args.get("VALUE");
        if (v == "off") mode = msg::STIM_OFF;
        else if (v == "pain_relief") mode = msg::STIM_PAIN_RELIEF;
        else if (v == "massage") mode = msg::STIM_MASSAGE;
        else if (v == "relax") mode = msg::STIM_RELAX;
        else throw cli::UsageError("set-stim-mode: '" + v + "' is not one of off, pain_relief, massage, relax");
      } else {
        value = args.get_double("VALUE", -1e9, 1e9);
      }
    }
    launch::SessionWatcher w(target_options(args, "rehab-session"), false, false);
    if (!w.send(e.cmd, value, mode)) {
      std::fprintf(stderr, "rehab session: no coordinator of bed %s on domain %s acknowledged\n",
                   args.get("--bed").c_str(), args.get("--domain").c_str());
      return 1;
    }
    std::printf("sent %s to bed %s\n", action.c_str(), args.get("--bed").c_str());
    return 0;
  }
  throw cli::UsageError("unknown action '" + action + "' (see 'rehab session --help')");
}

int cmd_estop(int argc, char** argv) {
  cli::ArgParser args("rehab estop",
                      "Engage the emergency stop of a bed: every actuator goes to its safe state\n"
                      "(stimulator off, robot safe) and stays there, latched, until --reset. Exits 0\n"
                      "only when both actuators reported their safe state (within 3 s).");
  args.flag("--reset", "release the latched emergency stop (actuators stay disarmed until armed)");
  args.option("--reason", "TEXT", "why (recorded)", std::string("operator request"));
  add_target_options(args);
  if (!args.parse(argc, argv)) return 0;
  launch::SessionWatcher w(target_options(args, "rehab-estop"), false, false);
  const bool engage = !args.get_flag("--reset");
  std::string report;
  if (!w.send_estop(engage, args.get("--reason"), report)) {
    std::fprintf(stderr, "rehab estop: bed %s, domain %s: %s %s\n", args.get("--bed").c_str(),
                 args.get("--domain").c_str(), engage ? "emergency stop sent but" : "reset sent;", report.c_str());
    return 1;
  }
  std::printf("emergency stop %s for bed %s: %s\n", engage ? "ENGAGED" : "reset", args.get("--bed").c_str(),
              report.c_str());
  return 0;
}

int cmd_monitor(int argc, char** argv) {
  cli::ArgParser args("rehab monitor",
                      "Watch session state, events, safety events and health (read-only).");
  add_target_options(args);
  args.flag("--all", "watch every bed of the domain");
  args.option("--duration", "S", "stop after S seconds (default: until Ctrl-C)");
  if (!args.parse(argc, argv)) return 0;
  node::install_signal_handlers();
  auto o = target_options(args, "rehab-monitor");
  launch::SessionWatcher w(o, args.get_flag("--all"), true);
  const auto end = args.has("--duration")
                       ? SteadyClock::now() + std::chrono::duration<double>(args.get_double("--duration", 0, 1e6))
                       : SteadyClock::time_point::max();
  while (!node::shutdown_requested() && SteadyClock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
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
