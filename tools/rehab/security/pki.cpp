#include "pki.hpp"

#include <fcntl.h>
#include <openssl/bn.h>
#include <openssl/ec.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "rehab/common/access.hpp"

namespace rehab::pki {
namespace fs = std::filesystem;
namespace {

[[noreturn]] void fail(const std::string& what) {
  std::string detail;
  unsigned long e;
  while ((e = ERR_get_error()) != 0) {
    char buf[256];
    ERR_error_string_n(e, buf, sizeof(buf));
    detail += std::string(detail.empty() ? ": " : "; ") + buf;
  }
  throw std::runtime_error(what + detail);
}

template <class T, void (*F)(T*)>
struct Deleter {
  void operator()(T* p) const { F(p); }
};
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Cert = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Crl = std::unique_ptr<X509_CRL, Deleter<X509_CRL, X509_CRL_free>>;
using Bio = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
void free_p7(PKCS7* p) { PKCS7_free(p); }
using P7 = std::unique_ptr<PKCS7, Deleter<PKCS7, free_p7>>;

std::int64_t now_s() { return static_cast<std::int64_t>(std::time(nullptr)); }

std::string iso_utc(std::int64_t t) {
  const std::time_t tt = static_cast<std::time_t>(t);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%S", &tm);
  return buf;
}

// Written with mode 0600 (a key) or 0644, through a temporary file and a rename: a crash never
// leaves half a certificate.
void write_file(const fs::path& path, const std::string& data, bool secret) {
  const auto tmp = path.string() + ".tmp";
  const int fd =
      ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, secret ? 0600 : 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + tmp + ": " + std::strerror(errno));
  ::fchmod(fd, secret ? 0600 : 0644);
  std::size_t done = 0;
  while (done < data.size()) {
    const auto n = ::write(fd, data.data() + done, data.size() - done);
    if (n <= 0) {
      ::close(fd);
      throw std::runtime_error("cannot write " + tmp + ": " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) throw std::runtime_error("cannot write " + tmp);
  fs::rename(tmp, path);
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string bio_text(BIO* b) {
  char* data = nullptr;
  const long n = BIO_get_mem_data(b, &data);
  return std::string(data, static_cast<std::size_t>(n));
}

Key new_key() {
  Key k(EVP_EC_gen("P-256"));
  if (!k) fail("cannot generate an EC P-256 key");
  return k;
}

std::string key_pem(EVP_PKEY* k) {
  Bio b(BIO_new(BIO_s_mem()));
  if (PEM_write_bio_PrivateKey(b.get(), k, nullptr, nullptr, 0, nullptr, nullptr) != 1)
    fail("cannot encode a key");
  return bio_text(b.get());
}
std::string cert_pem(X509* c) {
  Bio b(BIO_new(BIO_s_mem()));
  if (PEM_write_bio_X509(b.get(), c) != 1) fail("cannot encode a certificate");
  return bio_text(b.get());
}

Key load_key(const fs::path& p) {
  Bio b(BIO_new_file(p.c_str(), "r"));
  if (!b) fail("cannot read " + p.string());
  Key k(PEM_read_bio_PrivateKey(b.get(), nullptr, nullptr, nullptr));
  if (!k) fail(p.string() + " is not a PEM private key");
  return k;
}
Cert load_cert(const fs::path& p) {
  Bio b(BIO_new_file(p.c_str(), "r"));
  if (!b) fail("cannot read " + p.string());
  Cert c(PEM_read_bio_X509(b.get(), nullptr, nullptr, nullptr));
  if (!c) fail(p.string() + " is not a PEM certificate");
  return c;
}

std::int64_t asn1_seconds(const ASN1_TIME* t) {
  std::tm tm{};
  if (ASN1_TIME_to_tm(t, &tm) != 1) return 0;
  return static_cast<std::int64_t>(timegm(&tm));
}

std::string serial_hex(X509* c) {
  std::unique_ptr<BIGNUM, Deleter<BIGNUM, BN_free>> bn(
      ASN1_INTEGER_to_BN(X509_get0_serialNumber(c), nullptr));
  char* hex = BN_bn2hex(bn.get());
  std::string out(hex);
  OPENSSL_free(hex);
  return out;
}

void add_ext(X509* cert, X509* issuer, int nid, const char* value) {
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, issuer, cert, nullptr, nullptr, 0);
  X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &ctx, nid, value);
  if (ext == nullptr) fail(std::string("cannot make extension ") + value);
  X509_add_ext(cert, ext, -1);
  X509_EXTENSION_free(ext);
}

// `issuer` null: self-signed (the CA).
Cert make_cert(EVP_PKEY* key, const std::string& cn, const std::string& org,
               const std::string& country, std::int64_t not_before, std::int64_t not_after,
               X509* issuer, EVP_PKEY* issuer_key, bool ca) {
  Cert c(X509_new());
  X509_set_version(c.get(), 2);
  std::unique_ptr<BIGNUM, Deleter<BIGNUM, BN_free>> bn(BN_new());
  if (!bn || BN_rand(bn.get(), 127, BN_RAND_TOP_ANY, BN_RAND_BOTTOM_ANY) != 1)
    fail("no random serial");
  BN_to_ASN1_INTEGER(bn.get(), X509_get_serialNumber(c.get()));
  ASN1_TIME_set(X509_getm_notBefore(c.get()), static_cast<time_t>(not_before));
  ASN1_TIME_set(X509_getm_notAfter(c.get()), static_cast<time_t>(not_after));
  X509_NAME* name = X509_get_subject_name(c.get());
  X509_NAME_add_entry_by_txt(name, "C", MBSTRING_UTF8,
                             reinterpret_cast<const unsigned char*>(country.c_str()), -1, -1, 0);
  X509_NAME_add_entry_by_txt(name, "O", MBSTRING_UTF8,
                             reinterpret_cast<const unsigned char*>(org.c_str()), -1, -1, 0);
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_UTF8,
                             reinterpret_cast<const unsigned char*>(cn.c_str()), -1, -1, 0);
  X509_set_issuer_name(c.get(), issuer ? X509_get_subject_name(issuer) : name);
  X509_set_pubkey(c.get(), key);
  X509* signer = issuer ? issuer : c.get();
  add_ext(c.get(), signer, NID_basic_constraints, ca ? "critical,CA:TRUE" : "critical,CA:FALSE");
  add_ext(c.get(), signer, NID_key_usage,
          ca ? "critical,digitalSignature,keyCertSign,cRLSign"
             : "critical,digitalSignature,keyAgreement");
  add_ext(c.get(), signer, NID_subject_key_identifier, "hash");
  if (!ca) add_ext(c.get(), signer, NID_authority_key_identifier, "keyid:always");
  if (X509_sign(c.get(), issuer_key ? issuer_key : key, EVP_sha256()) == 0)
    fail("cannot sign the certificate of " + cn);
  return c;
}

// S/MIME, detached, text: what Fast DDS's access control reads (as `openssl smime -sign -text`).
std::string smime_sign(const std::string& text, X509* cert, EVP_PKEY* key) {
  const int flags = PKCS7_DETACHED | PKCS7_TEXT | PKCS7_STREAM;
  Bio in(BIO_new_mem_buf(text.data(), static_cast<int>(text.size())));
  P7 p7(PKCS7_sign(cert, key, nullptr, in.get(), flags));
  if (!p7) fail("cannot sign a document");
  Bio out(BIO_new(BIO_s_mem()));
  if (SMIME_write_PKCS7(out.get(), p7.get(), in.get(), flags) != 1)
    fail("cannot write the S/MIME document");
  return bio_text(out.get());
}

struct Revoked {
  std::string name, serial;
  std::int64_t at = 0;
};

std::string crl_pem(X509* ca, EVP_PKEY* ca_key, const std::vector<Revoked>& revoked, int number) {
  Crl crl(X509_CRL_new());
  X509_CRL_set_version(crl.get(), 1);
  X509_CRL_set_issuer_name(crl.get(), X509_get_subject_name(ca));
  std::unique_ptr<ASN1_TIME, Deleter<ASN1_TIME, ASN1_TIME_free>> last(
      ASN1_TIME_set(nullptr, std::time(nullptr)));
  X509_CRL_set1_lastUpdate(crl.get(), last.get());
  // OpenSSL refuses every certificate once a CRL's next update has passed: it lasts as long as the
  // CA.
  X509_CRL_set1_nextUpdate(crl.get(), X509_get0_notAfter(ca));
  for (const auto& r : revoked) {
    X509_REVOKED* entry = X509_REVOKED_new();
    BIGNUM* bn = nullptr;
    if (BN_hex2bn(&bn, r.serial.c_str()) == 0) fail("bad serial " + r.serial);
    ASN1_INTEGER* serial = BN_to_ASN1_INTEGER(bn, nullptr);
    BN_free(bn);
    X509_REVOKED_set_serialNumber(entry, serial);
    ASN1_INTEGER_free(serial);
    std::unique_ptr<ASN1_TIME, Deleter<ASN1_TIME, ASN1_TIME_free>> at(
        ASN1_TIME_set(nullptr, static_cast<time_t>(r.at)));
    X509_REVOKED_set_revocationDate(entry, at.get());
    X509_CRL_add0_revoked(crl.get(), entry);
  }
  std::unique_ptr<ASN1_INTEGER, Deleter<ASN1_INTEGER, ASN1_INTEGER_free>> crl_number(
      ASN1_INTEGER_new());
  ASN1_INTEGER_set(crl_number.get(), number);
  X509_CRL_add1_ext_i2d(crl.get(), NID_crl_number, crl_number.get(), 0, 0);
  X509_CRL_sort(crl.get());
  if (X509_CRL_sign(crl.get(), ca_key, EVP_sha256()) == 0) fail("cannot sign the revocation list");
  Bio b(BIO_new(BIO_s_mem()));
  PEM_write_bio_X509_CRL(b.get(), crl.get());
  return bio_text(b.get());
}

// An exclusive lock of the store for the lifetime of the object.
class StoreLock {
 public:
  explicit StoreLock(const fs::path& dir) {
    fs::create_directories(dir);
    fd_ = ::open((dir / ".lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0600);
    if (fd_ < 0 || ::flock(fd_, LOCK_EX) != 0)
      throw std::runtime_error("cannot lock " + (dir / ".lock").string());
  }
  ~StoreLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  StoreLock(const StoreLock&) = delete;
  StoreLock& operator=(const StoreLock&) = delete;

 private:
  int fd_ = -1;
};

nlohmann::json read_json(const fs::path& p, nlohmann::json fallback) {
  if (!fs::exists(p)) return fallback;
  return nlohmann::json::parse(read_file(p));
}

std::vector<Revoked> revoked_list(const fs::path& dir) {
  std::vector<Revoked> out;
  for (const auto& r : read_json(dir / "ca" / "revoked.json", nlohmann::json::array())) {
    out.push_back({r.at("name").get<std::string>(), r.at("serial").get<std::string>(),
                   r.at("at").get<std::int64_t>()});
  }
  return out;
}

void write_crl(const fs::path& dir, const std::vector<Revoked>& revoked) {
  auto ca = load_cert(dir / "ca" / "ca.crt");
  auto key = load_key(dir / "ca" / "ca.key");
  nlohmann::json list = nlohmann::json::array();
  for (const auto& r : revoked)
    list.push_back({{"name", r.name}, {"serial", r.serial}, {"at", r.at}});
  write_file(dir / "ca" / "revoked.json", list.dump(1) + "\n", false);
  write_file(dir / "ca" / "crl.pem",
             crl_pem(ca.get(), key.get(), revoked, static_cast<int>(revoked.size()) + 1), false);
}

void rule_xml(std::ostringstream& o, const char* kind, const std::vector<access::Access>& list,
              const std::vector<std::string>& parts) {
  std::set<std::string> names;
  for (const auto& a : list) names.insert(a.topic->name);
  if (names.empty() || parts.empty()) return;
  o << "        <" << kind << ">\n          <topics>\n";
  for (const auto& n : names) o << "            <topic>" << n << "</topic>\n";
  o << "          </topics>\n          <partitions>\n";
  for (const auto& p : parts) o << "            <partition>" << p << "</partition>\n";
  o << "          </partitions>\n        </" << kind << ">\n";
}

}  // namespace

std::string governance_xml() {
  std::ostringstream o;
  const auto rule = [&](const char* expr, const char* protection) {
    o << "        <topic_rule>\n"
      << "          <topic_expression>" << expr << "</topic_expression>\n"
      << "          <enable_discovery_protection>false</enable_discovery_protection>\n"
      << "          <enable_liveliness_protection>false</enable_liveliness_protection>\n"
      << "          <enable_read_access_control>true</enable_read_access_control>\n"
      << "          <enable_write_access_control>true</enable_write_access_control>\n"
      << "          <metadata_protection_kind>NONE</metadata_protection_kind>\n"
      << "          <data_protection_kind>" << protection << "</data_protection_kind>\n"
      << "        </topic_rule>\n";
  };
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<!-- Generated by `rehab security`: no unauthenticated participant joins a domain; every\n"
    << "     topic's readers and writers are access-controlled; patient data, commands, status, "
       "session\n"
    << "     and safety streams are encrypted (AES-GCM), and so are the health streams. -->\n"
    << "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\"\n"
    << "     "
       "xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/"
       "omg_shared_ca_governance.xsd\">\n"
    << "  <domain_access_rules>\n    <domain_rule>\n"
    << "      <domains><id_range><min>0</min><max>232</max></id_range></domains>\n"
    << "      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n"
    << "      <enable_join_access_control>true</enable_join_access_control>\n"
    << "      <discovery_protection_kind>NONE</discovery_protection_kind>\n"
    << "      <liveliness_protection_kind>NONE</liveliness_protection_kind>\n"
    << "      <rtps_protection_kind>NONE</rtps_protection_kind>\n"
    << "      <topic_access_rules>\n";
  // Every topic encrypted, the heartbeats too: Fast DDS 2.9.1 fails to decode a SIGNed payload
  // whose length is not a multiple of 4 ("Error decoding encoded payload"; docs/security.md).
  rule("*", "ENCRYPT");
  o << "      </topic_access_rules>\n    </domain_rule>\n  </domain_access_rules>\n</dds>\n";
  return o.str();
}

std::string permissions_xml(const std::string& identity, const std::string& subject,
                            std::int64_t not_before_s, std::int64_t not_after_s) {
  std::string bed;
  const auto* role = access::role_of_identity(identity, &bed);
  if (role == nullptr)
    throw std::runtime_error("'" + identity + "' is not an identity of a known role");
  const auto parts = access::partitions(*role, bed);
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<!-- Generated by `rehab security` from common/src/access.cpp: role " << role->name
    << (bed.empty() ? std::string() : ", bed " + bed) << ". Default DENY. -->\n"
    << "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\"\n"
    << "     "
       "xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/"
       "omg_shared_ca_permissions.xsd\">\n"
    << "  <permissions>\n    <grant name=\"" << identity << "_grant\">\n"
    << "      <subject_name>" << subject << "</subject_name>\n"
    << "      <validity><not_before>" << iso_utc(not_before_s) << "</not_before><not_after>"
    << iso_utc(not_after_s) << "</not_after></validity>\n"
    << "      <allow_rule>\n        "
       "<domains><id_range><min>0</min><max>232</max></id_range></domains>\n";
  rule_xml(o, "publish", role->publish, parts);
  rule_xml(o, "subscribe", role->subscribe, parts);
  o << "      </allow_rule>\n      <default>DENY</default>\n    </grant>\n  "
       "</permissions>\n</dds>\n";
  return o.str();
}

Store::Store(std::string dir) : dir_(std::move(dir)) {}

bool Store::exists() const { return fs::exists(fs::path(dir_) / "ca" / "ca.crt"); }
bool Store::has_ca_key() const { return fs::exists(fs::path(dir_) / "ca" / "ca.key"); }

bool Store::init_if_missing(const StoreSettings& settings) {
  {
    StoreLock lock{fs::path(dir_)};
    if (exists()) return false;
  }
  try {
    init(settings);
    return true;
  } catch (const std::runtime_error&) {
    if (exists()) return false;  // another process made it meanwhile
    throw;
  }
}

void Store::init(const StoreSettings& settings) {
  const fs::path dir(dir_);
  StoreLock lock(dir);
  if (exists())
    throw std::runtime_error(dir_ + " already holds a CA (ca/ca.crt); use another folder");
  fs::create_directories(dir / "ca");
  fs::create_directories(dir / "identities");
  fs::permissions(dir, fs::perms::owner_all);
  fs::permissions(dir / "ca", fs::perms::owner_all);
  const auto now = now_s();
  auto key = new_key();
  auto ca =
      make_cert(key.get(), settings.organisation + " CA", settings.organisation, settings.country,
                now - 86400, now + static_cast<std::int64_t>(settings.ca_days) * 86400, nullptr,
                nullptr, true);
  write_file(dir / "ca" / "ca.key", key_pem(key.get()), true);
  write_file(dir / "ca" / "ca.crt", cert_pem(ca.get()), false);
  write_file(
      dir / "ca" / "store.json",
      nlohmann::json{{"organisation", settings.organisation}, {"country", settings.country}}.dump(
          1) +
          "\n",
      false);
  write_crl(dir, {});
  const auto gov = governance_xml();
  write_file(dir / "governance.xml", gov, false);
  write_file(dir / "governance.p7s", smime_sign(gov, ca.get(), key.get()), false);
}

bool Store::has_identity(const std::string& name) const {
  const auto id = fs::path(dir_) / "identities" / name;
  return fs::exists(id / "cert.pem") && fs::exists(id / "key.pem") &&
         fs::exists(id / "permissions.p7s");
}

bool Store::issue(const std::string& name, int days, bool renew, int backdate_days) {
  if (access::role_of_identity(name) == nullptr) {
    std::string known;
    for (const auto& r : access::roles()) {
      known +=
          (known.empty() ? "" : ", ") + r.name + (r.scope == access::Scope::kBed ? ".<bed>" : "");
    }
    throw std::runtime_error("'" + name + "' is not an identity name; one of: " + known);
  }
  std::string bed;
  access::role_of_identity(name, &bed);
  if (!bed.empty()) {
    for (const char c : bed) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) {
        throw std::runtime_error("'" + name +
                                 "': the bed id may hold letters, digits, '_', '-', '.' only");
      }
    }
  }
  if (days < 1 || days > 36500) throw std::runtime_error("validity must be 1-36500 days");
  const fs::path dir(dir_);
  StoreLock lock(dir);
  if (!has_ca_key())
    throw std::runtime_error(dir_ +
                             " has no CA key (ca/ca.key): issue identities on the CA's host");
  const auto id = dir / "identities" / name;
  if (!renew && has_identity(name)) {
    const auto cert = load_cert(id / "cert.pem");
    if (asn1_seconds(X509_get0_notAfter(cert.get())) > now_s()) return false;
  }
  const auto settings = read_json(dir / "ca" / "store.json", nlohmann::json::object());
  const auto org = settings.value("organisation", std::string("Hybrid Rehab Clinic"));
  const auto country = settings.value("country", std::string("DE"));
  auto ca = load_cert(dir / "ca" / "ca.crt");
  auto ca_key = load_key(dir / "ca" / "ca.key");
  const auto not_before = now_s() - 86400 - static_cast<std::int64_t>(backdate_days) * 86400;
  const auto not_after = not_before + 86400 + static_cast<std::int64_t>(days) * 86400;
  auto key = new_key();
  auto cert = make_cert(key.get(), name, org, country, not_before, not_after, ca.get(),
                        ca_key.get(), false);
  fs::create_directories(id);
  fs::permissions(id, fs::perms::owner_all);
  write_file(id / "key.pem", key_pem(key.get()), true);
  write_file(id / "cert.pem", cert_pem(cert.get()), false);
  const auto subject = "CN=" + name + ", O=" + org + ", C=" + country;
  const auto xml = permissions_xml(name, subject, not_before, not_after);
  write_file(id / "permissions.xml", xml, false);
  write_file(id / "permissions.p7s", smime_sign(xml, ca.get(), ca_key.get()), false);
  return true;
}

