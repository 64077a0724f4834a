// fuzzy_inference: the two-block pain model over DDS. Block 1 turns four normalised EMG features
// into muscle contraction; block 2 combines contraction, the resistive torque T = Kt*I from the
// joint state and the range of motion achieved so far into a pain level. Publishes one estimate
// per feature window; reloads the .fis files when they change (an invalid file is refused and the
// running model keeps going).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>

#include "rehab/common/config.hpp"
#include "rehab/common/node.hpp"
#include "rehab/fuzzy/pain_model.hpp"

namespace rehab {
namespace {

msg::PainClass to_msg(fuzzy::PainClass c) {
  switch (c) {
    case fuzzy::PainClass::kNone:
      return msg::PAIN_NONE;
    case fuzzy::PainClass::kMild:
      return msg::PAIN_MILD;
    case fuzzy::PainClass::kModerate:
      return msg::PAIN_MODERATE;
    case fuzzy::PainClass::kSevere:
      return msg::PAIN_SEVERE;
  }
  return msg::PAIN_SEVERE;  // unknown: the worst
}
namespace fs = std::filesystem;

struct FuzzyConfig {
  std::string block1, block2;
  int emg_channel = 0;      // which channel's features feed block 1
  int torque_joint = 0;     // which joint's torque is the resistive torque
  double torque_scale = 1;  // device torque (or force) → the model's N·m range
  double rom_goal = 0;      // position (m or rad) that counts as 100 % range of motion
  int resolution = 101;
};

FuzzyConfig load_config(const std::string& file) {
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  FuzzyConfig c;
  c.block1 = config::resolve_relative(file, root.string("block1_fis"));
  c.block2 = config::resolve_relative(file, root.string("block2_fis"));
  c.emg_channel = static_cast<int>(root.integer("emg_channel", 0, 7));
  c.torque_joint = static_cast<int>(root.integer("torque_joint", 0, 7));
  c.torque_scale = root.number("torque_scale", 1e-6, 1e6);
  c.rom_goal = root.number("rom_goal", 1e-6, 100);
  c.resolution = static_cast<int>(root.integer("output_resolution", 11, 100001));
  root.finish();
  return c;
}

int run(int argc, char** argv) {
  cli::ArgParser args("fuzzy_inference",
                      "Fuzzy pain estimation (two Mamdani blocks from .fis files) over DDS.");
  node::add_service_options(args, true);
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto cfg = load_config(file);
  fuzzy::EngineOptions options;
  options.resolution = cfg.resolution;
  auto model = std::make_unique<fuzzy::PainModel>(cfg.block1, cfg.block2, options);
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("fuzzy_inference", args.get("--log-level"));
  node::apply_rt_priority(args, *log);  // the EMG chain is on the latency budget
  node::install_signal_handlers();

  dds::Participant participant(node::participant_options(args, "fuzzy_inference"));
  node::HealthReporter health(participant, "fuzzy_inference");
  auto writer = participant.make_writer<msg::PainEstimate>(topics::kPainEstimate);
  std::mutex mutex;
  double torque = 0, rom_max = 0;
  std::uint64_t estimates = 0, refused_inputs = 0;
  msg::PainEstimate out;
  out.fis_hash(model->content_hash());

  auto joint_reader = participant.make_reader<msg::JointState>(
      topics::kJointState, {[&](const msg::JointState& js, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        if (static_cast<std::size_t>(cfg.torque_joint) < js.joints().size()) {
          const double t = js.joints()[static_cast<std::size_t>(cfg.torque_joint)].torque_nm();
          if (std::isfinite(t)) torque = std::abs(t) * cfg.torque_scale;
        }
        if (js.end_effector_sample() && std::isfinite(js.end_effector_position_m())) {
          rom_max = std::max(rom_max, js.end_effector_position_m());
        }
      }});
  auto event_reader = participant.make_reader<msg::SessionEvent>(
      topics::kSessionEvents, {[&](const msg::SessionEvent& e, const auto&) {
        if (e.kind() != msg::EVENT_SESSION_STARTED) return;
        std::lock_guard<std::mutex> lock(mutex);
        rom_max = 0;  // range of motion is counted per session
      }});
  auto features_reader = participant.make_reader<msg::EmgFeatures>(
      topics::kEmgFeatures, {[&](const msg::EmgFeatures& f, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        if (static_cast<std::size_t>(cfg.emg_channel) >= f.normalised().size()) {
          if (refused_inputs++ < 5)
            log->warn("features carry {} channels; configured channel {}", f.normalised().size(),
                      cfg.emg_channel);
          return;
        }
        const auto& n = f.normalised()[static_cast<std::size_t>(cfg.emg_channel)];
        fuzzy::PainInputs in{n.rms(),     n.ssi(),
                             n.v_order(), n.log(),
                             torque,      std::clamp(100.0 * rom_max / cfg.rom_goal, 0.0, 100.0)};
        fuzzy::PainEstimate est;
        if (model->estimate(in, est) != fuzzy::EvalStatus::kOk) {
          if (refused_inputs++ < 5)
            log->warn("non-finite input refused (features {})", f.sequence_number());
          return;
        }
        out.source_timestamp_ns(f.source_timestamp_ns());
        out.pain(est.pain);
        out.pain_class(to_msg(est.pain_class));
        out.contraction(est.contraction);
        out.input_rms(est.inputs_used[0]);
        out.input_ssi(est.inputs_used[1]);
        out.input_v_order(est.inputs_used[2]);
        out.input_log(est.inputs_used[3]);
        out.resistive_torque_nm(est.inputs_used[4]);
        out.range_of_motion_pct(est.inputs_used[5]);
        out.top_rules().clear();
        for (int block = 1; block <= 2; ++block) {
          for (const auto& r : block == 1 ? est.top_rules_block1 : est.top_rules_block2) {
            if (r.rule == 0) continue;
            msg::RuleFiring rf;
            rf.block(static_cast<std::uint16_t>(block));
            rf.rule(static_cast<std::uint16_t>(r.rule));
            rf.strength(r.strength);
            out.top_rules().push_back(rf);
          }
        }
        writer->write(out);
        ++estimates;
      }});

  log->info("running: {} + {} (hash {}), resolution {}", cfg.block1, cfg.block2,
            model->content_hash(), cfg.resolution);
  health.set_state(msg::HEALTH_OK);
  std::error_code ec;
  auto mtime1 = fs::last_write_time(cfg.block1, ec);
  auto mtime2 = fs::last_write_time(cfg.block2, ec);
  int ticks = 0;
  while (!node::shutdown_requested()) {
    std::this_thread::sleep_for(topics::kHeartbeatPeriod);
    if (++ticks % 10 == 0) {
      // Reload on change; a file that does not load is refused and the running model stays.
      const auto m1 = fs::last_write_time(cfg.block1, ec);
      const auto m2 = fs::last_write_time(cfg.block2, ec);
      if (!ec && (m1 != mtime1 || m2 != mtime2)) {
        mtime1 = m1;
        mtime2 = m2;
        try {
          auto fresh = std::make_unique<fuzzy::PainModel>(fuzzy::PainModel::from_text(
              config::read_text_file(cfg.block1), config::read_text_file(cfg.block2), cfg.block1,
              cfg.block2, options));
          std::lock_guard<std::mutex> lock(mutex);
          model = std::move(fresh);
          out.fis_hash(model->content_hash());
          health.set_state(msg::HEALTH_OK);
          log->info("reloaded the pain model (hash {})", model->content_hash());
        } catch (const std::exception& e) {
          health.set_state(msg::HEALTH_DEGRADED,
                           std::string("reload refused, previous model kept: ") + e.what());
          log->error("reload refused, previous model kept: {}", e.what());
        }
      }
    }
    std::uint64_t n;
    {
      std::lock_guard<std::mutex> lock(mutex);
      n = estimates;
    }
    health.publish(n, 0, 0, features_reader->sequence_gaps());
  }
  log->info("stopped after {} estimates", estimates);
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("fuzzy_inference", [&] { return rehab::run(argc, argv); });
}
