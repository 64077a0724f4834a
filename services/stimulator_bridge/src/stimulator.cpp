#include "rehab/stim/stimulator.hpp"

#include <algorithm>

#include "rehab/sciencemode/rehamove3_master.hpp"
#include "rehab/sciencemode/rehastim2_master.hpp"
#include "rehab/stim/serial_stimulator.hpp"

namespace rehab::stim {

SimulatedStimulator::SimulatedStimulator(dds::Participant& participant)
    : writer_(participant.make_writer<sim::SimStimOutput>(topics::kSimStimOutput)) {}

void SimulatedStimulator::apply(const std::vector<ChannelOutput>& outputs) {
  sample_.amplitude().resize(outputs.size());
  sample_.frequency_hz().resize(outputs.size());
  sample_.pulse_width_us().resize(outputs.size());
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    sample_.amplitude()[i] = outputs[i].amplitude;
    sample_.frequency_hz()[i] = outputs[i].frequency_hz;
    sample_.pulse_width_us()[i] = outputs[i].pulse_width_us;
  }
  sample_.source_timestamp_ns(0);
  if (gate_.should_write(sample_, SteadyClock::now())) writer_->write(sample_);
}

SimulatedStimulator::~SimulatedStimulator() {
  writer_->wait_for_acks(std::chrono::milliseconds(200));
}

// The simulated output stage has no failure of its own; the fault tests make it report one.
bool SimulatedStimulator::fault(std::string& reason) {
  if (!fault::device_fault_armed()) return false;
  reason = "output stage fault reported by the simulated device (fault hook)";
  return true;
}

std::unique_ptr<Stimulator> make_stimulator(const StimBridgeConfig& config,
                                            dds::Participant& participant,
                                            std::function<void(const std::string&)> log) {
  if (config.backend == "simulated") return std::make_unique<SimulatedStimulator>(participant);
  SerialStimulatorOptions o;
  o.port = config.device.port;
  o.log = std::move(log);
  if (config.backend == "rehastim2") {
    sciencemode::Rehastim2Config p;
    p.channels = config.profile.channels;
    p.keepalive_s = config.device.keepalive_s;
    o.line = kRehastim2Line;
    return std::make_unique<SerialStimulator>(std::make_unique<sciencemode::Rehastim2Master>(p),
                                              std::move(o));
  }
  if (config.backend == "rehamove3") {
    sciencemode::Rehamove3Config p;
    p.channels = std::min(config.profile.channels, 4);
    p.poll_idle_s = config.device.keepalive_s;
    p.poll_running_s = std::min(p.poll_running_s, p.poll_idle_s);
    o.line = kRehamove3Line;
    return std::make_unique<SerialStimulator>(std::make_unique<sciencemode::Rehamove3Master>(p),
                                              std::move(o));
  }
  throw std::invalid_argument("unknown stimulator backend '" + config.backend + "'");
}

}  // namespace rehab::stim
