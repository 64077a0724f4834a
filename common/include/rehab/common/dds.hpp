// The DDS runtime every service uses: a participant created from the XML profiles in deploy/dds,
// and typed writers/readers built from the topic contracts in topics.hpp. Matched, deadline-missed
// and liveliness events are surfaced to the service through callbacks and counters.
#pragma once

#include <atomic>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/fault_hook.hpp"
#include "rehab/common/time.hpp"
#include "rehab/common/topics.hpp"
#include "rehab/common/types.hpp"

namespace rehab::dds {

namespace fdds = eprosima::fastdds::dds;

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ParticipantOptions {
  int domain_id = 0;
  std::string bed_id;         // the bed this process belongs to (its DDS partition "bed:<id>")
  std::string profiles_file;  // "" = default search (see default_profiles_file())
  std::string profile = "rehab_participant";
  std::string name;  // participant name shown in discovery tools
  // UDPv4 instead of the profile's shared-memory transport (see Participant::Participant).
  bool no_shared_memory = false;
  // DDS Security (security.hpp): the identity this participant runs as, from the store or host
  // bundle `security_dir` ("" = security::default_store()). Required unless `insecure` (the
  // development switch: no security, this host only) or the profile has security of its own.
  std::string security_dir;
  std::string identity;
  bool insecure = false;
  // Benchmarks of the transport only (netns_probe ping/pong across network namespaces, the plain
  // baseline of tests/netns/security_latency.py): no security and the profile's transports as they
  // are. No service or tool of the system sets it.
  bool unsecured_network_benchmark = false;
  // "bed" (a live bed: partition bed:<id>) or "replay" (a replayed recording: replay:<id>, which no
  // live bed's process joins).
  std::string partition_kind = "bed";
};

using GuidPrefix = eprosima::fastrtps::rtps::GuidPrefix_t;
// 24 hex digits, as the endpoint reports carry it.
std::string to_hex(const GuidPrefix& prefix);
// "<prefix hex>.<entity id hex>": a writer's or reader's GUID as the audit trail records it.
std::string to_string(const eprosima::fastrtps::rtps::GUID_t& guid);
inline eprosima::fastrtps::rtps::GUID_t guid_of(const fdds::InstanceHandle_t& handle) {
  return eprosima::fastrtps::rtps::iHandle2GUID(handle);
}

// $REHAB_DDS_PROFILES, else <exe>/../../deploy/dds/profiles.xml, else ./deploy/dds/profiles.xml.
std::string default_profiles_file();

// The least history a writer of a volatile stream keeps, whatever its contract's depth, so a sample
// a reader missed can still be repaired (see writer_qos).
inline constexpr int kWriterRepairDepth = 64;
// The contract, with a history of at least kWriterRepairDepth for a volatile stream.
fdds::DataWriterQos writer_qos(const topics::QosContract& c);
// The keys (instances) a reader holds: a reader of one bed, up to kMaxKeysPerBed (a topic is keyed
// by bed; heartbeats by bed and service); a reader of every bed (`all_beds`), up to kMaxBeds beds'.
// Fast DDS's default of 10 instances rejected every sample of an eleventh key: a station watching
// two beds heard 5 of each bed's 8 services' heartbeats.
inline constexpr int kMaxKeysPerBed = 32;
inline constexpr int kMaxBeds = 64;
// Room in a reader's max_samples, beyond keys x depth, for the changes it knows it is missing.
inline constexpr int kReaderGapAllowance = 5000;
fdds::DataReaderQos reader_qos(const topics::QosContract& c, bool all_beds = false);
// For a reader that keeps everything (the recorder): the contract, but a deep history and no
// lifespan, so a reader that falls behind (a loaded host) still gets every sample the writer has.
fdds::DataReaderQos archive_reader_qos(const topics::QosContract& c, bool all_beds = false);

class Participant;

// Counters of a writer's or reader's DDS status events; safe to read from any thread.
struct StreamCounters {
  const char* topic = "";
  bool writer = false;
  std::atomic<int> matched{0};
  std::atomic<std::uint32_t> deadline_misses{0};
  std::atomic<int> alive_writers{0};  // readers only
  std::atomic<std::uint32_t> liveliness_losses{0};
  std::atomic<std::uint32_t> incompatible_qos{0};
  std::atomic<std::uint64_t> samples{0};
  std::atomic<std::uint32_t> rejected{0};  // readers only: samples refused by a resource limit
  // The remote participants matched with it (count of their endpoints), for the endpoint report.
  mutable std::mutex peers_mutex;
  std::map<GuidPrefix, int> peers;
  void note_match(const fdds::InstanceHandle_t& remote, int change) {
    std::lock_guard<std::mutex> lock(peers_mutex);
    auto& n = peers[guid_of(remote).guidPrefix];
    n += change;
    if (n <= 0) peers.erase(guid_of(remote).guidPrefix);
  }
};

template <class T>
class Writer {
 public:
  struct Callbacks {
    std::function<void(int current_matched)> on_matched{};
    std::function<void()> on_deadline_missed{};
  };

