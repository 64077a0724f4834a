#include "rehab/common/dds.hpp"

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <filesystem>

#include "rehab/common/cli.hpp"
#include "rehab/common/security.hpp"

namespace rehab::dds {
namespace {

eprosima::fastrtps::Duration_t to_duration(std::chrono::milliseconds ms) {
  if (ms.count() <= 0) return eprosima::fastrtps::c_TimeInfinite;
  return eprosima::fastrtps::Duration_t(static_cast<std::int32_t>(ms.count() / 1000),
                                        static_cast<std::uint32_t>((ms.count() % 1000) * 1000000));
}

template <class Qos>
void apply_contract(Qos& qos, const topics::QosContract& c) {
  qos.reliability().kind = c.reliability == topics::Reliability::kReliable
                               ? fdds::RELIABLE_RELIABILITY_QOS
                               : fdds::BEST_EFFORT_RELIABILITY_QOS;
  qos.durability().kind = c.durability == topics::Durability::kTransientLocal
                              ? fdds::TRANSIENT_LOCAL_DURABILITY_QOS
                              : fdds::VOLATILE_DURABILITY_QOS;
  qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  qos.history().depth = c.history_depth;
  qos.deadline().period = to_duration(c.deadline);
  qos.liveliness().kind = c.liveliness == topics::Liveliness::kManualByTopic
                              ? fdds::MANUAL_BY_TOPIC_LIVELINESS_QOS
                              : fdds::AUTOMATIC_LIVELINESS_QOS;
  qos.liveliness().lease_duration = to_duration(c.liveliness_lease);
  if (c.liveliness_lease.count() > 0) {
    qos.liveliness().announcement_period = to_duration(c.liveliness_lease / 3);
  }
  qos.lifespan().duration = to_duration(c.lifespan);
}

// The partition of one bed; a station watching every bed subscribes to "bed:*". A replayed
// recording is published in "replay:<bed>", which no live bed's process joins.
std::string bed_partition(const std::string& kind, const std::string& bed) {
  return kind + ":" + bed;
}

// Under DDS Security a lease that expires during the handshakes of a loaded host is not always
// recovered by Fast DDS 2.9; safety never rests on it (command deadline 50 ms, liveliness 100 ms).
constexpr std::int32_t kSecureLeaseS = 3;

std::once_flag g_profiles_once;
std::string g_profiles_loaded;

}  // namespace

std::string default_profiles_file() {
  if (const char* env = std::getenv("REHAB_DDS_PROFILES"); env != nullptr && *env != '\0')
    return env;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const auto candidate =
        exe.parent_path().parent_path().parent_path() / "deploy/dds/profiles.xml";
    if (std::filesystem::exists(candidate)) return candidate.string();
  }
  return "deploy/dds/profiles.xml";
}

fdds::DataWriterQos writer_qos(const topics::QosContract& c) {
  fdds::DataWriterQos qos = fdds::DATAWRITER_QOS_DEFAULT;
  apply_contract(qos, c);
  // A reader that missed a sample can only have it repaired while the writer still holds it. A
  // contract's depth is what a reader needs (a bridge wants only the latest status); the writer of
  // a volatile stream keeps at least kWriterRepairDepth samples so the recorder's repair, one
  // heartbeat later, finds them: with depth 1 a 50 Hz status had been overwritten 20 ms after it
  // was sent, and a recorder that fell behind under load lost 1-3 messages of every such stream.
  // Command streams too, within their 100 ms lifespan (the writer drops an expired sample: a repair
  // never delivers a stale command). Transient-local streams keep their depth: a late joiner gets
  // exactly the latched history.
  const int depth = c.durability == topics::Durability::kVolatile
                        ? std::max(c.history_depth, kWriterRepairDepth)
                        : c.history_depth;
  qos.history().depth = depth;
  qos.resource_limits().max_samples_per_instance = depth;
  // A writer writes its own bed's keys only (one, or one per service it relays for heartbeats).
  qos.resource_limits().max_instances = kMaxKeysPerBed;
  qos.resource_limits().max_samples = kMaxKeysPerBed * depth;
  qos.publish_mode().kind = fdds::SYNCHRONOUS_PUBLISH_MODE;
  qos.data_sharing().off();
  // A sample a reader missed (a datagram lost between hosts, a reader that fell behind) is repaired
  // after the reader answers the writer's next heartbeat: with Fast DDS's 3 s default the writer
  // has long overwritten it (the EMG frames' 32 samples last 160 ms). Every 100 ms, it is repaired
  // while still in the history (a whole single-host session used 26-29 CPU-s with either period).
  qos.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 100'000'000);
  return qos;
}

