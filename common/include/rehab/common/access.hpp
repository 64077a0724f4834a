// Who may write and read what: the least-privilege policy of the system, defined once.
//
// Every DDS participant runs as one identity of the clinic CA (security.hpp). An identity is a role
// and, for the roles that belong to one bed, that bed: "aan_coordinator.bed1" may write robot and
// stimulation commands in partition bed:bed1 and nowhere else. The same table generates the DDS
// Security permissions documents (`rehab security`) and tells the launcher which writer-reader
// pairs must have matched before therapy starts.
#pragma once

#include <string>
#include <vector>

#include "rehab/common/topics.hpp"

namespace rehab::access {

// Where a role's permissions apply.
enum class Scope {
  kBed,       // one bed: partition bed:<bed>; the identity is "<role>.<bed>"
  kEveryBed,  // every bed, read-only (a monitoring station): partition bed:* and replay:*
  kReplay,    // replayed recordings only: partition replay:* (never a live bed)
};

struct Access {
  const topics::TopicSpec* topic;
  // Created when the process starts (the launcher expects it matched before therapy); false for
  // an endpoint made later or only sometimes (a freeze's discovery probe, a tool's writer).
  bool at_start;
};

struct Role {
  std::string name;
  Scope scope;
  bool service;  // one of the system's processes (publishes heartbeats and endpoint reports)
  std::vector<Access> publish;
  std::vector<Access> subscribe;
};

// Every role: the eight services, "therapist" (a therapist station of one bed: session control and
// the emergency stop), "monitor.<bed>" / "monitor" (read-only), "remote_relay" (forwards one bed's
// monitoring streams) and "replay".
const std::vector<Role>& roles();
const Role* find_role(const std::string& name);
// The role of an identity name ("stimulator_bridge.bed1" -> stimulator_bridge; "monitor" ->
// monitor); nullptr when the name is not of the form the role's scope requires.
const Role* role_of_identity(const std::string& identity, std::string* bed = nullptr);
// "<role>.<bed>" for a bed role, the role's name otherwise.
std::string identity_name(const Role& role, const std::string& bed);
// The DDS partition expression of a role's permissions ("bed:bed1", "bed:*", "replay:*").
std::vector<std::string> partitions(const Role& role, const std::string& bed);

bool may_publish(const Role& role, const std::string& topic);
bool may_subscribe(const Role& role, const std::string& topic);
// The roles that may write `topic` in a live bed's partition (the recorder attributes a writer with
// them); a replay writes only in replay:*.
std::vector<std::string> writers_of(const std::string& topic);

// A writer-reader pair that must have matched before therapy starts.
struct Pair {
  std::string topic;
  std::string writer;  // service (role) name
  std::string reader;
};
// Every pair between the given services of one bed, from their at-start endpoints.
std::vector<Pair> required_pairs(const std::vector<std::string>& services);

}  // namespace rehab::access
