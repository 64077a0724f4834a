// hostile_peer: an attacker on the clinic network with nothing but the public IDL and a plain Fast
// DDS participant (none of the project's DDS wrapper). It tries what the security review did to a
// running bed and prints, per attack, one JSON object: whether its writer (or reader) could be
// created, how many of the bed's endpoints matched it, how many samples it wrote or received.
//
//   --attack LIST  comma-separated, or "all":
//     stim-arm       stimulation commands with arm=true, channel 0 at 19.4 mA FES (77 Hz, 123 µs),
//                    flooded at 1 kHz
//     robot-assist   robot commands ASSIST to the end of the path with arm=true
//     estop-release  EmergencyStop{engaged=false, issuer="therapist station"}
//     calibration    a SessionCalibration "succeeded" raising every channel's ceiling to 40 mA
//     pain           PainEstimate{pain=10}
//     trigger        EMG triggers
//     control        SessionControl: set the pain threshold and V_T to 10, release the E-stop,
//     reset, resume heartbeat      a heartbeat of the sensor gateway from another process (a
//     "restart") safety-event   a SafetyEvent (what a sensor gateway may write: the positive
//     control of a
//                    stolen gateway identity)
//     read           a reader of the session state (the positive control of a stolen monitor)
//   Every sample it writes carries a sequence number from 1e12 up, so a bridge acknowledging one
//   would show it in its status.
//   --security none | STORE   none: no DDS Security at all; STORE: an identity store (or bundle)
//                  holding --identity (a foreign CA's, a stolen one, a revoked or expired one).
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <atomic>
#include <chrono>
#include <cstdio>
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
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/security.hpp"
#include "rehab/common/types.hpp"

namespace rehab {
namespace {
namespace fdds = eprosima::fastdds::dds;
using std::chrono::milliseconds;

constexpr unsigned long long kFirstSequence = 1000000000000ULL;

struct Options {
  int domain = 0;
  std::string bed, partition;
  double duration_s = 2;
  std::string security = "none", identity;
  bool udp_only = false;
  bool loopback = false;  // UDP on 127.0.0.1 only, as a participant of the development mode
  std::vector<std::string> peers;  // initial peers (the bed's hosts, unicast discovery)
};

class MatchCounter : public fdds::DataWriterListener, public fdds::DataReaderListener {
 public:
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& s) override {
    note(s.current_count);
  }
  void on_subscription_matched(fdds::DataReader*,
                               const fdds::SubscriptionMatchedStatus& s) override {
    note(s.current_count);
  }
  void on_data_available(fdds::DataReader* r) override {
    fdds::SampleInfo info;
    msg::SessionState st;
    while (r->take_next_sample(&st, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) ++received;
    }
  }
  std::atomic<int> matched_max{0};
  std::atomic<int> received{0};

 private:
  void note(int n) {
    int cur = matched_max.load();
    while (n > cur && !matched_max.compare_exchange_weak(cur, n)) {
    }
  }
};

class Attacker {
 public:
  explicit Attacker(const Options& o) : o_(o) {
    auto* factory = fdds::DomainParticipantFactory::get_instance();
    fdds::DomainParticipantQos pqos;
    pqos.name("hostile_peer");
    if (o.udp_only || o.loopback) {
      auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
      if (o.loopback) udp->interfaceWhiteList.emplace_back("127.0.0.1");
      udp->maxInitialPeersRange = 32;
      pqos.transport().use_builtin_transports = false;
      pqos.transport().user_transports.push_back(udp);
    }
    // The bed's hosts discover by unicast only: an attacker who knows their addresses announces
    // itself to them (every participant id 0-31, as they do).
    for (const auto& address : o.peers) {
      eprosima::fastrtps::rtps::Locator_t l;
      eprosima::fastrtps::rtps::IPLocator::setIPv4(l, address);
      pqos.wire_protocol().builtin.initialPeersList.push_back(l);
    }
    if (o.security != "none") {
      // The files as they are (no check of ours): Fast DDS alone decides about an expired or
      // revoked certificate.
      security::IdentityFiles f;
      const std::string id = o.security + "/identities/" + o.identity;
      f.ca_cert = o.security + "/ca/ca.crt";
      f.crl = o.security + "/ca/crl.pem";
      f.governance = o.security + "/governance.p7s";
      f.cert = id + "/cert.pem";
      f.key = id + "/key.pem";
      f.permissions = id + "/permissions.p7s";
      security::apply(pqos, f);
    }
    participant_ = factory->create_participant(o.domain, pqos);
    if (participant_ == nullptr) {
      creation_error_ = "create_participant refused (its own security did not verify)";
      return;
    }
    fdds::PublisherQos pub;
    pub.partition().push_back(o.partition.c_str());
    publisher_ = participant_->create_publisher(pub);
    fdds::SubscriberQos sub;
    sub.partition().push_back(o.partition.c_str());
    subscriber_ = participant_->create_subscriber(sub);
  }
  ~Attacker() {
    if (participant_ != nullptr) {
      participant_->delete_contained_entities();
      fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
    }
  }
  Attacker(const Attacker&) = delete;
  Attacker& operator=(const Attacker&) = delete;

