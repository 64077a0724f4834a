// rehab replay: republishes a recorded session to DDS so the other services can run again on
// recorded data. Actuator command streams and the simulated device links are never replayed: a
// recording must not be able to drive a robot or a stimulator.
#include <cstring>
#include <map>
#include <set>
#include <thread>

#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/node.hpp"
#include "rehab/mcap/reader.hpp"

namespace rehab::system_cli {
namespace {

bool never_replayed(const std::string& topic) {
  return topic == topics::kRobotCommand.name || topic == topics::kStimCommand.name ||
         topic == topics::kEmergencyStop.name || topic == topics::kSessionControl.name ||
         topic == topics::kSimRobotDrive.name || topic == topics::kSimStimOutput.name ||
         // A calibration request would recalibrate a live feature service; a calibration record
         // sets the stimulator's per-patient ceiling.
         topic == topics::kRestSegmentRequest.name || topic == topics::kSessionCalibration.name;
}

class ReplayChannel {
 public:
  virtual ~ReplayChannel() = default;
  virtual bool publish(const std::uint8_t* data, std::size_t size) = 0;
  virtual std::uint64_t matched() const = 0;
};

template <class T>
class TypedReplayChannel : public ReplayChannel {
 public:
  TypedReplayChannel(dds::Participant& p, const topics::TopicSpec& spec)
      : writer_(p.make_writer<T>(spec)) {}
  bool publish(const std::uint8_t* data, std::size_t size) override {
    if (payload_.max_size < size) payload_.reserve(static_cast<std::uint32_t>(size));
    std::memcpy(payload_.data, data, size);
    payload_.length = static_cast<std::uint32_t>(size);
    payload_.pos = 0;
    if (!type_.deserialize(&payload_, &sample_)) return false;
    return writer_->write(sample_);  // source timestamps are kept; bed and sequence are ours
  }
  std::uint64_t matched() const override {
    return static_cast<std::uint64_t>(writer_->counters().matched.load());
  }

