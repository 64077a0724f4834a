#include "rehab/feature_service/feature_node.hpp"

#include <cmath>
#include <stdexcept>

#include "rehab/common/config.hpp"

namespace rehab::feature_service {
namespace {

dsp::FeatureRange load_range(config::JsonObject& o, const std::string& key) {
  const auto v = o.numbers(key, 2, 2, 0, 1e12);
  if (v[0] >= v[1]) o.fail(key, "min must be below max");
  return {v[0], v[1]};
}

// Every feature is computed and published; the fuzzy stage picks what it uses.
const std::vector<dsp::Feature> kPublishedFeatures{
    dsp::Feature::kRms,    dsp::Feature::kMav, dsp::Feature::kIemg,
    dsp::Feature::kSsi,    dsp::Feature::kVar, dsp::Feature::kWl,
    dsp::Feature::kVOrder, dsp::Feature::kLog, dsp::Feature::kLog1p};

// The segment must hold this share of its samples (jitter of the frame timestamps aside).
constexpr double kMinRestFraction = 0.98;

// After a rejected frame the filters see a splice (the samples before and after it are joined):
// no trigger for this long, which holds the transient and the detector's 2-of-3 group of 50 ms
// windows.
constexpr double kRejectHoldOffMs = 200.0;

std::size_t samples_of(double ms, double fs) {
  return static_cast<std::size_t>(std::lround(ms * fs / 1000.0));
}

dsp::FeatureParams params_of(const FeatureServiceConfig& c) {
  dsp::FeatureParams p;
  p.v_order = c.v_order;
  return p;
}

}  // namespace

FeatureServiceConfig load_feature_service_config(const std::string& file) {
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  FeatureServiceConfig c;
  c.filter.fs_hz = root.number("sample_rate_hz", 200, 10000);
  c.filter.channels = static_cast<int>(root.integer("channels", 1, 8));
  // The amplifier's input range: a sample beyond it cannot come from the electrodes.
  c.filter.input_range = root.number("input_range_uv", 10, 1e6);
  auto band = root.object("bandpass");
  c.filter.band = dsp::BandType::kBandpass;
  c.filter.band_order = static_cast<int>(band.integer("order", 1, 10));
  c.filter.band_low_hz = band.number("low_hz", 0.1, 5000);
  c.filter.band_high_hz = band.number("high_hz", 0.1, 5000);
  if (c.filter.band_high_hz <= c.filter.band_low_hz ||
      c.filter.band_high_hz >= c.filter.fs_hz / 2) {
    band.fail("high_hz", "must be above low_hz and below half the sample rate");
  }
  band.finish();
  const auto mains = root.choice("mains_filter", {"notch", "bandstop", "none"});
  c.filter.mains = mains == "notch"      ? dsp::MainsFilter::kNotch
                   : mains == "bandstop" ? dsp::MainsFilter::kBandstop
                                         : dsp::MainsFilter::kNone;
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

FeatureNode::FeatureNode(const FeatureServiceConfig& config, Outputs outputs,
                         std::shared_ptr<spdlog::logger> log)
    : cfg_(config),
      out_(std::move(outputs)),
      log_(std::move(log)),
      channels_(config.filter.channels),
      fs_(config.filter.fs_hz),
      window_(samples_of(config.window_ms, config.filter.fs_hz)),
      hop_(samples_of(config.hop_ms, config.filter.fs_hz)),
      settle_(static_cast<std::uint64_t>(config.settle_s * config.filter.fs_hz)),
      rest_end_(settle_ + static_cast<std::uint64_t>(config.rest_s * config.filter.fs_hz)),
      filter_(config.filter),
      extractor_({config.filter.channels, window_, hop_, kPublishedFeatures, params_of(config)}) {
  if (!log_) throw std::invalid_argument("FeatureNode needs a logger");
  features_.window_length_samples(static_cast<std::uint32_t>(window_));
  features_.hop_samples(static_cast<std::uint32_t>(hop_));
  features_.sample_rate_hz(fs_);
  features_.channels().resize(static_cast<std::size_t>(channels_));
  features_.normalised().resize(static_cast<std::size_t>(channels_));
  features_.calibrated(true);
  trigger_event_.channel(static_cast<std::uint16_t>(cfg_.trigger_channel));
}

std::int64_t FeatureNode::timestamp_of(std::uint64_t index) const {
  return frame_ts_ +
         static_cast<std::int64_t>(
             (static_cast<double>(index) - static_cast<double>(frame_first_)) * 1e9 / fs_);
}

void FeatureNode::reject(const msg::EmgFrame& f, const std::string& why,
                         const std::string& health_detail) {
  if (rejected_++ < 5) log_->warn("frame {} rejected: {}", f.sequence_number(), why);
  if (trigger_) trigger_->hold_off(stream_index_ - trigger_origin_, kRejectHoldOffMs);
  const auto frame_end_ns =
      f.source_timestamp_ns() + static_cast<std::int64_t>(f.samples_per_channel() * 1e9 / fs_);
  if (segment_.active && segment_.problem.empty() &&
      f.source_timestamp_ns() < segment_.request.segment_end_ns() &&
      frame_end_ns > segment_.request.segment_start_ns()) {
    segment_.problem = "frame " + std::to_string(f.sequence_number()) +
                       " rejected during the segment (" + why + ")";
  }
  if (out_.health)
    out_.health(NodeHealth::kDegraded,
                std::to_string(rejected_) + " frames rejected (" + health_detail + ")");
}

void FeatureNode::on_frame(const msg::EmgFrame& f) {
  if (f.channel_count() != channels_ || std::abs(f.sample_rate_hz() - fs_) > 1e-6 * fs_ ||
      f.samples_uv().size() != static_cast<std::size_t>(channels_) * f.samples_per_channel()) {
    // The message strings are built only on this (rare) path.
    reject(f,
           std::to_string(f.channel_count()) + " channels at " +
               std::to_string(f.sample_rate_hz()) + " Hz with " +
               std::to_string(f.samples_uv().size()) + " values, configured " +
               std::to_string(channels_) + " at " + std::to_string(fs_) + " Hz",
           "channel count / rate");
    return;
  }
  const std::size_t n = f.samples_per_channel();
  const auto nch = static_cast<std::size_t>(channels_);
  filtered_.assign(f.samples_uv().begin(), f.samples_uv().end());
  const auto status = filter_.process(filtered_.data(), filtered_.data(), n);
  if (!status.ok()) {
    reject(f, status.message(), status.message());
    return;
  }
  frame_ts_ = f.source_timestamp_ns();
  frame_first_ = stream_index_;
  if (segment_.active) segment_samples(f, n);
  // Rest statistics for the trigger threshold, then the detector.
  if (!trigger_ && stream_index_ + n > settle_) {
    for (std::size_t i = 0; i < n; ++i) {
      const auto idx = stream_index_ + i;
      if (idx >= settle_ && idx < rest_end_) {
        rest_.add(std::abs(filtered_[i * nch + static_cast<std::size_t>(cfg_.trigger_channel)]));
      }
    }
    if (stream_index_ + n >= rest_end_) {
      install_threshold(std::max(rest_.threshold(cfg_.k_sd), 1e-9),
                        stream_index_ + n);  // it sees samples from the next frame on
      log_->info(
          "provisional trigger threshold {:.2f} uV = mean {:.2f} + {} x SD {:.2f} of {:.1f} s "
          "start-up rest (rectified, filtered)",
          trigger_->threshold(), rest_.mean(), cfg_.k_sd, rest_.sd(), cfg_.rest_s);
      if (out_.health) out_.health(NodeHealth::kOk, "");
    }
  } else if (trigger_) {
    trigger_->push(filtered_.data(), n, [&](const dsp::TriggerEvent& e) {
      auto& t = trigger_event_;
      t.source_timestamp_ns(timestamp_of(trigger_origin_ + e.start_sample));
      t.detected_timestamp_ns(timestamp_of(trigger_origin_ + e.detected_sample));
      t.onset_sample_index(trigger_origin_ + e.start_sample);
      t.threshold_uv(trigger_->threshold() * trigger_->threshold_scale());
      t.window_mean_uv(e.window_mean);
      t.repetition(repetition_);
      if (out_.trigger) out_.trigger(t);
      log_->info("EMG trigger: onset sample {}, window mean {:.1f} uV > {:.1f} uV",
                 t.onset_sample_index(), e.window_mean, t.threshold_uv());
    });
  }
  extractor_.push(filtered_.data(), n, [&](const dsp::FeatureWindow& w) {
    auto& out = features_;
    out.source_timestamp_ns(timestamp_of(w.start_sample + window_ - 1));
    out.emg_frame_timestamp_ns(frame_ts_);
    out.window_start_index(w.start_sample);
    for (std::size_t c = 0; c < nch; ++c) {
      auto& fsx = out.channels()[c];
      const int ch = static_cast<int>(c);
      fsx.rms_uv(w.value(0, ch));
      fsx.mav_uv(w.value(1, ch));
      fsx.iemg_uv(w.value(2, ch));
      fsx.ssi_uv2(w.value(3, ch));
      fsx.var_uv2(w.value(4, ch));
      fsx.wl_uv(w.value(5, ch));
      fsx.v_order_uv(w.value(6, ch));
      fsx.log_uv(w.value(7, ch));
      fsx.log1p_uv(w.value(8, ch));
      auto& nf = out.normalised()[c];
      nf.rms(dsp::normalise_0_10(fsx.rms_uv(), cfg_.rms));
      nf.ssi(dsp::normalise_0_10(fsx.ssi_uv2(), cfg_.ssi));
      nf.v_order(dsp::normalise_0_10(fsx.v_order_uv(), cfg_.v_order_range));
      nf.log(dsp::normalise_0_10(fsx.log_uv(), cfg_.log));
    }
    if (out_.features) out_.features(out);
  });
  stream_index_ += n;
  ++processed_;
}

void FeatureNode::install_threshold(double threshold, std::uint64_t origin) {
  if (trigger_) {
    trigger_->set_threshold(threshold);
    return;
  }
  dsp::TriggerConfig tc;
  tc.fs_hz = fs_;
  tc.threshold = threshold;
  tc.rearm_ms = cfg_.rearm_ms;
  tc.channels = channels_;
  tc.channel = cfg_.trigger_channel;
  tc.threshold_scale = threshold_scale_;
  // A window mean above the amplifier's full scale is not muscle activity.
  tc.max_window_mean = cfg_.filter.input_range;
  trigger_ = std::make_unique<dsp::TriggerDetector>(tc);
  trigger_origin_ = origin;  // our index of the first sample the detector will see
}

void FeatureNode::on_rest_request(const msg::RestSegmentRequest& r) {
  if (segment_.active)
    log_->warn("rest segment {} replaced by {}", segment_.request.request_id(), r.request_id());
  segment_ = Segment{};
  segment_.active = true;
  segment_.request = r;
  const double duration_s = static_cast<double>(r.segment_end_ns() - r.segment_start_ns()) * 1e-9;
  if (!(duration_s > 0.0) || duration_s > 60.0) {
    finish_segment("segment of " + std::to_string(duration_s) +
                   " s: end must be after start, at most 60 s");
  } else if (!std::isfinite(r.k_sd()) || r.k_sd() <= 0.0 || r.k_sd() > 10.0) {
    finish_segment("k_sd " + std::to_string(r.k_sd()) + " outside (0, 10]");
  } else {
    log_->info("rest segment {}: {:.2f} s, threshold = mean + {} x SD", r.request_id(), duration_s,
               r.k_sd());
  }
}

void FeatureNode::segment_samples(const msg::EmgFrame& f, std::size_t n) {
  auto& seg = segment_;
  const auto& r = seg.request;
  const std::int64_t frame_end_ns = timestamp_of(stream_index_ + n);
  const bool overlaps =
      frame_end_ns > r.segment_start_ns() && f.source_timestamp_ns() < r.segment_end_ns();
  if (overlaps) {
    if (seg.indexed && f.first_sample_index() != seg.next_index && seg.problem.empty()) {
      const auto missing =
          static_cast<long long>(f.first_sample_index()) - static_cast<long long>(seg.next_index);
      seg.problem = "EMG index gap of " + std::to_string(missing) + " samples at sample " +
                    std::to_string(seg.next_index);
    }
    const auto nch = static_cast<std::size_t>(channels_);
    const auto ch = static_cast<std::size_t>(cfg_.trigger_channel);
    for (std::size_t i = 0; i < n; ++i) {
      const std::int64_t ts = timestamp_of(stream_index_ + i);
      if (ts >= r.segment_start_ns() && ts < r.segment_end_ns())
        seg.stats.add(std::abs(filtered_[i * nch + ch]));
    }
  }
  seg.next_index = f.first_sample_index() + n;
  seg.indexed = true;
  if (frame_end_ns > r.segment_end_ns()) finish_segment(seg.problem);
}

void FeatureNode::finish_segment(const std::string& invalid_reason) {
  auto& seg = segment_;
  const auto& r = seg.request;
  msg::EmgRestCalibration out;
  out.request_id(r.request_id());
  out.channel(static_cast<std::uint16_t>(cfg_.trigger_channel));
  out.segment_start_ns(r.segment_start_ns());
  out.segment_end_ns(r.segment_end_ns());
  const double duration_s = static_cast<double>(r.segment_end_ns() - r.segment_start_ns()) * 1e-9;
  const auto expected = static_cast<std::uint64_t>(std::llround(std::max(0.0, duration_s) * fs_));
  out.samples(seg.stats.count());
  out.expected_samples(expected);
  out.duration_s(static_cast<double>(seg.stats.count()) / fs_);
  out.k_sd(r.k_sd());
  out.mean_uv(seg.stats.mean());
  out.sd_uv(seg.stats.sd());
  std::string why = invalid_reason;
  if (why.empty() &&
      static_cast<double>(seg.stats.count()) < kMinRestFraction * static_cast<double>(expected)) {
    why = "too short: " + std::to_string(seg.stats.count()) + " samples of the " +
          std::to_string(expected) + " in the segment";
  }
  if (why.empty() && !(seg.stats.sd() > 0.0)) why = "flat EMG on the trigger channel (SD 0)";
  out.valid(why.empty());
  out.reason(why);
  out.threshold_uv(0.0);
  if (why.empty()) {
    out.threshold_uv(seg.stats.threshold(r.k_sd()));
    install_threshold(out.threshold_uv(), stream_index_);  // runs in on_frame before the detector
    log_->info(
        "trigger threshold {:.2f} uV = mean {:.2f} + {} x SD {:.2f} of the {:.2f} s rest segment "
        "{} "
        "({} samples, rectified, filtered)",
        out.threshold_uv(), out.mean_uv(), r.k_sd(), out.sd_uv(), out.duration_s(), r.request_id(),
        out.samples());
    if (out_.health) out_.health(NodeHealth::kOk, "");
  } else {
    log_->warn("rest segment {} invalid: {}", r.request_id(), why);
  }
  seg.active = false;
  if (rest_out_) rest_out_(out);
}

void FeatureNode::on_repetition_started(std::uint32_t repetition) {
  repetition_ = repetition;
  // Blanking from now: the limb may drop as the robot hands over to resistance.
  if (trigger_ && cfg_.blanking_ms > 0)
    trigger_->start_blanking(stream_index_ - trigger_origin_, cfg_.blanking_ms);
}

void FeatureNode::on_threshold_scale(double scale) {
  if (scale > 0 && scale != threshold_scale_) {
    threshold_scale_ = scale;
    if (trigger_) trigger_->set_threshold_scale(threshold_scale_);
    log_->info("EMG threshold scale now {:.2f}", threshold_scale_);
  }
}

}  // namespace rehab::feature_service
