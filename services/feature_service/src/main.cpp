// feature_service: filters EMG frames (Butterworth band-pass + mains notch, streaming), computes
// windowed time-domain features and their 0–10 normalisation, and detects EMG triggers
// (threshold = mean + k·SD of the rectified filtered EMG of a rest segment: the one the coordinator
// announces when it calibrates, or provisionally the config's start-up rest).
// Event-driven: all work happens in the frame callback, in FeatureNode (feature_node.hpp).
#include <mutex>

#include "rehab/common/config.hpp"
#include "rehab/common/node.hpp"
#include "rehab/feature_service/feature_node.hpp"

namespace rehab {
namespace {

msg::HealthState to_health_state(feature_service::NodeHealth h) {
  switch (h) {
    case feature_service::NodeHealth::kStarting:
      return msg::HEALTH_STARTING;
    case feature_service::NodeHealth::kOk:
      return msg::HEALTH_OK;
    case feature_service::NodeHealth::kDegraded:
      return msg::HEALTH_DEGRADED;
  }
  return msg::HEALTH_DEGRADED;
}

int run(int argc, char** argv) {
  cli::ArgParser args(
      "feature_service",
      "EMG features: streaming Butterworth filters, windowed time-domain features,\n"
      "0-10 normalisation, EMG trigger detection.");
  node::add_service_options(args, true);
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto cfg = feature_service::load_feature_service_config(file);
  dsp::FilterChain filter_check(cfg.filter);  // validates the design before anything starts
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("feature_service", args.get("--log-level"));
  node::apply_rt_priority(args, *log);  // the EMG chain is on the latency budget
  node::install_signal_handlers();

  dds::Participant participant(node::participant_options(args, "feature_service"));
  node::HealthReporter health(participant, "feature_service");
  auto features_writer = participant.make_writer<msg::EmgFeatures>(topics::kEmgFeatures);
  auto trigger_writer = participant.make_writer<msg::EmgTrigger>(topics::kEmgTriggers);
  auto rest_writer = participant.make_writer<msg::EmgRestCalibration>(topics::kEmgRestCalibration);

  std::mutex mutex;
  feature_service::FeatureNode processor(
      cfg,
      {[&](msg::EmgFeatures& f) { features_writer->write(f); },
       [&](msg::EmgTrigger& t) { trigger_writer->write(t); },
       [&](feature_service::NodeHealth h, const std::string& detail) {
         health.set_state(to_health_state(h), detail);
       }},
      log);
  processor.set_rest_calibration_output([&](msg::EmgRestCalibration& r) { rest_writer->write(r); });

  auto frame_reader = participant.make_reader<msg::EmgFrame>(
      topics::kEmgFrames, {[&](const msg::EmgFrame& f, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        processor.on_frame(f);
      }});
  auto event_reader = participant.make_reader<msg::SessionEvent>(
      topics::kSessionEvents, {[&](const msg::SessionEvent& e, const auto&) {
        if (e.kind() != msg::EVENT_REPETITION_STARTED) return;
        std::lock_guard<std::mutex> lock(mutex);
        processor.on_repetition_started(e.repetition());
      }});
  auto rest_request_reader = participant.make_reader<msg::RestSegmentRequest>(
      topics::kRestSegmentRequest, {[&](const msg::RestSegmentRequest& r, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        processor.on_rest_request(r);
      }});
  auto state_reader = participant.make_reader<msg::SessionState>(
      topics::kSessionState, {[&](const msg::SessionState& s, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        processor.on_threshold_scale(s.emg_threshold_scale());
      }});

  log->info(
      "running: {} ch at {} Hz, band-pass {}-{} Hz order {}, mains {} {} Hz, window {} hop {} "
      "samples",
      cfg.filter.channels, cfg.filter.fs_hz, cfg.filter.band_low_hz, cfg.filter.band_high_hz,
      cfg.filter.band_order, cfg.filter.mains == dsp::MainsFilter::kNone ? "none" : "filter",
      cfg.filter.notch_hz, processor.window_samples(), processor.hop_samples());
  {
    std::lock_guard<std::mutex> lock(mutex);
    // Unless the first frames already completed the rest segment.
    if (!processor.calibrated()) {
      health.set_state(msg::HEALTH_STARTING, "calibrating the trigger threshold on rest EMG");
    }
  }
  while (!node::shutdown_requested()) {
    std::this_thread::sleep_for(topics::kHeartbeatPeriod);
    std::uint64_t p;
    {
      std::lock_guard<std::mutex> lock(mutex);
      p = processor.processed();
    }
    health.publish(p, 0, 0, frame_reader->sequence_gaps());
  }
  std::lock_guard<std::mutex> lock(mutex);
  log->info("stopped after {} frames ({} rejected)", processor.processed(), processor.rejected());
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("feature_service", [&] { return rehab::run(argc, argv); });
}