std::string Store::refresh(const std::vector<std::string>& names) {
  const fs::path dir(dir_);
  StoreLock lock(dir);
  if (!has_ca_key()) return "";
  std::string changed;
  auto ca = load_cert(dir / "ca" / "ca.crt");
  auto ca_key = load_key(dir / "ca" / "ca.key");
  const auto gov = governance_xml();
  if (!fs::exists(dir / "governance.xml") || read_file(dir / "governance.xml") != gov) {
    write_file(dir / "governance.xml", gov, false);
    write_file(dir / "governance.p7s", smime_sign(gov, ca.get(), ca_key.get()), false);
    changed = "governance";
  }
  const auto settings = read_json(dir / "ca" / "store.json", nlohmann::json::object());
  const auto org = settings.value("organisation", std::string("Hybrid Rehab Clinic"));
  const auto country = settings.value("country", std::string("DE"));
  for (const auto& name : names) {
    const auto id = dir / "identities" / name;
    if (!fs::exists(id / "cert.pem") || access::role_of_identity(name) == nullptr) continue;
    auto cert = load_cert(id / "cert.pem");
    const auto xml = permissions_xml(name, "CN=" + name + ", O=" + org + ", C=" + country,
                                     asn1_seconds(X509_get0_notBefore(cert.get())),
                                     asn1_seconds(X509_get0_notAfter(cert.get())));
    if (fs::exists(id / "permissions.xml") && read_file(id / "permissions.xml") == xml) continue;
    write_file(id / "permissions.xml", xml, false);
    write_file(id / "permissions.p7s", smime_sign(xml, ca.get(), ca_key.get()), false);
    changed += (changed.empty() ? "" : ", ") + ("permissions of " + name);
  }
  return changed;
}

