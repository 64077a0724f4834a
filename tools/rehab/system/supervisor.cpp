#include "supervisor.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <thread>

#include "rehab/common/node.hpp"

namespace rehab::launch {
namespace {
std::mutex g_print_mutex;
constexpr auto kStopGrace = std::chrono::seconds(4);
}  // namespace

void print_line(const std::string& prefix, const std::string& line) {
  std::lock_guard<std::mutex> lock(g_print_mutex);
  std::fprintf(stdout, "%-18s %s\n", ("[" + prefix + "]").c_str(), line.c_str());
  std::fflush(stdout);
}

Supervisor::Supervisor(std::vector<ServiceEntry> services, ChildOptions options)
    : options_(std::move(options)) {
  for (auto& s : services) {
    Child c;
    c.entry = std::move(s);
    children_.push_back(std::move(c));
  }
}

Supervisor::~Supervisor() { stop_all(); }

std::vector<std::string> Supervisor::argv_for(const ServiceEntry& e, bool no_shared_memory) const {
  if (!e.command.empty()) {
    auto argv = e.command;
    argv.insert(argv.end(), e.args.begin(), e.args.end());
    return argv;
  }
  std::vector<std::string> argv{options_.bin_dir + "/" + e.executable,
                                "--config",
                                e.config,
                                "--bed",
                                options_.bed,
                                "--domain",
                                std::to_string(options_.domain),
                                "--dds-profile",
                                e.dds_profile.empty() ? options_.dds_profile : e.dds_profile};
  if (!options_.dds_profiles_file.empty()) {
    argv.push_back("--dds-profiles");
    argv.push_back(options_.dds_profiles_file);
  }
  if (options_.insecure) {
    argv.push_back("--insecure");
  } else {
    argv.push_back("--security");
    argv.push_back(options_.security_dir);
    argv.push_back("--identity");
    argv.push_back(identity_of(e, options_.bed));
  }
  // A service this launcher restarts may ask to be restarted after a freeze (node.hpp).
  if (e.restart != RestartPolicy::kNever && e.max_restarts > 0)
    argv.push_back("--restart-after-freeze");
  // A restarted service never takes a shared-memory port again (node.cpp, --no-shared-memory).
  if (no_shared_memory) argv.push_back("--no-shared-memory");
  argv.insert(argv.end(), e.args.begin(), e.args.end());
  return argv;
}

void Supervisor::spawn(Child& c) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0)
    throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  const auto argv = argv_for(c.entry, c.restarts > 0 && c.entry.command.empty());
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    ::setpgid(0, 0);
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    // Our tools started as commands (rehab monitor) take their security from here.
    if (options_.insecure) {
      ::setenv("REHAB_INSECURE", "1", 1);
    } else {
      ::setenv("REHAB_SECURITY_DIR", options_.security_dir.c_str(), 1);
      const auto id = identity_of(c.entry, options_.bed);
      if (!id.empty()) ::setenv("REHAB_IDENTITY", id.c_str(), 1);
    }
    std::vector<char*> cargv;
    for (const auto& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
    cargv.push_back(nullptr);
    // A command names its program as a path or a name looked up in PATH.
    ::execvp(cargv[0], cargv.data());
    std::fprintf(stderr, "cannot start %s: %s\n", cargv[0], std::strerror(errno));
    ::_exit(127);
  }
  ::close(fds[1]);
  ::fcntl(fds[0], F_SETFL, O_NONBLOCK);
  c.pid = pid;
  c.out_fd = fds[0];
  c.stopping = false;
  print_line("launch", "started " + c.entry.name + " (pid " + std::to_string(pid) + ")");
}