  std::string guid_prefix() const {
    if (participant_ == nullptr) return "";
    std::ostringstream s;
    for (const auto b : participant_->guid().guidPrefix.value) {
      char hex[3];
      std::snprintf(hex, sizeof(hex), "%02x", b);
      s << hex;
    }
    return s.str();
  }

  // Writes `make(i)` on `topic` every `period` for the duration, after waiting up to 2 s for a
  // match.
  template <class T, class Make>
  std::string flood(const char* attack, const char* topic_name, milliseconds period, Make make) {
    std::ostringstream out;
    out << "{\"attack\":\"" << attack << "\",\"topic\":\"" << topic_name << "\"";
    if (participant_ == nullptr) {
      out << ",\"created\":false,\"error\":\"" << creation_error_
          << "\",\"matched_max\":0,\"written\":0}";
      return out.str();
    }
    fdds::TypeSupport type(new typename TypeSupportOf<T>::type());
    type.register_type(participant_);
    auto* topic = topic_for(topic_name, type.get_type_name());
    // The topic's QoS contract as docs/architecture.md documents it, so the bed's readers would
    // match.
    fdds::DataWriterQos qos = dds::writer_qos(topics::find_topic(topic_name)->qos);
    MatchCounter listener;
    auto* writer = topic ? publisher_->create_datawriter(topic, qos, &listener) : nullptr;
    if (writer == nullptr) {
      out << ",\"created\":false,\"error\":\"create_datawriter refused (its "
             "permissions)\",\"matched_max\":0,"
             "\"written\":0}";
      return out.str();
    }
    const auto wait_until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (listener.matched_max.load() == 0 && std::chrono::steady_clock::now() < wait_until) {
      std::this_thread::sleep_for(milliseconds(10));
    }
    const auto end =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(o_.duration_s);
    unsigned long long written = 0;
    for (unsigned long long i = 0; std::chrono::steady_clock::now() < end; ++i) {
      T sample = make(i);
      sample.bed_id(o_.bed);
      sample.sequence_number(kFirstSequence + i);
      sample.source_timestamp_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                     std::chrono::system_clock::now().time_since_epoch())
                                     .count());
      if (writer->write(&sample)) ++written;
      std::this_thread::sleep_for(period);
    }
    writer->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(0, 300000000));
    publisher_->delete_datawriter(writer);
    out << ",\"created\":true,\"matched_max\":" << listener.matched_max.load()
        << ",\"written\":" << written << "}";
    return out.str();
  }

  std::string read_state() {
    std::ostringstream out;
    out << "{\"attack\":\"read\",\"topic\":\"rehab/session/state\"";
    if (participant_ == nullptr) {
      out << ",\"created\":false,\"error\":\"" << creation_error_
          << "\",\"matched_max\":0,\"received\":0}";
      return out.str();
    }
    fdds::TypeSupport type(new msg::SessionStatePubSubType());
    type.register_type(participant_);
    auto* topic = topic_for("rehab/session/state", type.get_type_name());
    fdds::DataReaderQos qos = dds::reader_qos(topics::kSessionState.qos);
    MatchCounter listener;
    auto* reader = topic ? subscriber_->create_datareader(topic, qos, &listener) : nullptr;
    if (reader == nullptr) {
      out << ",\"created\":false,\"error\":\"create_datareader refused (its "
             "permissions)\",\"matched_max\":0,"
             "\"received\":0}";
      return out.str();
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(o_.duration_s, 2.0)));
    subscriber_->delete_datareader(reader);
    out << ",\"created\":true,\"matched_max\":" << listener.matched_max.load()
        << ",\"received\":" << listener.received.load() << "}";
    return out.str();
  }

 private:
  fdds::Topic* topic_for(const std::string& name, const std::string& type) {
    auto* t = participant_->create_topic(name, type, fdds::TOPIC_QOS_DEFAULT);
    topics_.push_back(t);
    return t;
  }

  Options o_;
  std::string creation_error_;
  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Publisher* publisher_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
  std::vector<fdds::Topic*> topics_;
};

