// console: the therapist's and the remote clinician's screen of a session. One DDS participant of
// its bed (or of every bed), an HTTP(S) + WebSocket server for the page (services/console/web), and
// the Foxglove WebSocket protocol for live engineering views. docs/console.md.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include "rehab/common/cli.hpp"
#include "rehab/common/config.hpp"
#include "rehab/common/node.hpp"
#include "rehab/common/security.hpp"
#include "rehab/console/credentials.hpp"
#include "rehab/console/hub.hpp"
#include "rehab/console/server.hpp"

#ifndef REHAB_CONSOLE_WEB_ROOT
#define REHAB_CONSOLE_WEB_ROOT ""
#endif

namespace rehab {
namespace {

std::vector<std::string> split_beds(const std::string& list) {
  std::vector<std::string> out;
  std::stringstream ss(list);
  std::string b;
  while (std::getline(ss, b, ',')) {
    if (b.empty()) continue;
    cli::check_bed_id(b, "--beds");
    out.push_back(b);
  }
  return out;
}

struct ConsoleConfig {
  std::string bind = "127.0.0.1";
  int port = 8080;
  std::string users;
  std::string role = "therapist";
  bool foxglove = false;
  bool all_beds = false;
  std::string tls_cert, tls_key;
  bool any_port_if_taken = false;
  std::string audit;  // "": no audit file
};

// deploy/console.json: {"bind", "port", "users", "role", "foxglove", "all_beds", "tls_cert",
// "tls_key", "port_taken", "audit"}; all optional (defaults above); paths relative to the file;
// "{bed}" in "audit" is the bed's id.
ConsoleConfig load_config(const std::string& file) {
  ConsoleConfig c;
  if (file.empty()) return c;
  const auto j = config::load_json_file(file);
  config::JsonObject o(j, file);
  if (auto v = o.optional_string("bind")) c.bind = *v;
  if (auto v = o.optional_integer("port", 0, 65535)) c.port = static_cast<int>(*v);
  if (auto v = o.optional_string("users")) c.users = config::resolve_relative(file, *v);
  if (o.has("role")) c.role = o.choice("role", {"therapist", "observer"});
  if (auto v = o.optional_boolean("foxglove")) c.foxglove = *v;
  if (auto v = o.optional_boolean("all_beds")) c.all_beds = *v;
  if (auto v = o.optional_string("tls_cert")) c.tls_cert = config::resolve_relative(file, *v);
  if (auto v = o.optional_string("tls_key")) c.tls_key = config::resolve_relative(file, *v);
  if (auto v = o.optional_string("audit")) c.audit = config::resolve_relative(file, *v);
  // "any": when the port is taken (a second bed's console on the same host), any free one; the
  // console prints the address it took.
  if (o.has("port_taken")) c.any_port_if_taken = o.choice("port_taken", {"fail", "any"}) == "any";
  o.finish();
  return c;
}

int add_user(const cli::ArgParser& args) {
  const auto file = args.get("--add-user");
  if (!args.has("NAME")) throw cli::UsageError("--add-user FILE NAME: the user's NAME is missing");
  const auto name = args.get("NAME");
  const auto role = console::role_from(args.get("--role"));
  if (!role) throw cli::UsageError("--role must be therapist or observer");
  std::string password;
  if (::isatty(0)) std::fprintf(stderr, "password for %s: ", name.c_str());
  std::getline(std::cin, password);
  if (!password.empty() && password.back() == '\r') password.pop_back();
  console::add_user(file, name, *role, split_beds(args.get("--beds")), password);
  std::printf("%s: user %s (%s) written\n", file.c_str(), name.c_str(), console::role_name(*role));
  return 0;
}

int run(int argc, char** argv) {
  cli::ArgParser args(
      "console",
      "The therapist console: a web page (HTTP or HTTPS + WebSocket) of one bed or of every bed,\n"
      "and the Foxglove WebSocket protocol; users log in against a credentials file.\n"
      "  console --add-user FILE NAME --role therapist|observer [--beds b1,b2]  (password on "
      "stdin)");
  node::add_service_options(args, false);
  args.option("--role", "ROLE",
              "therapist (may command its bed; DDS identity therapist.<bed>) or observer\n"
              "(read-only; observer.<bed>); with --add-user: the user's role");
  args.flag("--all-beds", "every bed of the domain, read-only (DDS identity monitor)");
  args.option("--users", "FILE", "credentials file (console --add-user)");
  args.option("--port", "N", "TCP port (0: any free one)");
  args.option("--bind", "ADDR",
              "address to listen on (default 127.0.0.1; 0.0.0.0 for every interface)");
  args.flag("--foxglove", "also serve the Foxglove WebSocket protocol at /foxglove (read-only)");
  args.option("--tls-cert", "FILE",
              "HTTPS: certificate chain (PEM), e.g. from `rehab security console-cert`");
  args.option("--tls-key", "FILE", "HTTPS: private key (PEM)");
  args.option("--audit", "FILE",
              "append every command, emergency stop and answer (refusals included) to FILE,\n"
              "one JSON line each, fsynced ({bed}: the bed's id)");
  args.option("--web-root", "DIR",
              "the page's files (default: the checkout's services/console/web)");
  args.option("--add-user", "FILE", "add or replace user NAME in the credentials FILE and exit");
  args.option("--beds", "LIST", "with --add-user: the beds the user holds (default: every bed)",
              std::string(""));
  args.positional("NAME", "with --add-user: the user's name", false);
  if (!args.parse(argc, argv)) return 0;
  if (args.has("--add-user")) return add_user(args);
  if (args.has("NAME"))
    throw cli::UsageError("unexpected argument '" + args.get("NAME") +
                          "' (NAME goes with --add-user)");

  auto cfg = load_config(args.get("--config"));
  if (args.has("--bind")) cfg.bind = args.get("--bind");
  if (args.has("--port")) cfg.port = args.get_int("--port", 0, 65535);
  if (args.has("--users")) cfg.users = args.get("--users");
  if (args.has("--role")) cfg.role = args.get("--role");
  if (args.get_flag("--foxglove")) cfg.foxglove = true;
  if (args.get_flag("--all-beds")) cfg.all_beds = true;
  if (args.has("--tls-cert")) cfg.tls_cert = args.get("--tls-cert");
  if (args.has("--tls-key")) cfg.tls_key = args.get("--tls-key");
  if (args.has("--audit")) cfg.audit = args.get("--audit");
  const auto role = console::role_from(cfg.role);
  if (!role) throw cli::UsageError("--role must be therapist or observer, not '" + cfg.role + "'");
  if (cfg.users.empty())
    throw cli::UsageError("--users FILE is required (create it with console --add-user)");
  auto users = console::load_credentials(cfg.users);
  if (users.empty()) throw cli::UsageError(cfg.users + ": no users");
  const std::string web_root =
      args.has("--web-root") ? args.get("--web-root") : REHAB_CONSOLE_WEB_ROOT;
  const auto uplot = (std::filesystem::path(web_root) / "node_modules" / "uplot" / "dist").string();
  if (!std::filesystem::is_regular_file(std::filesystem::path(web_root) / "index.html")) {
    throw cli::UsageError("--web-root " + web_root + ": no index.html");
  }
  if (!std::filesystem::is_regular_file(std::filesystem::path(uplot) / "uPlot.iife.min.js")) {
    throw cli::UsageError(uplot + ": uPlot is not installed (scripts/install-deps.sh installs it)");
  }
  if (node::check_only(args, args.has("--config") ? args.get("--config") : "console")) return 0;
  auto log = node::make_logger("console", args.get("--log-level"));
  node::install_signal_handlers();

  console::HubOptions ho;
  ho.dds = node::participant_options(args, "console");
  // Started by `rehab launch` as a command: its security comes from the launcher's environment.
  if (!args.get_flag("--insecure") && !args.has("--security") && !args.has("--identity")) {
    if (const char* env = std::getenv("REHAB_INSECURE");
        env != nullptr && std::string(env) == "1") {
      ho.dds.insecure = true;
      ho.dds.identity.clear();
      log->warn("{}", security::kInsecureWarning);
    }
  }
  const char* env_identity = std::getenv("REHAB_IDENTITY");
  const bool identity_given =
      args.has("--identity") || (env_identity != nullptr && *env_identity != '\0');
  if (!args.has("--identity") && identity_given) ho.dds.identity = env_identity;
  ho.all_beds = cfg.all_beds;
  ho.foxglove = cfg.foxglove;
  // The DDS identity decides what it may do, whatever its users may: a therapist station may
  // command its bed; an observer, or a console of every bed (monitor), may not.
  if (!identity_given) {
    ho.dds.identity =
        cfg.all_beds
            ? "monitor"
            : (*role == console::Role::kTherapist ? "therapist." : "observer.") + ho.dds.bed_id;
  }
  ho.may_command = !cfg.all_beds && *role == console::Role::kTherapist;
  char host[128] = {0};
  ::gethostname(host, sizeof(host) - 1);
  ho.host_name = host;
  if (!cfg.audit.empty()) {
    for (std::size_t at; (at = cfg.audit.find("{bed}")) != std::string::npos;)
      cfg.audit.replace(at, 5, cfg.all_beds ? std::string("all-beds") : ho.dds.bed_id);
    const auto parent = std::filesystem::path(cfg.audit).parent_path();
    std::error_code ec;
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    if (ec)
      throw std::runtime_error("audit file " + cfg.audit + ": cannot create " + parent.string() +
                               ": " + ec.message());
    ho.audit_file = cfg.audit;
  }
  console::Hub hub(ho, log);
  console::Authenticator auth(std::move(users));
  console::ServerOptions so;
  so.bind = cfg.bind;
  so.port = cfg.port;
  so.web_root = web_root;
  so.uplot_dist = uplot;
  so.tls_cert = cfg.tls_cert;
  so.tls_key = cfg.tls_key;
  so.foxglove = cfg.foxglove;
  std::unique_ptr<console::Server> server = std::make_unique<console::Server>(so, hub, auth, log);
  try {
    server->start();
  } catch (const std::exception& e) {
    if (!cfg.any_port_if_taken || so.port == 0) throw;
    log->warn("{}; taking any free port instead", e.what());
    so.port = 0;
    server = std::make_unique<console::Server>(so, hub, auth, log);
    server->start();
  }
  const std::string scheme = server->tls() ? "https" : "http";
  std::printf("console: listening on %s://%s:%d/ (bed %s, role %s%s%s)\n", scheme.c_str(),
              cfg.bind.c_str(), server->port(), cfg.all_beds ? "*" : ho.dds.bed_id.c_str(),
              cfg.role.c_str(), cfg.foxglove ? ", Foxglove at /foxglove" : "",
              ho.dds.insecure ? ", DDS Security OFF" : "");
  std::fflush(stdout);
  log->info("{} users; DDS identity {}{}", auth.user_count(),
            ho.dds.insecure ? "(none: insecure)" : ho.dds.identity,
            ho.may_command ? ", may command" : ", read-only");
  if (!ho.audit_file.empty()) log->info("audit file {}", ho.audit_file);
  // No heartbeat of its own: a therapist station's or an observer's DDS permissions allow it no
  // writer but its commands. Its health is GET /api/health.
  while (!node::shutdown_requested()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  log->info("stopping");
  server->stop();
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("console", [&] { return rehab::run(argc, argv); });
}