  // Fills bed_id, sequence_number and (when 0) source_timestamp_ns, then writes (through the
  // fault hook when one is installed, selects this topic and is armed: fault_hook.hpp).
  bool write(T& sample) {
    sample.bed_id(bed_id_);
    sample.sequence_number(++sequence_);
    if (sample.source_timestamp_ns() == 0) sample.source_timestamp_ns(now_ns());
    if (hooked_ && fault::armed()) return write_through_hook(sample);
    const bool ok = writer_->write(&sample);
    if (ok) counters_.samples.fetch_add(1, std::memory_order_relaxed);
    return ok;
  }
  void assert_liveliness() { writer_->assert_liveliness(); }
  // Blocks until every matched reliable reader acknowledged what was written, or the timeout.
  bool wait_for_acks(std::chrono::milliseconds timeout) {
    return writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(
               static_cast<std::int32_t>(timeout.count() / 1000),
               static_cast<std::uint32_t>((timeout.count() % 1000) * 1000000))) ==
           ReturnCode_t::RETCODE_OK;
  }
  const StreamCounters& counters() const { return counters_; }
  std::uint64_t last_sequence() const { return sequence_; }
  // True when a reader of the participant `prefix` has matched this writer.
  bool matched_participant(const GuidPrefix& prefix) const {
    std::lock_guard<std::mutex> lock(counters_.peers_mutex);
    return counters_.peers.count(prefix) != 0;
  }
  const topics::TopicSpec& spec() const { return *spec_; }
  // Blocks until at least `n` readers matched or the timeout passes.
  bool wait_for_matched(int n, std::chrono::milliseconds timeout) const;
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

 private:
  friend class Participant;
  class Listener : public fdds::DataWriterListener {
   public:
    explicit Listener(Writer* w) : w_(w) {}
    void on_publication_matched(fdds::DataWriter*,
                                const fdds::PublicationMatchedStatus& s) override {
      w_->counters_.matched = s.current_count;
      w_->counters_.note_match(s.last_subscription_handle, s.current_count_change);
      w_->notify_endpoints_changed();
      if (w_->callbacks_.on_matched) w_->callbacks_.on_matched(s.current_count);
    }
    void on_offered_deadline_missed(fdds::DataWriter*,
                                    const fdds::OfferedDeadlineMissedStatus&) override {
      w_->counters_.deadline_misses++;
      if (w_->callbacks_.on_deadline_missed) w_->callbacks_.on_deadline_missed();
    }
    void on_liveliness_lost(fdds::DataWriter*, const fdds::LivelinessLostStatus&) override {
      w_->counters_.liveliness_losses++;
    }
    void on_offered_incompatible_qos(fdds::DataWriter*,
                                     const fdds::OfferedIncompatibleQosStatus&) override {
      w_->counters_.incompatible_qos++;
    }

   private:
    Writer* w_;
  };

  Writer(const topics::TopicSpec& spec, std::string bed, Callbacks cb)
      : spec_(&spec),
        bed_id_(std::move(bed)),
        callbacks_(std::move(cb)),
        listener_(this),
        hooked_(fault::selects(spec.name)) {
    counters_.topic = spec.name;
    counters_.writer = true;
  }
  void notify_endpoints_changed();

  bool write_through_hook(const T& sample) {
    T copy = sample;
    const auto& hook = fault::spec();
    if (hook.kind == fault::Kind::kCorrupt) {
      fault::corrupt(copy, hook.corruption);
      const bool ok = writer_->write(&copy);
      if (ok) counters_.samples.fetch_add(1, std::memory_order_relaxed);
      return ok;
    }
    // Published later with the original write time as the DDS source timestamp.
    const std::int64_t written_ns = now_ns();
    fault::post_delayed(this, SteadyClock::now() + hook.delay, [this, copy, written_ns]() mutable {
      const eprosima::fastrtps::Time_t stamp(static_cast<std::int32_t>(written_ns / 1000000000),
                                             static_cast<std::uint32_t>(written_ns % 1000000000));
      if (writer_->write_w_timestamp(&copy, fdds::HANDLE_NIL, stamp) == ReturnCode_t::RETCODE_OK) {
        counters_.samples.fetch_add(1, std::memory_order_relaxed);
      }
    });
    return true;
  }

