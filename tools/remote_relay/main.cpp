// remote_relay: forwards one bed's monitoring streams from the clinic's DDS network (unicast UDP)
// to a remote monitoring station reached over TCP, and nothing the other way.
//
// Two participants: the clinic side (profile --clinic-profile, no TCP transport) holds only
// readers; the remote side (profile --remote-profile, TCP only) holds only writers. A remote
// participant therefore finds no reader it could reach: the clinic's own participants have no
// transport in common with it, and the relay's TCP side reads nothing. That is the read-only
// guarantee (docs/deployment.md, "Remote monitoring over TCP").
#include <fastrtps/xmlparser/XMLProfileManager.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/node.hpp"
#include "rehab/common/topics.hpp"
#include "rehab/common/types.hpp"

namespace rehab {
namespace {

// What `rehab monitor` reads.
const char* const kDefaultTopics =
    "rehab/health/heartbeat,rehab/session/state,rehab/session/events,rehab/session/outcome,"
    "rehab/safety/events,rehab/sim/truth";

struct ForwardBase {
  virtual ~ForwardBase() = default;
  virtual std::uint64_t forwarded() const = 0;
  virtual std::uint64_t failed() const = 0;
  virtual const std::string& topic() const = 0;
  virtual int writers() const = 0;  // clinic writers matched
  virtual int readers() const = 0;  // remote readers matched
};

template <class T>
class Forward : public ForwardBase {
 public:
  Forward(dds::Participant& clinic, dds::Participant& remote, const topics::TopicSpec& spec)
      : topic_(spec.name) {
    // The writer first: nothing read may find it missing.
    writer_ = remote.template make_writer<T>(spec);
    reader_ = clinic.template make_reader<T>(spec, {[this](const T& sample, const auto&) {
                                               T copy = sample;  // keeps its source timestamp
                                               if (writer_->write(copy)) {
                                                 forwarded_.fetch_add(1, std::memory_order_relaxed);
                                               } else {
                                                 failed_.fetch_add(1, std::memory_order_relaxed);
                                               }
                                             }});
  }
  ~Forward() override { reader_.reset(); }  // no callback may run into a deleted writer
  std::uint64_t forwarded() const override { return forwarded_.load(); }
  std::uint64_t failed() const override { return failed_.load(); }
  const std::string& topic() const override { return topic_; }
  int writers() const override { return reader_->counters().matched.load(); }
  int readers() const override { return writer_->counters().matched.load(); }

 private:
  std::string topic_;
  std::unique_ptr<dds::Writer<T>> writer_;
  std::unique_ptr<dds::Reader<T>> reader_;
  std::atomic<std::uint64_t> forwarded_{0};
  std::atomic<std::uint64_t> failed_{0};
};

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

int run(int argc, char** argv) {
  cli::ArgParser args(
      "remote_relay",
      "Forward one bed's monitoring streams from the clinic (UDP) to a remote station\n"
      "(TCP), one way: the TCP side has writers only.");
  args.option("--bed", "ID", "bed (session) id", std::string("bed1"));
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles (default: deploy/dds/profiles.xml)");
  args.required("--clinic-profile", "NAME",
                "participant profile of the clinic side (no TCP transport)");
  args.required("--remote-profile", "NAME", "participant profile of the remote side (TCP only)");
  args.option("--topics", "LIST", "comma-separated topics to forward", std::string(kDefaultTopics));
  args.option("--log-level", "LEVEL", "trace|debug|info|warn|error", std::string("info"));
  node::add_security_options(args);
  if (!args.parse(argc, argv)) return 0;
  auto log = node::make_logger("remote_relay", args.get("--log-level"));
  std::vector<const topics::TopicSpec*> specs;
  for (const auto& name : split_list(args.get("--topics"))) {
    const auto* spec = topics::find_topic(name);
    if (spec == nullptr)
      throw cli::UsageError("--topics: '" + name + "' is not a topic of the system");
    specs.push_back(spec);
  }
  if (specs.empty()) throw cli::UsageError("--topics: no topic given");
  if (args.get("--clinic-profile") == args.get("--remote-profile")) {
    throw cli::UsageError(
        "--clinic-profile and --remote-profile must differ (the sides need different transports)");
  }
  node::install_signal_handlers();
  // The two participants must not see each other through the process: intraprocess delivery
  // ignores transports, would hand the relay's own TCP-side writers to its clinic-side readers (a
  // loop) and would make the TCP side's samples reachable without TCP.
  eprosima::fastrtps::LibrarySettingsAttributes library;
  library.intraprocess_delivery = eprosima::fastrtps::INTRAPROCESS_OFF;
  eprosima::fastrtps::xmlparser::XMLProfileManager::library_settings(library);
  dds::ParticipantOptions o;
  o.domain_id = args.get_int("--domain", 0, 232);
  o.bed_id = args.get("--bed");
  o.profiles_file = args.get("--dds-profiles");
  o.profile = args.get("--clinic-profile");
  o.name = "remote_relay@" + o.bed_id + "/clinic";
  cli::check_bed_id(o.bed_id);
  const char* env_identity = std::getenv("REHAB_IDENTITY");
  node::apply_security_options(args, o,
                               env_identity != nullptr && *env_identity != '\0'
                                   ? std::string(env_identity)
                                   : "remote_relay." + o.bed_id);
  if (!args.get_flag("--insecure") && std::getenv("REHAB_INSECURE") != nullptr &&
      std::string(std::getenv("REHAB_INSECURE")) == "1") {
    o.insecure = true;
    o.identity.clear();
  }
  dds::Participant clinic(o);
  o.profile = args.get("--remote-profile");
  o.name = "remote_relay@" + o.bed_id + "/remote";
  dds::Participant remote(o);
  std::vector<std::unique_ptr<ForwardBase>> forwards;
  for (const auto* spec : specs) {
    const bool known = visit_topic_type(spec->type_name, [&](auto tag) {
      using T = typename decltype(tag)::type;
      forwards.push_back(std::make_unique<Forward<T>>(clinic, remote, *spec));
    });
    if (!known) throw dds::DdsError(std::string("no type support for ") + spec->type_name);
  }
  log->info("forwarding {} topics of bed {} (domain {}) from profile {} to profile {}",
            forwards.size(), o.bed_id, o.domain_id, args.get("--clinic-profile"),
            args.get("--remote-profile"));
  auto next_report = SteadyClock::now() + std::chrono::seconds(10);
  while (!node::shutdown_requested()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (SteadyClock::now() < next_report) continue;
    next_report += std::chrono::seconds(10);
    std::string line;
    for (const auto& f : forwards) {
      line += (line.empty() ? "" : ", ") + f->topic() + " " + std::to_string(f->forwarded()) +
              " (" + std::to_string(f->writers()) + " writers -> " + std::to_string(f->readers()) +
              " readers)";
      if (f->failed() != 0) line += " " + std::to_string(f->failed()) + " failed";
    }
    log->info("forwarded: {}", line);
  }
  std::uint64_t total = 0;
  for (const auto& f : forwards) total += f->forwarded();
  forwards.clear();  // readers and writers before their participants
  log->info("stopped: {} samples forwarded", total);
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("remote_relay", [&] { return rehab::run(argc, argv); });
}
