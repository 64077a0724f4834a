// DDS Security for every participant: the identity store, and the participant settings that make a
// participant an authenticated identity of the clinic CA (PKI-DH, permissions, AES-GCM, the CRL).
//
// An identity store (`rehab security init`, tools/rehab/security) or a host's bundle of it
// (`rehab security bundle`) holds:
//   ca/ca.crt                          the clinic CA: identity CA and permissions CA
//   ca/crl.pem                         revoked identities (signed by the CA; always present)
//   ca/ca.key                          the CA's private key (only in the store on the CA's host)
//   governance.p7s                     what is protected on which domains (signed)
//   identities/<name>/cert.pem key.pem permissions.p7s   one identity (key readable by its owner
//   only)
// Without security a participant runs only with --insecure: a development switch that keeps it on
// this host (shared memory and UDPv4 on 127.0.0.1) and says so in every heartbeat.
#pragma once

#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <stdexcept>
#include <string>

namespace rehab::security {

class SecurityError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// $REHAB_SECURITY_DIR, else <executable>/../../security (the checkout's git-ignored `security/`
// when run from build/bin), else ./security.
std::string default_store();

struct IdentityFiles {
  std::string name;
  std::string dir;  // the store or bundle
  std::string ca_cert, crl, governance, cert, key, permissions;
  std::int64_t not_after_s = 0;  // the certificate's expiry (Unix time)
};

// Identity `name` in `dir`, every file checked: present, the private key readable by its owner
// only, the certificate not expired. SecurityError names what is wrong and what to run.
IdentityFiles locate(const std::string& dir, const std::string& name);

// Adds the DDS Security plugins and the identity's files to a participant's properties.
void apply(eprosima::fastdds::dds::DomainParticipantQos& qos, const IdentityFiles& files);
// True when the participant's properties already name an authentication plugin (a profile of its
// own).
bool has_security(const eprosima::fastdds::dds::DomainParticipantQos& qos);
// The development switch: only shared memory and UDPv4 bound to 127.0.0.1, so nothing of an
// unsecured participant reaches the network. SecurityError for a profile that needs the network
// (TCP, a discovery server on another address).
void restrict_to_this_host(eprosima::fastdds::dds::DomainParticipantQos& qos);

// The warning an unsecured run prints at start and carries in every heartbeat.
inline constexpr const char* kInsecureWarning =
    "DDS Security OFF (--insecure, development only): unauthenticated, unencrypted, this host only";

}  // namespace rehab::security
