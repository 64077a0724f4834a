// bench_raw_pingpong: the raw Fast DDS baseline of `rehab bench latency`.
//
// Two processes (this one and an echo it starts) exchange samples over plain
// DomainParticipant / DataWriter / DataReader API: nothing of Hybrid Rehab is on the data path
// (no typed wrappers, no generated types, no topic contracts). Each topic is an opaque byte
// payload of a given serialized size (the sizes of our messages are passed in by the caller), on
// a hand-written TopicDataType with the CDR encapsulation header, reliable, volatile, keep-last
// with the given depth (a writer may keep more than its readers, as ours do), synchronous
// publishing, data-sharing off, the given heartbeat period: the same QoS our topics use.
//
// Per sample the ping process records:
//   rtt       ping write call -> pong received by the ping's listener
//   one_way   DDS source timestamp of the ping (taken inside write()) -> DDS source timestamp of
//   the
//             pong the echo wrote from its listener. This is a hop measured exactly as `rehab bench
//             latency` measures our hops: upstream write -> downstream write it caused, in another
//             process, on one host clock (CLOCK_REALTIME).
// Prints a table and writes JSON (--json). Never fails on time; exit 1 only when samples are lost.
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/node.hpp"

extern char** environ;

namespace {

namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::SerializedPayload_t;

std::int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// An opaque sample: `size` bytes after the 4-byte encapsulation header. Bytes 0..7 carry the ping
// index, 8..15 the ping's DDS source timestamp (filled in by the echo).
struct RawSample {
  std::vector<std::uint8_t> bytes;
};

class RawType : public fdds::TopicDataType {
 public:
  RawType(const std::string& name, std::uint32_t size) : size_(size) {
    setName(name.c_str());
    m_typeSize = size + 4;
    m_isGetKeyDefined = false;
  }
  bool serialize(void* data, SerializedPayload_t* payload) override {
    const auto& s = *static_cast<RawSample*>(data);
    if (payload->max_size < size_ + 4 || s.bytes.size() != size_) return false;
    payload->data[0] = 0x00;  // CDR little endian
    payload->data[1] = 0x01;
    payload->data[2] = 0x00;
    payload->data[3] = 0x00;
    std::memcpy(payload->data + 4, s.bytes.data(), size_);
    payload->length = size_ + 4;
    payload->encapsulation = CDR_LE;
    return true;
  }
  bool deserialize(SerializedPayload_t* payload, void* data) override {
    auto& s = *static_cast<RawSample*>(data);
    if (payload->length != size_ + 4) return false;
    s.bytes.assign(payload->data + 4, payload->data + 4 + size_);
    return true;
  }
  std::function<std::uint32_t()> getSerializedSizeProvider(void*) override {
    const auto n = size_ + 4;
    return [n] { return n; };
  }
  void* createData() override {
    auto* s = new RawSample;
    s->bytes.resize(size_);
    return s;
  }
  void deleteData(void* data) override { delete static_cast<RawSample*>(data); }
  bool getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) override { return false; }
  bool is_bounded() const override { return true; }

 private:
  std::uint32_t size_;
};

struct TopicSpec {
  std::string name;
  std::uint32_t size = 0;
  int depth = 1;         // the readers' history depth
  int writer_depth = 0;  // the writers' (0: the same as the readers')
  long period_us = 0;    // interval between its pings (0: --period-us)
};

// "name:bytes:depth[:writer_depth[:period_us]],..."
std::vector<TopicSpec> parse_topics(const std::string& text,
                                    const std::string& option = "--topics") {
  std::vector<TopicSpec> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::vector<std::string> f;
    std::stringstream fs(item);
    for (std::string x; std::getline(fs, x, ':');) f.push_back(x);
    if (f.size() < 3 || f.size() > 5)
      throw rehab::cli::UsageError(option + ": '" + item +
                                   "' is not name:bytes:depth[:writer_depth[:period_us]]");
    TopicSpec t;
    t.name = f[0];
    const auto number = [&](const std::string& x) {
      std::size_t used = 0;
      const long v = std::stol(x, &used);
      if (used != x.size()) throw std::invalid_argument("");
      return v;
    };
    try {
      const long size = number(f[1]);
      const long depth = number(f[2]);
      const long writer_depth = f.size() > 3 ? number(f[3]) : depth;
      const long period_us = f.size() > 4 ? number(f[4]) : 0;
      if (size < 16 || size > 1 << 20 || depth < 1 || depth > 1000 || writer_depth < depth ||
          writer_depth > 1000 || period_us < 0 || period_us > 1000000)
        throw std::out_of_range("");
      // RTPS carries serialized payloads in 4-byte multiples; so does CDR with its padding.
      t.size = static_cast<std::uint32_t>((size + 3) / 4 * 4);
      t.depth = static_cast<int>(depth);
      t.writer_depth = static_cast<int>(writer_depth);
      t.period_us = period_us;
    } catch (const std::exception&) {
      throw rehab::cli::UsageError(
          option + ": '" + item +
          "': bytes must be 16..1048576, depth 1..1000, writer_depth depth..1000 and "
          "period_us 0..1000000");
    }
    if (t.name.empty()) throw rehab::cli::UsageError(option + ": '" + item + "' has no name");
    out.push_back(t);
  }
  if (out.empty()) throw rehab::cli::UsageError(option + ": no topic given");
  return out;
}

