// Starts the services of one host as child processes, prefixes their output with the service
// name, restarts them by policy, and stops them in order. Children run in their own process
// group (a terminal's Ctrl-C reaches only the launcher, which then stops them in order) and die
// with the launcher if it is killed (PR_SET_PDEATHSIG), so no process is ever orphaned.
#pragma once

#include <sys/types.h>

#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "deployment.hpp"
#include "rehab/common/time.hpp"

namespace rehab::launch {

// Thread-safe line output shared by the supervisor and the session monitor.
void print_line(const std::string& prefix, const std::string& line);

struct ChildOptions {
  std::string bin_dir;
  std::string bed;
  int domain = 0;
  std::string dds_profile;
  std::string dds_profiles_file;  // "" = the services' default
  // DDS Security: the identity store or host bundle every service runs from (each as its own
  // identity, identity_of()), or the development switch (no security, this host only).
  std::string security_dir;
  bool insecure = false;
};

class Supervisor {
 public:
  Supervisor(std::vector<ServiceEntry> services, ChildOptions options);
  ~Supervisor();

  void start_all();
  // Reads output, reaps and restarts; returns within ~timeout.
  void poll(int timeout_ms);
  // Ordered stop; returns when every child has exited.
  void stop_all();
  // Kills (SIGKILL) one service's process — for fault injection through the launcher.
  bool kill_service(const std::string& name, int signal);
  // Stops one service (SIGTERM) and starts it again whatever its restart policy: a fresh
  // participant, e.g. for a pair of participants whose security handshake never completed.
  bool restart_service(const std::string& name, const std::string& why);
  bool runs(const std::string& name) const;
  // A required service that exited and will not be restarted.
  bool required_service_failed(std::string& which) const;
  int running_count() const;
  std::vector<std::string> argv_for(const ServiceEntry& e, bool no_shared_memory) const;

 private:
  struct Child {
    ServiceEntry entry;
    pid_t pid = -1;
    int out_fd = -1;
    std::string partial;
    int restarts = 0;
    bool failed_permanently = false;
    bool stopping = false;
    SteadyClock::time_point restart_at{};
    bool restart_pending = false;
    bool restart_requested = false;
  };
  void spawn(Child& c);
  void drain(Child& c, bool flush_partial);
  void on_exit(Child& c, int status);
  void stop_group(ServiceKind kind);

  std::vector<Child> children_;
  ChildOptions options_;
  bool stopping_ = false;
};

}  // namespace rehab::launch
