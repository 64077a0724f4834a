// The clinic's DDS Security material, made with OpenSSL's library: a CA (EC P-256), one identity
// (certificate and private key) per service and station of each bed, the governance document and a
// permissions document per identity generated from the access table (common/access.hpp), both
// signed by the CA as S/MIME, and a certificate revocation list. Layout: common/security.hpp.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace rehab::pki {

struct StoreSettings {
  std::string organisation = "Hybrid Rehab Clinic";
  std::string country = "DE";
  int ca_days = 3650;
};

struct IdentityInfo {
  std::string name;
  std::string serial;  // hex
  std::int64_t not_before_s = 0;
  std::int64_t not_after_s = 0;
  bool revoked = false;
  bool has_key = false;  // its private key is in this store
};

// One identity store on disk. Every change takes an exclusive lock of DIR/.lock, so two launchers
// issuing at once do not overwrite each other.
class Store {
 public:
  explicit Store(std::string dir);

  const std::string& dir() const { return dir_; }
  bool exists() const;      // a CA certificate is there
  bool has_ca_key() const;  // and its private key (the CA's host)
  // Creates the CA, an empty revocation list and the signed governance. Refused
  // (std::runtime_error) when the folder already holds a CA.
  void init(const StoreSettings& settings);
  // init() unless a CA is there already (two launchers of one host may both find none): true when
  // it created one.
  bool init_if_missing(const StoreSettings& settings);
  // Issues identity `name` (a role of access.hpp, "<role>.<bed>" for a bed role): a key pair, a
  // certificate valid for `days` days from `backdate_days` days ago, and its signed permissions.
  // An existing valid identity is kept unless `renew`. Returns true when it issued one.
  bool issue(const std::string& name, int days, bool renew, int backdate_days = 0);
  // What this version generates from the access table, for a store an older one wrote: the
  // governance and the permissions of `names` are written and signed again where they differ (the
  // certificates stay). Needs the CA's key; returns what it rewrote ("" when nothing).
  std::string refresh(const std::vector<std::string>& names);
  // Adds the identity's certificate to the revocation list and removes its key from the store.
  void revoke(const std::string& name);
  // A host's bundle: the CA certificate, the revocation list, the governance and only the named
  // identities (their keys private to the owner), in `out` (created; must be empty or absent).
  void bundle(const std::vector<std::string>& names, const std::string& out) const;
  std::vector<IdentityInfo> list() const;
  // An HTTPS server certificate of the clinic CA (for the therapist console), valid for the DNS
  // names and IP addresses in `hosts` (subjectAltName; at least one), for `days` days: writes
  // `out_dir`/console.crt (the certificate, then the CA's) and `out_dir`/console.key (0600).
  // A browser that trusts the clinic CA (ca/ca.crt) then trusts the console.
  void issue_tls_server(const std::vector<std::string>& hosts, int days,
                        const std::string& out_dir) const;
  bool has_identity(const std::string& name) const;

 private:
  std::string dir_;
};

// The permissions document of an identity (XML, unsigned) and the governance document: exposed for
// the tests, which check them against the access table.
std::string permissions_xml(const std::string& identity, const std::string& subject,
                            std::int64_t not_before_s, std::int64_t not_after_s);
std::string governance_xml();

}  // namespace rehab::pki
