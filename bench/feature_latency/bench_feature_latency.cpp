// bench_feature_latency: the feature service's latency over real DDS, in one process.
//
// A source participant publishes EmgFrame samples on a private domain; a node participant runs
// the feature service's FeatureNode on each (filters, all features, normalisation, trigger) and
// publishes EmgFeatures; the source participant reads them back. Each frame carries its publish
// time, and every feature window carries the timestamp of the frame that completed it, so each
// received window gives one publish → features-received latency (two DDS hops plus the work).
// Inside the node, the time from the frame callback's entry to the return of the features write
// is the node's own "frame received → features published" latency.
//
// In the same run the same hops are measured with a trivial echo instead of FeatureNode (an
// EmgFeatures sample of the same size, carrying the frame's timestamp), so the figures are also
// given as a ratio to that baseline. The two pipelines run side by side on two beds (partitions),
// interleaved half a period apart (alternating which goes first), so both see the same load. Frames
// are published at a fixed period (default 1 ms) and by default hold one hop of samples, so every
// frame completes one window. Fast DDS's intra-process shortcut is off unless --intraprocess: the
// samples then go through the transport (shared memory) as between two processes. Prints figures;
// never fails on time.
#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <spdlog/sinks/null_sink.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/feature_service/feature_node.hpp"

namespace rehab {
namespace {

using Clock = std::chrono::steady_clock;

std::int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
      .count();
}

struct Percentiles {
  std::size_t count = 0;
  double p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0, mean_us = 0;
};

Percentiles percentiles(std::vector<std::int64_t> ns) {
  Percentiles p;
  p.count = ns.size();
  if (ns.empty()) return p;
  std::sort(ns.begin(), ns.end());
  // Nearest-rank percentiles.
  const auto at = [&](double q) {
    const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(ns.size())));
    return static_cast<double>(ns[std::min(ns.size() - 1, rank == 0 ? 0 : rank - 1)]) / 1000.0;
  };
  p.p50_us = at(0.50);
  p.p99_us = at(0.99);
  p.p999_us = at(0.999);
  p.max_us = static_cast<double>(ns.back()) / 1000.0;
  double sum = 0;
  for (auto v : ns) sum += static_cast<double>(v);
  p.mean_us = sum / static_cast<double>(ns.size()) / 1000.0;
  return p;
}

nlohmann::json to_json(const Percentiles& p) {
  return {{"count", p.count},      {"p50_us", p.p50_us}, {"p99_us", p.p99_us},
          {"p99_9_us", p.p999_us}, {"max_us", p.max_us}, {"mean_us", p.mean_us}};
}

struct Settings {
  feature_service::FeatureServiceConfig config;
  std::size_t frames = 0;  // measured frames
  std::size_t warmup = 0;  // frames sent first and not measured
  std::size_t frame_samples = 0;
  std::chrono::microseconds period{0};
  dds::ParticipantOptions participant;
};

struct RunResult {
  std::size_t published = 0;
  std::size_t received = 0;    // feature windows back at the source, measured frames only
  std::size_t mismatched = 0;  // windows whose frame timestamp was not the expected one
  std::size_t expected = 0;    // measured frames that complete a window
  std::size_t lost = 0;        // frames and feature samples lost in transit (sequence gaps)
  Percentiles end_to_end;      // frame published → features received
  Percentiles in_node;         // frame callback entered → features write returned
};

enum class Mode { kEcho, kFeatures };

// A pool of frames of a synthetic EMG (rest noise with a 3 s contraction every 8 s, 50 Hz hum);
// frame k of a run is pool[k % size] with its own index. 16 s of signal bounds the memory at 10
// kHz.
std::vector<msg::EmgFrame> make_frame_pool(const Settings& s) {
  const int nch = s.config.filter.channels;
  const double fs = s.config.filter.fs_hz;
  const auto pool_size = std::min(
      s.warmup + s.frames,
      static_cast<std::size_t>(std::ceil(16.0 * fs / static_cast<double>(s.frame_samples))));
  std::vector<msg::EmgFrame> frames(pool_size);
  std::uint32_t lcg = 2024;
  std::uint64_t index = 0;
  for (auto& f : frames) {
    f.sample_rate_hz(fs);
    f.channel_count(static_cast<std::uint16_t>(nch));
    f.samples_per_channel(static_cast<std::uint32_t>(s.frame_samples));
    auto& x = f.samples_uv();
    x.resize(s.frame_samples * static_cast<std::size_t>(nch));
    for (std::size_t i = 0; i < s.frame_samples; ++i, ++index) {
      const double t = static_cast<double>(index) / fs;
      const bool burst = std::fmod(t, 8.0) > 5.0;
      for (int c = 0; c < nch; ++c) {
        lcg = lcg * 1664525u + 1013904223u;
        const double noise = static_cast<double>(lcg >> 8) / static_cast<double>(1u << 24) - 0.5;
        x[i * static_cast<std::size_t>(nch) + static_cast<std::size_t>(c)] = static_cast<float>(
            (burst ? 300.0 : 10.0) * noise + 15.0 * std::sin(2 * M_PI * 50 * t + c));
      }
    }
  }
  return frames;
}