  Participant* owner_ = nullptr;
  const topics::TopicSpec* spec_;
  std::string bed_id_;
  Callbacks callbacks_;
  Listener listener_;
  fdds::DataWriter* writer_ = nullptr;
  std::uint64_t sequence_ = 0;
  StreamCounters counters_;
  const bool hooked_;
};

template <class T>
class Reader {
 public:
  struct Callbacks {
    std::function<void(const T&, const fdds::SampleInfo&)> on_data{};
    std::function<void(int current_matched)> on_matched{};
    std::function<void(std::uint32_t total_misses)> on_deadline_missed{};
    // alive_count after the change, and whether a writer was lost (true) or appeared (false).
    std::function<void(int alive_count, bool lost)> on_liveliness_changed{};
    // One writer is gone for this reader: its liveliness was lost or it unmatched (the writer's
    // GUID as SampleInfo::publication_handle carries it).
    std::function<void(const fdds::InstanceHandle_t& writer)> on_writer_lost{};
  };

  const StreamCounters& counters() const { return counters_; }
  const topics::TopicSpec& spec() const { return *spec_; }
  // Samples whose sequence_number skipped ahead (lost in transit or never sent), over all writers.
  std::uint64_t sequence_gaps() const { return gaps_.load(); }
  bool wait_for_matched(int n, std::chrono::milliseconds timeout) const;
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

 private:
  friend class Participant;
  class Listener : public fdds::DataReaderListener {
   public:
    explicit Listener(Reader* r) : r_(r) {}
    void on_data_available(fdds::DataReader* reader) override {
      fdds::SampleInfo info;
      while (reader->take_next_sample(&r_->sample_, &info) == ReturnCode_t::RETCODE_OK) {
        if (!info.valid_data) continue;
        r_->note_sequence(info, r_->sample_.sequence_number());
        r_->counters_.samples.fetch_add(1, std::memory_order_relaxed);
        if (r_->callbacks_.on_data) r_->callbacks_.on_data(r_->sample_, info);
      }
    }
    void on_subscription_matched(fdds::DataReader*,
                                 const fdds::SubscriptionMatchedStatus& s) override {
      r_->counters_.matched = s.current_count;
      r_->counters_.note_match(s.last_publication_handle, s.current_count_change);
      r_->notify_endpoints_changed();
      if (r_->callbacks_.on_matched) r_->callbacks_.on_matched(s.current_count);
      if (s.current_count_change < 0 && r_->callbacks_.on_writer_lost) {
        r_->callbacks_.on_writer_lost(s.last_publication_handle);
      }
    }
    void on_requested_deadline_missed(fdds::DataReader*,
                                      const fdds::RequestedDeadlineMissedStatus& s) override {
      r_->counters_.deadline_misses = s.total_count;
      if (r_->callbacks_.on_deadline_missed) r_->callbacks_.on_deadline_missed(s.total_count);
    }
    void on_liveliness_changed(fdds::DataReader*, const fdds::LivelinessChangedStatus& s) override {
      r_->counters_.alive_writers = s.alive_count;
      const bool lost = s.not_alive_count_change > 0 || s.alive_count_change < 0;
      if (lost) r_->counters_.liveliness_losses++;
      if (r_->callbacks_.on_liveliness_changed)
        r_->callbacks_.on_liveliness_changed(s.alive_count, lost);
      if (lost && r_->callbacks_.on_writer_lost)
        r_->callbacks_.on_writer_lost(s.last_publication_handle);
    }
    void on_requested_incompatible_qos(fdds::DataReader*,
                                       const fdds::RequestedIncompatibleQosStatus&) override {
      r_->counters_.incompatible_qos++;
    }
    void on_sample_rejected(fdds::DataReader*, const fdds::SampleRejectedStatus& s) override {
      r_->counters_.rejected = s.total_count;
    }

   private:
    Reader* r_;
  };

  Reader(const topics::TopicSpec& spec, Callbacks cb)
      : spec_(&spec), callbacks_(std::move(cb)), listener_(this) {
    counters_.topic = spec.name;
  }
  void notify_endpoints_changed();

  void note_sequence(const fdds::SampleInfo& info, std::uint64_t seq) {
    // Keyed by writer GUID; a restarted writer starts again at 1 and is not a gap.
    auto& last = last_seq_[info.publication_handle];
    if (last != 0 && seq > last + 1) gaps_ += seq - last - 1;
    last = seq;
  }

