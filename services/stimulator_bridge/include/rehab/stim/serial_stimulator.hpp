// A stimulator on a serial port: one I/O thread of its own runs a protocol's PC side
// (sciencemode::StimProtocol: the RehaStim 2's ScienceMode 2, the RehaMove 3's ScienceMode 4
// mid-level) on the port, so that the bridge's loop never waits on the line.
//
// The bridge's envelope, ramp and per-patient ceiling apply above it unchanged: apply() takes
// the bridge's outputs as they are. Fail safe: a port that cannot be opened, closes, stalls or
// returns garbage, and any error the device reports, make fault() true at once (the protocol says
// why), so the bridge switches every output off and disarms; the port is opened again (every
// reopen_period) and the device initialised anew. Destruction sends the protocol's stop and waits
// up to 100 ms for its answer.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/serial_link.hpp"
#include "rehab/sciencemode/protocol.hpp"
#include "rehab/stim/stimulator.hpp"

namespace rehab::stim {

using SerialStimulatorOptions = serial::LinkOptions;

// The line settings of the devices (../shared/devices/README.md).
constexpr serial::Settings kRehastim2Line{460800, 'E', 1, false};  // SM2-PDF §2.1 Table 4
constexpr serial::Settings kRehamove3Line{3000000, 'N', 2, true};  // libsmpt's serial port

class SerialStimulator : public Stimulator {
 public:
  SerialStimulator(std::unique_ptr<sciencemode::StimProtocol> protocol,
                   SerialStimulatorOptions options);
  ~SerialStimulator() override;
  void apply(const std::vector<ChannelOutput>& outputs) override;
  bool fault(std::string& reason) override;
  // For tests and the benchmark: what the device acknowledged.
  std::vector<sciencemode::StimOutput> applied();

 private:
  std::mutex mutex_;  // guards protocol_ and wanted_
  std::unique_ptr<sciencemode::StimProtocol> protocol_;
  std::vector<sciencemode::StimOutput> wanted_;
  bool wanted_changed_ = false;
  std::unique_ptr<serial::LinkRunner> runner_;
};

}  // namespace rehab::stim
