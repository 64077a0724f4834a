// stimulator_bridge: drives the stimulator through a Stimulator backend within the device and
// patient envelope, publishes the actual output of every channel, and switches off on its own.
#include <mutex>

#include "rehab/common/change_gate.hpp"
#include "rehab/common/node.hpp"
#include "rehab/common/safe_cause.hpp"
#include "rehab/common/writer_binding.hpp"
#include "rehab/stim/stimulator.hpp"

namespace rehab {
namespace {

int run(int argc, char** argv) {
  cli::ArgParser args(
      "stimulator_bridge",
      "Stimulator bridge: device profile and per-patient amplitude ceiling, ramped\n"
      "amplitude, immediate switch-off on timeout, lost commander or emergency stop.");
  node::add_service_options(args, true);
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto json = config::load_json_file(file);
  auto cfg = stim::load_stim_config(config::JsonObject(json, file));
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("stimulator_bridge", args.get("--log-level"));
  node::install_signal_handlers();
  node::apply_rt_priority(args, *log);  // before the participant: the DDS threads inherit it

  dds::Participant participant(node::participant_options(args, "stimulator_bridge"));
  node::HealthReporter health(participant, "stimulator_bridge");
  auto device =
      stim::make_stimulator(cfg, participant, [log, backend = cfg.backend](const std::string& l) {
        const bool bad = l.rfind("device fault", 0) == 0 || l.rfind("link lost", 0) == 0;
        log->log(bad ? spdlog::level::warn : spdlog::level::info, "{}: {}", backend, l);
      });
  stim::StimBridgeCore core(cfg);
  dds::WriterBinding binding;  // the coordinator whose commands it takes (writer_binding.hpp)
  std::mutex mutex;
  const auto t0 = SteadyClock::now();
  const auto now_s = [&] { return std::chrono::duration<double>(SteadyClock::now() - t0).count(); };
  auto safety_writer = participant.make_writer<msg::SafetyEvent>(topics::kSafetyEvents);
  auto status_writer = participant.make_writer<msg::StimulatorStatus>(topics::kStimStatus);
  msg::StimulatorStatus status;
  status.amplitude_unit(cfg.profile.unit());
  std::string last_reason = core.safe_reason();
  // The status is written on every event (a command, whose sequence number it acknowledges; a lost
  // stream; an emergency stop; a calibration) and on a tick only when it changed (a ramp, a
  // timeout) or 50 ms after the last one (readers' deadline: 100 ms).
  dds::ChangeGate<msg::StimulatorStatus> status_gate(std::chrono::milliseconds(50));

  // With the mutex held: apply the output now and publish the status, so "off" is visible at once.
  const auto apply_now = [&](bool event) {
    const auto& out = core.update(now_s());
    device->apply(out);
    status.source_timestamp_ns(0);
    status.mode(core.mode());
    status.armed(core.armed());
    status.outputs().resize(out.size());
    for (std::size_t i = 0; i < out.size(); ++i) {
      auto& o = status.outputs()[i];
      o.channel(static_cast<std::uint16_t>(i));
      o.amplitude(out[i].amplitude);
      o.frequency_hz(out[i].frequency_hz);
      o.pulse_width_us(out[i].pulse_width_us);
    }
    status.last_command_sequence(core.last_command_sequence());
    status.safe_reason(core.safe_reason());
    status.safe_cause(core.safe_cause());
    status.rejected_commands(core.rejected());
    status.amplitude_ceiling(core.ceilings());
    status.estop_latched(core.estopped());
    status.foreign_samples(binding.foreign_samples());
    if (status_gate.should_write(status, SteadyClock::now(), event)) status_writer->write(status);
    if (core.safe_reason() != last_reason) {
      const std::string previous = last_reason;
      last_reason = core.safe_reason();
      // Armed again (a therapist's start, resume or reset re-armed it): the safe state is over.
      if (last_reason.empty() && !previous.empty() && core.armed()) {
        log->info("armed again (the safe state was: {})", previous);
        msg::SafetyEvent ev;
        ev.kind(msg::SAFETY_CLEARED);
        ev.source("stimulator_bridge");
        ev.subject("stimulator");
        ev.reason("armed again by command " + std::to_string(core.last_command_sequence()) +
                  " (was: " + previous + ")");
        safety_writer->write(ev);
      }
      if (const auto kind = safety::event_kind(core.safe_cause()); !last_reason.empty() && kind) {
        log->warn("output off: {}", last_reason);
        msg::SafetyEvent ev;
        ev.kind(*kind);
        ev.source("stimulator_bridge");
        ev.subject("stimulator");
        ev.reason(last_reason);
        safety_writer->write(ev);
      }
    }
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
    health.report_security_event(std::string("stimulator ") + stream, dds::to_string(writer),
                                 std::string(stream) + " refused: " + why +
                                     (who.empty() ? "" : " (announced identity " + who + ")"));
  };
  auto command_reader = participant.make_reader<msg::StimulationCommand>(
      topics::kStimCommand,
      {[&](const msg::StimulationCommand& c, const dds::fdds::SampleInfo& info) {
         std::lock_guard<std::mutex> lock(mutex);
         const auto verdict = binding.check(dds::guid_of(info.publication_handle));
         if (verdict == dds::WriterBinding::Verdict::kForeign) {
           refuse_foreign(
               "command", info,
               "a second command writer while bound to " + dds::to_string(*binding.writer()));
           apply_now(false);  // nothing changed but the count: the status gate decides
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
             log->warn("command {} refused: {}", c.sequence_number(), why);
             last_refusal = why;
             refusals_since_log = 0;
           }
         } else {
           last_refusal.clear();
           if (!was_armed) log->info("armed by command {}", c.sequence_number());
         }
         apply_now(true);
       },
       nullptr,
       [&](std::uint32_t) {
         std::lock_guard<std::mutex> lock(mutex);
         core.on_command_stream_lost("command deadline missed (no command for 50 ms)",
                                     msg::SAFE_COMMAND_TIMEOUT);
         apply_now(true);
       },
       nullptr,
       // Only the bound writer's loss counts (a foreign writer that leaves changes nothing); the
       // next writer to command binds, disarmed, and needs a therapist's arm.
       [&](const dds::fdds::InstanceHandle_t& writer) {
         std::lock_guard<std::mutex> lock(mutex);
         if (!binding.release(dds::guid_of(writer))) return;
         log->warn("command writer {} lost", dds::to_string(dds::guid_of(writer)));
         core.on_command_stream_lost("command writer liveliness lost",
                                     msg::SAFE_COMMAND_STREAM_LOST);
         apply_now(true);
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
        apply_now(true);
      }});

