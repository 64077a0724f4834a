// The stimulator as the bridge sees it; the simulated backend drives the plant simulator's output
// stage, a real backend (e.g. a serial-protocol stimulator) implements the same call.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rehab/common/change_gate.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/stim/stim_bridge.hpp"

namespace rehab::stim {

class Stimulator {
 public:
  virtual ~Stimulator() = default;
  virtual void apply(const std::vector<ChannelOutput>& outputs) = 0;
  // True while the device reports a fault (output stage, electrode, link), with the reason.
  virtual bool fault(std::string& reason) = 0;
};

class SimulatedStimulator : public Stimulator {
 public:
  // The output stage's link carries the outputs when they change, else at least every 15 ms: the
  // simulated stage switches off on its own after 50 ms without them (plant_simulator).
  static constexpr std::chrono::milliseconds kLinkRefresh{15};
  explicit SimulatedStimulator(dds::Participant& participant);
  // Waits (at most 200 ms) until the plant has every output written: the last one is all off.
  ~SimulatedStimulator() override;
  void apply(const std::vector<ChannelOutput>& outputs) override;
  bool fault(std::string& reason) override;

 private:
  std::unique_ptr<dds::Writer<sim::SimStimOutput>> writer_;
  sim::SimStimOutput sample_;
  dds::ChangeGate<sim::SimStimOutput> gate_{kLinkRefresh};
};

// The backend the configuration names; `log` takes the backend's own log lines.
std::unique_ptr<Stimulator> make_stimulator(const StimBridgeConfig& config,
                                            dds::Participant& participant,
                                            std::function<void(const std::string&)> log);

}  // namespace rehab::stim
