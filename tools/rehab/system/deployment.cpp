#include "deployment.hpp"

#include <filesystem>
#include <set>

namespace rehab::launch {
namespace fs = std::filesystem;

const char* to_string(ServiceKind k) {
  switch (k) {
    case ServiceKind::kService: return "service";
    case ServiceKind::kActuator: return "actuator";
    case ServiceKind::kDevice: return "device";
  }
  return "?";
}

Deployment load_deployment(const std::string& file) {
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  Deployment d;
  d.file = file;
  d.name = root.string("name");
  d.domain = static_cast<int>(root.integer("domain", 0, 232));
  d.bed = root.string("bed");
  if (d.bed.empty() || d.bed.size() > 64 || d.bed.find('\'') != std::string::npos) {
    root.fail("bed", "must be 1-64 characters without quotes");
  }
  d.dds_profile = root.string("dds_profile");
  std::set<std::string> names;
  for (auto h : root.objects("hosts", 1, 64)) {
    HostEntry host;
    host.name = h.string("name");
    host.match = h.strings("match", 1, 64);
    for (auto s : h.objects("services", 1, 32)) {
      ServiceEntry e;
      e.name = s.string("name");
      if (!names.insert(host.name + "/" + e.name).second) s.fail("name", "duplicate service name '" + e.name + "'");
      e.executable = s.choice("executable", {"plant_simulator", "sensor_gateway", "feature_service",
                                              "fuzzy_inference", "aan_coordinator", "robot_bridge",
                                              "stimulator_bridge", "session_recorder"});
      const auto cfg = s.string("config");
      e.config = config::resolve_relative(file, cfg);
      if (!fs::exists(e.config)) s.fail("config", "file not found: " + e.config);
      if (s.has("args")) e.args = s.strings("args", 0, 64);
      else s.optional_string("args");
      const auto restart = s.choice("restart", {"never", "on-failure", "always"});
      e.restart = restart == "never" ? RestartPolicy::kNever
                  : restart == "always" ? RestartPolicy::kAlways : RestartPolicy::kOnFailure;
      e.max_restarts = static_cast<int>(s.integer("max_restarts", 0, 1000));
      const auto kind = s.choice("kind", {"service", "actuator", "device"});
      e.kind = kind == "actuator" ? ServiceKind::kActuator
               : kind == "device" ? ServiceKind::kDevice : ServiceKind::kService;
      e.required = s.boolean("required");
      s.finish();
      host.services.push_back(std::move(e));
    }
    h.finish();
    d.hosts.push_back(std::move(host));
  }
  auto session = root.object("session");
  d.autostart_session = session.boolean("autostart");
  d.exit_when_session_ends = session.boolean("exit_when_finished");
  d.startup_timeout_s = session.number("startup_timeout_s", 1, 600);
  session.finish();
  root.finish();
  return d;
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

}  // namespace rehab::launch