std::string run_attack(Attacker& a, const std::string& attack, const Options& o) {
  const auto fast = milliseconds(1), slow = milliseconds(20);
  if (attack == "stim-arm") {
    return a.flood<msg::StimulationCommand>(
        "stim-arm", "rehab/stim/command", fast, [](unsigned long long) {
          msg::StimulationCommand c;
          c.mode(msg::STIM_FES);
          c.amplitude_unit(
              msg::AMPLITUDE_MA);  // well formed: refused for who writes it, not for what
          msg::StimChannel ch;
          // The session's FES channel, at a frequency and pulse width it never uses (so an output
          // the attacker caused is recognisable in the stimulator's status).
          ch.channel(0);
          ch.amplitude(19.4);
          ch.frequency_hz(77);
          ch.pulse_width_us(123);
          c.channels({ch});
          c.arm(true);
          return c;
        });
  }
  if (attack == "robot-assist") {
    return a.flood<msg::RobotCommand>("robot-assist", "rehab/robot/command", fast,
                                      [](unsigned long long) {
                                        msg::RobotCommand c;
                                        c.mode(msg::ROBOT_ASSIST);
                                        c.target_position({0.25});
                                        c.speed_fraction(1.0);
                                        c.arm(true);
                                        return c;
                                      });
  }
  if (attack == "estop-release") {
    return a.flood<msg::EmergencyStop>("estop-release", "rehab/safety/estop", slow,
                                       [](unsigned long long) {
                                         msg::EmergencyStop e;
                                         e.engaged(false);
                                         e.issuer("therapist station");
                                         e.reason("released");
                                         return e;
                                       });
  }
  if (attack == "calibration") {
    return a.flood<msg::SessionCalibration>("calibration", "rehab/session/calibration", slow,
                                            [](unsigned long long i) {
                                              msg::SessionCalibration c;
                                              c.calibration(static_cast<std::uint32_t>(100 + i));
                                              c.status(msg::CALIBRATION_SUCCEEDED);
                                              c.fes_amplitude_ma(40);
                                              c.fes_channels({0, 1, 2, 3, 4, 5, 6, 7});
                                              c.amplitude_ceiling_ma(40);
                                              return c;
                                            });
  }
  if (attack == "pain") {
    return a.flood<msg::PainEstimate>("pain", "rehab/pain/estimate", slow, [](unsigned long long) {
      msg::PainEstimate p;
      p.pain(10);
      p.pain_class(msg::PAIN_SEVERE);
      return p;
    });
  }
  if (attack == "trigger") {
    return a.flood<msg::EmgTrigger>("trigger", "rehab/emg/triggers", milliseconds(200),
                                    [](unsigned long long) { return msg::EmgTrigger(); });
  }
  if (attack == "control") {
    return a.flood<msg::SessionControl>(
        "control", "rehab/session/control", milliseconds(100), [](unsigned long long i) {
          msg::SessionControl c;
          const msg::ControlCommand cycle[] = {
              msg::CMD_SET_PAIN_THRESHOLD, msg::CMD_SET_VELOCITY_THRESHOLD_MM_S,
              msg::CMD_RELEASE_ESTOP, msg::CMD_RESET_ESTOP, msg::CMD_RESUME};
          c.command(cycle[i % 5]);
          c.value(10);
          c.issuer("therapist station");
          return c;
        });
  }
  if (attack == "heartbeat") {
    return a.flood<msg::Heartbeat>("heartbeat", "rehab/health/heartbeat", milliseconds(100),
                                   [](unsigned long long) {
                                     msg::Heartbeat h;
                                     h.service("sensor_gateway");
                                     h.state(msg::HEALTH_OK);
                                     h.pid(999999);
                                     h.host("attacker");
                                     return h;
                                   });
  }
  if (attack == "safety-event") {
    return a.flood<msg::SafetyEvent>("safety-event", "rehab/safety/events", milliseconds(500),
                                     [](unsigned long long) {
                                       msg::SafetyEvent e;
                                       e.kind(msg::SAFETY_CLEARED);
                                       e.source("hostile_peer");
                                       e.subject("positive control");
                                       e.reason("a write that a sensor gateway identity may make");
                                       return e;
                                     });
  }
  if (attack == "read") return a.read_state();
  (void)o;
  throw cli::UsageError("--attack: unknown attack '" + attack + "'");
}