void Store::revoke(const std::string& name) {
  const fs::path dir(dir_);
  StoreLock lock(dir);
  if (!has_ca_key())
    throw std::runtime_error(dir_ +
                             " has no CA key (ca/ca.key): revoke identities on the CA's host");
  const auto id = dir / "identities" / name;
  if (!fs::exists(id / "cert.pem"))
    throw std::runtime_error("no identity '" + name + "' in " + dir_);
  auto cert = load_cert(id / "cert.pem");
  auto revoked = revoked_list(dir);
  revoked.push_back({name, serial_hex(cert.get()), now_s()});
  write_crl(dir, revoked);
  // Keep the certificate as the record of what was revoked; the key is gone with it.
  const auto record = dir / "identities" / ".revoked" / (name + "-" + serial_hex(cert.get()));
  fs::create_directories(record.parent_path());
  fs::rename(id, record);
  fs::remove(record / "key.pem");
}

void Store::bundle(const std::vector<std::string>& names, const std::string& out) const {
  const fs::path dir(dir_), to(out);
  if (fs::exists(to) && !fs::is_empty(to)) throw std::runtime_error(out + " is not empty");
  for (const auto& n : names) {
    if (!has_identity(n))
      throw std::runtime_error("no identity '" + n + "' in " + dir_ + " (rehab security issue " +
                               n + ")");
  }
  fs::create_directories(to / "ca");
  fs::create_directories(to / "identities");
  fs::permissions(to, fs::perms::owner_all);
  fs::copy_file(dir / "ca" / "ca.crt", to / "ca" / "ca.crt");
  fs::copy_file(dir / "ca" / "crl.pem", to / "ca" / "crl.pem");
  fs::copy_file(dir / "governance.p7s", to / "governance.p7s");
  for (const auto& n : names) {
    const auto from = dir / "identities" / n;
    const auto id = to / "identities" / n;
    fs::create_directories(id);
    fs::permissions(id, fs::perms::owner_all);
    for (const char* f : {"cert.pem", "permissions.p7s", "permissions.xml"})
      fs::copy_file(from / f, id / f);
    write_file(id / "key.pem", read_file(from / "key.pem"), true);
  }
}

