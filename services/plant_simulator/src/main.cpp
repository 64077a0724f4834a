// plant_simulator: the simulated patient and devices as one process. It plays the EMG amplifier,
// the robot drive and the stimulator output stage for the services' simulated device backends.
#include <algorithm>
#include <cmath>
#include <mutex>

#include "rehab/common/node.hpp"
#include "rehab/plant/plant.hpp"

namespace rehab {
namespace {

// A real drive and stimulator stop on their own when their host link goes quiet; so does the model.
// 50 ms (5 of the bridges' 10 ms updates; a bridge's link writes a setpoint when it changes and at
// least every 15 ms): with a bridge that dies, the output stops within the 100 ms the system
// allows from any fault.
constexpr auto kLinkTimeout = std::chrono::milliseconds(50);

plant::DriveMode to_drive_mode(msg::RobotMode m) {
  switch (m) {
    case msg::ROBOT_RESIST:
      return plant::DriveMode::kResist;
    case msg::ROBOT_ASSIST:
      return plant::DriveMode::kAssist;
    case msg::ROBOT_RETURN_TO_START:
      return plant::DriveMode::kReturnToStart;
    case msg::ROBOT_SAFE:
      return plant::DriveMode::kSafe;
    case msg::ROBOT_HOLD:
      break;
  }
  return plant::DriveMode::kHold;
}

int run(int argc, char** argv) {
  cli::ArgParser args("plant_simulator",
                      "Simulated patient, EMG amplifier, robot drive and stimulator output stage.\n"
                      "Seeded and repeatable; publishes on the rehab/sim/* device topics.");
  node::add_service_options(args, true);
  if (!args.parse(argc, argv)) return 0;
  const auto config_file = args.get("--config");
  const auto json = config::load_json_file(config_file);
  auto cfg = plant::load_plant_config(config::JsonObject(json, config_file));
  if (node::check_only(args, config_file)) return 0;
  auto log = node::make_logger("plant_simulator", args.get("--log-level"));
  node::install_signal_handlers();
  node::apply_rt_priority(args, *log);  // before the participant: the DDS threads inherit it

  plant::Plant plant(cfg);
  dds::Participant participant(node::participant_options(args, "plant_simulator"));
  node::HealthReporter health(participant, "plant_simulator");

  std::mutex mutex;
  plant::DriveCommand drive;
  auto drive_time = SteadyClock::time_point{};
  std::vector<plant::StimChannelOutput> stim;
  auto stim_time = SteadyClock::time_point{};

  auto emg_writer = participant.make_writer<sim::SimEmgChunk>(topics::kSimEmg);
  auto sensor_writer = participant.make_writer<sim::SimRobotSensors>(topics::kSimRobotSensors);
  auto truth_writer = participant.make_writer<sim::SimTruth>(topics::kSimTruth);
  auto drive_reader = participant.make_reader<sim::SimRobotDrive>(
      topics::kSimRobotDrive, {[&](const sim::SimRobotDrive& d, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        drive.mode = to_drive_mode(d.mode());
        drive.target = d.target_position();
        drive.max_speed = d.max_speed();
        drive.resistance = d.resistance();
        drive_time = SteadyClock::now();
      }});
  // The simulated patient hears the therapist: during a calibration it relaxes (session state).
  bool calibrating = false;
  auto state_reader = participant.make_reader<msg::SessionState>(
      topics::kSessionState, {[&](const msg::SessionState& st, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        calibrating = st.phase() == msg::PHASE_CALIBRATING;
      }});
  auto stim_reader = participant.make_reader<sim::SimStimOutput>(
      topics::kSimStimOutput, {[&](const sim::SimStimOutput& s, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        stim.resize(s.amplitude().size());
        for (std::size_t i = 0; i < stim.size(); ++i) {
          stim[i].amplitude_ma = s.amplitude()[i];
          stim[i].frequency_hz = i < s.frequency_hz().size() ? s.frequency_hz()[i] : 0.0;
          stim[i].pulse_width_us = i < s.pulse_width_us().size() ? s.pulse_width_us()[i] : 0.0;
        }
        stim_time = SteadyClock::now();
      }});

  const double period_s = cfg.emg.chunk_samples / cfg.emg.sample_rate_hz;
  // Two wake-ups per update: on the even ones the amplifier's chunk is acquired and published (and
  // the physics advanced), on the odd ones, half an update later, the drive reports its encoders.
  // Written back to back, the encoder reading woke the robot bridge (SCHED_FIFO 20) just as the
  // gateway (15) woke for the chunk, and the bridge took the gateway's CPU: 70 µs more at p50 on
  // plant->gateway for the chunks an encoder write followed, measured in one bench run
  // (docs/latency.md). Real devices have clocks of their own; only a simulation lines them up.
  const auto update = std::chrono::nanoseconds(static_cast<std::int64_t>(period_s * 1e9));
  node::PeriodicLoop loop(update / 2);
  const auto first_deadline = loop.next_deadline();  // wake-up 1 (odd: the encoders)
  const auto sensor_every =
      static_cast<std::uint64_t>(std::max(1L, std::lround(1.0 / (period_s * cfg.encoder_rate_hz))));
  log->info("running: {} joint(s), EMG {} ch at {} Hz in chunks of {}, seed {}", cfg.joints.size(),
            cfg.emg.channels, cfg.emg.sample_rate_hz, cfg.emg.chunk_samples, cfg.seed);
  health.set_state(msg::HEALTH_OK);

  sim::SimEmgChunk chunk;
  chunk.sample_rate_hz(cfg.emg.sample_rate_hz);
  chunk.channel_count(static_cast<std::uint16_t>(cfg.emg.channels));
  chunk.adc_limit_uv(static_cast<float>(cfg.emg.adc_limit_uv));
  sim::SimRobotSensors sensors;
  sim::SimTruth truth;
  std::vector<float> emg;
  auto next_heartbeat = SteadyClock::now();
  auto next_truth = SteadyClock::now();
  bool drive_link_lost = true, stim_link_lost = true;
  int last_repetition = 0;
  constexpr int kMaxChunksPerWake = 400;  // 2 s of EMG at 1 kHz in chunks of 5
  // Sample i is acquired at clock_start + i / fs. The clock is placed so that the loop's even
  // wake-ups fall on the acquisition of each chunk's last sample: chunk j (samples jB .. jB+B-1)
  // ends at clock_start + (jB+B-1) / fs = the loop's 2(j+1)-th deadline.
  const auto clock_start =
      first_deadline + (update - update / 2) -
      std::chrono::duration_cast<SteadyClock::duration>(
          std::chrono::duration<double>((cfg.emg.chunk_samples - 1) / cfg.emg.sample_rate_hz));
  const std::int64_t clock_start_ns =
      now_ns() +
      std::chrono::duration_cast<std::chrono::nanoseconds>(clock_start - SteadyClock::now())
          .count();
  while (!node::shutdown_requested()) {
    loop.wait();
    const auto now = SteadyClock::now();
    // The index of the deadline this wake-up is for (1, 2, ...; a late one skips some).
    const auto tick =
        static_cast<std::uint64_t>((loop.next_deadline() - first_deadline) / (update / 2));
    {
      std::lock_guard<std::mutex> lock(mutex);
      const bool drive_lost = now - drive_time > kLinkTimeout;
      if (drive_lost != drive_link_lost) {
        log->info(drive_lost ? "robot drive link quiet: holding" : "robot drive link up");
        drive_link_lost = drive_lost;
      }
      plant.set_drive(drive);
      plant.set_drive_link_lost(drive_lost);
      const bool stim_lost = now - stim_time > kLinkTimeout;
      if (stim_lost != stim_link_lost) {
        log->info(stim_lost ? "stimulator link quiet: output off" : "stimulator link up");
        stim_link_lost = stim_lost;
      }
      plant.set_stimulation(stim_lost ? std::vector<plant::StimChannelOutput>{} : stim);
      if (calibrating != plant.calibrating()) {
        log->info(calibrating
                      ? "calibration: the patient relaxes and lets the stimulation move the limb"
                      : "calibration over");
        plant.set_calibrating(calibrating);
      }
    }
    // The amplifier's sample clock is steady: a late wake-up (a loaded host) publishes the chunks
    // that were acquired meanwhile, stamped with their own acquisition time, so the EMG keeps its
    // rate in wall-clock time (a rest segment holds all its samples). Bounded per wake-up.
    // As a real amplifier does, a chunk is published once its last sample has been acquired:
    // `acquired` samples have been, the newest at clock_start + (acquired - 1) / fs.
    // (1e-3 of a sample of tolerance, so a wake-up on the instant itself counts it despite
    // rounding.)
    const auto acquired = static_cast<std::uint64_t>(
        std::chrono::duration<double>(SteadyClock::now() - clock_start).count() *
            cfg.emg.sample_rate_hz +
        1.001);
    for (int k = 0;
         k < kMaxChunksPerWake &&
         plant.emg_samples() + static_cast<std::uint64_t>(cfg.emg.chunk_samples) <= acquired;
         ++k) {
      const auto first_index = plant.emg_samples();
      emg.clear();
      plant.advance(period_s, emg);
      chunk.source_timestamp_ns(clock_start_ns +
                                static_cast<std::int64_t>(static_cast<double>(first_index) * 1e9 /
                                                          cfg.emg.sample_rate_hz));
      chunk.first_sample_index(first_index);
      chunk.samples_per_channel(
          static_cast<std::uint32_t>(emg.size() / static_cast<std::size_t>(cfg.emg.channels)));
      chunk.samples_uv(emg);
      emg_writer->write(chunk);
    }
    if (plant.repetition() != last_repetition) {
      last_repetition = plant.repetition();
      log->info("repetition {} starts: patient behaviour '{}'", last_repetition,
                plant::to_string(plant.behaviour()));
    }

    // The drive reports at its encoder rate, half an update after the chunk: every
    // `sensor_every`-th odd wake-up.
    if (tick % 2 == 1 && (tick / 2) % sensor_every == 0) {
      const auto readings = plant.joints();
      sensors.position().resize(readings.size());
      sensors.velocity().resize(readings.size());
      sensors.motor_current_a().resize(readings.size());
      for (std::size_t i = 0; i < readings.size(); ++i) {
        sensors.position()[i] = readings[i].position;
        sensors.velocity()[i] = readings[i].velocity;
        sensors.motor_current_a()[i] = readings[i].motor_current_a;
      }
      // The fault tests' device fault: the drive reports one (the robot bridge must go SAFE).
      sensors.fault(fault::device_fault_armed());
      sensors.fault_reason(sensors.fault() ? "drive fault (fault hook)" : "");
      sensors.source_timestamp_ns(0);
      sensor_writer->write(sensors);
    }

    if (now >= next_truth) {
      next_truth = now + std::chrono::milliseconds(50);
      truth.source_timestamp_ns(0);
      truth.voluntary_activation(plant.voluntary_activation());
      truth.fes_activation(plant.fes_activation());
      truth.true_pain(plant.true_pain());
      truth.behaviour(plant::to_string(plant.behaviour()));
      truth.repetition(static_cast<std::uint32_t>(plant.repetition()));
      truth_writer->write(truth);
    }
    if (now >= next_heartbeat) {
      next_heartbeat = now + topics::kHeartbeatPeriod;
      health.publish(loop.count(), loop.take_max_period_ms(), loop.overruns(),
                     drive_reader->sequence_gaps() + stim_reader->sequence_gaps());
    }
  }
  log->info("stopping after {:.1f} s of simulated time", plant.time_s());
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("plant_simulator", [&] { return rehab::run(argc, argv); });
}
