// rehab security init | issue | deployment | bundle | revoke | list — the clinic's DDS Security
// material (pki.hpp), from the access table (common/access.hpp).
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <set>

#include "../system/deployment.hpp"
#include "pki.hpp"
#include "rehab/common/access.hpp"
#include "rehab/common/cli.hpp"
#include "rehab/common/security.hpp"

namespace rehab::security_cli {
namespace {
namespace fs = std::filesystem;

void add_dir(cli::ArgParser& args) {
  args.option("--dir", "DIR",
              "identity store (default: $REHAB_SECURITY_DIR, else the checkout's security/)");
}
std::string dir_of(const cli::ArgParser& args) {
  return fs::absolute(args.has("--dir") ? args.get("--dir") : security::default_store()).string();
}

std::string utc(std::int64_t t) {
  const std::time_t tt = static_cast<std::time_t>(t);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%d", &tm);
  return buf;
}

std::vector<std::string> split_list(const std::string& list) {
  std::vector<std::string> out;
  std::size_t pos = 0;
  while (pos <= list.size()) {
    const auto comma = std::min(list.find(',', pos), list.size());
    if (comma > pos) out.push_back(list.substr(pos, comma - pos));
    pos = comma + 1;
  }
  return out;
}

// Every identity the hosts of a deployment need (or one host's), each bed's therapist station among
// them.
std::vector<std::string> deployment_identities(const std::string& file, const std::string& host,
                                               const std::string& bed) {
  const auto d = launch::load_deployment(file);
  std::set<std::string> ids;
  bool found = false;
  for (const auto& h : d.hosts) {
    if (!host.empty() && h.name != host) continue;
    found = true;
    bool coordinator = false;
    for (const auto& s : h.services) coordinator = coordinator || s.executable == "aan_coordinator";
    for (const auto& id : launch::identities_for(d, h, launch::bed_of(d, h, bed),
                                                 coordinator && d.autostart_session)) {
      ids.insert(id);
    }
  }
  if (!found) throw cli::UsageError(file + ": no host named '" + host + "'");
  return {ids.begin(), ids.end()};
}

int cmd_init(int argc, char** argv) {
  cli::ArgParser args(
      "rehab security init",
      "Create a clinic's identity store: a CA (EC P-256; its private key ca/ca.key stays on this\n"
      "host, readable by its owner only), an empty revocation list and the signed governance\n"
      "(every domain: authenticated participants only, access control on every topic, patient\n"
      "data, commands, status, session and safety streams encrypted, health signed).");
  add_dir(args);
  args.option("--org", "NAME", "organisation in every certificate",
              std::string("Hybrid Rehab Clinic"));
  args.option("--country", "CC", "two-letter country code", std::string("DE"));
  args.option("--days", "N", "CA validity in days", std::string("3650"));
  if (!args.parse(argc, argv)) return 0;
  pki::StoreSettings st;
  st.organisation = args.get("--org");
  if (st.organisation.empty() || st.organisation.find_first_of(",=/\"<>&") != std::string::npos) {
    throw cli::UsageError("--org: '" + st.organisation +
                          "' must be non-empty without , = / \" < > &");
  }
  st.country = args.get("--country");
  if (st.country.size() != 2 || !std::isupper(static_cast<unsigned char>(st.country[0])) ||
      !std::isupper(static_cast<unsigned char>(st.country[1]))) {
    throw cli::UsageError("--country: '" + st.country + "' is not a two-letter code such as DE");
  }
  st.ca_days = args.get_int("--days", 30, 36500);
  const auto dir = dir_of(args);
  pki::Store(dir).init(st);
  std::printf(
      "identity store created in %s (CA %s/ca/ca.crt; keep %s/ca/ca.key on this host only)\n",
      dir.c_str(), dir.c_str(), dir.c_str());
  return 0;
}

int cmd_issue(int argc, char** argv) {
  cli::ArgParser args(
      "rehab security issue",
      "Issue identities: NAME is a role (e.g. monitor) or <role>.<bed> for a bed's service or "
      "station\n"
      "(e.g. aan_coordinator.bed1, therapist.bed2, observer.bed1). Each gets a key pair, a\n"
      "certificate of the clinic CA and its permissions (default DENY; what the role may write\n"
      "and read, in its bed's partition only).");
  args.positional("NAMES", "comma-separated identity names");
  add_dir(args);
  args.option("--days", "N", "validity in days", std::string("365"));
  args.flag("--renew", "issue again even if a valid one exists");
  args.option("--backdate-days", "N", "start the validity N days ago (tests: an expired identity)",
              std::string("0"));
  if (!args.parse(argc, argv)) return 0;
  pki::Store store(dir_of(args));
  if (!store.exists())
    throw cli::UsageError(store.dir() + " holds no identity store (rehab security init)");
  for (const auto& name : split_list(args.get("NAMES"))) {
    const bool issued =
        store.issue(name, args.get_int("--days", 1, 36500), args.get_flag("--renew"),
                    args.get_int("--backdate-days", 0, 36500));
    std::printf("%s: %s\n", name.c_str(),
                issued ? "issued" : "valid already (--renew issues it again)");
  }
  return 0;
}

int cmd_console_cert(int argc, char** argv) {
  cli::ArgParser args(
      "rehab security console-cert",
      "Issue the therapist console's HTTPS certificate from the clinic CA, for the host names and\n"
      "addresses its browsers use (e.g. console.clinic.local,10.0.0.5). Browsers that trust the\n"
      "clinic CA (ca/ca.crt) trust the console; give the files to `console --tls-cert --tls-key`.");
  args.positional("HOSTS", "comma-separated DNS names and IP addresses");
  add_dir(args);
  args.option("--days", "N", "validity in days (at most 825, what browsers accept)",
              std::string("365"));
  args.option("--out", "DIR",
              "where to write console.crt and console.key (default: DIR/console-tls)");
  if (!args.parse(argc, argv)) return 0;
  pki::Store store(dir_of(args));
  if (!store.exists())
    throw cli::UsageError(store.dir() + " holds no identity store (rehab security init)");
  const auto out = args.has("--out") ? args.get("--out") : store.dir() + "/console-tls";
  store.issue_tls_server(split_list(args.get("HOSTS")), args.get_int("--days", 1, 825), out);
  std::printf("%s/console.crt, %s/console.key: issued for %s\n", out.c_str(), out.c_str(),
              args.get("HOSTS").c_str());
  return 0;
}

int cmd_deployment(int argc, char** argv) {
  cli::ArgParser args(
      "rehab security deployment",
      "Issue every identity a deployment needs (each service of each host as its bed's role, each\n"
      "bed's therapist station), creating the store with a new CA if there is none.");
  args.positional("DEPLOYMENT", "deployment file");
  add_dir(args);
  args.option("--host", "NAME", "only this host's identities");
  args.option("--bed", "ID", "override the hosts' bed id");
  if (!args.parse(argc, argv)) return 0;
  if (args.has("--bed")) cli::check_bed_id(args.get("--bed"));
  pki::Store store(dir_of(args));
  if (store.init_if_missing(pki::StoreSettings{}))
    std::printf("identity store created in %s\n", store.dir().c_str());
  const auto ids =
      deployment_identities(args.get("DEPLOYMENT"), args.get("--host"), args.get("--bed"));
  if (const auto changed = store.refresh(ids); !changed.empty())
    std::printf("updated: %s\n", changed.c_str());
  for (const auto& id : ids) {
    std::printf("%s: %s\n", id.c_str(), store.issue(id, 365, false) ? "issued" : "valid already");
  }
  return 0;
}

int cmd_bundle(int argc, char** argv) {
  cli::ArgParser args(
      "rehab security bundle",
      "Write one host's bundle: the CA certificate, the revocation list, the governance and only\n"
      "that host's identities (a deployment host's, or --identities), to copy to the host and run\n"
      "with `rehab launch --security OUT`. No other identity's key is in it, and no CA key.");
  args.positional("DEPLOYMENT", "deployment file (unless --identities)", false);
  add_dir(args);
  args.option("--host", "NAME", "the deployment host");
  args.option("--bed", "ID", "override the host's bed id");
  args.option("--identities", "LIST", "comma-separated identities instead of a deployment host's");
  args.required("--out", "DIR", "the bundle folder (created; must be empty)");
  if (!args.parse(argc, argv)) return 0;
  std::vector<std::string> ids;
  if (args.has("--identities")) {
    ids = split_list(args.get("--identities"));
  } else {
    if (!args.has("DEPLOYMENT") || !args.has("--host"))
      throw cli::UsageError("give DEPLOYMENT and --host, or --identities");
    if (args.has("--bed")) cli::check_bed_id(args.get("--bed"));
    ids = deployment_identities(args.get("DEPLOYMENT"), args.get("--host"), args.get("--bed"));
  }
  pki::Store(dir_of(args)).bundle(ids, args.get("--out"));
  std::printf("bundle of %zu identities in %s\n", ids.size(), args.get("--out").c_str());
  return 0;
}

int cmd_revoke(int argc, char** argv) {
  cli::ArgParser args(
      "rehab security revoke",
      "Revoke identities: their certificates enter the revocation list (ca/crl.pem), their keys\n"
      "leave the store. Every participant loads the list when it starts: copy the new ca/crl.pem\n"
      "(or new bundles) to every host and restart its services.");
  args.positional("NAMES", "comma-separated identity names");
  add_dir(args);
  if (!args.parse(argc, argv)) return 0;
  pki::Store store(dir_of(args));
  for (const auto& name : split_list(args.get("NAMES"))) {
    store.revoke(name);
    std::printf("%s: revoked\n", name.c_str());
  }
  return 0;
}

int cmd_list(int argc, char** argv) {
  cli::ArgParser args("rehab security list",
                      "List the store's identities: validity, revocation, key present.");
  add_dir(args);
  if (!args.parse(argc, argv)) return 0;
  pki::Store store(dir_of(args));
  if (!store.exists())
    throw cli::UsageError(store.dir() + " holds no identity store (rehab security init)");
  std::printf("%s (CA key %s)\n", store.dir().c_str(), store.has_ca_key() ? "here" : "not here");
  const auto now = static_cast<std::int64_t>(std::time(nullptr));
  for (const auto& i : store.list()) {
    std::printf("  %-32s valid %s .. %s%s%s\n", i.name.c_str(), utc(i.not_before_s).c_str(),
                utc(i.not_after_s).c_str(), i.not_after_s <= now ? "  EXPIRED" : "",
                i.has_key ? "" : "  (no key)");
  }
  return 0;
}

}  // namespace

int cli_main(int argc, char** argv) {
  const std::string program = "rehab security";
  return cli::guarded_main(program, [&] {
    if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
      std::printf(
          "usage: rehab security init|issue|deployment|bundle|revoke|list|console-cert "
          "[options]\n\n"
          "The clinic's DDS Security: a CA, one identity per service and station of each bed, "
          "permissions\n"
          "of least privilege per bed (common/src/access.cpp), a revocation list. `rehab launch` "
          "creates\n"
          "the store and the identities a host needs on its first run; '<command> --help' for "
          "each.\n");
      return argc < 2 ? 2 : 0;
    }
    const std::string sub = argv[1];
    if (sub == "init") return cmd_init(argc - 1, argv + 1);
    if (sub == "issue") return cmd_issue(argc - 1, argv + 1);
    if (sub == "deployment") return cmd_deployment(argc - 1, argv + 1);
    if (sub == "bundle") return cmd_bundle(argc - 1, argv + 1);
    if (sub == "revoke") return cmd_revoke(argc - 1, argv + 1);
    if (sub == "list") return cmd_list(argc - 1, argv + 1);
    if (sub == "console-cert") return cmd_console_cert(argc - 1, argv + 1);
    throw cli::UsageError("unknown command '" + sub + "' (see 'rehab security --help')");
  });
}

}  // namespace rehab::security_cli
