// The RehaStim 2 backend: ScienceMode 2 on a serial port (460 800 baud 8E1, no flow control), run
// by an I/O thread of its own so that the bridge's loop never waits on the line.
//
// The bridge's envelope, ramp and per-patient ceiling apply above it unchanged: apply() takes
// the bridge's outputs as they are. Fail safe: a port that cannot be opened, closes, stalls (no
// answer within 100 ms) or returns garbage, and any error the device reports, make fault() true
// at once, so the bridge switches every output off and disarms; the port is opened again and the
// device greeted anew (a restart of either side begins disarmed). Destruction sends
// StopChannelListMode and waits up to 100 ms for its answer.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/serial_port.hpp"
#include "rehab/sciencemode/rehastim2_master.hpp"
#include "rehab/stim/stimulator.hpp"

namespace rehab::stim {

struct Rehastim2Options {
  std::string port;  // e.g. /dev/ttyUSB0, or a fake device's pty
  sciencemode::Rehastim2Config protocol;
  std::chrono::milliseconds reopen_period{200};
  // Where the backend's log lines go (the bridge's logger); default: nowhere.
  std::function<void(const std::string&)> log;
};

class Rehastim2Stimulator : public Stimulator {
 public:
  static constexpr serial::Settings kLine{460800, 'E', 1, false};  // SM2-PDF §2.1 Table 4

  explicit Rehastim2Stimulator(Rehastim2Options options);
  ~Rehastim2Stimulator() override;
  void apply(const std::vector<ChannelOutput>& outputs) override;
  bool fault(std::string& reason) override;

  // For tests and the benchmark: what the device acknowledged, and the protocol's counters.
  std::vector<sciencemode::StimOutput> applied();
  sciencemode::Rehastim2Master::State state();
  sciencemode::Rehastim2Master::Counters counters();

 private:
  void run();
  double now_s() const;
  void close_port(const std::string& why);

  Rehastim2Options opt_;
  const std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
  std::mutex mutex_;  // guards master_ and wanted_
  sciencemode::Rehastim2Master master_;
  std::vector<sciencemode::StimOutput> wanted_;
  bool wanted_changed_ = false;
  std::unique_ptr<serial::Port> port_;  // the I/O thread's alone
  int wake_fd_ = -1;                    // eventfd: apply() wakes the I/O thread at once
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace rehab::stim