namespace {

// Keep-last `depth` of every key the reader may hold (see kMaxKeysPerBed). Fast DDS allocates the
// samples as they arrive; the limits bound them. max_samples also leaves room for the changes a
// reader knows it is missing: Fast DDS refuses a sample while the samples held plus the missing
// changes of its writer reach max_samples, so with exactly keys x depth (32 for a depth-1 status
// reader) a reader that had missed 32 samples of a 64-deep writer refused every new one until the
// gap was repaired (the coordinator refused 11 at a session's start). kReaderGapAllowance is Fast
// DDS's default max_samples, what every reader had before.
void limit_reader(fdds::DataReaderQos& qos, int depth, bool all_beds) {
  auto& rl = qos.resource_limits();
  rl.max_instances = all_beds ? kMaxBeds * kMaxKeysPerBed : kMaxKeysPerBed;
  rl.max_samples_per_instance = std::max(depth, 1);
  rl.max_samples = rl.max_instances * rl.max_samples_per_instance + kReaderGapAllowance;
}

}  // namespace

fdds::DataReaderQos reader_qos(const topics::QosContract& c, bool all_beds) {
  fdds::DataReaderQos qos = fdds::DATAREADER_QOS_DEFAULT;
  apply_contract(qos, c);
  limit_reader(qos, c.history_depth, all_beds);
  qos.data_sharing().off();
  return qos;
}

fdds::DataReaderQos archive_reader_qos(const topics::QosContract& c, bool all_beds) {
  fdds::DataReaderQos qos = reader_qos(c, all_beds);
  qos.history().depth = std::max(c.history_depth, 1000);
  limit_reader(qos, qos.history().depth, all_beds);
  qos.lifespan().duration = eprosima::fastrtps::c_TimeInfinite;
  return qos;
}

Participant::Participant(const ParticipantOptions& options) : options_(options) {
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  const std::string file =
      options_.profiles_file.empty() ? default_profiles_file() : options_.profiles_file;
  if (!std::filesystem::exists(file)) {
    throw DdsError("DDS profiles file not found: " + file +
                   " (set --dds-profiles or REHAB_DDS_PROFILES)");
  }
  bool load_failed = false;
  std::call_once(g_profiles_once, [&] {
    if (factory->load_XML_profiles_file(file) != ReturnCode_t::RETCODE_OK) load_failed = true;
    g_profiles_loaded = file;
  });
  if (load_failed) throw DdsError("cannot load DDS profiles from " + file + " (malformed XML?)");
  fdds::DomainParticipantQos pqos;
  if (factory->get_participant_qos_from_profile(options_.profile, pqos) !=
      ReturnCode_t::RETCODE_OK) {
    throw DdsError("participant profile '" + options_.profile + "' not found in " + file);
  }
  if (!options_.name.empty()) pqos.name(options_.name);
  if (const auto problem = cli::bed_id_problem(options_.bed_id); !problem.empty()) {
    throw DdsError("bed id '" + options_.bed_id + "' " + problem);
  }
  if (options_.partition_kind != "bed" && options_.partition_kind != "replay") {
    throw DdsError("partition kind '" + options_.partition_kind + "' is neither bed nor replay");
  }
  if (options_.insecure) {
    if (security::has_security(pqos)) {
      throw DdsError("--insecure, but profile '" + options_.profile + "' of " + file +
                     " enables DDS Security");
    }
    security::restrict_to_this_host(pqos);
  } else if (security::has_security(pqos)) {
    secure_ = true;  // a profile with security of its own (its identity is in the profile)
  } else if (options_.unsecured_network_benchmark) {
    // dds.hpp: a transport benchmark's plain baseline, never a participant of the system.
  } else {
    const auto dir =
        options_.security_dir.empty() ? security::default_store() : options_.security_dir;
    const auto files = security::locate(dir, options_.identity);
    security::apply(pqos, files);
    secure_ = true;
    identity_ = options_.identity;
    auto& lease = pqos.wire_protocol().builtin.discovery_config.leaseDuration;
    if (lease.seconds < kSecureLeaseS) lease = eprosima::fastrtps::Duration_t(kSecureLeaseS, 0);
  }
  if (options_.no_shared_memory) {
    // A process that died by a signal leaves its shared-memory port behind; a new participant
    // that takes the same port recreates its segment while peers keep writing into the old one, so
    // those peers never reach it (Fast DDS 2.9; fixed upstream in eProsima/Fast-DDS#4728). A
    // process restarted after a freeze met the same (the coordinator never heard it again). Over
    // UDPv4 (loopback on one host) the restarted process is reached by every peer.
    // A profile without shared memory (TCP, UDP only) is left as it is.
    auto& t = pqos.transport();
    auto& user = t.user_transports;
    const auto is_shm = [](const auto& d) {
      return std::dynamic_pointer_cast<eprosima::fastdds::rtps::SharedMemTransportDescriptor>(d) !=
             nullptr;
    };
    const bool had_shm = t.use_builtin_transports || std::any_of(user.begin(), user.end(), is_shm);
    if (had_shm) {
      user.erase(std::remove_if(user.begin(), user.end(), is_shm), user.end());
      t.use_builtin_transports = false;
      const bool has_udp = std::any_of(user.begin(), user.end(), [](const auto& d) {
        return std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(d) !=
               nullptr;
      });
      if (!has_udp)
        user.push_back(std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>());
    }
  }
  // Only the security callbacks: every entity keeps its own listener for its own events.
  participant_ =
      factory->create_participant(options_.domain_id, pqos, &listener_, fdds::StatusMask::none());
  if (participant_ == nullptr) {
    throw DdsError(
        "cannot create a DDS participant on domain " + std::to_string(options_.domain_id) +
        " with profile '" + options_.profile + "'" +
        (secure_ ? " (DDS Security refused it: the identity's certificate, key, permissions or "
                   "governance do not verify against the CA; Fast DDS's log above says which)"
                 : ""));
  }
  prefix_ = participant_->guid().guidPrefix;
  const auto partition = bed_partition(options_.partition_kind, options_.bed_id);
  fdds::PublisherQos pub_qos = fdds::PUBLISHER_QOS_DEFAULT;
  pub_qos.partition().push_back(partition.c_str());
  fdds::SubscriberQos sub_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
  sub_qos.partition().push_back(partition.c_str());
  publisher_ = participant_->create_publisher(pub_qos);
  subscriber_ = participant_->create_subscriber(sub_qos);
  if (publisher_ == nullptr || subscriber_ == nullptr)
    throw DdsError("cannot create publisher/subscriber");
}

