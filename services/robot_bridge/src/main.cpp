// robot_bridge: drives the robot through a RobotDevice backend, publishes joint state and status,
// and holds on its own when its commands stop, become invalid, or an emergency stop arrives.
#include <cmath>
#include <mutex>

#include "rehab/common/change_gate.hpp"
#include "rehab/common/node.hpp"
#include "rehab/common/safe_cause.hpp"
#include "rehab/common/writer_binding.hpp"
#include "rehab/robot/robot_device.hpp"

namespace rehab {
namespace {

int run(int argc, char** argv) {
  cli::ArgParser args("robot_bridge",
                      "Robot bridge: device envelope, joint state (T = Kt*I, 50 Hz smoothed\n"
                      "end-effector velocity) and fail-safe hold on its own.");
  node::add_service_options(args, true);
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  auto cfg = robot::load_robot_config(root);
  const auto backend = cfg.backend;
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("robot_bridge", args.get("--log-level"));
  node::install_signal_handlers();
  node::apply_rt_priority(args, *log);  // before the participant: the DDS threads inherit it

  dds::Participant participant(node::participant_options(args, "robot_bridge"));
  node::HealthReporter health(participant, "robot_bridge");
  auto device = robot::make_robot_device(cfg, participant, [log, backend](const std::string& l) {
    const bool bad = l.rfind("device fault", 0) == 0 || l.rfind("link lost", 0) == 0;
    log->log(bad ? spdlog::level::warn : spdlog::level::info, "{}: {}", backend, l);
  });
  robot::RobotBridgeCore core(cfg);
  dds::WriterBinding binding;  // the coordinator whose commands it takes (writer_binding.hpp)
  std::mutex mutex;
  robot::DeviceReading reading;
  const auto t0 = SteadyClock::now();
  const auto now_s = [&] { return std::chrono::duration<double>(SteadyClock::now() - t0).count(); };

  auto safety_writer = participant.make_writer<msg::SafetyEvent>(topics::kSafetyEvents);
  std::string last_reason = core.safe_reason();
  // Called with the mutex held whenever the core may have changed its mind: applies at once
  // (event-driven: a lost stream or an E-stop does not wait for the next loop tick).
  const auto apply_now = [&] {
    const auto sp = core.update(now_s(), reading);
    device->apply(sp);
    if (core.safe_reason() != last_reason) {
      const std::string previous = last_reason;
      last_reason = core.safe_reason();
      // Armed again (a therapist's start, resume or reset re-armed it): the safe state is over.
      if (last_reason.empty() && !previous.empty() && core.armed()) {
        log->info("armed again (the safe state was: {})", previous);
        msg::SafetyEvent ev;
        ev.kind(msg::SAFETY_CLEARED);
        ev.source("robot_bridge");
        ev.subject("robot");
        ev.reason("armed again by command " + std::to_string(core.last_command_sequence()) +
                  " (was: " + previous + ")");
        safety_writer->write(ev);
      }
      if (const auto kind = safety::event_kind(core.safe_cause()); !last_reason.empty() && kind) {
        log->warn("safe state: {} ({})", last_reason, sp.mode == msg::ROBOT_SAFE ? "SAFE" : "HOLD");
        msg::SafetyEvent ev;
        ev.kind(*kind);
        ev.source("robot_bridge");
        ev.subject("robot");
        ev.reason(last_reason);
        safety_writer->write(ev);
      }
    }
  };

  auto status_writer = participant.make_writer<msg::RobotStatus>(topics::kRobotStatus);
  msg::RobotStatus status;
  bool have_reading = false;
  // Written on every event (a command, whose sequence number it acknowledges; a lost stream; an
  // emergency stop) and on a tick only when it changed (at start, at target, a timeout) or 50 ms
  // after the last one (readers' deadline: 100 ms).
  dds::ChangeGate<msg::RobotStatus> status_gate(std::chrono::milliseconds(50));
  // With the mutex held: the status of what was just applied.
  const auto publish_status = [&](bool event) {
    status.source_timestamp_ns(0);
    status.mode(core.mode());
    status.armed(core.armed());
    status.at_start(have_reading && core.at_start(reading));
    status.at_target(have_reading && core.at_target(reading));
    status.last_command_sequence(core.last_command_sequence());
    status.safe_reason(core.safe_reason());
    status.safe_cause(core.safe_cause());
    status.rejected_commands(core.rejected());
    status.estop_latched(core.estopped());
    status.foreign_samples(binding.foreign_samples());
    if (status_gate.should_write(status, SteadyClock::now(), event)) status_writer->write(status);
  };

  std::string last_refusal;
  int refusals_since_log = 0;
  // With the mutex held: a sample of `stream` from a writer the bridge does not take it from.
  const auto refuse_foreign = [&](const char* stream, const dds::fdds::SampleInfo& info,
                                  const std::string& why) {
    const auto writer = dds::guid_of(info.publication_handle);
    if (std::string(stream) != "command")
      binding.count_foreign();  // a command was counted by check()
    if (!binding.first_offence(writer)) return;
    const auto who = participant.announced_identity(writer.guidPrefix);
    log->error("{} from writer {} ({}) refused: {}", stream, dds::to_string(writer),
               who.empty() ? "unknown identity" : "announced identity " + who, why);
    health.report_security_event(std::string("robot ") + stream, dds::to_string(writer),
                                 std::string(stream) + " refused: " + why +
                                     (who.empty() ? "" : " (announced identity " + who + ")"));
  };
  auto command_reader = participant.make_reader<msg::RobotCommand>(
      topics::kRobotCommand,
      {[&](const msg::RobotCommand& c, const dds::fdds::SampleInfo& info) {
         std::lock_guard<std::mutex> lock(mutex);
         const auto verdict = binding.check(dds::guid_of(info.publication_handle));
         if (verdict == dds::WriterBinding::Verdict::kForeign) {
           refuse_foreign(
               "command", info,
               "a second command writer while bound to " + dds::to_string(*binding.writer()));
           publish_status(false);
           return;
         }
         if (verdict == dds::WriterBinding::Verdict::kBound) {
           log->info("commands taken from writer {} from now on",
                     dds::to_string(*binding.writer()));
         }
         std::string why;
         const bool was_armed = core.armed();
         if (!core.on_command(c, now_s(), why)) {
           // Log when the reason changes (and every 500th), never every cycle.
           if (why != last_refusal || ++refusals_since_log >= 500) {
             log->warn("command {} rejected: {} ({} out of envelope so far)", c.sequence_number(),
                       why, core.rejected());
             last_refusal = why;
             refusals_since_log = 0;
           }
         } else {
           last_refusal.clear();
           if (!was_armed) log->info("armed by command {}", c.sequence_number());
         }
         apply_now();
         // Event-driven, like the stimulator's: the command's effect is visible without waiting
         // for the next tick.
         publish_status(true);
       },
       nullptr,
       [&](std::uint32_t) {
         std::lock_guard<std::mutex> lock(mutex);
         core.on_command_stream_lost("command deadline missed (no command for 50 ms)",
                                     msg::SAFE_COMMAND_TIMEOUT);
         apply_now();
         publish_status(true);
       },
       nullptr,
       // Only the bound writer's loss counts (a foreign writer that leaves changes nothing).
       [&](const dds::fdds::InstanceHandle_t& writer) {
         std::lock_guard<std::mutex> lock(mutex);
         if (!binding.release(dds::guid_of(writer))) return;
         log->warn("command writer {} lost", dds::to_string(dds::guid_of(writer)));
         core.on_command_stream_lost("command writer liveliness lost",
                                     msg::SAFE_COMMAND_STREAM_LOST);
         apply_now();
         publish_status(true);
       }});
  // Engaged by any writer; reset only by the bound coordinator, and only after the latest stop.
  dds::EstopGate estop_gate;
  auto estop_reader = participant.make_reader<msg::EmergencyStop>(
      topics::kEmergencyStop, {[&](const msg::EmergencyStop& e, const dds::fdds::SampleInfo& info) {
        std::lock_guard<std::mutex> lock(mutex);
        switch (estop_gate.check(e.engaged(), e.source_timestamp_ns(),
                                 dds::guid_of(info.publication_handle), binding)) {
          case dds::EstopGate::Verdict::kEngage:
            core.on_emergency_stop(true, e.issuer() + ": " + e.reason());
            break;
          case dds::EstopGate::Verdict::kForeign:
            refuse_foreign(
                "emergency-stop reset", info,
                "a reset from a writer that is not the coordinator the bridge is bound to");
            break;
          case dds::EstopGate::Verdict::kStale:
            log->warn("emergency-stop reset by {} older than the latest stop: the stop stays",
                      e.issuer());
            break;
          case dds::EstopGate::Verdict::kReset:
            core.on_emergency_stop(false, e.issuer() + ": " + e.reason());
            log->info("emergency stop reset by {}", e.issuer());
            break;
        }
        apply_now();
        publish_status(true);
      }});
  auto joint_writer = participant.make_writer<msg::JointState>(topics::kJointState);

  const double period = 1.0 / cfg.joint_state_rate_hz;
  node::PeriodicLoop loop(std::chrono::nanoseconds(static_cast<std::int64_t>(period * 1e9)));
  const int ee_every = std::max(1, static_cast<int>(std::lround(cfg.joint_state_rate_hz / 50.0)));
  robot::EndEffectorVelocity ee_velocity;
  msg::JointState js;
  js.joints().resize(cfg.joints.size());
  for (std::size_t i = 0; i < cfg.joints.size(); ++i) js.joints()[i].name(cfg.joints[i].name);
  auto next_heartbeat = SteadyClock::now();
  health.set_state(msg::HEALTH_OK);
  log->info("running: {} ({} joints), backend {}, command timeout {} ms; disarmed", cfg.device,
            cfg.joints.size(), backend, cfg.command_timeout_s * 1000);
  while (!node::shutdown_requested()) {
    loop.wait();
    {
      std::lock_guard<std::mutex> lock(mutex);
      have_reading = device->read(reading);
      apply_now();
      // A device fault is in the heartbeat too: the watchdog treats it as a safety stop.
      const bool device_fault = have_reading && reading.fault;
      if (device_fault != (health.state() == msg::HEALTH_FAULT)) {
        health.set_state(device_fault ? msg::HEALTH_FAULT : msg::HEALTH_OK,
                         device_fault ? "device fault: " + reading.fault_reason : "");
      }
      publish_status(false);
    }
    if (have_reading && reading.position.size() >= cfg.joints.size()) {
      js.source_timestamp_ns(0);
      for (std::size_t i = 0; i < cfg.joints.size(); ++i) {
        auto& j = js.joints()[i];
        j.position(reading.position[i]);
        j.velocity(i < reading.velocity.size() ? reading.velocity[i] : 0.0);
        j.motor_current_a(i < reading.motor_current_a.size() ? reading.motor_current_a[i] : 0.0);
        j.torque_nm(core.torque(i, j.motor_current_a()));
      }
      const bool ee_sample = loop.count() % static_cast<std::uint64_t>(ee_every) == 0;
      js.end_effector_sample(ee_sample);
      if (ee_sample) {
        const double ee = reading.position[0] * cfg.path_scale;
        js.end_effector_position_m(ee);
        if (std::isfinite(ee)) {
          js.end_effector_velocity_m_s(ee_velocity.push(ee, period * ee_every));
        } else {
          // A broken reading (already a device fault) must not poison the moving average for good.
          js.end_effector_velocity_m_s(ee);
          ee_velocity = robot::EndEffectorVelocity{};
        }
      }
      joint_writer->write(js);
    }
    if (SteadyClock::now() >= next_heartbeat) {
      next_heartbeat = SteadyClock::now() + topics::kHeartbeatPeriod;
      health.publish(loop.count(), loop.take_max_period_ms(), loop.overruns(),
                     command_reader->sequence_gaps());
    }
  }
  // Leave the robot holding, explicitly — not merely by going quiet.
  {
    std::lock_guard<std::mutex> lock(mutex);
    core.on_command_stream_lost("bridge shutting down", msg::SAFE_SHUTDOWN);
    robot::DriveSetpoint hold;
    hold.mode = msg::ROBOT_HOLD;
    for (int i = 0; i < 3; ++i) device->apply(hold);
  }
  log->info("stopped: robot commanded to hold");
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("robot_bridge", [&] { return rehab::run(argc, argv); });
}