// Measured frames that complete at least one window (each is measured once).
std::size_t expected_windows(Mode mode, const Settings& s, std::size_t window, std::size_t hop) {
  if (mode == Mode::kEcho) return s.frames;
  std::size_t count = 0;
  std::size_t last_frame = SIZE_MAX;
  const std::size_t total = s.warmup + s.frames;
  for (std::size_t end = window - 1; end / s.frame_samples < total; end += hop) {
    const std::size_t k = end / s.frame_samples;
    if (k != last_frame && k >= s.warmup) ++count;
    last_frame = k;
  }
  return count;
}

// One source → node → source loop on a bed (DDS partition) of its own, so the echo and the feature
// pipelines run side by side in one domain without seeing each other's samples.
class Pipeline {
 public:
  Pipeline(Mode mode, const Settings& s, const std::string& bed)
      : mode_(mode),
        s_(s),
        total_(s.warmup + s.frames),
        e2e_(total_, -1),
        in_node_(total_, -1),
        published_at_(total_, 0),
        source_(options(s, bed, "latency_source_" + bed)),
        node_(options(s, bed, "latency_node_" + bed)),
        log_(std::make_shared<spdlog::logger>("bench",
                                              std::make_shared<spdlog::sinks::null_sink_mt>())),
        features_writer_(node_.make_writer<msg::EmgFeatures>(topics::kEmgFeatures)),
        processor_(s.config, {[this](msg::EmgFeatures& f) { publish_features(f); }, {}, {}}, log_) {
    const auto nch = static_cast<std::size_t>(s.config.filter.channels);
    echo_.window_length_samples(1);
    echo_.channels().resize(nch);
    echo_.normalised().resize(nch);
    frame_reader_ = node_.make_reader<msg::EmgFrame>(
        topics::kEmgFrames, {[this](const msg::EmgFrame& f, const auto&) { on_frame(f); }});
    frame_writer_ = source_.make_writer<msg::EmgFrame>(topics::kEmgFrames);
    features_reader_ = source_.make_reader<msg::EmgFeatures>(
        topics::kEmgFeatures, {[this](const msg::EmgFeatures& f, const auto&) { on_features(f); }});
  }

  bool wait_for_matched(std::chrono::milliseconds timeout) {
    return frame_writer_->wait_for_matched(1, timeout) &&
           features_writer_->wait_for_matched(1, timeout) &&
           frame_reader_->wait_for_matched(1, timeout) &&
           features_reader_->wait_for_matched(1, timeout);
  }

  // Publishes frame k (contents from the pool) stamped with its publish time.
  void publish(std::size_t k, const msg::EmgFrame& content) {
    scratch_.sample_rate_hz(content.sample_rate_hz());
    scratch_.channel_count(content.channel_count());
    scratch_.samples_per_channel(content.samples_per_channel());
    scratch_.samples_uv() = content.samples_uv();
    scratch_.first_sample_index(k * s_.frame_samples);
    auto ts = steady_now_ns();
    if (ts <= last_ts_) ts = last_ts_ + 1;
    last_ts_ = ts;
    published_at_[k] = ts;  // stored before the frame exists on the wire
    published_count_.store(k + 1, std::memory_order_release);
    scratch_.source_timestamp_ns(ts);
    frame_writer_->write(scratch_);
  }

  std::size_t received() const { return received_.load(std::memory_order_acquire); }

  // Stops the callbacks, then summarises what they stored.
  RunResult finish() {
    const std::size_t lost_frames = frame_reader_->sequence_gaps();
    const std::size_t lost_features = features_reader_->sequence_gaps();
    features_reader_.reset();
    frame_reader_.reset();
    RunResult r;
    r.published = s_.frames;
    r.mismatched = mismatched_.load();
    r.lost = lost_frames + lost_features;
    std::vector<std::int64_t> e, n;
    for (std::size_t k = s_.warmup; k < total_; ++k) {
      if (e2e_[k] >= 0) e.push_back(e2e_[k]);
      if (in_node_[k] >= 0) n.push_back(in_node_[k]);
    }
    r.received = e.size();
    r.expected = expected_windows(mode_, s_, processor_.window_samples(), processor_.hop_samples());
    r.end_to_end = percentiles(std::move(e));
    r.in_node = percentiles(std::move(n));
    return r;
  }

