// session_recorder: records every topic of a bed into a crash-safe MCAP file (chunked, zstd,
// CRCs) with each channel's OMG IDL schema, so Foxglove and other MCAP readers decode it. A
// writer thread with a bounded queue keeps DDS callbacks from ever waiting on the disk; every
// lost message is counted and reported in the heartbeat.
#include <algorithm>
#include <ctime>
#include <filesystem>
#include <mutex>

#include "rehab/common/access.hpp"
#include "rehab/common/config.hpp"
#include "rehab/common/node.hpp"
#include "rehab/fuzzy/pain_model.hpp"
#include "rehab/idl/schemas.hpp"
#include "rehab/mcap/recording_queue.hpp"

namespace rehab {
namespace {
namespace fs = std::filesystem;

struct RecorderConfig {
  std::string output_dir;
  std::vector<std::string> topics;  // empty = every topic of the system
  std::string compression;
  double flush_interval_ms = 0;
  double queue_mb = 0;
  std::string patient_id;                   // pseudonymous
  std::vector<std::string> metadata_files;  // recorded with their content and hash
};

RecorderConfig load_config(const std::string& file) {
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  RecorderConfig c;
  const auto resolve = [&](const std::string& p) { return config::resolve_relative(file, p); };
  c.output_dir = resolve(root.string("output_dir"));
  if (const auto problem = config::writable_folder_problem(c.output_dir); !problem.empty()) {
    root.fail("output_dir", problem);
  }
  const auto topics = root.strings("topics", 0, 64);
  for (const auto& t : topics) {
    if (topics::find_topic(t) == nullptr) root.fail("topics", "unknown topic '" + t + "'");
  }
  c.topics = topics;
  c.compression = root.choice("compression", {"zstd", "lz4", "none"});
  c.flush_interval_ms = root.number("flush_interval_ms", 10, 1000);
  c.queue_mb = root.number("queue_mb", 1, 4096);
  c.patient_id = root.string("patient_id");
  for (const auto& m : root.strings("metadata_files", 0, 32)) {
    const auto p = resolve(m);
    if (!fs::exists(p)) root.fail("metadata_files", "file not found: " + p);
    c.metadata_files.push_back(p);
  }
  root.finish();
  return c;
}

// One recorded topic: a typed reader that re-serialises each sample to its CDR bytes.
class TopicRecorderBase {
 public:
  virtual ~TopicRecorderBase() = default;
  virtual std::uint64_t received() const = 0;
};

template <class T>
class TopicRecorder : public TopicRecorderBase {
 public:
  TopicRecorder(dds::Participant& p, const topics::TopicSpec& spec, mcap::RecordingQueue& queue,
                std::uint16_t schema, std::string bed, bool all_beds)
      : participant_(p), spec_(spec), queue_(queue), schema_(schema), bed_(std::move(bed)) {
    // Archive QoS: a recorder that falls behind must not drop what it has not taken yet.
    reader_ = p.make_reader<T>(spec, {[this](const T& s, const auto& info) { record(s, info); }},
                               all_beds, true);
  }
  std::uint64_t received() const override { return reader_->counters().samples.load(); }

 private:
  // publish_time is the DDS source timestamp (taken inside the writer's write()), so hop latencies
  // can be computed from any recording; the sample's own source_timestamp_ns is in its payload.
  // The audit trail attributes every sample: one channel per writer, its metadata naming the
  // writer's GUID, the identity its participant announced (Fast DDS 2.9.1 authenticates the
  // certificate and enforces its permissions, but does not check the announced name) and the roles
  // the access table permits to write the topic at all.
  std::uint16_t channel_of(const dds::fdds::SampleInfo& info) {
    const auto writer = dds::guid_of(info.publication_handle);
    const auto it = channels_.find(writer);
    if (it != channels_.end()) return it->second;
    std::string permitted;
    for (const auto& r : access::writers_of(spec_.name))
      permitted += (permitted.empty() ? "" : ",") + r;
    const auto identity = participant_.announced_identity(writer.guidPrefix);
    const auto ch =
        queue_.add_channel(spec_.name, "cdr", schema_,
                           {{"bed", bed_},
                            {"writer", dds::to_string(writer)},
                            {"writer_identity", identity},
                            {"writer_identity_source",
                             participant_.secure() ? "announced in its DDS Security identity token"
                                                   : "DDS Security off"},
                            {"permitted_writers", permitted}});
    channels_.emplace(writer, ch);
    return ch;
  }