struct Options {
  int domain = 0;
  std::string transport;  // "profile", "shm", "udp"
  std::string profiles_file, profile;
  bool data_sharing = false;
  bool async_publish = false;
  int depth_override = 0;  // 0: each topic's own depth
  int heartbeat_ms = 0;    // writers' heartbeat period (0: Fast DDS's default)
  int fanout = 0;  // extra reader processes on every ping topic (like our recorder and monitors)
};

fdds::DomainParticipant* make_participant(const Options& o, const std::string& name) {
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  fdds::DomainParticipantQos pqos = fdds::PARTICIPANT_QOS_DEFAULT;
  if (o.transport == "profile") {
    if (factory->load_XML_profiles_file(o.profiles_file) != ReturnCode_t::RETCODE_OK)
      throw std::runtime_error("cannot load DDS profiles from " + o.profiles_file);
    if (factory->get_participant_qos_from_profile(o.profile, pqos) != ReturnCode_t::RETCODE_OK)
      throw std::runtime_error("profile '" + o.profile + "' not in " + o.profiles_file);
  } else {
    pqos.transport().use_builtin_transports = false;
    if (o.transport == "shm") {
      pqos.transport().user_transports.push_back(
          std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>());
      // Discovery metatraffic still needs a locator every participant can reach: UDP too, but data
      // between two processes on one host then goes through shared memory.
      pqos.transport().user_transports.push_back(
          std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>());
    } else {
      pqos.transport().user_transports.push_back(
          std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>());
    }
  }
  pqos.name(name);
  auto* p = factory->create_participant(o.domain, pqos);
  if (p == nullptr)
    throw std::runtime_error("cannot create a participant on domain " + std::to_string(o.domain));
  return p;
}

fdds::DataWriterQos writer_qos(const Options& o, int depth) {
  fdds::DataWriterQos q = fdds::DATAWRITER_QOS_DEFAULT;
  if (o.heartbeat_ms > 0)
    q.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(
        o.heartbeat_ms / 1000, static_cast<std::uint32_t>(o.heartbeat_ms % 1000) * 1000000u);
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
  q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = depth;
  // The limits our writers and readers of one bed have (common/src/dds.cpp: 32 keys).
  q.resource_limits().max_samples_per_instance = depth;
  q.resource_limits().max_instances = 32;
  q.resource_limits().max_samples = 32 * depth;
  q.publish_mode().kind =
      o.async_publish ? fdds::ASYNCHRONOUS_PUBLISH_MODE : fdds::SYNCHRONOUS_PUBLISH_MODE;
  if (o.data_sharing)
    q.data_sharing().automatic();
  else
    q.data_sharing().off();
  return q;
}

fdds::DataReaderQos reader_qos(const Options& o, int depth) {
  fdds::DataReaderQos q = fdds::DATAREADER_QOS_DEFAULT;
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
  q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = depth;
  q.resource_limits().max_samples_per_instance = depth;
  q.resource_limits().max_instances = 32;
  q.resource_limits().max_samples = 32 * depth;
  if (o.data_sharing)
    q.data_sharing().automatic();
  else
    q.data_sharing().off();
  return q;
}

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

// Counts matches of a writer or reader (the ping waits for both directions before measuring).
struct MatchCounter : public fdds::DataWriterListener {
  std::atomic<int> matched{0};
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& s) override {
    matched = s.current_count;
  }
};

