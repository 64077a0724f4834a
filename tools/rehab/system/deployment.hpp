// Deployment files: which services run on which host, with which configuration and DDS profile.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"

namespace rehab::launch {

enum class RestartPolicy { kNever, kOnFailure, kAlways };
// Stop order: services first (reverse start order), then actuator bridges (after they have
// commanded their safe state), then devices (the simulator, so the bridges' last commands land),
// then infrastructure (a program every other participant needs until the end).
enum class ServiceKind { kService, kActuator, kDevice, kInfrastructure };

// ${NAME} values: the environment first, then the host's "variables", then the deployment's.
using Variables = std::map<std::string, std::string>;

struct ServiceEntry {
  std::string name;
  std::string executable;  // in the folder of the rehab binary ("" for a command)
  std::string config;      // absolute (resolved against the deployment file)
  std::vector<std::string> args;
  // A program that is not a Hybrid Rehab service (a monitoring station's
  // `rehab monitor`): run as given, after ${NAME} expansion, without --config/--bed/--domain.
  std::vector<std::string> command;
  std::string dds_profile;  // "" = the host's
  // The DDS Security role a command runs as ("monitor", "observer", "remote_relay", ...; a
  // bed role gets the host's bed). An executable runs as its own role.
  std::string role;
  // The bed a command's bed role serves when it is not the host's (remote_relay on a station
  // relays one bed); may name ${VARIABLES}. Empty: the host's bed.
  std::string bed;
  RestartPolicy restart = RestartPolicy::kNever;
  int max_restarts = 0;
  ServiceKind kind = ServiceKind::kService;
  bool required = true;  // the session cannot run without it
};

struct HostEntry {
  std::string name;
  std::vector<std::string> match;  // host names that run this part ("*" = any)
  std::string bed;                 // "" = the deployment's (a clinic runs one bed per host)
  std::string dds_profile;         // "" = the deployment's
  Variables variables;
  std::vector<ServiceEntry> services;
};

struct Deployment {
  std::string file;
  std::string name;
  int domain = 0;
  std::string bed;
  std::string dds_profile;
  // Fast DDS XML profiles of every participant of the deployment (absolute; "" = the services'
  // default). ${NAME} in it is expanded per host, so addresses come from the environment.
  std::string dds_profiles;
  Variables variables;
  std::vector<HostEntry> hosts;
  // The session the launcher drives after start-up (absent: just run the services).
  bool autostart_session = false;
  bool exit_when_session_ends = false;
  double startup_timeout_s = 20;
};

Deployment load_deployment(const std::string& file);
const HostEntry* select_host(const Deployment& d, const std::string& host_name);
const char* to_string(ServiceKind k);
// The bed a host runs: `override` (--bed) if given, else the host's, else the deployment's.
std::string bed_of(const Deployment& d, const HostEntry& h, const std::string& override_bed = "");
// The DDS Security identities the services of one host run as (a bed role gets `bed`), plus the
// therapist station of the bed when the host drives its session.
std::vector<std::string> identities_for(const Deployment& d, const HostEntry& h,
                                        const std::string& bed, bool drives_session);
// The identity one service runs as ("" for a command without a role); `bed` is the host's, used
// unless the service names its own (already expanded, as plan_host leaves it).
std::string identity_of(const ServiceEntry& s, const std::string& bed);
// A service's own "bed" with the host's variables expanded and checked ("" when it has none).
std::string service_bed(const Deployment& d, const HostEntry& h, const ServiceEntry& s,
                        const std::string& host_bed);

// The variables of one host: the deployment's, overridden by the host's, overridden by the
// environment, plus `builtin` (REHAB_BIN, REHAB_DOMAIN, …), which nothing overrides.
Variables host_variables(const Deployment& d, const HostEntry& h, const Variables& builtin);
// Replaces every ${NAME}; an unknown NAME is an error naming `where` and the variable.
std::string expand(const std::string& text, const Variables& vars, const std::string& where);

}  // namespace rehab::launch