Participant::~Participant() {
  if (participant_ == nullptr) return;
  participant_->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  participant_ = nullptr;
}

fdds::Subscriber* Participant::all_beds_subscriber() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (all_subscriber_ != nullptr) return all_subscriber_;
  fdds::SubscriberQos qos = fdds::SUBSCRIBER_QOS_DEFAULT;
  qos.partition().push_back((options_.partition_kind + ":*").c_str());
  all_subscriber_ = participant_->create_subscriber(qos);
  if (all_subscriber_ == nullptr) throw DdsError("cannot create the all-beds subscriber");
  return all_subscriber_;
}

void Participant::remove_writer(fdds::DataWriter* w, const StreamCounters* c) {
  if (participant_ == nullptr) return;
  publisher_->delete_datawriter(w);
  std::lock_guard<std::mutex> lock(mutex_);
  writers_.erase(std::remove(writers_.begin(), writers_.end(), w), writers_.end());
  retire(c);
}

void Participant::remove_reader(fdds::DataReader* r, const StreamCounters* c) {
  // A reader that outlives its participant was deleted with it (and r is gone).
  if (participant_ == nullptr) return;
  std::unique_lock<std::mutex> lock(mutex_);
  // Through its own subscriber: an every-bed reader belongs to all_subscriber_, and deleting it
  // through the bed's subscriber fails, leaving a reader whose listener is gone.
  const bool every_bed =
      std::find(all_readers_.begin(), all_readers_.end(), r) != all_readers_.end();
  all_readers_.erase(std::remove(all_readers_.begin(), all_readers_.end(), r), all_readers_.end());
  lock.unlock();
  (every_bed ? all_subscriber_ : subscriber_)->delete_datareader(r);
  lock.lock();
  readers_.erase(std::remove(readers_.begin(), readers_.end(), r), readers_.end());
  retire(c);
}

// With mutex_ held: the stream's misses stay in the participant's total after it is deleted.
void Participant::retire(const StreamCounters* c) {
  retired_deadline_misses_ += c->deadline_misses.load();
  retired_rejected_ += c->rejected.load();
  streams_.erase(std::remove(streams_.begin(), streams_.end(), c), streams_.end());
}

std::chrono::milliseconds Participant::participant_lease() const {
  const auto d = participant_->get_qos().wire_protocol().builtin.discovery_config.leaseDuration;
  return std::chrono::milliseconds(static_cast<std::int64_t>(d.seconds) * 1000 +
                                   d.nanosec / 1000000);
}

void Participant::reannounce_endpoints() {
  // A topic of its own (type Heartbeat), so the probe matches nothing of the system.
  static const topics::TopicSpec kProbe{"rehab/internal/discovery_probe", "rehab::msg::Heartbeat",
                                        "safety", topics::kHeartbeat.qos,
                                        "discovery probe after a freeze"};
  auto* topic = topic_for<msg::Heartbeat>(kProbe);
  auto* w = publisher_->create_datawriter(topic, writer_qos(kProbe.qos));
  auto* r = subscriber_->create_datareader(topic, reader_qos(kProbe.qos));
  if (w != nullptr) publisher_->delete_datawriter(w);
  if (r != nullptr) subscriber_->delete_datareader(r);
}