void Store::issue_tls_server(const std::vector<std::string>& hosts, int days,
                             const std::string& out_dir) const {
  if (hosts.empty())
    throw std::runtime_error("a TLS server certificate needs at least one host name or address");
  if (days < 1 || days > 825)
    throw std::runtime_error("a TLS server certificate's validity must be 1-825 days");
  std::string san;
  for (const auto& h : hosts) {
    if (h.empty() || h.size() > 253)
      throw std::runtime_error("host name '" + h + "' is empty or too long");
    bool ip = true;
    for (const char c : h) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == ':')) {
        throw std::runtime_error("'" + h + "' is not a host name or an IP address");
      }
      if (!(std::isdigit(static_cast<unsigned char>(c)) || c == '.' || c == ':' ||
            std::isxdigit(static_cast<unsigned char>(c))))
        ip = false;
    }
    const bool looks_ip =
        ip && (h.find(':') != std::string::npos || std::count(h.begin(), h.end(), '.') == 3);
    san += (san.empty() ? "" : ",") + std::string(looks_ip ? "IP:" : "DNS:") + h;
  }
  const fs::path dir(dir_);
  if (!has_ca_key())
    throw std::runtime_error(dir_ +
                             " has no CA key (ca/ca.key): issue certificates on the CA's host");
  const auto settings = read_json(dir / "ca" / "store.json", nlohmann::json::object());
  const auto org = settings.value("organisation", std::string("Hybrid Rehab Clinic"));
  const auto country = settings.value("country", std::string("DE"));
  auto ca = load_cert(dir / "ca" / "ca.crt");
  auto ca_key = load_key(dir / "ca" / "ca.key");
  auto key = new_key();
  Cert c(X509_new());
  X509_set_version(c.get(), 2);
  std::unique_ptr<BIGNUM, Deleter<BIGNUM, BN_free>> bn(BN_new());
  if (!bn || BN_rand(bn.get(), 127, BN_RAND_TOP_ANY, BN_RAND_BOTTOM_ANY) != 1)
    fail("no random serial");
  BN_to_ASN1_INTEGER(bn.get(), X509_get_serialNumber(c.get()));
  const auto not_before = now_s() - 3600;
  ASN1_TIME_set(X509_getm_notBefore(c.get()), static_cast<time_t>(not_before));
  ASN1_TIME_set(X509_getm_notAfter(c.get()),
                static_cast<time_t>(not_before + 3600 + static_cast<std::int64_t>(days) * 86400));
  X509_NAME* name = X509_get_subject_name(c.get());
  const auto cn = "console " + hosts.front();
  X509_NAME_add_entry_by_txt(name, "C", MBSTRING_UTF8,
                             reinterpret_cast<const unsigned char*>(country.c_str()), -1, -1, 0);
  X509_NAME_add_entry_by_txt(name, "O", MBSTRING_UTF8,
                             reinterpret_cast<const unsigned char*>(org.c_str()), -1, -1, 0);
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_UTF8,
                             reinterpret_cast<const unsigned char*>(cn.c_str()), -1, -1, 0);
  X509_set_issuer_name(c.get(), X509_get_subject_name(ca.get()));
  X509_set_pubkey(c.get(), key.get());
  add_ext(c.get(), ca.get(), NID_basic_constraints, "critical,CA:FALSE");
  add_ext(c.get(), ca.get(), NID_key_usage, "critical,digitalSignature");
  add_ext(c.get(), ca.get(), NID_ext_key_usage, "serverAuth");
  add_ext(c.get(), ca.get(), NID_subject_alt_name, san.c_str());
  add_ext(c.get(), ca.get(), NID_subject_key_identifier, "hash");
  add_ext(c.get(), ca.get(), NID_authority_key_identifier, "keyid:always");
  if (X509_sign(c.get(), ca_key.get(), EVP_sha256()) == 0)
    fail("cannot sign the console's certificate");
  const fs::path out(out_dir);
  fs::create_directories(out);
  write_file(out / "console.key", key_pem(key.get()), true);
  write_file(out / "console.crt", cert_pem(c.get()) + cert_pem(ca.get()), false);
}

std::vector<IdentityInfo> Store::list() const {
  std::vector<IdentityInfo> out;
  const fs::path ids = fs::path(dir_) / "identities";
  if (!fs::exists(ids)) return out;
  std::set<std::string> revoked_serials;
  for (const auto& r : revoked_list(dir_)) revoked_serials.insert(r.serial);
  for (const auto& e : fs::directory_iterator(ids)) {
    if (!e.is_directory() || e.path().filename().string().front() == '.') continue;
    if (!fs::exists(e.path() / "cert.pem")) continue;
    auto cert = load_cert(e.path() / "cert.pem");
    IdentityInfo i;
    i.name = e.path().filename().string();
    i.serial = serial_hex(cert.get());
    i.not_before_s = asn1_seconds(X509_get0_notBefore(cert.get()));
    i.not_after_s = asn1_seconds(X509_get0_notAfter(cert.get()));
    i.revoked = revoked_serials.count(i.serial) != 0;
    i.has_key = fs::exists(e.path() / "key.pem");
    out.push_back(i);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  return out;
}

}  // namespace rehab::pki
