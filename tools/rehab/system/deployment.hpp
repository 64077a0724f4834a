// Deployment files: which services run on which host, with which configuration.
#pragma once

#include <string>
#include <vector>

#include "rehab/common/config.hpp"

namespace rehab::launch {

enum class RestartPolicy { kNever, kOnFailure, kAlways };
// Stop order: services first (reverse start order), then actuator bridges (after they have
// commanded their safe state), then devices (the simulator, so the bridges' last commands land).
enum class ServiceKind { kService, kActuator, kDevice };

struct ServiceEntry {
  std::string name;
  std::string executable;            // in the folder of the rehab binary
  std::string config;                // absolute (resolved against the deployment file)
  std::vector<std::string> args;
  RestartPolicy restart = RestartPolicy::kNever;
  int max_restarts = 0;
  ServiceKind kind = ServiceKind::kService;
  bool required = true;              // the session cannot run without it
};

struct HostEntry {
  std::string name;
  std::vector<std::string> match;    // host names that run this part ("*" = any)
  std::vector<ServiceEntry> services;
};

struct Deployment {
  std::string file;
  std::string name;
  int domain = 0;
  std::string bed;
  std::string dds_profile;
  std::vector<HostEntry> hosts;
  // The session the launcher drives after start-up (absent: just run the services).
  bool autostart_session = false;
  bool exit_when_session_ends = false;
  double startup_timeout_s = 20;
};

Deployment load_deployment(const std::string& file);
const HostEntry* select_host(const Deployment& d, const std::string& host_name);
const char* to_string(ServiceKind k);

}  // namespace rehab::launch
