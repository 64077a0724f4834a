#include "deployment.hpp"

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>

#include "rehab/common/access.hpp"
#include "rehab/common/cli.hpp"

namespace rehab::launch {
namespace fs = std::filesystem;

const char* to_string(ServiceKind k) {
  switch (k) {
    case ServiceKind::kService:
      return "service";
    case ServiceKind::kActuator:
      return "actuator";
    case ServiceKind::kDevice:
      return "device";
    case ServiceKind::kInfrastructure:
      return "infrastructure";
  }
  return "?";
}

namespace {

bool valid_variable_name(const std::string& name) {
  if (name.empty() || name.size() > 64 || std::isdigit(static_cast<unsigned char>(name[0])))
    return false;
  for (const char c : name) {
    if (!(std::isupper(static_cast<unsigned char>(c)) ||
          std::isdigit(static_cast<unsigned char>(c)) || c == '_')) {
      return false;
    }
  }
  return true;
}

Variables read_variables(config::JsonObject& o) {
  Variables vars;
  if (!o.has("variables")) return vars;
  const auto& raw = o.raw("variables");
  if (!raw.is_object()) o.fail("variables", "must be an object of NAME: \"value\" strings");
  for (const auto& [name, value] : raw.items()) {
    if (!valid_variable_name(name))
      o.fail("variables", "'" + name + "' is not a variable name (A-Z, 0-9, _)");
    if (!value.is_string()) o.fail("variables." + name, "must be a string");
    vars[name] = value.get<std::string>();
  }
  return vars;
}

// A bed id becomes a DDS partition, a security identity and a file name (cli::bed_id_problem).
void check_bed(config::JsonObject& o, const std::string& key, const std::string& bed) {
  if (const auto problem = cli::bed_id_problem(bed); !problem.empty())
    o.fail(key, "'" + bed + "' " + problem);
}

}  // namespace

Deployment load_deployment(const std::string& file) {
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  Deployment d;
  d.file = file;
  d.name = root.string("name");
  d.domain = static_cast<int>(root.integer("domain", 0, 232));
  d.bed = root.string("bed");
  check_bed(root, "bed", d.bed);
  d.dds_profile = root.string("dds_profile");
  if (const auto profiles = root.optional_string("dds_profiles")) {
    d.dds_profiles = config::resolve_relative(file, *profiles);
    if (!fs::exists(d.dds_profiles)) root.fail("dds_profiles", "file not found: " + d.dds_profiles);
  }
  d.variables = read_variables(root);
  std::set<std::string> names;
  for (auto h : root.objects("hosts", 1, 64)) {
    HostEntry host;
    host.name = h.string("name");
    for (const auto& other : d.hosts) {
      if (other.name == host.name) h.fail("name", "duplicate host name '" + host.name + "'");
    }
    host.match = h.strings("match", 1, 64);
    if (const auto bed = h.optional_string("bed")) {
      check_bed(h, "bed", *bed);
      host.bed = *bed;
    }
    if (const auto profile = h.optional_string("dds_profile")) host.dds_profile = *profile;
    host.variables = read_variables(h);
    for (auto s : h.objects("services", 1, 32)) {
      ServiceEntry e;
      e.name = s.string("name");
      if (!names.insert(host.name + "/" + e.name).second)
        s.fail("name", "duplicate service name '" + e.name + "'");
      if (s.has("command")) {
        if (s.has("executable") || s.has("config")) {
          s.fail("command",
                 "a service has either a command or an executable and a config, not both");
        }
        e.command = s.strings("command", 1, 64);
      } else {
        e.executable =
            s.choice("executable",
                     {"plant_simulator", "sensor_gateway", "feature_service", "fuzzy_inference",
                      "aan_coordinator", "robot_bridge", "stimulator_bridge", "session_recorder",
                      // a fake device of tests/devices (a simulated session with a real protocol)
                      "fake_stimulator"});
        const auto cfg = s.string("config");
        e.config = config::resolve_relative(file, cfg);
        if (!fs::exists(e.config)) s.fail("config", "file not found: " + e.config);
      }
      if (const auto profile = s.optional_string("dds_profile")) e.dds_profile = *profile;
      if (const auto role = s.optional_string("role")) {
        if (!e.executable.empty())
          s.fail("role", "an executable runs as its own role; \"role\" is for a command");
        if (access::find_role(*role) == nullptr)
          s.fail("role", "unknown DDS Security role '" + *role + "'");
        e.role = *role;
        if (const auto own_bed = s.optional_string("bed")) {
          if (access::find_role(*role)->scope != access::Scope::kBed) {
            s.fail("bed", "role '" + *role + "' is not a role of one bed");
          }
          if (own_bed->find("${") == std::string::npos) check_bed(s, "bed", *own_bed);
          e.bed = *own_bed;
        }
      } else if (!e.executable.empty()) {
        e.role = e.executable;
      }
      if (s.has("args"))
        e.args = s.strings("args", 0, 64);
      else
        s.optional_string("args");
      const auto restart = s.choice("restart", {"never", "on-failure", "always"});
      e.restart = restart == "never"    ? RestartPolicy::kNever
                  : restart == "always" ? RestartPolicy::kAlways
                                        : RestartPolicy::kOnFailure;
      e.max_restarts = static_cast<int>(s.integer("max_restarts", 0, 1000));
      const auto kind = s.choice("kind", {"service", "actuator", "device", "infrastructure"});
      e.kind = kind == "actuator"         ? ServiceKind::kActuator
               : kind == "device"         ? ServiceKind::kDevice
               : kind == "infrastructure" ? ServiceKind::kInfrastructure
                                          : ServiceKind::kService;
      e.required = s.boolean("required");
      s.finish();
      host.services.push_back(std::move(e));
    }
    h.finish();
    d.hosts.push_back(std::move(host));
  }
  // One of each per bed: two stimulator bridges (or coordinators, gateways…) of one bed would both
  // act on its commands. Only the recorder may run more than once (a bedside and a remote copy).
  std::map<std::pair<std::string, std::string>, std::string> single;
  for (const auto& h : d.hosts) {
    const auto bed = h.bed.empty() ? d.bed : h.bed;
    for (const auto& s : h.services) {
      if (s.executable.empty() || s.executable == "session_recorder") continue;
      const auto [it, inserted] =
          single.emplace(std::make_pair(bed, s.executable), h.name + "/" + s.name);
      if (!inserted) {
        throw config::ConfigError(file + ": hosts: bed " + bed + " has two " + s.executable +
                                  " services (" + it->second + " and " + h.name + "/" + s.name +
                                  "); a bed has one of each, only the recorder may run twice");
      }
    }
  }
  auto session = root.object("session");
  d.autostart_session = session.boolean("autostart");
  d.exit_when_session_ends = session.boolean("exit_when_finished");
  d.startup_timeout_s = session.number("startup_timeout_s", 1, 600);
  session.finish();
  root.finish();
  return d;
}

std::string bed_of(const Deployment& d, const HostEntry& h, const std::string& override_bed) {
  if (!override_bed.empty()) return override_bed;
  return h.bed.empty() ? d.bed : h.bed;
}

std::string identity_of(const ServiceEntry& s, const std::string& bed) {
  if (s.role.empty()) return "";
  const auto* role = access::find_role(s.role);
  return role == nullptr ? std::string()
                         : access::identity_name(*role, s.bed.empty() ? bed : s.bed);
}

std::string service_bed(const Deployment& d, const HostEntry& h, const ServiceEntry& s,
                        const std::string& host_bed) {
  if (s.bed.empty()) return "";
  const auto where = d.file + ": host " + h.name + ": service " + s.name + ": bed";
  const auto bed = expand(s.bed, host_variables(d, h, {{"REHAB_BED", host_bed}}), where);
  if (const auto problem = cli::bed_id_problem(bed); !problem.empty()) {
    throw config::ConfigError(where + ": '" + bed + "' " + problem);
  }
  return bed;
}

std::vector<std::string> identities_for(const Deployment& d, const HostEntry& h,
                                        const std::string& bed, bool drives_session) {
  std::set<std::string> ids;
  for (auto s : h.services) {
    s.bed = service_bed(d, h, s, bed);
    const auto id = identity_of(s, bed);
    if (!id.empty()) ids.insert(id);
  }
  if (drives_session) ids.insert(access::identity_name(*access::find_role("therapist"), bed));
  return {ids.begin(), ids.end()};
}

const HostEntry* select_host(const Deployment& d, const std::string& host_name) {
  for (const auto& h : d.hosts) {
    if (h.name == host_name) return &h;
  }
  for (const auto& h : d.hosts) {
    for (const auto& m : h.match) {
      if (m == host_name || m == "*") return &h;
    }
  }
  return nullptr;
}

Variables host_variables(const Deployment& d, const HostEntry& h, const Variables& builtin) {
  Variables vars = d.variables;
  for (const auto& [name, value] : h.variables) vars[name] = value;
  for (auto& [name, value] : vars) {
    if (const char* env = std::getenv(name.c_str()); env != nullptr) value = env;
  }
  for (const auto& [name, value] : builtin) vars[name] = value;
  return vars;
}

std::string expand(const std::string& text, const Variables& vars, const std::string& where) {
  std::string out;
  std::size_t pos = 0;
  for (;;) {
    const auto start = text.find("${", pos);
    if (start == std::string::npos) break;
    const auto end = text.find('}', start);
    if (end == std::string::npos)
      throw config::ConfigError(where + ": unterminated '${' in \"" + text + "\"");
    const auto name = text.substr(start + 2, end - start - 2);
    const auto it = vars.find(name);
    if (it == vars.end()) {
      throw config::ConfigError(
          where + ": ${" + name +
          "} is not defined (add it to the deployment's \"variables\" or the host's)");
    }
    out.append(text, pos, start - pos).append(it->second);
    pos = end + 1;
  }
  return out.append(text, pos, std::string::npos);
}

}  // namespace rehab::launch
