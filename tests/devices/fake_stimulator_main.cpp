// fake_stimulator: a stimulator of the project's own on a pseudo-terminal, "device" in its
// configuration: "rehastim2" speaks the device side of ScienceMode 2 (fake_rehastim2.hpp:
// greeting, acknowledgements, limits, the 1.2 s watchdog), "rehamove3" the ScienceMode 4 mid level
// (fake_rehamove3.hpp: Ml_Init first, results, the 2 s watchdog). It drives the plant simulator's
// output stage with what it applies, so a whole simulated session runs with the real protocol
// stack in the loop.
//
// Every change of what it applies is printed as one line,
//   applied t_ns=<CLOCK_MONOTONIC ns> max_ma=<largest current> ch=<mA,...>
// and every device event as "event t_ns=<ns> <text>", for the tests to time against.
// With --control-stdin it takes, one per line: "error switch|electrode|module" (a stimulation
// error), "unplug" (the master end closed: a pulled cable; the device goes on until its watchdog
// stops it), "plug" (a new pty at the same link), "stall" / "resume" (it stops reading and
// answering), "garbage N" (N random bytes).
#include <poll.h>
#include <unistd.h>

#include <cstdio>
#include <random>
#include <sstream>

#include "rehab/common/change_gate.hpp"
#include "rehab/common/config.hpp"
#include "rehab/common/node.hpp"
#include "rehab/common/serial_port.hpp"
#include "rehab/devices/fake_stimulator.hpp"

namespace rehab {
namespace {

long long mono_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

int run(int argc, char** argv) {
  cli::ArgParser args(
      "fake_stimulator",
      "A fake stimulator (RehaStim 2 or RehaMove 3, the device side of its protocol)\n"
      "on a pseudo-terminal, driving the plant simulator's output stage with what it\n"
      "applies.");
  node::add_service_options(args, true);
  args.flag("--control-stdin", "take fault commands on standard input (see the source's header)");
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  const auto kind = root.choice("device", {"rehastim2", "rehamove3"});
  const auto link = root.string("link");
  devices::FakeLimits limits;
  limits.watchdog_s = root.optional_number("watchdog_ms", 100, 10000).value_or(0) / 1000.0;
  limits.max_current_ma =
      static_cast<int>(root.optional_integer("max_current_ma", 1, 130).value_or(0));
  root.finish();
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("fake_stimulator", args.get("--log-level"));
  node::install_signal_handlers();

  auto pty = std::make_unique<serial::Pty>(link);
  std::printf("event t_ns=%lld pty %s linked at %s\n", mono_ns(), pty->slave_path().c_str(),
              link.c_str());
  std::fflush(stdout);
  dds::Participant participant(node::participant_options(args, "fake_stimulator"));
  node::HealthReporter health(participant, "fake_stimulator");
  auto writer = participant.make_writer<sim::SimStimOutput>(topics::kSimStimOutput);
  sim::SimStimOutput sample;
  // As the simulated backend: the output stage switches off after 50 ms without a sample.
  dds::ChangeGate<sim::SimStimOutput> gate{std::chrono::milliseconds(15)};
  auto device = devices::make_fake_stimulator(kind, limits);
  const auto t0 = std::chrono::steady_clock::now();
  const auto now_s = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const bool control = args.get_flag("--control-stdin");
  bool stalled = false;
  std::mt19937 rng(7);
  std::string line_buf;
  health.set_state(msg::HEALTH_OK);
  auto next_heartbeat = std::chrono::steady_clock::now();
  std::uint8_t buf[512];
  while (!node::shutdown_requested()) {
    pollfd fds[2] = {{pty ? pty->fd() : -1, POLLIN, 0}, {control ? 0 : -1, POLLIN, 0}};
    ::poll(fds, 2, 1);
    const double now = now_s();
    std::vector<std::uint8_t> out;
    if (pty && pty->open() && !stalled) {
      for (std::size_t n; (n = pty->read_some(buf, sizeof buf)) > 0;) {
        const auto a = device->on_bytes(buf, n, now);
        out.insert(out.end(), a.begin(), a.end());
      }
    }
    if (!stalled) {
      const auto t = device->tick(now);
      out.insert(out.end(), t.begin(), t.end());
    } else {
      device->tick(now);  // stalled on the line, the device's watchdog still runs
    }
    if (control && (fds[1].revents & POLLIN)) {
      char c[256];
      const auto n = ::read(0, c, sizeof c);
      if (n > 0) line_buf.append(c, static_cast<std::size_t>(n));
      for (std::size_t eol; (eol = line_buf.find('\n')) != std::string::npos;) {
        std::istringstream cmd(line_buf.substr(0, eol));
        line_buf.erase(0, eol + 1);
        std::string verb, arg;
        cmd >> verb >> arg;
        if (verb == "error") {
          const auto e = device->inject(arg, now);
          out.insert(out.end(), e.begin(), e.end());
        } else if (verb == "unplug" && pty) {
          pty->close();
        } else if (verb == "plug") {
          pty.reset();
          pty = std::make_unique<serial::Pty>(link);
        } else if (verb == "stall") {
          stalled = true;
        } else if (verb == "resume") {
          stalled = false;
        } else if (verb == "garbage") {
          const int count = arg.empty() ? 16 : std::stoi(arg);
          for (int i = 0; i < count; ++i) out.push_back(static_cast<std::uint8_t>(rng()));
        }
        std::printf("event t_ns=%lld control: %s %s\n", mono_ns(), verb.c_str(), arg.c_str());
      }
    }
    if (!out.empty() && pty && !stalled) pty->write_all(out.data(), out.size());
    for (const auto& e : device->take_events())
      std::printf("event t_ns=%lld %s (%s)\n", mono_ns(), e.c_str(), device->state().c_str());
    const auto& o = device->outputs();
    sample.amplitude().resize(o.size());
    sample.frequency_hz().resize(o.size());
    sample.pulse_width_us().resize(o.size());
    for (std::size_t i = 0; i < o.size(); ++i) {
      sample.amplitude()[i] = o[i].amplitude_ma;
      sample.frequency_hz()[i] = o[i].frequency_hz;
      sample.pulse_width_us()[i] = o[i].pulse_width_us;
    }
    if (device->take_changed()) {
      double max_ma = 0;
      std::string ch;
      for (const auto& c : o) {
        max_ma = std::max(max_ma, c.amplitude_ma);
        ch += (ch.empty() ? "" : ",") + std::to_string(static_cast<int>(c.amplitude_ma));
      }
      std::printf("applied t_ns=%lld max_ma=%g ch=%s\n", mono_ns(), max_ma, ch.c_str());
    }
    std::fflush(stdout);
    if (gate.should_write(sample, SteadyClock::now())) writer->write(sample);
    if (std::chrono::steady_clock::now() >= next_heartbeat) {
      next_heartbeat = std::chrono::steady_clock::now() + topics::kHeartbeatPeriod;
      health.publish(0, 0, 0, 0);
    }
  }
  log->info("stopped ({} valid packets, {} frames dropped)", device->valid_packets(),
            device->rejected_frames());
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("fake_rehastim2", [&] { return rehab::run(argc, argv); });
}