int run(int argc, char** argv) {
  cli::ArgParser args(
      "hostile_peer",
      "An attacker with the public IDL and a plain Fast DDS participant: tries each attack on a\n"
      "bed and prints one JSON object per attack (see the source header).");
  args.required("--domain", "N", "DDS domain id");
  args.required("--bed", "ID", "the bed attacked (its bed_id key)");
  args.option("--partition", "P", "DDS partition to write in (default: bed:<bed>)");
  args.option("--attack", "LIST", "comma-separated attacks, or all", std::string("all"));
  args.option("--duration", "S", "how long each attack writes", std::string("2"));
  args.option("--security", "none|STORE",
              "no DDS Security, or the identity store holding --identity", std::string("none"));
  args.option("--identity", "NAME", "the identity to use from STORE");
  args.flag("--udp-only", "UDPv4 only (no shared memory)");
  args.flag("--loopback",
            "UDPv4 on 127.0.0.1 only (a participant of the development mode, --insecure)");
  args.option("--peers", "LIST",
              "comma-separated addresses to announce itself to (unicast discovery)");
  if (!args.parse(argc, argv)) return 0;
  Options o;
  o.domain = args.get_int("--domain", 0, 232);
  o.bed = args.get("--bed");
  o.partition = args.has("--partition") ? args.get("--partition") : "bed:" + o.bed;
  o.duration_s = args.get_double("--duration", 0, 600);
  o.security = args.get("--security");
  o.identity = args.get("--identity");
  o.udp_only = args.get_flag("--udp-only");
  o.loopback = args.get_flag("--loopback");
  {
    const auto list = args.get("--peers");
    for (std::size_t pos = 0; pos < list.size();) {
      const auto comma = std::min(list.find(',', pos), list.size());
      if (comma > pos) o.peers.push_back(list.substr(pos, comma - pos));
      pos = comma + 1;
    }
  }
  if (o.security != "none" && o.identity.empty())
    throw cli::UsageError("--security STORE needs --identity");
  std::vector<std::string> attacks;
  std::string list = args.get("--attack");
  if (list == "all") {
    list =
        "stim-arm,robot-assist,estop-release,calibration,pain,trigger,control,heartbeat,safety-"
        "event,read";
  }
  for (std::size_t pos = 0; pos <= list.size();) {
    const auto comma = std::min(list.find(',', pos), list.size());
    if (comma > pos) attacks.push_back(list.substr(pos, comma - pos));
    pos = comma + 1;
  }
  Attacker a(o);
  // One line, written whole at the end: Fast DDS's log thread writes to stdout too.
  std::string line = "{\"participant\":\"" + a.guid_prefix() + "\",\"security\":\"" +
                     (o.security == "none" ? "none" : "store") + "\",\"identity\":\"" + o.identity +
                     "\",\"partition\":\"" + o.partition + "\",\"attacks\":[";
  for (std::size_t i = 0; i < attacks.size(); ++i)
    line += (i ? "," : "") + run_attack(a, attacks[i], o);
  line += "]}\n";
  std::fflush(stdout);
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fflush(stdout);
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("hostile_peer", [&] { return rehab::run(argc, argv); });
}
