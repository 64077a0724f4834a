// The feature service's frame processing, without DDS: EMG frames in, feature windows and trigger
// events out through callbacks. The node (main.cpp) feeds it from its DDS readers and publishes
// what it emits; the latency benchmark (bench/feature_latency) runs the same class between its own
// writer and reader. Not thread-safe: the caller serialises the calls (the node holds one mutex).
#pragma once

#include <spdlog/spdlog.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "emg.h"  // generated from idl/emg.idl
#include "rehab/dsp/features.hpp"
#include "rehab/dsp/normalise.hpp"
#include "rehab/dsp/sos_filter.hpp"
#include "rehab/dsp/trigger.hpp"
#include "session.h"  // RestSegmentRequest

namespace rehab::feature_service {

struct FeatureServiceConfig {
  dsp::FilterChainConfig filter;
  double window_ms = 0, hop_ms = 0, v_order = 2;
  // Normalisation ranges (µV units of each feature) for RMS, SSI, v-order, LOG.
  dsp::FeatureRange rms, ssi, v_order_range, log;
  int trigger_channel = 0;
  double settle_s = 0;  // filter start-up transient skipped before the rest segment
  double rest_s = 0;    // rest segment for the trigger threshold
  double k_sd = 0;
  double blanking_ms = 0;  // after each repetition-start event
  double rearm_ms = 0;
};

// Reads and validates a feature-service JSON config; ConfigError names the file, key and range.
FeatureServiceConfig load_feature_service_config(const std::string& file);

enum class NodeHealth { kStarting, kOk, kDegraded };

class FeatureNode {
 public:
  struct Outputs {
    std::function<void(msg::EmgFeatures&)> features;
    std::function<void(msg::EmgTrigger&)> trigger;
    std::function<void(NodeHealth, const std::string& detail)> health;
  };

  // Throws std::invalid_argument when the filter design or the window is impossible.
  FeatureNode(const FeatureServiceConfig& config, Outputs outputs,
              std::shared_ptr<spdlog::logger> log);

  // One EMG frame: checked (channel count, rate, NaN/Inf), filtered, fed to the rest statistics or
  // the trigger detector, then to the feature windows. A rejected frame changes no state.
  void on_frame(const msg::EmgFrame& frame);
  // A repetition started: later triggers carry its number; blanking starts now.
  void on_repetition_started(std::uint32_t repetition);
  // The therapist's threshold scale from the session state (ignored unless > 0 and changed).
  void on_threshold_scale(double scale);

  // Calibration driven by the coordinator: the statistics (mean, population SD of the rectified
  // filtered EMG of the trigger channel) over exactly the samples whose acquisition time lies in
  // [segment_start_ns, segment_end_ns), and threshold = mean + k_sd·SD. The result is emitted once
  // the first sample at or after the end has been seen; a valid one replaces the trigger threshold
  // (the start-up rest of the config gives only a provisional one). Invalid (and said so): fewer
  // than 98 % of the segment's samples, an index gap in the frames, a frame rejected during the
  // segment (NaN/Inf, wrong channel count or rate), a flat channel (SD 0), or a request that is
  // malformed (end not after start, longer than 60 s, k_sd not in (0, 10]). A new request replaces
  // one in progress.
  void on_rest_request(const msg::RestSegmentRequest& request);
  void set_rest_calibration_output(std::function<void(msg::EmgRestCalibration&)> out) {
    rest_out_ = std::move(out);
  }
  bool rest_segment_active() const { return segment_.active; }

  std::uint64_t processed() const { return processed_; }
  std::uint64_t rejected() const { return rejected_; }
  std::size_t window_samples() const { return window_; }
  std::size_t hop_samples() const { return hop_; }
  bool calibrated() const { return trigger_ != nullptr; }
  const FeatureServiceConfig& config() const { return cfg_; }

 private:
  std::int64_t timestamp_of(std::uint64_t index) const;
  void install_threshold(double threshold, std::uint64_t origin);
  void segment_samples(const msg::EmgFrame& frame, std::size_t n);
  void finish_segment(const std::string& invalid_reason);
  void reject(const msg::EmgFrame& frame, const std::string& why, const std::string& health_detail);

  // parameters
  FeatureServiceConfig cfg_;
  Outputs out_;
  std::shared_ptr<spdlog::logger> log_;
  int channels_;
  double fs_;
  std::size_t window_;
  std::size_t hop_;
  std::uint64_t settle_;
  std::uint64_t rest_end_;

  // processing
  dsp::FilterChain filter_;
  dsp::FeatureExtractor extractor_;
  dsp::RestStatistics rest_;
  std::unique_ptr<dsp::TriggerDetector> trigger_;

  // coordinator-driven rest segment
  struct Segment {
    bool active = false;
    msg::RestSegmentRequest request;
    dsp::RestStatistics stats;
    std::uint64_t next_index = 0;  // gateway index expected next (gap check)
    bool indexed = false;          // next_index valid
    std::string problem;           // first reason the segment is invalid
  } segment_;
  std::function<void(msg::EmgRestCalibration&)> rest_out_;

  // outputs (reused so the per-frame path does not allocate)
  std::vector<double> filtered_;
  msg::EmgFeatures features_;
  msg::EmgTrigger trigger_event_;

  // state
  std::uint64_t rejected_ = 0, processed_ = 0;
  std::uint32_t repetition_ = 0;
  double threshold_scale_ = 1.0;
  std::uint64_t stream_index_ = 0;    // samples consumed by the filter (our own index)
  std::uint64_t trigger_origin_ = 0;  // our index of the detector's sample 0
  std::int64_t frame_ts_ = 0;         // source timestamp of the frame being processed
  std::uint64_t frame_first_ = 0;     // our index of its first sample
};

}  // namespace rehab::feature_service
