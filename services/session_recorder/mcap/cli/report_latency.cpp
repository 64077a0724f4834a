// The latency section of `rehab report`: per-hop figures from any recording, computed from
// causally linked messages (see docs/latency.md):
//   gateway->feature    EmgFeatures.emg_frame_timestamp_ns = EmgFrame.source_timestamp_ns
//   feature->fuzzy      PainEstimate.source_timestamp_ns = EmgFeatures.source_timestamp_ns
//   fuzzy->coordinator  StimulationCommand.cause_timestamp_ns = PainEstimate.source_timestamp_ns
//   coordinator->stim   first StimulatorStatus.last_command_sequence =
//   StimulationCommand.sequence_number coordinator->robot  first RobotStatus.last_command_sequence
//   = RobotCommand.sequence_number EMG->stim command   newest sample of the window's frame
//   (latency::newest_sample_ns) -> the command estop->stim zero    EmergencyStop (engaged) -> first
//   later StimulatorStatus at 0 with the E-stop reason
// Every hop is measured from publish time to publish time: the recorder stores the DDS source
// timestamp (taken inside the writer's write()) as each message's MCAP publish_time, as
// `rehab bench latency` measures. EMG sample -> stimulation command starts at the acquisition time
// of the newest sample of the frame that completed the feature window.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <unordered_map>

#include "cli.hpp"
#include "rehab/common/latency.hpp"

