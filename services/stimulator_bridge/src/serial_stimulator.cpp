#include "rehab/stim/serial_stimulator.hpp"

namespace rehab::stim {

SerialStimulator::SerialStimulator(std::unique_ptr<sciencemode::StimProtocol> protocol,
                                   SerialStimulatorOptions options)
    : protocol_(std::move(protocol)) {
  if (options.port.empty())
    throw std::invalid_argument(std::string(protocol_->name()) + ": no serial port configured");
  wanted_.resize(protocol_->applied().size());
  runner_ = std::make_unique<serial::LinkRunner>(*protocol_, mutex_, std::move(options), [this] {
    if (!wanted_changed_) return;
    protocol_->set_outputs(wanted_);
    wanted_changed_ = false;
  });
}

// The runner stops first (its stop written and confirmed), then the protocol goes.
SerialStimulator::~SerialStimulator() { runner_.reset(); }

void SerialStimulator::apply(const std::vector<ChannelOutput>& outputs) {
  bool changed = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (std::size_t i = 0; i < wanted_.size(); ++i) {
      sciencemode::StimOutput o;
      if (i < outputs.size())
        o = {outputs[i].amplitude, outputs[i].frequency_hz, outputs[i].pulse_width_us};
      if (o.amplitude_ma != wanted_[i].amplitude_ma || o.frequency_hz != wanted_[i].frequency_hz ||
          o.pulse_width_us != wanted_[i].pulse_width_us) {
        wanted_[i] = o;
        changed = true;
      }
    }
    wanted_changed_ = wanted_changed_ || changed;
  }
  if (changed) runner_->wake();
}

bool SerialStimulator::fault(std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  return protocol_->fault(runner_->now_s(), reason);
}

std::vector<sciencemode::StimOutput> SerialStimulator::applied() {
  std::lock_guard<std::mutex> lock(mutex_);
  return protocol_->applied();
}

}  // namespace rehab::stim
