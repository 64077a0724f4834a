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
  std::uint64_t matched() const override { return static_cast<std::uint64_t>(writer_->counters().matched.load()); }

 private:
  std::unique_ptr<dds::Writer<T>> writer_;
  typename TypeSupportOf<T>::type type_;
  eprosima::fastrtps::rtps::SerializedPayload_t payload_{1024};
  T sample_;
};

}  // namespace

int cmd_replay(int argc, char** argv) {
  cli::ArgParser args("rehab replay",
                      "Republish a recorded session to DDS at its recorded pace (or faster).\n"
                      "Robot and stimulation commands, emergency stops, therapist commands and the\n"
                      "simulated device links are never replayed.");
  args.positional("FILE", "recording (.mcap)");
  args.option("--rate", "R", "speed factor, 0.1..100", std::string("1"));
  args.option("--topics", "LIST", "comma-separated topics to replay (default: every replayable one)");
  args.option("--bed", "ID", "bed to publish as (default: the recording's bed)");
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles");
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
  args.option("--wait-ms", "MS", "wait this long for subscribers before starting", std::string("1000"));
  if (!args.parse(argc, argv)) return 0;
  const double rate = args.get_double("--rate", 0.1, 100);
  mcap::Reader reader;
  reader.open(args.get("FILE"));
  std::string bed = args.get("--bed");
  for (const auto& m : reader.metadata()) {
    if (bed.empty() && m.name == "session" && m.entries.count("bed")) bed = m.entries.at("bed");
  }
  if (bed.empty()) bed = "replay";
  std::set<std::string> wanted;
  if (args.has("--topics")) {
    std::string list = args.get("--topics");
    for (std::size_t pos = 0; pos <= list.size();) {
      const auto comma = list.find(',', pos);
      const auto t = list.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
      if (!t.empty()) {
        if (topics::find_topic(t) == nullptr) throw cli::UsageError("--topics: unknown topic '" + t + "'");
        if (never_replayed(t)) throw cli::UsageError("--topics: '" + t + "' is an actuator or control stream and is never replayed");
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
  dds::Participant participant(po);
  std::map<std::uint16_t, std::unique_ptr<ReplayChannel>> channels;
  std::vector<std::uint16_t> ids;
  for (const auto& [id, ch] : reader.channels()) {
    const auto* spec = topics::find_topic(ch.topic);
    if (spec == nullptr || never_replayed(ch.topic) || (!wanted.empty() && wanted.count(ch.topic) == 0)) continue;
    visit_topic_type(spec->type_name, [&](auto tag) {
      using T = typename decltype(tag)::type;
      channels[id] = std::make_unique<TypedReplayChannel<T>>(participant, *spec);
    });
    ids.push_back(id);
  }
  if (channels.empty()) throw cli::UsageError("nothing to replay in " + args.get("FILE"));
  std::this_thread::sleep_for(std::chrono::milliseconds(args.get_int("--wait-ms", 0, 60000)));
  node::install_signal_handlers();
  std::fprintf(stderr, "replaying %zu topics of %s as bed %s on domain %d at %.2fx\n", channels.size(),
               args.get("FILE").c_str(), bed.c_str(), po.domain_id, rate);
  std::uint64_t first_log = 0, published = 0, failed = 0;
  const auto start = SteadyClock::now();
  reader.read_messages(
      [&](const mcap::MessageView& m) {
        if (node::shutdown_requested()) return false;
        if (first_log == 0) first_log = m.log_time_ns;
        const auto due = start + std::chrono::nanoseconds(static_cast<std::int64_t>(
                                     static_cast<double>(m.log_time_ns - first_log) / rate));
        std::this_thread::sleep_until(due);
        auto it = channels.find(m.channel->id);
        if (it != channels.end()) {
          if (it->second->publish(m.data, m.size)) ++published;
          else ++failed;
        }
        return true;
      },
      ids);
  std::printf("replayed %llu messages (%llu could not be decoded)\n", static_cast<unsigned long long>(published),
              static_cast<unsigned long long>(failed));
  return failed == 0 ? 0 : 1;
}

}  // namespace rehab::system_cli
