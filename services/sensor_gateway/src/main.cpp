// sensor_gateway: acquires EMG from a source and publishes checked, timestamped, sequenced frames.
#include <functional>
#include <mutex>
#include <thread>

#include "rehab/common/node.hpp"
#include "rehab/gateway/cyton.hpp"
#include "rehab/gateway/file_source.hpp"
#include "rehab/gateway/gateway.hpp"
#include "rehab/gateway/health.hpp"

namespace rehab {
namespace {

// The simulated amplifier: blocks arrive on the plant simulator's device topic and are handed to
// the gateway in the DDS callback itself (event-driven: no queue, no thread hand-over on the EMG
// path). A block the gateway could not keep up with is dropped by DDS's keep-last history and shows
// up as an index gap in the gateway's counters, never silently.
class SimulatedEmgSource : public gateway::EmgSource {
 public:
  SimulatedEmgSource(dds::Participant& p, std::function<void(const gateway::SourceBlock&)> on_block)
      : on_block_(std::move(on_block)) {
    reader_ = p.make_reader<sim::SimEmgChunk>(topics::kSimEmg,
                                              {[this](const sim::SimEmgChunk& c, const auto&) {
                                                block_.timestamp_ns = c.source_timestamp_ns();
                                                block_.first_index = c.first_sample_index();
                                                block_.sample_rate_hz = c.sample_rate_hz();
                                                block_.channels = c.channel_count();
                                                block_.samples = c.samples_uv();
                                                block_.adc_limit = c.adc_limit_uv();
                                                on_block_(block_);
                                              }});
  }
  // Blocks are delivered to the handler; the caller's loop only paces itself here.
  bool next(gateway::SourceBlock&, std::chrono::milliseconds timeout) override {
    std::this_thread::sleep_for(timeout);
    return false;
  }