 private:
  static dds::ParticipantOptions options(const Settings& s, const std::string& bed,
                                         const std::string& name) {
    auto o = s.participant;
    o.bed_id = bed;
    o.name = name;
    return o;
  }

  // The node: its frame callback, as in the feature service's main.cpp.
  void on_frame(const msg::EmgFrame& f) {
    entered_ = steady_now_ns();
    frame_no_ = static_cast<std::size_t>(f.first_sample_index() / s_.frame_samples);
    if (mode_ == Mode::kFeatures) {
      processor_.on_frame(f);
      return;
    }
    echo_.source_timestamp_ns(f.source_timestamp_ns());
    echo_.emg_frame_timestamp_ns(f.source_timestamp_ns());
    echo_.window_start_index(f.first_sample_index());
    publish_features(echo_);
  }

  void publish_features(msg::EmgFeatures& f) {
    features_writer_->write(f);
    if (frame_no_ < total_) in_node_[frame_no_] = steady_now_ns() - entered_;
  }

  // The source's reader of what the node published.
  void on_features(const msg::EmgFeatures& f) {
    const auto now = steady_now_ns();
    // The frame that completed this window, found by its publish time among the frames published
    // so far (a lost frame shifts FeatureNode's windows against the frame numbers, not this).
    const auto published = published_count_.load(std::memory_order_acquire);
    const auto end = published_at_.begin() + static_cast<std::ptrdiff_t>(published);
    const auto it = std::lower_bound(published_at_.begin(), end, f.emg_frame_timestamp_ns());
    if (it == end || *it != f.emg_frame_timestamp_ns()) {
      mismatched_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    const auto k = static_cast<std::size_t>(it - published_at_.begin());
    e2e_[k] = now - published_at_[k];
    received_.fetch_add(1, std::memory_order_release);
  }

  // parameters
  Mode mode_;
  const Settings& s_;
  std::size_t total_;
  // results: preallocated slots, callbacks only store into them
  std::vector<std::int64_t> e2e_, in_node_, published_at_;
  std::atomic<std::size_t> received_{0};
  std::atomic<std::size_t> mismatched_{0};  // windows not traceable to their frame (must stay 0)
  std::atomic<std::size_t> published_count_{0};
  // DDS (participants first: they must outlive their writers and readers)
  dds::Participant source_;
  dds::Participant node_;
  std::shared_ptr<spdlog::logger> log_;
  std::unique_ptr<dds::Writer<msg::EmgFeatures>> features_writer_;
  feature_service::FeatureNode processor_;
  std::unique_ptr<dds::Reader<msg::EmgFrame>> frame_reader_;
  std::unique_ptr<dds::Writer<msg::EmgFrame>> frame_writer_;
  std::unique_ptr<dds::Reader<msg::EmgFeatures>> features_reader_;
  // node state (its callbacks run one at a time)
  msg::EmgFeatures echo_;
  std::size_t frame_no_ = 0;
  std::int64_t entered_ = 0;
  // source state
  msg::EmgFrame scratch_;
  std::int64_t last_ts_ = 0;
};

// Runs both pipelines side by side: frame k goes to one at start + k·period and to the other half a
// period later, so both see the same machine load without queueing behind each other.
std::pair<RunResult, RunResult> run_both(const Settings& s) {
  const auto pool = make_frame_pool(s);
  Pipeline echo(Mode::kEcho, s, "latency_echo");
  Pipeline features(Mode::kFeatures, s, "latency_features");
  if (!echo.wait_for_matched(std::chrono::seconds(10)) ||
      !features.wait_for_matched(std::chrono::seconds(10))) {
    throw std::runtime_error("writers and readers did not match within 10 s (domain " +
                             std::to_string(s.participant.domain_id) + ")");
  }
  const std::size_t total = s.warmup + s.frames;
  auto next = Clock::now() + std::chrono::milliseconds(20);
  for (std::size_t k = 0; k < total; ++k) {
    const auto& content = pool[k % pool.size()];
    // Which goes first alternates, so neither always meets the publisher's own wake-up.
    Pipeline& first = k % 2 == 0 ? echo : features;
    Pipeline& second = k % 2 == 0 ? features : echo;
    std::this_thread::sleep_until(next);
    first.publish(k, content);
    std::this_thread::sleep_until(next + s.period / 2);
    second.publish(k, content);
    next += s.period;
  }
  // Windows still in flight: wait until nothing arrived for 500 ms.
  std::size_t seen = echo.received() + features.received();
  for (auto quiet_since = Clock::now();
       Clock::now() - quiet_since < std::chrono::milliseconds(500);) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const auto now_seen = echo.received() + features.received();
    if (now_seen != seen) {
      seen = now_seen;
      quiet_since = Clock::now();
    }
  }
  return {echo.finish(), features.finish()};
}