  // The per-patient ceiling of the FES channels from the session's calibration (latched topic, so a
  // restarted bridge takes the current one).
  auto calibration_reader = participant.make_reader<msg::SessionCalibration>(
      topics::kSessionCalibration,
      {[&](const msg::SessionCalibration& c, const dds::fdds::SampleInfo& info) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!binding.from_bound_participant(dds::guid_of(info.publication_handle))) {
          // Also before any command: the latched record of a coordinator not yet bound. A ceiling
          // is only ever lowered then, never raised, whoever wrote it.
          bool lowers = true;
          for (const auto ch : c.fes_channels()) {
            lowers = lowers && ch < core.ceilings().size() &&
                     c.amplitude_ceiling_ma() <= core.ceiling(ch);
          }
          if (binding.bound() || !lowers) {
            refuse_foreign(
                "calibration record", info,
                binding.bound()
                    ? "a record from a writer that is not the coordinator the bridge is bound to"
                    : "it would raise a ceiling before any coordinator commanded");
            apply_now(false);
            return;
          }
        }
        const bool calibrating =
            c.status() == msg::CALIBRATION_REST || c.status() == msg::CALIBRATION_FES;
        for (const auto ch : c.fes_channels()) {
          std::string why;
          const bool ok = core.set_patient_ceiling(ch, c.amplitude_ceiling_ma(), calibrating, why);
          if (!ok || !why.empty()) {
            log->warn("calibration {}: ceiling {} {} for channel {}: {}", c.calibration(),
                      c.amplitude_ceiling_ma(), cfg.profile.amplitude_unit, ch, why);
          } else {
            log->info("calibration {}: channel {} ceiling now {} {}", c.calibration(), ch,
                      core.ceiling(ch), cfg.profile.amplitude_unit);
          }
        }
        apply_now(true);
      }});

  node::PeriodicLoop loop(std::chrono::milliseconds(10));
  auto next_heartbeat = SteadyClock::now();
  health.set_state(msg::HEALTH_OK);
  log->info("running: profile {} ({} ch, max {} {}), ramp {} {}/s, timeout {} ms; disarmed",
            cfg.profile.name, cfg.profile.channels, cfg.profile.max_amplitude,
            cfg.profile.amplitude_unit, cfg.ramp_rate_per_s, cfg.profile.amplitude_unit,
            cfg.command_timeout_s * 1000);
  while (!node::shutdown_requested()) {
    loop.wait();
    {
      std::lock_guard<std::mutex> lock(mutex);
      std::string fault_reason;
      const bool device_fault = device->fault(fault_reason);
      core.set_device_fault(device_fault, fault_reason);
      // The heartbeat says so too: the watchdog treats a reported fault as a safety stop.
      if (device_fault != (health.state() == msg::HEALTH_FAULT)) {
        health.set_state(device_fault ? msg::HEALTH_FAULT : msg::HEALTH_OK,
                         device_fault ? "device fault: " + fault_reason : "");
      }
      apply_now(false);
    }
    if (SteadyClock::now() >= next_heartbeat) {
      next_heartbeat = SteadyClock::now() + topics::kHeartbeatPeriod;
      health.publish(loop.count(), loop.take_max_period_ms(), loop.overruns(),
                     command_reader->sequence_gaps());
    }
  }
  {
    std::lock_guard<std::mutex> lock(mutex);
    core.on_command_stream_lost("bridge shutting down", msg::SAFE_SHUTDOWN);
    for (int i = 0; i < 3; ++i) apply_now(true);
  }
  log->info("stopped: every output at 0");
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("stimulator_bridge", [&] { return rehab::run(argc, argv); });
}
