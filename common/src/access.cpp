#include "rehab/common/access.hpp"

#include <algorithm>
#include <set>

namespace rehab::access {
namespace {
using namespace topics;

// A process frozen longer than its lease re-announces its endpoints through a topic of its own
// (dds.cpp, reannounce_endpoints): created only then.
const TopicSpec kDiscoveryProbe{"rehab/internal/discovery_probe", "rehab::msg::Heartbeat", "safety",
                                kHeartbeat.qos, "discovery probe after a freeze"};

std::vector<Access> at_start(std::initializer_list<const TopicSpec*> list) {
  std::vector<Access> out;
  for (const auto* t : list) out.push_back({t, true});
  return out;
}
std::vector<Access> later(std::initializer_list<const TopicSpec*> list) {
  std::vector<Access> out;
  for (const auto* t : list) out.push_back({t, false});
  return out;
}
std::vector<Access> every_topic(bool start) {
  std::vector<Access> out;
  for (const auto* t : all_topics()) out.push_back({t, start});
  return out;
}
std::vector<Access> operator+(std::vector<Access> a, const std::vector<Access>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// What every service writes: its heartbeat, its endpoint report, safety events (security refusals
// among them), and the discovery probe after a freeze (which it also reads).
std::vector<Access> service_publish(std::initializer_list<const TopicSpec*> own) {
  return at_start(own) + at_start({&kHeartbeat, &kEndpointReport, &kSafetyEvents}) +
         later({&kDiscoveryProbe});
}
std::vector<Access> service_subscribe(std::initializer_list<const TopicSpec*> own) {
  return at_start(own) + later({&kDiscoveryProbe});
}

// What a monitoring station shows (rehab monitor) and the remote relay forwards.
std::vector<Access> monitoring_topics(bool start) {
  std::vector<Access> out;
  for (const auto* t : {&kHeartbeat, &kSessionState, &kSessionEvents, &kRepetitionOutcome,
                        &kSafetyEvents, &kSimTruth}) {
    out.push_back({t, start});
  }
  return out;
}

// A recording may be replayed on every topic but the ones that could drive or reconfigure a
// patient's devices (tools/rehab/system/replay.cpp refuses the same).
std::vector<Access> replayable() {
  static const std::set<std::string> never{
      kRobotCommand.name,  kStimCommand.name,   kEmergencyStop.name,      kSessionControl.name,
      kSimRobotDrive.name, kSimStimOutput.name, kRestSegmentRequest.name, kSessionCalibration.name};
  std::vector<Access> out;
  for (const auto* t : all_topics()) {
    if (never.count(t->name) == 0) out.push_back({t, false});
  }
  return out;
}

std::vector<Role> make_roles() {
  std::vector<Role> r;
  r.push_back({"plant_simulator", Scope::kBed, true,
               service_publish({&kSimEmg, &kSimRobotSensors, &kSimTruth}),
               service_subscribe({&kSimRobotDrive, &kSimStimOutput, &kSessionState})});
  r.push_back({"sensor_gateway", Scope::kBed, true, service_publish({&kEmgFrames}),
               service_subscribe({&kSimEmg})});
  r.push_back(
      {"feature_service", Scope::kBed, true,
       service_publish({&kEmgFeatures, &kEmgTriggers, &kEmgRestCalibration}),
       service_subscribe({&kEmgFrames, &kSessionEvents, &kSessionState, &kRestSegmentRequest})});
  r.push_back({"fuzzy_inference", Scope::kBed, true, service_publish({&kPainEstimate}),
               service_subscribe({&kEmgFeatures, &kJointState, &kSessionEvents})});
  r.push_back({"aan_coordinator", Scope::kBed, true,
               service_publish({&kRobotCommand, &kStimCommand, &kSessionState, &kSessionEvents,
                                &kRepetitionOutcome, &kEmergencyStop, &kRestSegmentRequest,
                                &kSessionCalibration}),
               service_subscribe({&kJointState, &kRobotStatus, &kStimStatus, &kPainEstimate,
                                  &kEmgFeatures, &kEmgTriggers, &kEmgRestCalibration,
                                  &kEmergencyStop, &kSessionControl, &kHeartbeat})});
  r.push_back({"robot_bridge", Scope::kBed, true,
               service_publish({&kJointState, &kRobotStatus, &kSimRobotDrive}),
               service_subscribe({&kRobotCommand, &kEmergencyStop, &kSimRobotSensors})});
  // The output stage of the plant only with the simulated backend (a real one drives a device):
  // permitted, not required at start-up.
  r.push_back({"stimulator_bridge", Scope::kBed, true,
               service_publish({&kStimStatus}) + later({&kSimStimOutput}),
               service_subscribe({&kStimCommand, &kEmergencyStop, &kSessionCalibration})});
  // The fake devices of the device-backend tests (tests/devices): each speaks a real device's
  // protocol on a pseudo-terminal and drives the plant simulator's output stage with what it
  // applies.
  r.push_back({"fake_stimulator", Scope::kBed, true, service_publish({&kSimStimOutput}),
               service_subscribe({})});
  r.push_back({"session_recorder", Scope::kBed, true, service_publish({}),
               every_topic(true) + later({&kDiscoveryProbe})});
  // A therapist station of one bed (rehab session / estop, the launcher driving a session).
  r.push_back({"therapist", Scope::kBed, false, later({&kSessionControl, &kEmergencyStop}),
               every_topic(false)});
  // Read-only: one bed (a remote observer), or every bed (the clinic's monitoring station).
  r.push_back({"observer", Scope::kBed, false, {}, every_topic(false)});
  r.push_back({"monitor", Scope::kEveryBed, false, {}, every_topic(false)});
  // Forwards one bed's monitoring streams to a remote station (tools/remote_relay).
  r.push_back(
      {"remote_relay", Scope::kBed, false, monitoring_topics(false), monitoring_topics(false)});
  r.push_back({"replay", Scope::kReplay, false, replayable(), {}});
  return r;
}

bool has(const std::vector<Access>& list, const std::string& topic) {
  return std::any_of(list.begin(), list.end(),
                     [&](const Access& a) { return topic == a.topic->name; });
}

}  // namespace

const std::vector<Role>& roles() {
  static const std::vector<Role> all = make_roles();
  return all;
}

const Role* find_role(const std::string& name) {
  for (const auto& r : roles()) {
    if (r.name == name) return &r;
  }
  return nullptr;
}

const Role* role_of_identity(const std::string& identity, std::string* bed) {
  const auto dot = identity.find('.');
  const auto* role = find_role(identity.substr(0, dot));
  if (role == nullptr) return nullptr;
  const bool bed_scoped = role->scope == Scope::kBed;
  if (bed_scoped != (dot != std::string::npos) || (bed_scoped && dot + 1 >= identity.size()))
    return nullptr;
  if (bed != nullptr) *bed = bed_scoped ? identity.substr(dot + 1) : std::string();
  return role;
}

std::string identity_name(const Role& role, const std::string& bed) {
  return role.scope == Scope::kBed ? role.name + "." + bed : role.name;
}

std::vector<std::string> partitions(const Role& role, const std::string& bed) {
  switch (role.scope) {
    case Scope::kBed:
      return {"bed:" + bed};
    case Scope::kEveryBed:
      return {"bed:*", "replay:*"};
    case Scope::kReplay:
      return {"replay:*"};
  }
  return {};
}

bool may_publish(const Role& role, const std::string& topic) { return has(role.publish, topic); }
bool may_subscribe(const Role& role, const std::string& topic) {
  return has(role.subscribe, topic);
}

std::vector<std::string> writers_of(const std::string& topic) {
  std::vector<std::string> out;
  for (const auto& r : roles()) {
    if (r.scope == Scope::kBed && may_publish(r, topic)) out.push_back(r.name);
  }
  return out;
}

std::vector<Pair> required_pairs(const std::vector<std::string>& services) {
  std::vector<Pair> out;
  for (const auto& w : services) {
    const auto* wr = find_role(w);
    if (wr == nullptr || !wr->service) continue;
    for (const auto& pub : wr->publish) {
      // The endpoint reports carry the matches themselves (and do not list their own).
      if (!pub.at_start || pub.topic == &kEndpointReport) continue;
      for (const auto& r : services) {
        const auto* rr = find_role(r);
        if (rr == nullptr || !rr->service || r == w) continue;
        for (const auto& sub : rr->subscribe) {
          if (sub.at_start && sub.topic == pub.topic) out.push_back({pub.topic->name, w, r});
        }
      }
    }
  }
  return out;
}

}  // namespace rehab::access