 private:
  std::function<void(const gateway::SourceBlock&)> on_block_;
  gateway::SourceBlock block_;  // reused: one reader callback at a time
  std::unique_ptr<dds::Reader<sim::SimEmgChunk>> reader_;
};

// The real time base of a recorded-file replay.
class SystemSourceClock : public gateway::SourceClock {
 public:
  std::int64_t steady_ns() override {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               SteadyClock::now().time_since_epoch())
        .count();
  }
  std::int64_t wall_ns() override { return now_ns(); }
  void sleep_until(std::int64_t steady_t_ns) override {
    std::this_thread::sleep_until(SteadyClock::time_point(std::chrono::nanoseconds(steady_t_ns)));
  }
};

// A problem stays in the heartbeat for 1 s (10 heartbeats) after it was last seen.
constexpr int kHealthHoldReports = 10;

int run(int argc, char** argv) {
  cli::ArgParser args("sensor_gateway",
                      "EMG acquisition: checks samples and publishes EMG frames.");
  node::add_service_options(args, true);
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto json = config::load_json_file(file);
  auto cfg = gateway::load_gateway_config(config::JsonObject(json, file));
  SystemSourceClock clock;
  std::unique_ptr<gateway::EmgSource> source;
  // Opened before --check-config returns: a missing or unreadable recording is a config error.
  if (cfg.source == "file")
    source = std::make_unique<gateway::FileEmgSource>(cfg.file, clock, cfg.channels);
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("sensor_gateway", args.get("--log-level"));
  node::apply_rt_priority(args, *log);  // the EMG chain is on the latency budget
  node::install_signal_handlers();

  dds::Participant participant(node::participant_options(args, "sensor_gateway"));
  node::HealthReporter health(participant, "sensor_gateway");
  auto writer = participant.make_writer<msg::EmgFrame>(topics::kEmgFrames);
  gateway::Gateway gw(cfg);
  gateway::HealthMonitor monitor(kHealthHoldReports);
  std::string last_rejection;
  std::uint64_t rejected_logged = 0;
  msg::EmgFrame frame;
  frame.sample_rate_hz(cfg.sample_rate_hz);
  frame.channel_count(static_cast<std::uint16_t>(cfg.channels));
  std::mutex gw_mutex;  // the simulated source's DDS callback and this thread
  // With gw_mutex held: checks one block and publishes its frames.
  const auto process = [&](const gateway::SourceBlock& b) {
    const auto why = gw.push(b, [&](const gateway::Frame& f) {
      frame.source_timestamp_ns(f.timestamp_ns);
      frame.first_sample_index(f.first_index);
      frame.samples_per_channel(
          static_cast<std::uint32_t>(f.samples.size() / static_cast<std::size_t>(cfg.channels)));
      frame.samples_uv(f.samples);
      frame.clipped_samples(f.clipped);
      writer->write(frame);
    });
    if (!why.empty()) {
      last_rejection = why;
      if (rejected_logged++ < 10) log->warn("block dropped: {}", why);
    }
  };
  // The source goes first when run() ends: the simulated source's DDS reader calls `process`, so it
  // must be deleted before anything that callback uses (the mutex, the gateway, the writer: all
  // declared above) and before the participant. The source itself is declared above the participant
  // because a recorded file is opened before the participant exists. (Released only just before
  // the participant, after those objects, a frame arriving during shutdown could run on destroyed
  // ones: "malloc(): unaligned tcache chunk detected", signal 6, at the end of a CI session.)
  struct ReleaseSourceFirst {
    std::unique_ptr<gateway::EmgSource>& source;
    ~ReleaseSourceFirst() { source.reset(); }
  } release_source_first{source};
  if (cfg.source == "cyton") {
    gateway::cyton::CytonConfig cc;
    cc.port = cfg.cyton.port;
    cc.channels = cfg.channels;
    cc.gain = cfg.cyton.gain;
    cc.block_samples = cfg.cyton.block_samples;
    source = std::make_unique<gateway::cyton::CytonEmgSource>(
        cc, [log](const std::string& l) { log->info("cyton: {}", l); });
  }
  if (!source) {
    source = std::make_unique<SimulatedEmgSource>(participant, [&](const gateway::SourceBlock& b) {
      std::lock_guard<std::mutex> lock(gw_mutex);
      process(b);
    });
  }
  health.set_state(msg::HEALTH_OK);
  log->info("running: source {}{}, {} ch at {} Hz, {} samples per frame", cfg.source,
            cfg.source == "file" ? " " + cfg.file.path
            : cfg.source == "cyton"
                ? " on " + cfg.cyton.port + " (250 Hz: the Cyton dongle's limit)"
                : std::string(),
            cfg.channels, cfg.sample_rate_hz, cfg.frame_samples);
  auto* file_source = dynamic_cast<gateway::FileEmgSource*>(source.get());
  std::uint64_t skipped_logged = 0;
  bool end_logged = false;
  auto next_heartbeat = SteadyClock::now();
  gateway::SourceBlock block;
  while (!node::shutdown_requested()) {
    if (source->next(block, std::chrono::milliseconds(50))) {
      std::lock_guard<std::mutex> lock(gw_mutex);
      process(block);
    } else if (source->finished()) {
      if (!end_logged) {
        end_logged = true;
        std::lock_guard<std::mutex> lock(gw_mutex);
        log->warn("source ended after {} frames; no more EMG will be published",
                  gw.counters().frames);
      }
      std::this_thread::sleep_until(next_heartbeat);
    }
    if (file_source != nullptr && file_source->counters().skipped() > skipped_logged) {
      // Log the first few, then only the count in the heartbeat.
      if (skipped_logged < 10) log->warn("line skipped: {}", file_source->last_skip());
      skipped_logged = file_source->counters().skipped();
    }
    if (SteadyClock::now() >= next_heartbeat) {
      next_heartbeat = SteadyClock::now() + topics::kHeartbeatPeriod;
      gateway::GatewayCounters counters;
      gateway::GatewayHealth h;
      {
        std::lock_guard<std::mutex> lock(gw_mutex);
        counters = gw.counters();
        h = monitor.assess(counters, *source, last_rejection);
      }
      health.set_state(h.degraded ? msg::HEALTH_DEGRADED : msg::HEALTH_OK, h.detail);
      health.publish(counters.frames, 0, 0, counters.missing_samples);
    }
  }
  std::lock_guard<std::mutex> lock(gw_mutex);
  log->info("stopped after {} frames ({} gaps, {} rejected blocks, {} clipped samples){}{}",
            gw.counters().frames, gw.counters().gaps, gw.counters().rejected_blocks,
            gw.counters().clipped, file_source != nullptr ? "; " : "",
            file_source != nullptr ? file_source->health_detail() : "");
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("sensor_gateway", [&] { return rehab::run(argc, argv); });
}
