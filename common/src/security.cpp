#include "rehab/common/security.hpp"

#include <fastdds/rtps/transport/TCPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/TCPv6TransportDescriptor.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <memory>

namespace rehab::security {
namespace fs = std::filesystem;
namespace {

const char* kCreate =
    "create it with `rehab security init` (or `rehab launch`, which issues what a deployment "
    "needs)";

std::string require_file(const fs::path& p, const std::string& what, const std::string& name) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) {
    throw SecurityError("identity '" + name + "': " + what + " " + p.string() + " not found; " +
                        kCreate);
  }
  return fs::absolute(p).string();
}

std::int64_t certificate_not_after(const std::string& file, const std::string& name) {
  std::unique_ptr<BIO, decltype(&BIO_free)> bio(BIO_new_file(file.c_str(), "r"), BIO_free);
  if (!bio) throw SecurityError("identity '" + name + "': cannot read " + file);
  std::unique_ptr<X509, decltype(&X509_free)> cert(
      PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr), X509_free);
  if (!cert) throw SecurityError("identity '" + name + "': " + file + " is not a PEM certificate");
  std::tm tm{};
  if (ASN1_TIME_to_tm(X509_get0_notAfter(cert.get()), &tm) != 1) {
    throw SecurityError("identity '" + name + "': " + file + ": unreadable expiry date");
  }
  return static_cast<std::int64_t>(timegm(&tm));
}

std::string utc_date(std::int64_t t) {
  const std::time_t tt = static_cast<std::time_t>(t);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%d %H:%M UTC", &tm);
  return buf;
}

void set_property(eprosima::fastdds::dds::DomainParticipantQos& qos, const std::string& name,
                  const std::string& value) {
  auto& props = qos.properties().properties();
  for (auto& p : props) {
    if (p.name() == name) {
      p.value() = value;
      return;
    }
  }
  props.emplace_back(name, value);
}

}  // namespace

std::string default_store() {
  if (const char* env = std::getenv("REHAB_SECURITY_DIR"); env != nullptr && *env != '\0')
    return env;
  std::error_code ec;
  const auto exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    // build/bin/<exe> -> <checkout>/security (git-ignored)
    const auto checkout = exe.parent_path().parent_path().parent_path();
    if (fs::exists(checkout / "CMakeLists.txt") && fs::exists(checkout / "deploy")) {
      return (checkout / "security").string();
    }
  }
  return "security";
}

IdentityFiles locate(const std::string& dir, const std::string& name) {
  if (name.empty()) throw SecurityError("no DDS Security identity given (--identity NAME)");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw SecurityError("DDS Security: no identity store at " + dir + "; " + kCreate +
                        ", or pass --insecure for a development run on this host only");
  }
  const fs::path root(dir);
  const fs::path id = root / "identities" / name;
  if (!fs::is_directory(id, ec)) {
    throw SecurityError("identity '" + name + "' is not in " + dir + " (no " + id.string() +
                        "); issue it with `rehab security issue " + name +
                        "` on the CA's host and copy the host's bundle");
  }
  IdentityFiles f;
  f.name = name;
  f.dir = fs::absolute(root).string();
  f.ca_cert = require_file(root / "ca" / "ca.crt", "CA certificate", name);
  f.crl = require_file(root / "ca" / "crl.pem", "revocation list", name);
  f.governance = require_file(root / "governance.p7s", "signed governance", name);
  f.cert = require_file(id / "cert.pem", "certificate", name);
  f.key = require_file(id / "key.pem", "private key", name);
  f.permissions = require_file(id / "permissions.p7s", "signed permissions", name);
  struct stat st {};
  if (::stat(f.key.c_str(), &st) != 0)
    throw SecurityError("identity '" + name + "': cannot stat " + f.key);
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof(mode), "%04o", static_cast<unsigned>(st.st_mode & 07777));
    throw SecurityError("identity '" + name + "': private key " + f.key +
                        " is readable by others (mode " + mode + "); `chmod 600 " + f.key +
                        "`, and issue a new identity if others may have read it");
  }
  f.not_after_s = certificate_not_after(f.cert, name);
  if (f.not_after_s <= static_cast<std::int64_t>(std::time(nullptr))) {
    throw SecurityError("identity '" + name + "': certificate expired on " +
                        utc_date(f.not_after_s) + "; issue it again with `rehab security issue " +
                        name + " --renew`");
  }
  return f;
}