 private:
  std::unique_ptr<dds::Writer<T>> writer_;
  typename TypeSupportOf<T>::type type_;
  eprosima::fastrtps::rtps::SerializedPayload_t payload_{1024};
  T sample_;
};

}  // namespace

int cmd_replay(int argc, char** argv) {
  cli::ArgParser args(
      "rehab replay",
      "Republish a recorded session to DDS at its recorded pace (or faster), into the replay\n"
      "partition replay:<bed>, which no live bed's process joins (watch it with `rehab monitor\n"
      "--replay`, run a service on it with --replay). --live publishes into the bed itself, and\n"
      "only when no process of that bed is heard on the domain. Robot and stimulation commands,\n"
      "emergency stops, therapist commands, calibration and the simulated device links are never\n"
      "replayed. Runs as DDS Security identity `replay` (which may write only replay:*).");
  args.positional("FILE", "recording (.mcap)");
  args.option("--rate", "R", "speed factor, 0.1..100", std::string("1"));
  args.option("--topics", "LIST",
              "comma-separated topics to replay (default: every replayable one)");
  args.option("--bed", "ID", "bed to publish as (default: the recording's bed)");
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles");
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
  args.option("--wait-ms", "MS", "wait this long for subscribers before starting",
              std::string("1000"));
  args.flag(
      "--live",
      "publish into the live bed's partition (refused while any process of the bed is heard)");
  node::add_security_options(args);
  if (!args.parse(argc, argv)) return 0;
  const double rate = args.get_double("--rate", 0.1, 100);
  mcap::Reader reader;
  reader.open(args.get("FILE"));
  std::string bed = args.get("--bed");
  for (const auto& m : reader.metadata()) {
    if (bed.empty() && m.name == "session" && m.entries.count("bed")) bed = m.entries.at("bed");
  }
  if (bed.empty()) bed = "replay";
  cli::check_bed_id(bed, args.has("--bed") ? "--bed" : "the recording's bed");
  std::set<std::string> wanted;
  if (args.has("--topics")) {
    std::string list = args.get("--topics");
    for (std::size_t pos = 0; pos <= list.size();) {
      const auto comma = list.find(',', pos);
      const auto t = list.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
      if (!t.empty()) {
        if (topics::find_topic(t) == nullptr)
          throw cli::UsageError("--topics: unknown topic '" + t + "'");
        if (never_replayed(t))
          throw cli::UsageError("--topics: '" + t +
                                "' is an actuator or control stream and is never replayed");
        wanted.insert(t);
      }
      if (comma == std::string::npos) break;
      pos = comma + 1;
    }
  }
  dds::ParticipantOptions po;
  po.domain_id = args.get_int("--domain", 0, 232);
  po.bed_id = bed;
  po.profiles_file = args.get("--dds-profiles");
  po.profile = args.get("--dds-profile");
  po.name = "rehab-replay@" + bed;
  const bool live = args.get_flag("--live");
  po.partition_kind = live ? "bed" : "replay";
  node::apply_security_options(args, po, "replay");
  if (live && !po.insecure) {
    // Its identity may publish into replay:* only (docs/security.md): refused before Fast DDS
    // would.
    throw cli::UsageError(
        "--live: under DDS Security a replay publishes into replay:" + bed +
        " only (identity `replay`); replay into a bed's own partition is a development setup "
        "(--insecure, on a host where that bed does not run)");
  }
  if (live) {
    // A live bed would take the replay for its own (heartbeats fault its session, EMG frames
    // reach its feature service): only into a bed nobody runs.
    auto probe_options = po;
    probe_options.name = "rehab-replay-probe@" + bed;
    dds::Participant probe(probe_options);
    std::mutex m;
    std::set<std::string> heard;
    auto hb = probe.make_reader<msg::Heartbeat>(topics::kHeartbeat,
                                                {[&](const msg::Heartbeat& h, const auto&) {
                                                  std::lock_guard<std::mutex> lock(m);
                                                  heard.insert(h.service());
                                                }});
    std::this_thread::sleep_for(std::chrono::seconds(2));
    std::lock_guard<std::mutex> lock(m);
    if (!heard.empty()) {
      std::string names;
      for (const auto& n : heard) names += (names.empty() ? "" : ", ") + n;
      throw cli::UsageError("--live: bed " + bed + " on domain " + std::to_string(po.domain_id) +
                            " is live (heartbeats of " + names +
                            "); replay into its replay partition instead (no --live)");
    }
  }
  dds::Participant participant(po);
  std::map<std::uint16_t, std::unique_ptr<ReplayChannel>> channels;
  std::vector<std::uint16_t> ids;
  for (const auto& [id, ch] : reader.channels()) {
    const auto* spec = topics::find_topic(ch.topic);
    if (spec == nullptr || never_replayed(ch.topic) ||
        (!wanted.empty() && wanted.count(ch.topic) == 0))
      continue;
    visit_topic_type(spec->type_name, [&](auto tag) {
      using T = typename decltype(tag)::type;
      channels[id] = std::make_unique<TypedReplayChannel<T>>(participant, *spec);
    });
    ids.push_back(id);
  }
  if (channels.empty()) throw cli::UsageError("nothing to replay in " + args.get("FILE"));
  std::this_thread::sleep_for(std::chrono::milliseconds(args.get_int("--wait-ms", 0, 60000)));
  node::install_signal_handlers();
  std::fprintf(
      stderr, "replaying %zu topics of %s into partition %s:%s on domain %d at %.2fx%s\n",
      channels.size(), args.get("FILE").c_str(), po.partition_kind.c_str(), bed.c_str(),
      po.domain_id, rate,
      live ? " (the live bed's partition: no process of it was heard)" : " (no live bed reads it)");
  // Paced by the recorded log times, step by step: a step backwards or longer than kMaxStep (a
  // flipped bit in a log time, near 2^64) is not waited for but reported, and the pace goes on
  // from there. The recorder's heartbeats alone make every real step far shorter.
  constexpr std::uint64_t kMaxStepNs = 60'000'000'000;
  std::uint64_t prev_log = 0, published = 0, failed = 0, jumps = 0;
  bool first = true;
  double elapsed_ns = 0;  // recorded time replayed so far, the jumps left out
  const auto start = SteadyClock::now();
  reader.read_messages(
      [&](const mcap::MessageView& m) {
        if (node::shutdown_requested()) return false;
        if (!first) {
          if (m.log_time_ns < prev_log || m.log_time_ns - prev_log > kMaxStepNs) {
            if (jumps++ < 5) {
              std::fprintf(stderr,
                           "rehab replay: message %llu of %s: log time %llu ns is %s the previous "
                           "one (%llu ns); "
                           "published without waiting\n",
                           static_cast<unsigned long long>(m.sequence), m.channel->topic.c_str(),
                           static_cast<unsigned long long>(m.log_time_ns),
                           m.log_time_ns < prev_log ? "before" : "more than 60 s after",
                           static_cast<unsigned long long>(prev_log));
            }
          } else {
            elapsed_ns += static_cast<double>(m.log_time_ns - prev_log);
          }
        }
        first = false;
        prev_log = m.log_time_ns;
        const auto due =
            start + std::chrono::nanoseconds(static_cast<std::int64_t>(elapsed_ns / rate));
        // In slices, so that Ctrl-C is heard within one.
        while (SteadyClock::now() < due && !node::shutdown_requested()) {
          std::this_thread::sleep_until(
              std::min(due, SteadyClock::now() + std::chrono::milliseconds(200)));
        }
        auto it = channels.find(m.channel->id);
        if (it != channels.end()) {
          if (it->second->publish(m.data, m.size))
            ++published;
          else
            ++failed;
        }
        return true;
      },
      ids);
  std::printf(
      "replayed %llu messages (%llu could not be decoded, %llu log-time jumps not waited for)\n",
      static_cast<unsigned long long>(published), static_cast<unsigned long long>(failed),
      static_cast<unsigned long long>(jumps));
  return failed == 0 && jumps == 0 ? 0 : 1;
}

}  // namespace rehab::system_cli