  void record(const T& sample, const dds::fdds::SampleInfo& info) {
    // The reader's callback runs on one DDS thread per reader; the payload buffer is ours alone.
    const auto size = type_.getSerializedSizeProvider(const_cast<T*>(&sample))();
    if (payload_.max_size < size) payload_.reserve(size);
    payload_.length = 0;
    payload_.pos = 0;
    if (!type_.serialize(const_cast<T*>(&sample), &payload_)) return;
    queue_.try_push(channel_of(info), static_cast<std::uint32_t>(sample.sequence_number()),
                    static_cast<std::uint64_t>(now_ns()),
                    static_cast<std::uint64_t>(info.source_timestamp.to_ns()), payload_.data,
                    payload_.length);
  }

  dds::Participant& participant_;
  const topics::TopicSpec& spec_;
  mcap::RecordingQueue& queue_;
  std::uint16_t schema_;
  std::string bed_;
  std::map<eprosima::fastrtps::rtps::GUID_t, std::uint16_t> channels_;
  typename TypeSupportOf<T>::type type_;
  eprosima::fastrtps::rtps::SerializedPayload_t payload_{1024};
  std::unique_ptr<dds::Reader<T>> reader_;
};

std::string timestamp_for_file() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

int run(int argc, char** argv) {
  cli::ArgParser args(
      "session_recorder",
      "Records every topic of a bed into a crash-safe MCAP file (omgidl schemas, CDR).");
  node::add_service_options(args, true);
  args.option("--out", "FILE", "recording file (default: <output_dir>/<bed>_<UTC time>.mcap)");
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto cfg = load_config(file);
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("session_recorder", args.get("--log-level"));
  node::install_signal_handlers();

  const auto bed = args.get("--bed");
  cli::check_bed_id(bed);  // it names the file: never a path of its own
  std::string path = args.get("--out");
  if (path.empty()) {
    fs::create_directories(cfg.output_dir);
    // A name of its own: a restart within the same second gets "-2", "-3", …; the writer's
    // O_EXCL closes the race with another recorder picking the same name at the same moment.
    const auto stem = (fs::path(cfg.output_dir) / (bed + "_" + timestamp_for_file())).string();
    path = stem + ".mcap";
    for (int n = 2; fs::exists(path) && n < 1000; ++n)
      path = stem + "-" + std::to_string(n) + ".mcap";
  }
  mcap::WriterOptions wopt;
  wopt.exclusive = true;
  wopt.compression = cfg.compression == "zstd"  ? mcap::Compression::kZstd
                     : cfg.compression == "lz4" ? mcap::Compression::kLz4
                                                : mcap::Compression::kNone;
  wopt.flush_interval = std::chrono::milliseconds(static_cast<int>(cfg.flush_interval_ms));
  mcap::RecordingQueueOptions qopt;
  qopt.capacity_bytes = static_cast<std::size_t>(cfg.queue_mb * 1024 * 1024);
  std::mutex event_mutex;
  std::string loss_detail;
  bool cannot_write = false;  // the file refused data (a full disk, an I/O error): a fault, kept
  mcap::RecordingQueue queue(path, wopt, qopt, [&](const mcap::RecordingEvent& e) {
    std::lock_guard<std::mutex> lock(event_mutex);
    loss_detail =
        std::to_string(e.total_lost) + " messages lost (last: " + std::to_string(e.count) + " " +
        mcap::drop_reason_name(e.reason) + (e.detail.empty() ? "" : ", " + e.detail) + ")";
    if (e.reason == mcap::DropReason::kDiskFull || e.reason == mcap::DropReason::kWriteError)
      cannot_write = true;
  });

  std::map<std::string, std::string> meta{
      {"software", "hybrid-rehab 0.1.0"},
      {"bed", bed},
      {"domain", args.get("--domain")},
      {"patient_id", cfg.patient_id},
      {"started_utc", timestamp_for_file()},
      {"publish_time", "DDS source timestamp (the writer's write call)"}};
  queue.write_metadata("session", meta);
  for (const auto& m : cfg.metadata_files) {
    const auto text = config::read_text_file(m);
    queue.write_metadata(
        "file:" + fs::path(m).filename().string(),
        {{"path", m}, {"fnv1a64", fuzzy::to_hex(fuzzy::fnv1a64(text))}, {"content", text}});
  }

  // --rt-priority applies to the DDS threads only (created from here on), not to the queue's file
  // writer above: reception must never starve behind other processes, or a writer's history moves
  // on before the recorder has taken its samples; the 64 MB queue absorbs a slow disk. Memory is
  // not locked: the queue and the compression buffers would be faulted in page by page.
  node::apply_rt_priority(args, *log, false);
  dds::Participant participant(node::participant_options(args, "session_recorder"));
  node::HealthReporter health(participant, "session_recorder");
  std::vector<std::unique_ptr<TopicRecorderBase>> recorders;
  std::map<std::string, std::uint16_t> schema_ids;
  for (const auto* spec : topics::all_topics()) {
    if (!cfg.topics.empty() &&
        std::find(cfg.topics.begin(), cfg.topics.end(), spec->name) == cfg.topics.end()) {
      continue;
    }
    auto it = schema_ids.find(spec->type_name);
    if (it == schema_ids.end()) {
      const auto text = idl::schema_text(spec->idl_file);
      it = schema_ids.emplace(spec->type_name, queue.add_schema(spec->type_name, "omgidl", text))
               .first;
    }
    visit_topic_type(spec->type_name, [&](auto tag) {
      using T = typename decltype(tag)::type;
      recorders.push_back(
          std::make_unique<TopicRecorder<T>>(participant, *spec, queue, it->second, bed, false));
    });
  }
  // Every topic recorded, with its type: a topic without any message is "recorded, empty", not
  // "not in the recording" (a channel exists per writer, once it has written).
  std::map<std::string, std::string> recorded;
  for (const auto* spec : topics::all_topics()) {
    if (cfg.topics.empty() ||
        std::find(cfg.topics.begin(), cfg.topics.end(), spec->name) != cfg.topics.end()) {
      recorded[spec->name] = spec->type_name;
    }
  }
  queue.write_metadata("recorded_topics", recorded);
  log->info("recording {} topics of bed {} to {}", recorders.size(), bed, path);
  health.set_recording(path);
  health.set_state(msg::HEALTH_OK, "recording to " + path);
  while (!node::shutdown_requested()) {
    std::this_thread::sleep_for(topics::kHeartbeatPeriod);
    const auto st = queue.stats();
    {
      std::lock_guard<std::mutex> lock(event_mutex);
      // A recording that cannot be written is a fault (the coordinator pauses the session for the
      // therapist to see); one that dropped messages under load is degraded.
      if (cannot_write) {
        health.set_state(msg::HEALTH_FAULT,
                         "cannot write the recording " + path + ": " + loss_detail);
      } else if (!loss_detail.empty()) {
        health.set_state(msg::HEALTH_DEGRADED, loss_detail);
      }
    }
    health.publish(st.messages_durable, 0, 0, st.total_lost());
  }
  // Delete the readers first so nothing is pushed while the queue drains.
  recorders.clear();
  {
    // What was lost, in the file itself (when it can still be written): a reader that finds this
    // record knows the recording is not whole even though its summary and CRCs are fine.
    const auto lost = queue.stats();
    if (lost.total_lost() > 0) {
      queue.write_metadata("recording_losses",
                           {{"messages_lost", std::to_string(lost.total_lost())},
                            {"queue_full", std::to_string(lost.dropped_queue_full)},
                            {"too_large", std::to_string(lost.dropped_too_large)},
                            {"disk_full", std::to_string(lost.lost_disk_full)},
                            {"write_error", std::to_string(lost.lost_write_error)}});
    }
  }
  const auto status = queue.stop();
  const auto st = queue.stats();
  log->info("stopped: {} messages recorded ({} bytes), {} lost; file {}{}", st.messages_durable,
            st.bytes_written, st.total_lost(), path,
            status == mcap::WriteStatus::kOk ? "" : " (write error)");
  std::printf("recording: %s\n", path.c_str());
  return status == mcap::WriteStatus::kOk ? 0 : 1;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("session_recorder", [&] { return rehab::run(argc, argv); });
}
