// feature_service: filters EMG frames (Butterworth band-pass + mains notch, streaming), computes
// windowed time-domain features and their 0–10 normalisation, and detects EMG triggers
// (threshold = mean + k·SD of the rectified filtered EMG of a rest segment at start-up).
// Event-driven: all work happens in the frame callback.
#include <cmath>
#include <mutex>

#include "rehab/common/config.hpp"
#include "rehab/common/node.hpp"
#include "rehab/dsp/features.hpp"
#include "rehab/dsp/normalise.hpp"
#include "rehab/dsp/sos_filter.hpp"
#include "rehab/dsp/trigger.hpp"

namespace rehab {
namespace {

struct FeatureServiceConfig {
  dsp::FilterChainConfig filter;
  double window_ms = 0, hop_ms = 0, v_order = 2;
  // Normalisation ranges (µV units of each feature) for RMS, SSI, v-order, LOG.
  dsp::FeatureRange rms, ssi, v_order_range, log;
  int trigger_channel = 0;
  double settle_s = 0;     // filter start-up transient skipped before the rest segment
  double rest_s = 0;       // rest segment for the trigger threshold
  double k_sd = 0;
  double blanking_ms = 0;  // after each repetition-start event
  double rearm_ms = 0;
};

dsp::FeatureRange load_range(config::JsonObject& o, const std::string& key) {
  const auto v = o.numbers(key, 2, 2, 0, 1e12);
  if (v[0] >= v[1]) o.fail(key, "min must be below max");
  return {v[0], v[1]};
}

FeatureServiceConfig load_config(const std::string& file) {
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  FeatureServiceConfig c;
  c.filter.fs_hz = root.number("sample_rate_hz", 200, 10000);
  c.filter.channels = static_cast<int>(root.integer("channels", 1, 8));
  auto band = root.object("bandpass");
  c.filter.band = dsp::BandType::kBandpass;
  c.filter.band_order = static_cast<int>(band.integer("order", 1, 10));
  c.filter.band_low_hz = band.number("low_hz", 0.1, 5000);
  c.filter.band_high_hz = band.number("high_hz", 0.1, 5000);
  if (c.filter.band_high_hz <= c.filter.band_low_hz || c.filter.band_high_hz >= c.filter.fs_hz / 2) {
    band.fail("high_hz", "must be above low_hz and below half the sample rate");
  }
  band.finish();
  const auto mains = root.choice("mains_filter", {"notch", "bandstop", "none"});
  c.filter.mains = mains == "notch" ? dsp::MainsFilter::kNotch
                   : mains == "bandstop" ? dsp::MainsFilter::kBandstop : dsp::MainsFilter::kNone;
  c.filter.notch_hz = root.number("mains_hz", 50, 60);
  if (c.filter.notch_hz != 50 && c.filter.notch_hz != 60) root.fail("mains_hz", "must be 50 or 60");
  c.filter.bandstop_low_hz = c.filter.notch_hz - 2;
  c.filter.bandstop_high_hz = c.filter.notch_hz + 2;
  c.window_ms = root.number("window_ms", 5, 5000);
  c.hop_ms = root.number("hop_ms", 1, 5000);
  c.v_order = root.number("v_order", 0.1, 10);
  auto norm = root.object("normalisation");
  c.rms = load_range(norm, "rms_uv");
  c.ssi = load_range(norm, "ssi_uv2");
  c.v_order_range = load_range(norm, "v_order_uv");
  c.log = load_range(norm, "log_uv");
  norm.finish();
  auto trig = root.object("trigger");
  c.trigger_channel = static_cast<int>(trig.integer("channel", 0, c.filter.channels - 1));
  c.settle_s = trig.number("settle_s", 0, 10);
  c.rest_s = trig.number("rest_s", 0.5, 30);
  c.k_sd = trig.number("k_sd", 0.5, 10);
  c.blanking_ms = trig.number("blanking_ms", 0, 10000);
  c.rearm_ms = trig.number("rearm_ms", 0, 10000);
  trig.finish();
  root.finish();
  return c;
}

int run(int argc, char** argv) {
  cli::ArgParser args("feature_service",
                      "EMG features: streaming Butterworth filters, windowed time-domain features,\n"
                      "0-10 normalisation, EMG trigger detection.");
  node::add_service_options(args, true);
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto cfg = load_config(file);
  dsp::FilterChain filter_check(cfg.filter);  // validates the design before anything starts
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("feature_service", args.get("--log-level"));
  node::install_signal_handlers();

  const int nch = cfg.filter.channels;
  const double fs = cfg.filter.fs_hz;
  const auto window = static_cast<std::size_t>(std::lround(cfg.window_ms * fs / 1000.0));
  const auto hop = static_cast<std::size_t>(std::lround(cfg.hop_ms * fs / 1000.0));
  const std::vector<dsp::Feature> features{dsp::Feature::kRms, dsp::Feature::kMav, dsp::Feature::kIemg,
                                           dsp::Feature::kSsi, dsp::Feature::kVar, dsp::Feature::kWl,
                                           dsp::Feature::kVOrder, dsp::Feature::kLog, dsp::Feature::kLog1p};
  dsp::FilterChain filter(cfg.filter);
  dsp::FeatureParams params;
  params.v_order = cfg.v_order;
  dsp::FeatureExtractor extractor({nch, window, hop, features, params});
  dsp::RestStatistics rest;
  std::unique_ptr<dsp::TriggerDetector> trigger;

  dds::Participant participant(node::participant_options(args, "feature_service"));
  node::HealthReporter health(participant, "feature_service");
  auto features_writer = participant.make_writer<msg::EmgFeatures>(topics::kEmgFeatures);
  auto trigger_writer = participant.make_writer<msg::EmgTrigger>(topics::kEmgTriggers);

  std::mutex mutex;
  std::vector<double> filtered;
  msg::EmgFeatures out;
  out.window_length_samples(static_cast<std::uint32_t>(window));
  out.hop_samples(static_cast<std::uint32_t>(hop));
  out.sample_rate_hz(fs);
  out.channels().resize(static_cast<std::size_t>(nch));
  out.normalised().resize(static_cast<std::size_t>(nch));
  out.calibrated(true);
  std::uint64_t rejected = 0, processed = 0;
  std::uint32_t repetition = 0;
  double threshold_scale = 1.0;
  std::uint64_t stream_index = 0;     // samples consumed by the filter (our own index)
  std::uint64_t trigger_origin = 0;   // our index of the detector's sample 0
  std::int64_t frame_ts = 0;          // source timestamp of the frame being processed
  std::uint64_t frame_first = 0;      // our index of its first sample
  const auto settle = static_cast<std::uint64_t>(cfg.settle_s * fs);
  const auto rest_end = settle + static_cast<std::uint64_t>(cfg.rest_s * fs);
  const auto ts_of = [&](std::uint64_t index) {
    return frame_ts + static_cast<std::int64_t>((static_cast<double>(index) - static_cast<double>(frame_first)) * 1e9 / fs);
  };

  auto frame_reader = participant.make_reader<msg::EmgFrame>(
      topics::kEmgFrames, {[&](const msg::EmgFrame& f, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        if (f.channel_count() != nch || std::abs(f.sample_rate_hz() - fs) > 1e-6 * fs ||
            f.samples_uv().size() != static_cast<std::size_t>(nch) * f.samples_per_channel()) {
          if (rejected++ < 5) {
            log->warn("frame {} rejected: {} channels at {} Hz, configured {} at {} Hz", f.sequence_number(),
                      f.channel_count(), f.sample_rate_hz(), nch, fs);
          }
          health.set_state(msg::HEALTH_DEGRADED, std::to_string(rejected) + " frames rejected (channel count / rate)");
          return;
        }
        const std::size_t n = f.samples_per_channel();
        filtered.assign(f.samples_uv().begin(), f.samples_uv().end());
        const auto status = filter.process(filtered.data(), filtered.data(), n);
        if (!status.ok()) {
          if (rejected++ < 5) log->warn("frame {} rejected: {}", f.sequence_number(), status.message());
          health.set_state(msg::HEALTH_DEGRADED, std::to_string(rejected) + " frames rejected (" + status.message() + ")");
          return;
        }
        frame_ts = f.source_timestamp_ns();
        frame_first = stream_index;
        // Rest statistics for the trigger threshold, then the detector.
        if (!trigger && stream_index + n > settle) {
          for (std::size_t i = 0; i < n; ++i) {
            const auto idx = stream_index + i;
            if (idx >= settle && idx < rest_end) {
              rest.add(std::abs(filtered[i * static_cast<std::size_t>(nch) + static_cast<std::size_t>(cfg.trigger_channel)]));
            }
          }
          if (stream_index + n >= rest_end) {
            dsp::TriggerConfig tc;
            tc.fs_hz = fs;
            tc.threshold = std::max(rest.threshold(cfg.k_sd), 1e-9);
            tc.rearm_ms = cfg.rearm_ms;
            tc.channels = nch;
            tc.channel = cfg.trigger_channel;
            tc.threshold_scale = threshold_scale;
            trigger = std::make_unique<dsp::TriggerDetector>(tc);
            trigger_origin = stream_index + n;  // it sees samples from the next frame on
            log->info("trigger threshold {:.2f} uV = mean {:.2f} + {} x SD {:.2f} of {:.1f} s rest (rectified, filtered)",
                      tc.threshold, rest.mean(), cfg.k_sd, rest.sd(), cfg.rest_s);
            health.set_state(msg::HEALTH_OK);
          }
        } else if (trigger) {
          trigger->push(filtered.data(), n, [&](const dsp::TriggerEvent& e) {
            msg::EmgTrigger t;
            t.source_timestamp_ns(ts_of(trigger_origin + e.start_sample));
            t.detected_timestamp_ns(ts_of(trigger_origin + e.detected_sample));
            t.onset_sample_index(trigger_origin + e.start_sample);
            t.channel(static_cast<std::uint16_t>(cfg.trigger_channel));
            t.threshold_uv(trigger->threshold() * trigger->threshold_scale());
            t.window_mean_uv(e.window_mean);
            t.repetition(repetition);
            trigger_writer->write(t);
            log->info("EMG trigger: onset sample {}, window mean {:.1f} uV > {:.1f} uV", t.onset_sample_index(),
                      e.window_mean, t.threshold_uv());
          });
        }
        extractor.push(filtered.data(), n, [&](const dsp::FeatureWindow& w) {
          out.source_timestamp_ns(ts_of(w.start_sample + window - 1));
          out.emg_frame_timestamp_ns(frame_ts);
          out.window_start_index(w.start_sample);
          for (int c = 0; c < nch; ++c) {
            auto& fsx = out.channels()[static_cast<std::size_t>(c)];
            fsx.rms_uv(w.value(0, c));
            fsx.mav_uv(w.value(1, c));
            fsx.iemg_uv(w.value(2, c));
            fsx.ssi_uv2(w.value(3, c));
            fsx.var_uv2(w.value(4, c));
            fsx.wl_uv(w.value(5, c));
            fsx.v_order_uv(w.value(6, c));
            fsx.log_uv(w.value(7, c));
            fsx.log1p_uv(w.value(8, c));
            auto& nf = out.normalised()[static_cast<std::size_t>(c)];
            nf.rms(dsp::normalise_0_10(fsx.rms_uv(), cfg.rms));
            nf.ssi(dsp::normalise_0_10(fsx.ssi_uv2(), cfg.ssi));
            nf.v_order(dsp::normalise_0_10(fsx.v_order_uv(), cfg.v_order_range));
            nf.log(dsp::normalise_0_10(fsx.log_uv(), cfg.log));
          }
          features_writer->write(out);
        });
        stream_index += n;
        ++processed;
      }});
  auto event_reader = participant.make_reader<msg::SessionEvent>(
      topics::kSessionEvents, {[&](const msg::SessionEvent& e, const auto&) {
        if (e.kind() != msg::EVENT_REPETITION_STARTED) return;
        std::lock_guard<std::mutex> lock(mutex);
        repetition = e.repetition();
        // Blanking from now: the limb may drop as the robot hands over to resistance.
        if (trigger && cfg.blanking_ms > 0) trigger->start_blanking(stream_index - trigger_origin, cfg.blanking_ms);
      }});
  auto state_reader = participant.make_reader<msg::SessionState>(
      topics::kSessionState, {[&](const msg::SessionState& s, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        if (s.emg_threshold_scale() > 0 && s.emg_threshold_scale() != threshold_scale) {
          threshold_scale = s.emg_threshold_scale();
          if (trigger) trigger->set_threshold_scale(threshold_scale);
          log->info("EMG threshold scale now {:.2f}", threshold_scale);
        }
      }});

  log->info("running: {} ch at {} Hz, band-pass {}-{} Hz order {}, mains {} {} Hz, window {} hop {} samples",
            nch, fs, cfg.filter.band_low_hz, cfg.filter.band_high_hz, cfg.filter.band_order,
            cfg.filter.mains == dsp::MainsFilter::kNone ? "none" : "filter", cfg.filter.notch_hz, window, hop);
  health.set_state(msg::HEALTH_STARTING, "calibrating the trigger threshold on rest EMG");
  while (!node::shutdown_requested()) {
    std::this_thread::sleep_for(topics::kHeartbeatPeriod);
    std::uint64_t p;
    {
      std::lock_guard<std::mutex> lock(mutex);
      p = processed;
    }
    health.publish(p, 0, 0, frame_reader->counters().deadline_misses, frame_reader->sequence_gaps());
  }
  log->info("stopped after {} frames ({} rejected)", processed, rejected);
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("feature_service", [&] { return rehab::run(argc, argv); });
}