void apply(eprosima::fastdds::dds::DomainParticipantQos& qos, const IdentityFiles& f) {
  const auto file = [](const std::string& p) { return "file://" + p; };
  set_property(qos, "dds.sec.auth.plugin", "builtin.PKI-DH");
  set_property(qos, "dds.sec.auth.builtin.PKI-DH.identity_ca", file(f.ca_cert));
  set_property(qos, "dds.sec.auth.builtin.PKI-DH.identity_certificate", file(f.cert));
  set_property(qos, "dds.sec.auth.builtin.PKI-DH.private_key", file(f.key));
  // Loaded when the participant is created: a revocation reaches a running process at its restart.
  set_property(qos, "dds.sec.auth.builtin.PKI-DH.identity_crl", file(f.crl));
  set_property(qos, "dds.sec.access.plugin", "builtin.Access-Permissions");
  set_property(qos, "dds.sec.access.builtin.Access-Permissions.permissions_ca", file(f.ca_cert));
  set_property(qos, "dds.sec.access.builtin.Access-Permissions.governance", file(f.governance));
  set_property(qos, "dds.sec.access.builtin.Access-Permissions.permissions", file(f.permissions));
  set_property(qos, "dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

bool has_security(const eprosima::fastdds::dds::DomainParticipantQos& qos) {
  const auto& props = qos.properties().properties();
  return std::any_of(props.begin(), props.end(),
                     [](const auto& p) { return p.name() == "dds.sec.auth.plugin"; });
}

void restrict_to_this_host(eprosima::fastdds::dds::DomainParticipantQos& qos) {
  namespace rtps = eprosima::fastdds::rtps;
  auto& t = qos.transport();
  for (const auto& d : t.user_transports) {
    if (std::dynamic_pointer_cast<rtps::TCPv4TransportDescriptor>(d) ||
        std::dynamic_pointer_cast<rtps::TCPv6TransportDescriptor>(d)) {
      throw SecurityError(
          "--insecure keeps a participant on this host, and this profile uses TCP (a remote link): "
          "run it with DDS Security instead");
    }
  }
  // A discovery server elsewhere would take this participant's traffic off the host.
  for (const auto& server : qos.wire_protocol().builtin.discovery_config.m_DiscoveryServers) {
    for (const auto& l : server.metatrafficUnicastLocatorList) {
      if (!(l.address[12] == 127)) {
        throw SecurityError(
            "--insecure keeps a participant on this host, and this profile's discovery server is "
            "on another address: run it with DDS Security instead");
      }
    }
  }
  // The profile's UDPv4 settings (its initial peers' range above all: discovery is unicast to the
  // host's participant ids), bound to 127.0.0.1.
  std::shared_ptr<rtps::UDPv4TransportDescriptor> udp;
  for (const auto& d : t.user_transports) {
    if (auto u = std::dynamic_pointer_cast<rtps::UDPv4TransportDescriptor>(d)) {
      udp = std::make_shared<rtps::UDPv4TransportDescriptor>(*u);
      break;
    }
  }
  if (!udp) {
    udp = std::make_shared<rtps::UDPv4TransportDescriptor>();
    udp->maxInitialPeersRange = 32;
  }
  udp->interfaceWhiteList.clear();
  udp->interfaceWhiteList.emplace_back("127.0.0.1");
  t.user_transports.clear();
  t.user_transports.push_back(std::make_shared<rtps::SharedMemTransportDescriptor>());
  t.user_transports.push_back(udp);
  t.use_builtin_transports = false;
}

}  // namespace rehab::security