void print_row(const char* name, const Percentiles& p) {
  std::printf("  %-34s %8zu %9.1f %9.1f %9.1f %9.1f %9.1f\n", name, p.count, p.p50_us, p.p99_us,
              p.p999_us, p.max_us, p.mean_us);
}

void print_ratio(const char* name, const Percentiles& a, const Percentiles& b) {
  const auto r = [](double x, double y) { return y > 0 ? x / y : 0.0; };
  std::printf("  %-34s %8s %8.2fx %8.2fx %8.2fx %8.2fx %8.2fx\n", name, "", r(a.p50_us, b.p50_us),
              r(a.p99_us, b.p99_us), r(a.p999_us, b.p999_us), r(a.max_us, b.max_us),
              r(a.mean_us, b.mean_us));
}

nlohmann::json ratio_json(const Percentiles& a, const Percentiles& b) {
  const auto r = [](double x, double y) { return y > 0 ? x / y : 0.0; };
  return {{"p50", r(a.p50_us, b.p50_us)},
          {"p99", r(a.p99_us, b.p99_us)},
          {"p99_9", r(a.p999_us, b.p999_us)},
          {"max", r(a.max_us, b.max_us)},
          {"mean", r(a.mean_us, b.mean_us)}};
}

int main_body(int argc, char** argv) {
  cli::ArgParser args(
      "bench_feature_latency",
      "Feature-service latency over real DDS (frame published -> features received, and\n"
      "frame received -> features published inside the node), beside a trivial echo\n"
      "over the same hops measured in the same run. Prints figures; never fails on time.");
  args.option("--config", "FILE", "feature-service config",
              std::string(FEATURE_LATENCY_DEFAULT_CONFIG));
  args.option("--fs", "HZ", "override the config's sample rate (200..10000)");
  args.option("--channels", "N", "override the config's channel count (1..8)");
  args.option("--frames", "N", "measured frames per run (>= 10000 for the published figures)",
              std::string("10000"));
  args.option("--warmup", "N", "frames sent first and not measured", std::string("500"));
  args.option("--frame-samples", "N", "samples per channel per frame (default: one hop)");
  args.option("--period-us", "US", "interval between published frames", std::string("1000"));
  args.option("--domain", "N", "DDS domain id (default: 100 + pid % 100, private to this run)");
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles (default: deploy/dds/profiles.xml)");
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
  args.flag("--intraprocess", "let Fast DDS bypass the transport between the two participants");
  args.option("--json", "FILE", "also write the figures as JSON");
  if (!args.parse(argc, argv)) return 0;

  Settings s;
  const auto config_file = args.get("--config");
  s.config = feature_service::load_feature_service_config(config_file);
  if (args.has("--fs")) s.config.filter.fs_hz = args.get_double("--fs", 200, 10000);
  if (args.has("--channels")) s.config.filter.channels = args.get_int("--channels", 1, 8);
  if (s.config.filter.band_high_hz >= s.config.filter.fs_hz / 2) {
    throw cli::UsageError("--fs " + std::to_string(s.config.filter.fs_hz) +
                          " Hz is too low for the config's band-pass up to " +
                          std::to_string(s.config.filter.band_high_hz) + " Hz");
  }
  s.frames = static_cast<std::size_t>(args.get_int("--frames", 100, 10'000'000));
  s.warmup = static_cast<std::size_t>(args.get_int("--warmup", 0, 1'000'000));
  const auto hop =
      static_cast<std::size_t>(std::lround(s.config.hop_ms * s.config.filter.fs_hz / 1000.0));
  s.frame_samples = args.has("--frame-samples")
                        ? static_cast<std::size_t>(args.get_int("--frame-samples", 1, 100000))
                        : hop;
  s.period = std::chrono::microseconds(args.get_int("--period-us", 10, 1'000'000));
  s.participant.domain_id = args.has("--domain") ? args.get_int("--domain", 0, 232)
                                                 : 100 + static_cast<int>(::getpid() % 100);
  if (args.has("--dds-profiles")) s.participant.profiles_file = args.get("--dds-profiles");
  s.participant.profile = args.get("--dds-profile");
  // A benchmark of the feature path in one process: no DDS Security (this host only); the secured
  // system's latency is `rehab bench latency`'s.
  s.participant.insecure = true;

  if (!args.get_flag("--intraprocess")) {
    // Must be set before the first participant exists.
    eprosima::fastrtps::LibrarySettingsAttributes library;
    library.intraprocess_delivery = eprosima::fastrtps::INTRAPROCESS_OFF;
    eprosima::fastrtps::xmlparser::XMLProfileManager::library_settings(library);
  }

  const int nch = s.config.filter.channels;
  std::printf(
      "feature-service latency: %d ch at %.0f Hz, %zu samples/frame (window %.0f ms, hop %.0f ms), "
      "%zu frames + %zu warm-up every %lld us, domain %d, %s\n",
      nch, s.config.filter.fs_hz, s.frame_samples, s.config.window_ms, s.config.hop_ms, s.frames,
      s.warmup, static_cast<long long>(s.period.count()), s.participant.domain_id,
      args.get_flag("--intraprocess") ? "intra-process delivery"
                                      : "through the transport (no intra-process)");
  if (s.frames < 10000)
    std::printf("note: fewer than 10000 frames; percentiles above p99 are not meaningful\n");

  const auto [echo_result, features_result] = run_both(s);
  std::printf("\n  %-34s %8s %9s %9s %9s %9s %9s\n", "latency (us)", "windows", "p50", "p99",
              "p99.9", "max", "mean");
  print_row("baseline echo: publish->receive", echo_result.end_to_end);
  print_row("features:      publish->receive", features_result.end_to_end);
  print_ratio("  ratio to baseline", features_result.end_to_end, echo_result.end_to_end);
  print_row("baseline echo: in node", echo_result.in_node);
  print_row("features:      in node", features_result.in_node);
  print_ratio("  ratio to baseline", features_result.in_node, echo_result.in_node);
  std::printf(
      "\n  features added to the hop at p50: %.1f us; node p99 (frame received -> features "
      "published) "
      "%.1f us (target < 1000 us)\n",
      features_result.end_to_end.p50_us - echo_result.end_to_end.p50_us,
      features_result.in_node.p99_us);
  const bool complete = echo_result.received == echo_result.expected &&
                        features_result.received == features_result.expected &&
                        echo_result.mismatched == 0 && features_result.mismatched == 0;
  if (!complete) {
    std::printf(
        "  INCOMPLETE: windows received: echo %zu of %zu, features %zu of %zu; untraceable %zu + "
        "%zu\n",
        echo_result.received, echo_result.expected, features_result.received,
        features_result.expected, echo_result.mismatched, features_result.mismatched);
  }

  if (args.has("--json")) {
    nlohmann::json j;
    j["benchmark"] = "feature_latency";
    j["settings"] = {{"channels", nch},
                     {"sample_rate_hz", s.config.filter.fs_hz},
                     {"frame_samples", s.frame_samples},
                     {"window_ms", s.config.window_ms},
                     {"hop_ms", s.config.hop_ms},
                     {"frames", s.frames},
                     {"warmup", s.warmup},
                     {"period_us", s.period.count()},
                     {"intraprocess", args.get_flag("--intraprocess")},
                     {"dds_profile", s.participant.profile}};
    j["baseline_echo"] = {{"end_to_end", to_json(echo_result.end_to_end)},
                          {"in_node", to_json(echo_result.in_node)}};
    j["features"] = {{"end_to_end", to_json(features_result.end_to_end)},
                     {"in_node", to_json(features_result.in_node)}};
    j["ratio_to_baseline"] = {
        {"end_to_end", ratio_json(features_result.end_to_end, echo_result.end_to_end)},
        {"in_node", ratio_json(features_result.in_node, echo_result.in_node)}};
    j["complete"] = complete;
    j["lost_in_transit"] = {{"baseline_echo", echo_result.lost},
                            {"features", features_result.lost}};
    std::ofstream out(args.get("--json"));
    if (!out) throw std::runtime_error("cannot write " + args.get("--json"));
    out << j.dump(2) << "\n";
  }
  // Lost samples mean the measurement is broken, not slow.
  return complete ? 0 : 1;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("bench_feature_latency",
                                  [&] { return rehab::main_body(argc, argv); });
}
