// bench_devices: the time from the stimulator bridge's apply() to the fake device applying the
// change, through each serial backend (its I/O thread, the protocol's framing, the pty), p50 and
// p99; and, measured in the same run as the baseline, the pty alone carrying the same frame
// from one end to the other. The device side runs in a thread of this process on the pty's master.
#include <poll.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <mutex>
#include <thread>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/serial_port.hpp"
#include "rehab/devices/fake_stimulator.hpp"
#include "rehab/sciencemode/rehamove3_master.hpp"
#include "rehab/sciencemode/rehastim2_master.hpp"
#include "rehab/stim/serial_stimulator.hpp"

namespace {
using Clock = std::chrono::steady_clock;
namespace sm2 = rehab::sciencemode::sm2;

double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

void report(const char* what, std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) { return v[std::min(v.size() - 1, std::size_t(q * v.size()))]; };
  std::printf("%-44s n=%4zu  p50 %7.3f ms  p99 %7.3f ms  max %7.3f ms\n", what, v.size(), at(0.5),
              at(0.99), v.back());
}

double p(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(q * v.size()))];
}

}  // namespace

// The backend on a pty with the fake device in a thread that notes when what it applies changes:
// the time from apply() to that change, `n` times (alternately 20 and 21 mA on channel 1).
std::vector<double> through(std::unique_ptr<rehab::sciencemode::StimProtocol> protocol,
                            std::unique_ptr<rehab::devices::FakeStimulator> device,
                            rehab::serial::Settings line, int n) {
  std::vector<double> out_ms;
  rehab::serial::Pty pty;
  std::mutex mutex;
  Clock::time_point changed_at{};
  std::atomic<bool> stop{false};
  std::thread dev([&] {
    const auto t0 = Clock::now();
    std::uint8_t buf[512];
    while (!stop) {
      pollfd pf{pty.fd(), POLLIN, 0};
      ::poll(&pf, 1, 1);
      std::lock_guard<std::mutex> lock(mutex);
      const double now = std::chrono::duration<double>(Clock::now() - t0).count();
      auto out = device->tick(now);
      for (std::size_t k; (k = pty.read_some(buf, sizeof buf)) > 0;) {
        const auto a = device->on_bytes(buf, k, now);
        out.insert(out.end(), a.begin(), a.end());
      }
      if (device->take_changed()) changed_at = Clock::now();
      pty.write_all(out.data(), out.size());
    }
  });
  rehab::stim::SerialStimulatorOptions o;
  o.port = pty.slave_path();
  o.line = line;
  rehab::stim::SerialStimulator stim(std::move(protocol), o);
  std::string why;
  const auto until = Clock::now() + std::chrono::seconds(3);
  while (stim.fault(why) && Clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (stim.fault(why)) {
    std::fprintf(stderr, "bench_devices: the backend did not connect: %s\n", why.c_str());
  } else {
    std::vector<rehab::stim::ChannelOutput> out(8);
    for (int i = 0; i < n + 1; ++i) {
      out[1] = {20.0 + (i % 2), 35, 250};
      {
        std::lock_guard<std::mutex> lock(mutex);
        changed_at = {};
      }
      const auto t0 = Clock::now();
      stim.apply(out);
      Clock::time_point seen{};
      while (Clock::now() - t0 < std::chrono::seconds(1)) {
        {
          std::lock_guard<std::mutex> lock(mutex);
          seen = changed_at;
        }
        if (seen != Clock::time_point{}) break;
        std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
      if (seen == Clock::time_point{}) {
        std::fprintf(stderr, "bench_devices: change %d never applied\n", i);
        break;
      }
      if (i > 0) out_ms.push_back(ms(seen - t0));  // the first one also initialises
      // RehaStim 2 updates go at most once per main interval (28.5 ms at 35 Hz): wait past it.
      std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
  }
  stop = true;
  dev.join();
  return out_ms;
}

int main(int argc, char** argv) {
  rehab::cli::ArgParser args("bench_devices",
                             "Bridge command -> fake device applying it (RehaStim 2 backend on a\n"
                             "pty), against the pty alone carrying the same frame.");
  args.option("--samples", "N", "changes measured per case", std::string("200"));
  if (!args.parse(argc, argv)) return 0;
  const int n = std::stoi(args.get("--samples"));
  if (n < 10 || n > 100000) {
    std::fprintf(stderr, "bench_devices: --samples %d outside [10, 100000]\n", n);
    return 2;
  }

  // Baseline: the frame of one update, slave end to master end.
  std::vector<double> raw;
  {
    rehab::serial::Pty pty;
    rehab::serial::Port port(pty.slave_path(), rehab::stim::kRehastim2Line);
    const auto frame = sm2::encode(
        {1, 32, sm2::start_channel_list_data(std::vector<sm2::ChannelPulse>(8, {0, 250, 20}))});
    std::uint8_t buf[256];
    for (int i = 0; i < n; ++i) {
      const auto t0 = Clock::now();
      port.write_all(frame.data(), frame.size(), std::chrono::milliseconds(100));
      std::size_t got = 0;
      while (got < frame.size()) {
        pollfd pf{pty.fd(), POLLIN, 0};
        ::poll(&pf, 1, 100);
        got += pty.read_some(buf, sizeof buf);
      }
      raw.push_back(ms(Clock::now() - t0));
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }

  const auto rs2 = through(
      std::make_unique<rehab::sciencemode::Rehastim2Master>(rehab::sciencemode::Rehastim2Config{}),
      rehab::devices::make_fake_stimulator("rehastim2", {}), rehab::stim::kRehastim2Line, n);
  const auto rm3 = through(
      std::make_unique<rehab::sciencemode::Rehamove3Master>(rehab::sciencemode::Rehamove3Config{}),
      rehab::devices::make_fake_stimulator("rehamove3", {}), rehab::stim::kRehamove3Line, n);
  if (rs2.empty() || rm3.empty()) return 1;
  report("pty alone, one update frame (baseline)", raw);
  report("RehaStim 2: apply() -> device applies", rs2);
  report("RehaMove 3: apply() -> device applies", rm3);
  for (const auto& [name, v] :
       {std::pair<const char*, const std::vector<double>*>{"RehaStim 2", &rs2},
        {"RehaMove 3", &rm3}}) {
    std::printf("%s / baseline (same run): p50 %.1f, p99 %.1f\n", name, p(*v, 0.5) / p(raw, 0.5),
                p(*v, 0.99) / p(raw, 0.99));
  }
  return 0;
}