  Participant* owner_ = nullptr;
  const topics::TopicSpec* spec_;
  Callbacks callbacks_;
  Listener listener_;
  fdds::DataReader* reader_ = nullptr;
  T sample_;
  std::map<fdds::InstanceHandle_t, std::uint64_t> last_seq_;
  std::atomic<std::uint64_t> gaps_{0};
  StreamCounters counters_;
};

// One DomainParticipant per process. Deleting it deletes all DDS entities before the process exits
// (required with DDS Security). Writers and readers delete their own DDS entity when destroyed, so
// declare the Participant before the writers and readers that use it.
class Participant {
 public:
  explicit Participant(const ParticipantOptions& options);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  template <class T>
  std::unique_ptr<Writer<T>> make_writer(const topics::TopicSpec& spec,
                                         typename Writer<T>::Callbacks cb = {}) {
    std::unique_ptr<Writer<T>> w(new Writer<T>(spec, options_.bed_id, std::move(cb)));
    auto* topic = topic_for<T>(spec);
    w->writer_ = publisher_->create_datawriter(topic, writer_qos(spec.qos), &w->listener_,
                                               fdds::StatusMask::all());
    if (w->writer_ == nullptr) throw DdsError(std::string("cannot create writer on ") + spec.name);
    w->owner_ = this;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      writers_.push_back(w->writer_);
      streams_.push_back(&w->counters_);
    }
    return w;
  }

  // Readers see only this participant's bed unless all_beds is set: each bed is a DDS partition
  // ("bed:<id>"), so another bed's samples never reach this process at all. `archive`: see
  // archive_reader_qos().
  template <class T>
  std::unique_ptr<Reader<T>> make_reader(const topics::TopicSpec& spec,
                                         typename Reader<T>::Callbacks cb, bool all_beds = false,
                                         bool archive = false) {
    std::unique_ptr<Reader<T>> r(new Reader<T>(spec, std::move(cb)));
    auto* topic = topic_for<T>(spec);
    auto* subscriber = all_beds ? all_beds_subscriber() : subscriber_;
    r->reader_ = subscriber->create_datareader(
        topic, archive ? archive_reader_qos(spec.qos, all_beds) : reader_qos(spec.qos, all_beds),
        &r->listener_, fdds::StatusMask::all());
    if (r->reader_ == nullptr) throw DdsError(std::string("cannot create reader on ") + spec.name);
    r->owner_ = this;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      readers_.push_back(r->reader_);
      if (all_beds) all_readers_.push_back(r->reader_);
      streams_.push_back(&r->counters_);
    }
    return r;
  }

  const ParticipantOptions& options() const { return options_; }
  // Deadline-missed events of every writer and reader this participant has had (offered and
  // requested, cumulative, including deleted ones): what the heartbeat reports.
  std::uint32_t deadline_misses() const;
  // Samples its readers refused for a resource limit (cumulative, including deleted readers): lost.
  std::uint32_t rejected_samples() const;
  // The participant lease of the profile in use (how long a silent participant stays known).
  std::chrono::milliseconds participant_lease() const;
  // After this process was frozen longer than the participant lease, a peer may have dropped it
  // and rediscovered it while this side kept the peer: Fast DDS 2.9 then never re-sends this
  // side's endpoints (its discovery writers saw them acknowledged) and the pair stays unmatched.
  // Creating and deleting a probe writer and reader adds changes to both discovery writers, whose
  // heartbeats make such a peer request every endpoint again.
  void reannounce_endpoints();
  const std::string& bed_id() const { return options_.bed_id; }
  fdds::DomainParticipant* native() { return participant_; }

  // --- security ---
  bool secure() const { return secure_; }
  // The identity it runs as ("" when security is off).
  const std::string& identity() const { return identity_; }
  const GuidPrefix& guid_prefix() const { return prefix_; }
  // The identity a remote participant announced when it was discovered (its identity token's
  // subject CN; "" when unknown or security is off). Fast DDS 2.9.1 authenticates the certificate
  // and enforces its permissions, but does not check that the token names the same subject: this
  // is what the peer says it is, for the audit trail, not a proof.
  std::string announced_identity(const GuidPrefix& remote) const;
  // A remote participant this participant's security refused (its authentication failed).
  struct Refusal {
    GuidPrefix participant;
    std::string what;
  };
  std::uint32_t security_refusals() const { return refusals_.load(); }
  // Remote participants discovered at least `older_than` ago whose authentication has neither
  // succeeded nor failed (always empty without security). In Fast DDS 2.9.1 a handshake can stall
  // for good, and the pair then never matches (docs/security.md).
  struct PendingPeer {
    GuidPrefix participant;
    std::string identity;  // as announced; "" when unknown
    std::chrono::milliseconds waiting{0};
  };
  std::vector<PendingPeer> unauthenticated_peers(std::chrono::milliseconds older_than) const;
  // Called from a DDS thread for every refusal (keep it short; it may repeat for the same peer).
  void on_security_refusal(std::function<void(const Refusal&)> callback);

  // --- endpoint report ---
  struct EndpointState {
    std::string topic;
    bool writer = false;
    std::vector<GuidPrefix> matched;
  };
  std::vector<EndpointState> endpoints() const;
  // Incremented by every match change of any of its endpoints.
  std::uint64_t endpoint_generation() const { return endpoint_generation_.load(); }
  void endpoints_changed() { endpoint_generation_.fetch_add(1); }

 private:
  template <class T>
  fdds::Topic* topic_for(const topics::TopicSpec& spec) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = topics_.find(spec.name);
    if (it != topics_.end()) return it->second;
    fdds::TypeSupport type(new typename TypeSupportOf<T>::type());
    if (type.register_type(participant_) != ReturnCode_t::RETCODE_OK &&
        participant_->find_type(type.get_type_name()).empty()) {
      throw DdsError(std::string("cannot register type ") + spec.type_name);
    }
    auto* topic =
        participant_->create_topic(spec.name, type.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    if (topic == nullptr) throw DdsError(std::string("cannot create topic ") + spec.name);
    topics_[spec.name] = topic;
    return topic;
  }
  fdds::Subscriber* all_beds_subscriber();
  template <class T>
  friend class Writer;
  template <class T>
  friend class Reader;
  void remove_writer(fdds::DataWriter* w, const StreamCounters* c);
  void remove_reader(fdds::DataReader* r, const StreamCounters* c);
  void retire(const StreamCounters* c);

  class Listener : public fdds::DomainParticipantListener {
   public:
    explicit Listener(Participant* p) : p_(p) {}
    void on_participant_discovery(
        fdds::DomainParticipant*,
        eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override;
    void onParticipantAuthentication(
        fdds::DomainParticipant*,
        eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override;

   private:
    Participant* p_;
  };

  ParticipantOptions options_;
  Listener listener_{this};
  bool secure_ = false;
  std::string identity_;
  GuidPrefix prefix_;
  std::atomic<std::uint32_t> refusals_{0};
  std::atomic<std::uint64_t> endpoint_generation_{0};
  mutable std::mutex security_mutex_;
  std::map<GuidPrefix, std::string> announced_;
  std::map<GuidPrefix, SteadyClock::time_point>
      pending_auth_;  // discovered, not yet authorised or refused
  std::set<GuidPrefix> authorised_;
  std::function<void(const Refusal&)> on_refusal_;
  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Publisher* publisher_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
  fdds::Subscriber* all_subscriber_ = nullptr;
  mutable std::mutex mutex_;
  std::map<std::string, fdds::Topic*> topics_;
  std::vector<fdds::DataWriter*> writers_;
  std::vector<fdds::DataReader*> readers_;
  std::vector<fdds::DataReader*> all_readers_;  // those of all_subscriber_
  std::vector<const StreamCounters*> streams_;
  std::uint32_t retired_deadline_misses_ = 0;
  std::uint32_t retired_rejected_ = 0;
};

template <class T>
void Writer<T>::notify_endpoints_changed() {
  if (owner_ != nullptr) owner_->endpoints_changed();
}

template <class T>
void Reader<T>::notify_endpoints_changed() {
  if (owner_ != nullptr) owner_->endpoints_changed();
}

template <class T>
Writer<T>::~Writer() {
  fault::cancel_delayed(this);
  if (owner_ != nullptr && writer_ != nullptr) owner_->remove_writer(writer_, &counters_);
}

template <class T>
Reader<T>::~Reader() {
  if (owner_ != nullptr && reader_ != nullptr) owner_->remove_reader(reader_, &counters_);
}

template <class T>
bool Writer<T>::wait_for_matched(int n, std::chrono::milliseconds timeout) const {
  const auto end = SteadyClock::now() + timeout;
  while (counters_.matched.load() < n) {
    if (SteadyClock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

template <class T>
bool Reader<T>::wait_for_matched(int n, std::chrono::milliseconds timeout) const {
  const auto end = SteadyClock::now() + timeout;
  while (counters_.matched.load() < n) {
    if (SteadyClock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

}  // namespace rehab::dds