namespace rehab::recording {

using nlohmann::json;

namespace {

struct Row {
  std::int64_t source_ts = 0, pub = 0, link = 0;  // link: the field that ties it to another message
  std::uint64_t seq = 0;
  bool estop_zero = false, engaged = false;
};

std::int64_t int_field(const json& v, const char* name) {
  const auto it = v.find(name);
  if (it == v.end() || !it->is_number()) return 0;
  return it->is_number_unsigned() ? static_cast<std::int64_t>(it->get<std::uint64_t>())
                                  : it->get<std::int64_t>();
}

std::vector<latency::Stamped> stamped(const std::vector<Row>& rows) {
  std::vector<latency::Stamped> out;
  out.reserve(rows.size());
  for (const auto& r : rows) out.push_back({r.seq, r.pub});
  return out;
}

}  // namespace

json latency_from_recording(mcap::Reader& reader, std::vector<std::string>& notes) {
  enum Role {
    kFrames,
    kFeatures,
    kPain,
    kStimCmd,
    kStimStatus,
    kRobotCmd,
    kRobotStatus,
    kEstop,
    kRoles
  };
  const char* topics[kRoles] = {"rehab/emg/frames",   "rehab/emg/features", "rehab/pain/estimate",
                                "rehab/stim/command", "rehab/stim/status",  "rehab/robot/command",
                                "rehab/robot/status", "rehab/safety/estop"};
  std::map<std::uint16_t, Role> role_of;
  std::map<Role, std::unique_ptr<mcap::CdrDecoder>> decoders;
  for (int r = 0; r < kRoles; ++r) {
    for (const auto& [id, ch] : reader.channels()) {
      if (!topic_matches(ch.topic, topics[r])) continue;
      const mcap::SchemaInfo* s = reader.schema_of(ch);
      if (s == nullptr) break;
      // One channel per writer of the topic (the recorder's): all decoded with the first's schema.
      try {
        if (decoders.count(static_cast<Role>(r)) == 0) {
          decoders[static_cast<Role>(r)] =
              std::make_unique<mcap::CdrDecoder>(mcap::CdrDecoder::from_schema(*s));
        }
        role_of[id] = static_cast<Role>(r);
      } catch (const std::exception& e) {
        notes.push_back(std::string("latency: ") + topics[r] + " cannot be decoded: " + e.what());
        break;
      }
    }
  }
  std::vector<Row> rows[kRoles];
  std::vector<std::uint16_t> ids;
  for (const auto& [id, r] : role_of) ids.push_back(id);
  json value;
  bool has_cause = false;
  if (!ids.empty())
    reader.read_messages(
        [&](const mcap::MessageView& m) {
          const auto it = role_of.find(m.channel->id);
          if (it == role_of.end()) return true;
          std::string err;
          if (!decoders[it->second]->decode(m.data, m.size, value, err)) return true;
          Row row;
          row.source_ts = int_field(value, "source_timestamp_ns");
          row.pub = static_cast<std::int64_t>(m.publish_time_ns);
          switch (it->second) {
            case kFrames:
              row.link = latency::newest_sample_ns(
                  row.source_ts,
                  static_cast<std::uint32_t>(int_field(value, "samples_per_channel")),
                  value.value("sample_rate_hz", 0.0));
              break;
            case kFeatures:
              row.link = int_field(value, "emg_frame_timestamp_ns");
              break;
            case kStimCmd:
              row.seq = static_cast<std::uint64_t>(int_field(value, "sequence_number"));
              has_cause = has_cause || value.contains("cause_timestamp_ns");
              row.link = int_field(value, "cause_timestamp_ns");
              break;
            case kRobotCmd:
              row.seq = static_cast<std::uint64_t>(int_field(value, "sequence_number"));
              break;
            case kRobotStatus:
              row.seq = static_cast<std::uint64_t>(int_field(value, "last_command_sequence"));
              break;
            case kStimStatus: {
              row.seq = static_cast<std::uint64_t>(int_field(value, "last_command_sequence"));
              const auto reason = value.value("safe_reason", std::string());
              bool zero = reason.rfind("emergency stop:", 0) == 0;
              for (const auto& o : value.value("outputs", json::array()))
                zero = zero && o.value("amplitude", 1.0) == 0.0;
              row.estop_zero = zero;
              break;
            }
            case kEstop:
              row.engaged = value.value("engaged", false);
              break;
            default:
              break;
          }
          rows[it->second].push_back(row);
          return true;
        },
        ids);

  std::unordered_map<std::int64_t, const Row*> frame_by_ts, feat_by_ts, pain_by_ts;
  for (const auto& r : rows[kFrames]) frame_by_ts.emplace(r.source_ts, &r);
  for (const auto& r : rows[kFeatures]) feat_by_ts.emplace(r.source_ts, &r);
  for (const auto& r : rows[kPain]) pain_by_ts.emplace(r.source_ts, &r);
  std::vector<std::int64_t> g2f, f2z, z2c, e2e, estop;
  for (const auto& f : rows[kFeatures]) {
    const auto it = frame_by_ts.find(f.link);
    if (it != frame_by_ts.end()) g2f.push_back(f.pub - it->second->pub);
  }
  for (const auto& p : rows[kPain]) {
    const auto it = feat_by_ts.find(p.source_ts);
    if (it != feat_by_ts.end()) f2z.push_back(p.pub - it->second->pub);
  }
  for (const auto& c : rows[kStimCmd]) {
    if (c.link == 0) continue;
    const auto p = pain_by_ts.find(c.link);
    if (p == pain_by_ts.end()) continue;
    z2c.push_back(c.pub - p->second->pub);
    const auto f = feat_by_ts.find(c.link);
    if (f == feat_by_ts.end() || f->second->link == 0) continue;
    const auto fr = frame_by_ts.find(f->second->link);
    if (fr != frame_by_ts.end()) e2e.push_back(c.pub - fr->second->link);
  }
  // Statuses are in receive order; each E-stop takes the first zero status stamped after it.
  for (const auto& e : rows[kEstop]) {
    if (!e.engaged) continue;
    std::int64_t best = 0;
    for (const auto& s : rows[kStimStatus]) {
      if (s.estop_zero && s.pub >= e.pub && (best == 0 || s.pub < best)) best = s.pub;
    }
    if (best != 0) estop.push_back(best - e.pub);
  }
  bool write_times = false;
  for (const auto& m : reader.metadata()) {
    if (m.name == "session" && m.entries.count("publish_time") != 0) write_times = true;
  }
  if (!write_times)
    notes.push_back(
        "latency: the recording does not say its publish times are DDS write timestamps (older "
        "recorder): hops are computed from them anyway and may be meaningless");
  if (!has_cause && !rows[kStimCmd].empty())
    notes.push_back(
        "latency: stimulation commands carry no cause_timestamp_ns (older recording): "
        "no fuzzy->coordinator or EMG->stim figures");
  json hops = json::array();
  const auto add = [&](const char* hop, std::vector<std::int64_t> v) {
    hops.push_back(
        {{"hop", hop}, {"latency", latency::to_json(latency::percentiles(std::move(v)))}});
  };
  add("gateway->feature", std::move(g2f));
  add("feature->fuzzy", std::move(f2z));
  add("fuzzy->coordinator", std::move(z2c));
  add("coordinator->stim",
      latency::command_to_status(stamped(rows[kStimCmd]), stamped(rows[kStimStatus])));
  add("coordinator->robot",
      latency::command_to_status(stamped(rows[kRobotCmd]), stamped(rows[kRobotStatus])));
  add("EMG sample->stim command", std::move(e2e));
  add("estop->stim zero", std::move(estop));
  return hops;
}

void write_latency_section(const json& hops, std::ostream& md) {
  md << "## Latency\n\nPer hop, from causally linked messages (docs/latency.md says what links "
        "them), publish time to publish time, in µs.\n\n| hop | n | p50 | p99 | p99.9 | max "
        "|\n|---|---|---|---|---|---|\n";
  char buf[256];
  for (const auto& h : hops) {
    const auto& l = h["latency"];
    if (l["count"].get<std::size_t>() == 0) {
      md << "| " << h["hop"].get<std::string>() << " | 0 | no linked messages | | | |\n";
      continue;
    }
    std::snprintf(buf, sizeof buf, "| %s | %zu | %.1f | %.1f | %.1f | %.1f |\n",
                  h["hop"].get<std::string>().c_str(), l["count"].get<std::size_t>(),
                  l["p50_us"].get<double>(), l["p99_us"].get<double>(), l["p99_9_us"].get<double>(),
                  l["max_us"].get<double>());
    md << buf;
  }
  md << "\n";
}

}  // namespace rehab::recording