// One topic pair on one participant: a writer on `out_name` and a reader on `in_name`.
class Endpoint : public fdds::DataReaderListener {
 public:
  using OnSample = std::function<void(const RawSample&, const fdds::SampleInfo&)>;
  Endpoint(fdds::DomainParticipant* p, const Options& o, const TopicSpec& t,
           const std::string& out_name, const std::string& in_name, OnSample on_sample)
      : on_sample_(std::move(on_sample)), participant_(p) {
    const int depth = o.depth_override > 0 ? o.depth_override : t.depth;
    const int w_depth = o.depth_override > 0 ? o.depth_override : std::max(t.depth, t.writer_depth);
    fdds::TypeSupport type(new RawType("bench_raw_" + std::to_string(t.size), t.size));
    type.register_type(p);
    out_topic_ = p->create_topic(out_name, type.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    in_topic_ = p->create_topic(in_name, type.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    auto* out_topic = out_topic_;
    auto* in_topic = in_topic_;
    pub_ = p->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    sub_ = p->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    if (!out_topic || !in_topic || !pub_ || !sub_)
      throw std::runtime_error("cannot create topics for " + t.name);
    writer_ = pub_->create_datawriter(out_topic, writer_qos(o, w_depth), &writer_matches_);
    reader_ = sub_->create_datareader(in_topic, reader_qos(o, depth), this);
    if (!writer_ || !reader_)
      throw std::runtime_error("cannot create the writer/reader of " + t.name);
    sample_.bytes.resize(t.size);
  }
  void on_data_available(fdds::DataReader* r) override {
    fdds::SampleInfo info;
    while (r->take_next_sample(&sample_, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) on_sample_(sample_, info);
    }
  }
  void on_subscription_matched(fdds::DataReader*,
                               const fdds::SubscriptionMatchedStatus& s) override {
    reader_matched = s.current_count;
  }
  // The entities go before their listener does.
  ~Endpoint() override {
    if (reader_) sub_->delete_datareader(reader_);
    if (writer_) pub_->delete_datawriter(writer_);
    if (sub_) participant_->delete_subscriber(sub_);
    if (pub_) participant_->delete_publisher(pub_);
    if (out_topic_) participant_->delete_topic(out_topic_);
    if (in_topic_) participant_->delete_topic(in_topic_);
  }
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;
  bool write(RawSample& s) { return writer_->write(&s); }
  // The writer has `readers` matched readers and the reader a matched writer.
  bool matched(int readers) const {
    return writer_matched() >= readers && reader_matched.load() > 0;
  }
  int writer_matched() const { return writer_matches_.matched.load(); }
  std::atomic<int> reader_matched{0};

 private:
  OnSample on_sample_;
  MatchCounter writer_matches_;
  fdds::DomainParticipant* participant_;
  fdds::Topic* out_topic_ = nullptr;
  fdds::Topic* in_topic_ = nullptr;
  fdds::Publisher* pub_ = nullptr;
  fdds::Subscriber* sub_ = nullptr;
  fdds::DataWriter* writer_ = nullptr;
  fdds::DataReader* reader_ = nullptr;
  RawSample sample_;
};

// The echo replies to every ping; a listener (--listen) only reads them, as our recorder does.
int run_echo(const Options& o, const std::vector<TopicSpec>& topics, int max_seconds,
             bool listen_only) {
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);  // never outlive the ping process
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  auto* p = make_participant(o, listen_only ? "raw_listener" : "raw_echo");
  std::vector<std::unique_ptr<Endpoint>> eps;
  std::vector<RawSample> outs(topics.size());
  std::vector<std::atomic<Endpoint*>> self(topics.size());
  for (std::size_t k = 0; k < topics.size(); ++k) {
    outs[k].bytes.resize(topics[k].size);
    eps.push_back(std::make_unique<Endpoint>(
        p, o, topics[k], (listen_only ? "unused_" : "pong_") + topics[k].name,
        "ping_" + topics[k].name, [&, k](const RawSample& s, const fdds::SampleInfo& info) {
          Endpoint* ep = listen_only ? nullptr : self[k].load();
          if (ep == nullptr) return;  // not constructed yet: the ping counts it lost
          auto& out = outs[k];
          std::memcpy(out.bytes.data(), s.bytes.data(), 8);
          const std::int64_t ping_ts = info.source_timestamp.to_ns();
          std::memcpy(out.bytes.data() + 8, &ping_ts, 8);
          ep->write(out);
        }));
    self[k] = eps.back().get();
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(max_seconds);
  while (!g_stop && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  eps.clear();
  p->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
  return 0;
}

struct Stats {
  std::size_t count = 0;
  double p50 = 0, p99 = 0, p999 = 0, max = 0, mean = 0;  // µs
};

Stats stats_of(std::vector<std::int64_t> ns) {
  Stats s;
  s.count = ns.size();
  if (ns.empty()) return s;
  std::sort(ns.begin(), ns.end());
  const auto at = [&](double q) {
    const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(ns.size())));
    return static_cast<double>(ns[std::min(ns.size() - 1, rank == 0 ? 0 : rank - 1)]) / 1000.0;
  };
  s.p50 = at(0.5);
  s.p99 = at(0.99);
  s.p999 = at(0.999);
  s.max = static_cast<double>(ns.back()) / 1000.0;
  double sum = 0;
  for (auto v : ns) sum += static_cast<double>(v);
  s.mean = sum / static_cast<double>(ns.size()) / 1000.0;
  return s;
}

nlohmann::json to_json(const Stats& s) {
  return {{"count", s.count},   {"p50_us", s.p50}, {"p99_us", s.p99},
          {"p99_9_us", s.p999}, {"max_us", s.max}, {"mean_us", s.mean}};
}

// One topic's ping side. Every topic's endpoints are created (and matched) before the first is
// measured, so no discovery traffic of ours runs during a measurement.
class TopicRun {
 public:
  TopicRun(fdds::DomainParticipant* p, const Options& o, const TopicSpec& t, std::size_t warmup,
           std::size_t samples)
      : o_(o),
        t_(t),
        warmup_(warmup),
        total_(warmup + samples),
        sent_(total_, 0),
        rtt_(total_, -1),
        one_way_(total_, -1),
        ep_(p, o, t, "ping_" + t.name, "pong_" + t.name,
            [this](const RawSample& s, const fdds::SampleInfo& info) { on_pong(s, info); }) {}