void Supervisor::start_all() {
  for (auto& c : children_) {
    spawn(c);
    // A short stagger keeps discovery traffic from arriving all at once.
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

void Supervisor::drain(Child& c, bool flush_partial) {
  if (c.out_fd < 0) return;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(c.out_fd, buf, sizeof(buf));
    if (n > 0) {
      c.partial.append(buf, static_cast<std::size_t>(n));
      std::size_t pos;
      while ((pos = c.partial.find('\n')) != std::string::npos) {
        print_line(c.entry.name, c.partial.substr(0, pos));
        c.partial.erase(0, pos + 1);
      }
      continue;
    }
    if (n == 0) {  // writer closed: the child is gone
      if (!c.partial.empty()) print_line(c.entry.name, c.partial);
      c.partial.clear();
      ::close(c.out_fd);
      c.out_fd = -1;
    }
    break;
  }
  if (flush_partial && !c.partial.empty()) {
    print_line(c.entry.name, c.partial);
    c.partial.clear();
  }
}

void Supervisor::on_exit(Child& c, int status) {
  drain(c, true);
  c.pid = -1;
  std::string how = WIFEXITED(status)
                        ? "exited with status " + std::to_string(WEXITSTATUS(status))
                        : std::string("killed by signal ") + std::to_string(WTERMSIG(status));
  if (WIFEXITED(status) && WEXITSTATUS(status) == node::kExitRestart)
    how += " (it asked to be restarted)";
  const bool failed = !(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  if (c.restart_requested && !stopping_) {
    c.restart_requested = false;
    c.stopping = false;
    c.restart_pending = true;
    c.restart_at = SteadyClock::now() + std::chrono::milliseconds(300);
    print_line("launch",
               c.entry.name + " stopped (" + how + "); starting it again as asked" +
                   (c.entry.command.empty() ? ", over UDPv4 only (no shared memory)" : ""));
    ++c.restarts;  // the new process takes no shared-memory port (node.cpp)
    return;
  }
  if (stopping_ || c.stopping) {
    print_line("launch", c.entry.name + " stopped (" + how + ")");
    return;
  }
  const bool restart = c.entry.restart == RestartPolicy::kAlways ||
                       (c.entry.restart == RestartPolicy::kOnFailure && failed);
  if (restart && c.restarts < c.entry.max_restarts) {
    ++c.restarts;
    c.restart_pending = true;
    c.restart_at = SteadyClock::now() + std::chrono::milliseconds(300);
    print_line("launch",
               c.entry.name + " " + how + "; restarting (" + std::to_string(c.restarts) + "/" +
                   std::to_string(c.entry.max_restarts) + ")" +
                   (c.entry.command.empty() ? ", over UDPv4 only (no shared memory)" : ""));
  } else {
    c.failed_permanently = failed;
    print_line("launch", c.entry.name + " " + how + (restart ? "; restart limit reached" : ""));
  }
}

void Supervisor::poll(int timeout_ms) {
  std::vector<pollfd> fds;
  for (auto& c : children_) {
    if (c.out_fd >= 0) fds.push_back({c.out_fd, POLLIN, 0});
  }
  if (!fds.empty())
    ::poll(fds.data(), fds.size(), timeout_ms);
  else
    std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
  for (auto& c : children_) drain(c, false);
  for (auto& c : children_) {
    if (c.pid <= 0) continue;
    int status = 0;
    if (::waitpid(c.pid, &status, WNOHANG) == c.pid) on_exit(c, status);
  }
  for (auto& c : children_) {
    if (c.restart_pending && !stopping_ && SteadyClock::now() >= c.restart_at) {
      c.restart_pending = false;
      spawn(c);
    }
  }
}

void Supervisor::stop_group(ServiceKind kind) {
  std::vector<Child*> group;
  for (auto it = children_.rbegin(); it != children_.rend(); ++it) {
    if (it->entry.kind == kind && it->pid > 0) group.push_back(&*it);
  }
  for (auto* c : group) {
    c->stopping = true;
    ::kill(c->pid, SIGTERM);
  }
  const auto deadline = SteadyClock::now() + kStopGrace;
  for (;;) {
    bool any = false;
    for (auto* c : group) {
      if (c->pid <= 0) continue;
      drain(*c, false);
      int status = 0;
      if (::waitpid(c->pid, &status, WNOHANG) == c->pid)
        on_exit(*c, status);
      else
        any = true;
    }
    if (!any) break;
    if (SteadyClock::now() > deadline) {
      for (auto* c : group) {
        if (c->pid > 0) {
          print_line("launch", c->entry.name + " did not stop in time: SIGKILL");
          ::kill(-c->pid, SIGKILL);
          ::kill(c->pid, SIGKILL);
          int status = 0;
          ::waitpid(c->pid, &status, 0);
          on_exit(*c, status);
        }
      }
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

void Supervisor::stop_all() {
  if (running_count() == 0) return;
  stopping_ = true;
  stop_group(ServiceKind::kService);
  stop_group(ServiceKind::kActuator);
  stop_group(ServiceKind::kDevice);
  stop_group(ServiceKind::kInfrastructure);
}

bool Supervisor::kill_service(const std::string& name, int signal) {
  for (auto& c : children_) {
    if (c.entry.name == name && c.pid > 0) return ::kill(c.pid, signal) == 0;
  }
  return false;
}

bool Supervisor::restart_service(const std::string& name, const std::string& why) {
  for (auto& c : children_) {
    if ((c.entry.name != name && c.entry.executable != name) || c.pid <= 0) continue;
    print_line("launch", "restarting " + c.entry.name + ": " + why);
    c.restart_requested = true;
    c.stopping = true;
    return ::kill(c.pid, SIGTERM) == 0;
  }
  return false;
}

bool Supervisor::runs(const std::string& name) const {
  for (const auto& c : children_) {
    if (c.entry.name == name || c.entry.executable == name) return true;
  }
  return false;
}

bool Supervisor::required_service_failed(std::string& which) const {
  for (const auto& c : children_) {
    if (c.entry.required && c.failed_permanently) {
      which = c.entry.name;
      return true;
    }
  }
  return false;
}

int Supervisor::running_count() const {
  int n = 0;
  for (const auto& c : children_) n += (c.pid > 0 || c.restart_pending) ? 1 : 0;
  return n;
}

}  // namespace rehab::launch