std::uint32_t Participant::deadline_misses() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::uint32_t n = retired_deadline_misses_;
  for (const auto* c : streams_) n += c->deadline_misses.load();
  return n;
}

std::uint32_t Participant::rejected_samples() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::uint32_t n = retired_rejected_;
  for (const auto* c : streams_) n += c->rejected.load();
  return n;
}

}  // namespace rehab::dds

namespace rehab::dds {

std::string to_hex(const GuidPrefix& prefix) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (const auto b : prefix.value) {
    out += digits[(b >> 4) & 0xf];
    out += digits[b & 0xf];
  }
  return out;
}

std::string to_string(const eprosima::fastrtps::rtps::GUID_t& guid) {
  static const char* digits = "0123456789abcdef";
  std::string out = to_hex(guid.guidPrefix) + ".";
  for (const auto b : guid.entityId.value) {
    out += digits[(b >> 4) & 0xf];
    out += digits[b & 0xf];
  }
  return out;
}

std::string Participant::announced_identity(const GuidPrefix& remote) const {
  std::lock_guard<std::mutex> lock(security_mutex_);
  const auto it = announced_.find(remote);
  return it == announced_.end() ? std::string() : it->second;
}

void Participant::on_security_refusal(std::function<void(const Refusal&)> callback) {
  std::lock_guard<std::mutex> lock(security_mutex_);
  on_refusal_ = std::move(callback);
}

std::vector<Participant::PendingPeer> Participant::unauthenticated_peers(
    std::chrono::milliseconds older_than) const {
  std::lock_guard<std::mutex> lock(security_mutex_);
  std::vector<PendingPeer> out;
  const auto now = SteadyClock::now();
  for (const auto& [prefix, since] : pending_auth_) {
    const auto waiting = std::chrono::duration_cast<std::chrono::milliseconds>(now - since);
    if (waiting < older_than) continue;
    const auto it = announced_.find(prefix);
    out.push_back({prefix, it == announced_.end() ? std::string() : it->second, waiting});
  }
  return out;
}

std::vector<Participant::EndpointState> Participant::endpoints() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<EndpointState> out;
  for (const auto* c : streams_) {
    EndpointState e;
    e.topic = c->topic;
    e.writer = c->writer;
    std::lock_guard<std::mutex> peers_lock(c->peers_mutex);
    for (const auto& [prefix, n] : c->peers) e.matched.push_back(prefix);
    out.push_back(std::move(e));
  }
  return out;
}

void Participant::Listener::on_participant_discovery(
    fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) {
  using Status = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERY_STATUS;
  const auto prefix = info.info.m_guid.guidPrefix;
  std::lock_guard<std::mutex> lock(p_->security_mutex_);
  if (info.status == Status::REMOVED_PARTICIPANT || info.status == Status::DROPPED_PARTICIPANT) {
    p_->announced_.erase(prefix);
    p_->pending_auth_.erase(prefix);
    p_->authorised_.erase(prefix);
    return;
  }
  // Fast DDS reports a discovery before its handshake ends (PDPListener), and the handshake's
  // answer may come first: a peer already authorised is not pending.
  if (p_->secure_ && info.status == Status::DISCOVERED_PARTICIPANT &&
      p_->authorised_.count(prefix) == 0) {
    p_->pending_auth_.emplace(prefix, SteadyClock::now());
  }
  // The identity token's subject, e.g. "CN=aan_coordinator.bed1, O=..., C=...": keep the CN.
  for (const auto& prop : info.info.identity_token_.properties()) {
    if (prop.name() != "dds.cert.sn") continue;
    auto cn = prop.value();
    const auto at = cn.find("CN=");
    if (at != std::string::npos)
      cn = cn.substr(at + 3, cn.find(',', at) == std::string::npos ? std::string::npos
                                                                   : cn.find(',', at) - at - 3);
    p_->announced_[prefix] = cn;
  }
}

void Participant::Listener::onParticipantAuthentication(
    fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) {
  {
    std::lock_guard<std::mutex> lock(p_->security_mutex_);
    p_->pending_auth_.erase(info.guid.guidPrefix);
    if (info.status ==
        eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::AUTHORIZED_PARTICIPANT) {
      p_->authorised_.insert(info.guid.guidPrefix);
    }
  }
  if (info.status !=
      eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::UNAUTHORIZED_PARTICIPANT)
    return;
  p_->refusals_.fetch_add(1);
  std::function<void(const Refusal&)> callback;
  {
    std::lock_guard<std::mutex> lock(p_->security_mutex_);
    callback = p_->on_refusal_;
  }
  if (callback)
    callback(Refusal{
        info.guid.guidPrefix,
        "authentication failed (no identity of the clinic CA, or a revoked or expired one)"});
}

}  // namespace rehab::dds