  void wait_matched(std::chrono::steady_clock::time_point end) const {
    while (!ep_.matched(1 + o_.fanout)) {
      if (std::chrono::steady_clock::now() > end)
        throw std::runtime_error("topic " + t_.name +
                                 ": the echo and listeners did not match within 20 s (domain " +
                                 std::to_string(o_.domain) + ")");
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  // `samples` ping/pong exchanges (after the warm-up), one at a time, `period` apart.
  nlohmann::json run(std::chrono::microseconds default_period) {
    const auto period = t_.period_us > 0 ? std::chrono::microseconds(t_.period_us) : default_period;
    RawSample s;
    s.bytes.assign(t_.size, 0x5a);
    std::size_t lost = 0;
    auto next = std::chrono::steady_clock::now();
    for (std::uint64_t i = 0; i < total_; ++i) {
      std::this_thread::sleep_until(next);
      next += i < warmup_ ? std::min(period, default_period) : period;  // a quick warm-up
      std::memcpy(s.bytes.data(), &i, 8);
      sent_[i] = wall_ns();
      ep_.write(s);
      std::unique_lock<std::mutex> lock(m_);
      if (!cv_.wait_for(lock, std::chrono::seconds(1), [&] { return got_ > i; })) ++lost;
    }
    std::lock_guard<std::mutex> lock(m_);
    std::vector<std::int64_t> r, w, half;
    for (std::size_t i = warmup_; i < total_; ++i) {
      if (rtt_[i] < 0) continue;
      r.push_back(rtt_[i]);
      half.push_back(rtt_[i] / 2);
      w.push_back(one_way_[i]);
    }
    return {{"topic", t_.name},
            {"bytes", t_.size},
            {"depth", o_.depth_override > 0 ? o_.depth_override : t_.depth},
            {"writer_depth",
             o_.depth_override > 0 ? o_.depth_override : std::max(t_.depth, t_.writer_depth)},
            {"period_us", period.count()},
            {"lost", lost},
            {"rtt", to_json(stats_of(r))},
            {"rtt_half", to_json(stats_of(half))},
            {"one_way", to_json(stats_of(w))}};
  }

 private:
  void on_pong(const RawSample& s, const fdds::SampleInfo& info) {
    const auto now = wall_ns();
    std::uint64_t i = 0;
    std::int64_t ping_ts = 0;
    std::memcpy(&i, s.bytes.data(), 8);
    std::memcpy(&ping_ts, s.bytes.data() + 8, 8);
    {
      std::lock_guard<std::mutex> lock(m_);
      if (i >= total_ || rtt_[i] >= 0) return;
      rtt_[i] = now - sent_[i];
      one_way_[i] = info.source_timestamp.to_ns() - ping_ts;
      got_ = std::max<std::uint64_t>(got_, i + 1);
    }
    cv_.notify_one();
  }

  const Options& o_;
  TopicSpec t_;
  std::size_t warmup_, total_;
  std::mutex m_;
  std::condition_variable cv_;
  std::uint64_t got_ = 0;
  std::vector<std::int64_t> sent_, rtt_, one_way_;
  Endpoint ep_;  // last: its listener uses the members above
};

// The command line of a process this one starts (this executable again, same options): `role`
// first, so that the caller can replace it (and the value after it) per process.
std::vector<std::string> child_args(const Options& o, const std::string& role,
                                    const std::string& list_option, const std::string& list) {
  std::vector<std::string> a = {"/proc/self/exe", role,
                                "--domain",       std::to_string(o.domain),
                                list_option,      list,
                                "--transport",    o.transport,
                                "--dds-profiles", o.profiles_file,
                                "--dds-profile",  o.profile};
  if (o.data_sharing) a.push_back("--data-sharing");
  if (o.async_publish) a.push_back("--async");
  if (o.depth_override > 0) {
    a.push_back("--depth");
    a.push_back(std::to_string(o.depth_override));
  }
  if (o.heartbeat_ms > 0) {
    a.push_back("--heartbeat-ms");
    a.push_back(std::to_string(o.heartbeat_ms));
  }
  return a;
}

int run_ping(const Options& o, const std::vector<TopicSpec>& topics, const std::string& topics_arg,
             std::size_t warmup, std::size_t samples, std::chrono::microseconds period,
             const std::string& json_file, nlohmann::json* result_out = nullptr) {
  // Start the echo: this executable again, in its own process, with the same options.
  auto a = child_args(o, "--echo", "--topics", topics_arg);
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t echo = 0;
  if (posix_spawn(&echo, "/proc/self/exe", nullptr, nullptr, argv.data(), environ) != 0)
    throw std::runtime_error("cannot start the echo process");
  std::vector<pid_t> listeners;
  a[1] = "--listen";
  argv.clear();
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  for (int k = 0; k < o.fanout; ++k) {
    pid_t pid = 0;
    if (posix_spawn(&pid, "/proc/self/exe", nullptr, nullptr, argv.data(), environ) != 0)
      throw std::runtime_error("cannot start a listener process");
    listeners.push_back(pid);
  }
  const auto stop_children = [&] {
    for (pid_t pid : listeners) ::kill(pid, SIGTERM);
    for (pid_t pid : listeners) ::waitpid(pid, nullptr, 0);
  };
  nlohmann::json result;
  int rc = 0;
  try {
    auto* p = make_participant(o, "raw_ping");
    nlohmann::json rows = nlohmann::json::array();
    {
      std::vector<std::unique_ptr<TopicRun>> runs;
      for (const auto& t : topics)
        runs.push_back(std::make_unique<TopicRun>(p, o, t, warmup, samples));
      const auto match_end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      for (const auto& r : runs) r->wait_matched(match_end);
      std::this_thread::sleep_for(std::chrono::milliseconds(200));  // both directions settled
      for (const auto& r : runs) rows.push_back(r->run(period));
    }
    p->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
    result = {{"benchmark", "raw_fastdds_pingpong"},
              {"transport", o.transport},
              {"profile", o.transport == "profile" ? o.profile : ""},
              {"data_sharing", o.data_sharing},
              {"fanout", o.fanout},
              {"publish_mode", o.async_publish ? "asynchronous" : "synchronous"},
              {"samples", samples},
              {"period_us", period.count()},
              {"topics", rows}};
  } catch (...) {
    ::kill(echo, SIGTERM);
    ::waitpid(echo, nullptr, 0);
    stop_children();
    throw;
  }
  ::kill(echo, SIGTERM);
  int status = 0;
  ::waitpid(echo, &status, 0);
  stop_children();
  std::printf(
      "raw Fast DDS ping-pong (%s%s, %s publish, data-sharing %s, %d extra readers), %zu samples "
      "per topic\n",
      o.transport.c_str(), o.transport == "profile" ? (" " + o.profile).c_str() : "",
      o.async_publish ? "async" : "sync", o.data_sharing ? "auto" : "off", o.fanout, samples);
  std::printf("  %-16s %7s %5s | %9s %9s %9s %9s | %9s %9s\n", "topic", "bytes", "depth",
              "1way p50", "p99", "p99.9", "max", "RTT p50", "RTT p99");
  for (const auto& r : result["topics"]) {
    const auto& w = r["one_way"];
    std::printf("  %-16s %7u %5d | %9.1f %9.1f %9.1f %9.1f | %9.1f %9.1f%s\n",
                r["topic"].get<std::string>().c_str(), r["bytes"].get<unsigned>(),
                r["depth"].get<int>(), w["p50_us"].get<double>(), w["p99_us"].get<double>(),
                w["p99_9_us"].get<double>(), w["max_us"].get<double>(),
                r["rtt"]["p50_us"].get<double>(), r["rtt"]["p99_us"].get<double>(),
                r["lost"].get<std::size_t>() ? "  (samples lost)" : "");
    if (r["lost"].get<std::size_t>() > 0) rc = 1;
  }
  if (!json_file.empty()) {
    std::ofstream out(json_file);
    out << result.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write " + json_file);
  }
  if (result_out != nullptr) *result_out = result;
  return rc;
}

// The Fast DDS options for our sizes, one after the other in one run: the default profile (shared
// memory + UDPv4 built-ins), shared memory with UDP only for discovery, UDPv4 only, data-sharing,
// asynchronous publishing, history depth 1 for every topic.
// --chain: a source on a timer and K relays, each a process of its own, as our EMG chain is (the
// simulated amplifier, then the sensor gateway, feature service, fuzzy inference and coordinator).
// Stage 0 is written by the ping process at its deadlines, every period_0 (the acquisition of a
// chunk's newest sample); relay j (1..K) reads stage j-1 and writes stage j once it has received
// period_j / period_0 source samples' worth (our feature window completes on every 10th frame),
// from its listener, synchronously. Bytes 0..7 of every stage: the stage-0 index; 8..15: its
// deadline (wall clock ns); 16..23: stage 0's DDS source timestamp (set by relay 1). The ping
// process reads the last stage: end to end = its DDS source timestamp - the deadline, or - stage
// 0's write.
struct ChainSpec {
  std::vector<TopicSpec> stages;
  std::vector<long>
      every;  // stage j is written for the source samples i with (i + 1) % every[j] == 0
};

ChainSpec parse_chain(const std::string& text) {
  ChainSpec c;
  c.stages = parse_topics(text, "--chain");
  if (c.stages.size() < 2)
    throw rehab::cli::UsageError("--chain: '" + text + "': at least a source and one relay");
  const long p0 = c.stages[0].period_us;
  for (const auto& t : c.stages) {
    if (t.period_us <= 0 || t.period_us % (p0 > 0 ? p0 : 1) != 0 || p0 <= 0 || t.size < 24)
      throw rehab::cli::UsageError("--chain: '" + t.name +
                                   "': every stage needs bytes >= 24 and a period_us, a multiple "
                                   "of the source's (name:bytes:depth:writer_depth:period_us)");
    c.every.push_back(t.period_us / p0);
  }
  for (std::size_t j = 1; j < c.every.size(); ++j) {
    if (c.every[j] % c.every[j - 1] != 0)
      throw rehab::cli::UsageError("--chain: '" + c.stages[j].name +
                                   "': its period must be a multiple of the stage before");
  }
  return c;
}

std::string chain_topic(const TopicSpec& t) { return "chain_" + t.name; }
std::string unused_topic(const TopicSpec& t) {
  return "unused_" + std::to_string(::getpid()) + "_" + t.name;
}

// A relay (--relay J) or, with --listen, a reader of every stage (as our recorder and observer
// are).
int run_chain_member(const Options& o, const ChainSpec& c, int relay, int max_seconds) {
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  auto* p = make_participant(o, relay > 0 ? "raw_relay" : "raw_chain_listener");
  std::vector<std::unique_ptr<Endpoint>> eps;
  if (relay > 0) {
    const auto j = static_cast<std::size_t>(relay);
    if (j >= c.stages.size())
      throw rehab::cli::UsageError("--relay: " + std::to_string(relay) + " has no stage");
    RawSample out;
    out.bytes.assign(c.stages[j].size, 0x5a);
    std::atomic<Endpoint*> writer{nullptr};
    eps.push_back(std::make_unique<Endpoint>(p, o, c.stages[j], chain_topic(c.stages[j]),
                                             unused_topic(c.stages[j]),
                                             [](const RawSample&, const fdds::SampleInfo&) {}));
    writer = eps.back().get();
    const long every = c.every[j];
    eps.push_back(std::make_unique<Endpoint>(
        p, o, c.stages[j - 1], unused_topic(c.stages[j - 1]), chain_topic(c.stages[j - 1]),
        [&, j, every](const RawSample& s, const fdds::SampleInfo& info) {
          std::uint64_t i = 0;
          std::memcpy(&i, s.bytes.data(), 8);
          if ((i + 1) % static_cast<std::uint64_t>(every) != 0) return;
          std::memcpy(out.bytes.data(), s.bytes.data(), 24);
          if (j == 1) {
            const std::int64_t first = info.source_timestamp.to_ns();
            std::memcpy(out.bytes.data() + 16, &first, 8);
          }
          writer.load()->write(out);
        }));
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(max_seconds);
    while (!g_stop && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    eps.clear();
  } else {
    for (const auto& t : c.stages)
      eps.push_back(std::make_unique<Endpoint>(p, o, t, unused_topic(t), chain_topic(t),
                                               [](const RawSample&, const fdds::SampleInfo&) {}));
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(max_seconds);
    while (!g_stop && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    eps.clear();
  }
  p->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
  return 0;
}

// `chains` end-to-end chains measured (after `warmup` of them), printed, returned as JSON.
nlohmann::json run_chain(const Options& o, const ChainSpec& c, const std::string& chain_arg,
                         std::size_t warmup, std::size_t chains) {
  auto a = child_args(o, "--relay", "--chain", chain_arg);
  a.insert(a.begin() + 2, "0");  // the relay number, set per process below
  std::vector<pid_t> children;
  const auto stop_children = [&] {
    for (pid_t pid : children) ::kill(pid, SIGTERM);
    for (pid_t pid : children) ::waitpid(pid, nullptr, 0);
  };
  const auto spawn_member = [&](const std::string& role, const std::string& value) {
    auto args = a;
    args[1] = role;
    args[2] = value;
    if (role == "--listen") args.erase(args.begin() + 2);
    std::vector<char*> argv;
    for (auto& x : args) argv.push_back(x.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    if (posix_spawn(&pid, "/proc/self/exe", nullptr, nullptr, argv.data(), environ) != 0) {
      stop_children();
      throw std::runtime_error("cannot start a chain process");
    }
    children.push_back(pid);
  };
  for (std::size_t j = 1; j < c.stages.size(); ++j) spawn_member("--relay", std::to_string(j));
  for (int k = 0; k < o.fanout; ++k) spawn_member("--listen", "");
  const std::size_t last = c.stages.size() - 1;
  const auto every_end = static_cast<std::uint64_t>(c.every[last]);
  const std::uint64_t total = (warmup + chains) * every_end;
  std::mutex m;
  std::condition_variable cv;
  std::vector<std::int64_t> from_deadline, from_first, lateness, first_write;
  std::uint64_t newest_end = 0;
  std::size_t received = 0;
  nlohmann::json result;
  try {
    auto* p = make_participant(o, "raw_chain_source");
    {
      Endpoint source(p, o, c.stages[0], chain_topic(c.stages[0]), unused_topic(c.stages[0]),
                      [](const RawSample&, const fdds::SampleInfo&) {});
      Endpoint sink(p, o, c.stages[last], unused_topic(c.stages[last]), chain_topic(c.stages[last]),
                    [&](const RawSample& s, const fdds::SampleInfo& info) {
                      std::uint64_t i = 0;
                      std::int64_t deadline = 0, first = 0;
                      std::memcpy(&i, s.bytes.data(), 8);
                      std::memcpy(&deadline, s.bytes.data() + 8, 8);
                      std::memcpy(&first, s.bytes.data() + 16, 8);
                      std::lock_guard<std::mutex> l(m);
                      ++received;
                      newest_end = std::max(newest_end, i + 1);
                      if (i + 1 > warmup * every_end) {
                        const std::int64_t end = info.source_timestamp.to_ns();
                        from_deadline.push_back(end - deadline);
                        from_first.push_back(end - first);
                        first_write.push_back(first - deadline);
                      }
                      cv.notify_one();
                    });
      const auto match_end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      // The source reaches relay 1 and the listeners; the sink hears the last relay.
      while (source.writer_matched() < 1 + o.fanout) {
        if (std::chrono::steady_clock::now() > match_end)
          throw std::runtime_error("chain: relay 1 and the listeners did not match within 20 s");
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      while (sink.reader_matched.load() == 0) {
        if (std::chrono::steady_clock::now() > match_end)
          throw std::runtime_error("chain: the last relay did not match within 20 s");
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(500));  // every relay's links settled
      RawSample s;
      s.bytes.assign(c.stages[0].size, 0x5a);
      const auto period = std::chrono::microseconds(c.stages[0].period_us);
      const auto steady0 = std::chrono::steady_clock::now() + period;
      const std::int64_t wall0 = wall_ns() + std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                 steady0 - std::chrono::steady_clock::now())
                                                 .count();
      for (std::uint64_t i = 0; i < total && !g_stop; ++i) {
        const auto deadline = steady0 + i * period;
        std::this_thread::sleep_until(deadline);
        const auto woke = std::chrono::steady_clock::now();
        const std::int64_t deadline_wall =
            wall0 + std::chrono::duration_cast<std::chrono::nanoseconds>(i * period).count();
        std::memcpy(s.bytes.data(), &i, 8);
        std::memcpy(s.bytes.data() + 8, &deadline_wall, 8);
        source.write(s);
        if (i + 1 > warmup * every_end)
          lateness.push_back(
              std::chrono::duration_cast<std::chrono::nanoseconds>(woke - deadline).count());
      }
      std::unique_lock<std::mutex> l(m);
      cv.wait_for(l, std::chrono::seconds(2), [&] { return newest_end >= total; });
    }
    p->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
  } catch (...) {
    stop_children();
    throw;
  }
  stop_children();
  std::lock_guard<std::mutex> l(m);
  const std::size_t lost = (warmup + chains) > received ? warmup + chains - received : 0;
  nlohmann::json stages = nlohmann::json::array();
  for (std::size_t j = 0; j < c.stages.size(); ++j)
    stages.push_back({{"topic", c.stages[j].name},
                      {"bytes", c.stages[j].size},
                      {"depth", c.stages[j].depth},
                      {"writer_depth", std::max(c.stages[j].depth, c.stages[j].writer_depth)},
                      {"period_us", c.stages[j].period_us}});
  result = {{"relays", last},
            {"fanout", o.fanout},
            {"stages", stages},
            {"chains", chains},
            {"lost", lost},
            {"from_deadline", to_json(stats_of(from_deadline))},
            {"from_first_write", to_json(stats_of(from_first))},
            {"source_write_after_deadline", to_json(stats_of(first_write))},
            {"timer_lateness", to_json(stats_of(lateness))}};
  std::printf(
      "raw Fast DDS chain: a source every %ld us and %zu relays (%d extra readers per stage), %zu "
      "chains\n",
      c.stages[0].period_us, last, o.fanout, chains);
  std::printf("  %-34s %9s %9s %9s %9s\n", "", "p50", "p99", "p99.9", "max");
  for (const char* k :
       {"from_deadline", "from_first_write", "source_write_after_deadline", "timer_lateness"}) {
    const auto& w = result[k];
    std::printf("  %-34s %9.1f %9.1f %9.1f %9.1f\n", k, w["p50_us"].get<double>(),
                w["p99_us"].get<double>(), w["p99_9_us"].get<double>(), w["max_us"].get<double>());
  }
  if (lost > 0) std::printf("  (%zu chains lost)\n", lost);
  return result;
}

int run_variants(const Options& base, const std::vector<TopicSpec>& topics,
                 const std::string& topics_arg, std::size_t warmup, std::size_t samples,
                 std::chrono::microseconds period, const std::string& json_file) {
  struct Variant {
    const char* name;
    std::function<void(Options&)> set;
  };
  const std::vector<Variant> variants = {
      {"default profile (SHM + UDPv4)", [](Options&) {}},
      {"SHM data, UDPv4 discovery", [](Options& o) { o.transport = "shm"; }},
      {"UDPv4 only", [](Options& o) { o.transport = "udp"; }},
      {"data-sharing automatic", [](Options& o) { o.data_sharing = true; }},
      {"asynchronous publish", [](Options& o) { o.async_publish = true; }},
      {"history depth 1", [](Options& o) { o.depth_override = 1; }},
  };
  nlohmann::json all = nlohmann::json::array();
  int rc = 0;
  for (const auto& v : variants) {
    Options o = base;
    v.set(o);
    nlohmann::json r;
    std::printf("\n== %s\n", v.name);
    rc |= run_ping(o, topics, topics_arg, warmup, samples, period, "", &r);
    r["variant"] = v.name;
    all.push_back(r);
  }
  std::printf("\none-way p50 / p99 (us) per variant\n  %-30s", "variant");
  for (const auto& t : topics) std::printf(" %17s", t.name.c_str());
  std::printf("\n");
  for (const auto& r : all) {
    std::printf("  %-30s", r["variant"].get<std::string>().c_str());
    for (const auto& t : r["topics"])
      std::printf(" %8.1f/%8.1f", t["one_way"]["p50_us"].get<double>(),
                  t["one_way"]["p99_us"].get<double>());
    std::printf("\n");
  }
  if (!json_file.empty()) {
    std::ofstream out(json_file);
    out << nlohmann::json{{"benchmark", "raw_fastdds_options"}, {"variants", all}}.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write " + json_file);
  }
  return rc;
}

int main_body(int argc, char** argv) {
  rehab::cli::ArgParser args(
      "bench_raw_pingpong",
      "Raw Fast DDS ping-pong between this process and an echo process it starts: opaque payloads\n"
      "of the given sizes, reliable, volatile, keep-last, synchronous publishing. Per topic: the\n"
      "one-way hop (ping's DDS write timestamp -> the echo's DDS write timestamp of the reply) "
      "and\n"
      "the round trip. Prints figures, writes JSON; never fails on time.");
  args.option(
      "--topics", "LIST",
      "name:bytes:depth[:writer_depth[:period_us]],... (one ping-pong per\n"
      "topic, one topic after the other; a writer may keep a deeper history than its readers;\n"
      "period_us: that topic's interval between pings, as often as the stream it mirrors is\n"
      "written, since a process woken after a longer sleep answers more slowly)",
      std::string("emg_frame:128:32,features:352:16,pain:232:8,stim_command:72:1,robot_command:72:"
                  "1,estop:64:1"));
  args.option("--samples", "N", "measured exchanges per topic", std::string("2000"));
  args.option("--warmup", "N", "exchanges first, not measured", std::string("200"));
  args.option("--period-us", "US",
              "interval between pings of a topic without its own period, and of\n"
              "every warm-up exchange",
              std::string("1000"));
  args.option("--domain", "N", "DDS domain (default: 100 + pid % 100)");
  args.option("--transport", "KIND",
              "profile (the XML profile), shm (shared memory), udp (UDPv4 only)",
              std::string("profile"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles for --transport profile",
              std::string(RAW_PINGPONG_DEFAULT_PROFILES));
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
  args.flag("--data-sharing", "data-sharing delivery (automatic) instead of off");
  args.flag("--async", "asynchronous publish mode instead of synchronous");
  args.option("--depth", "N", "history depth for every topic instead of each topic's own");
  args.option("--heartbeat-ms", "MS", "reliable writers' heartbeat period (default: Fast DDS's)");
  args.option("--json", "FILE", "write the figures as JSON");
  args.flag("--variants",
            "measure the Fast DDS options one after the other (transports, data-sharing,\n"
            "async publishing, depth 1) and print them side by side");
  args.option("--fanout", "K",
              "extra reader processes on every ping topic (our writers also feed the\n"
              "recorder and monitors)",
              std::string("0"));
  args.option("--rt-priority", "N",
              "SCHED_FIFO priority of every process of the baseline (0: normal)", std::string("0"));
  args.option("--cpus", "LIST",
              "CPUs of every process of the baseline, e.g. 0 (default: any; `rehab bench\n"
              "latency` gives the CPUs of our EMG chain)");
  args.option(
      "--chain", "LIST",
      "also measure a chain, name:bytes:depth:writer_depth:period_us,...: the\n"
      "first stage written on a timer by this process, each later one relayed by a process of\n"
      "its own once per its period (a multiple of the one before), as our EMG chain is; end to\n"
      "end from the timer's deadline to the last relay's write");
  args.option("--chains", "N", "measured chains for --chain (default: --samples)");
  args.option("--relay", "J", "run as relay J of --chain (started by the ping process)");
  args.flag("--echo", "run as the echo process (started by the ping process)");
  args.flag("--listen", "run as a listener process (started by the ping process)");
  args.option("--max-seconds", "S", "echo: exit after this long at the latest", std::string("900"));
  if (!args.parse(argc, argv)) return 0;
  Options o;
  o.domain = args.has("--domain") ? args.get_int("--domain", 0, 232)
                                  : 100 + static_cast<int>(::getpid() % 100);
  o.transport = args.get("--transport");
  if (o.transport != "profile" && o.transport != "shm" && o.transport != "udp")
    throw rehab::cli::UsageError("--transport: '" + o.transport + "' is not profile, shm or udp");
  o.profiles_file = args.get("--dds-profiles");
  o.profile = args.get("--dds-profile");
  o.data_sharing = args.get_flag("--data-sharing");
  o.async_publish = args.get_flag("--async");
  o.depth_override = args.has("--depth") ? args.get_int("--depth", 1, 1000) : 0;
  o.heartbeat_ms = args.has("--heartbeat-ms") ? args.get_int("--heartbeat-ms", 1, 60000) : 0;
  const auto topics_arg = args.get("--topics");
  const auto topics = parse_topics(topics_arg);
  o.fanout = args.get_int("--fanout", 0, 8);
  if (const int prio = args.get_int("--rt-priority", 0, 99); prio > 0) {
    // Before any participant, so the DDS threads inherit it; the echo and listeners inherit it too.
    sched_param sp{};
    sp.sched_priority = prio;
    if (::sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
      std::fprintf(stderr, "bench_raw_pingpong: SCHED_FIFO %d not set: %s\n", prio,
                   std::strerror(errno));
  }
  if (const auto cpus = args.get("--cpus"); !cpus.empty()) {
    // Inherited, like the priority, by the echo and listener processes.
    if (const auto why = rehab::node::set_cpu_affinity(cpus); !why.empty())
      std::fprintf(stderr, "bench_raw_pingpong: --cpus %s not set: %s\n", cpus.c_str(),
                   why.c_str());
  }
  const auto chain_arg = args.get("--chain");
  if (!chain_arg.empty() && (args.has("--relay") || args.get_flag("--listen")))
    return run_chain_member(o, parse_chain(chain_arg),
                            args.has("--relay") ? args.get_int("--relay", 1, 64) : 0,
                            args.get_int("--max-seconds", 1, 86400));
  if (args.get_flag("--echo") || args.get_flag("--listen"))
    return run_echo(o, topics, args.get_int("--max-seconds", 1, 86400), args.get_flag("--listen"));
  if (args.get_flag("--variants"))
    return run_variants(o, topics, topics_arg,
                        static_cast<std::size_t>(args.get_int("--warmup", 0, 100000)),
                        static_cast<std::size_t>(args.get_int("--samples", 10, 1000000)),
                        std::chrono::microseconds(args.get_int("--period-us", 50, 1000000)),
                        args.has("--json") ? args.get("--json") : std::string());
  const auto warmup = static_cast<std::size_t>(args.get_int("--warmup", 0, 100000));
  const auto samples = static_cast<std::size_t>(args.get_int("--samples", 10, 1000000));
  const auto json_file = args.has("--json") ? args.get("--json") : std::string();
  if (chain_arg.empty())
    return run_ping(o, topics, topics_arg, warmup, samples,
                    std::chrono::microseconds(args.get_int("--period-us", 50, 1000000)), json_file);
  const auto chain = parse_chain(chain_arg);  // before anything runs: a bad list stops it at once
  nlohmann::json result;
  const int rc =
      run_ping(o, topics, topics_arg, warmup, samples,
               std::chrono::microseconds(args.get_int("--period-us", 50, 1000000)), "", &result);
  const auto chains = args.has("--chains")
                          ? static_cast<std::size_t>(args.get_int("--chains", 10, 1000000))
                          : samples;
  result["chain"] = run_chain(o, chain, chain_arg, std::min<std::size_t>(warmup, 20), chains);
  if (!json_file.empty()) {
    std::ofstream out(json_file);
    out << result.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write " + json_file);
  }
  return rc != 0 || result["chain"]["lost"].get<std::size_t>() > 0 ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("bench_raw_pingpong", [&] { return main_body(argc, argv); });
}
