#include "rehab/stim/stimulator.hpp"

#include "rehab/stim/rehastim2_stimulator.hpp"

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
  if (config.backend == "rehastim2") {
    Rehastim2Options o;
    o.port = config.device.port;
    o.protocol.channels = config.profile.channels;
    o.protocol.keepalive_s = config.device.keepalive_s;
    o.log = std::move(log);
    return std::make_unique<Rehastim2Stimulator>(std::move(o));
  }
  throw std::invalid_argument("unknown stimulator backend '" + config.backend + "'");
}

}  // namespace rehab::stim
