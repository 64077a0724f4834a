#include "rehab/devices/fake_stimulator.hpp"

#include <stdexcept>

#include "rehab/devices/fake_rehamove3.hpp"
#include "rehab/devices/fake_rehastim2.hpp"

namespace rehab::devices {

std::unique_ptr<FakeStimulator> make_fake_stimulator(const std::string& device, FakeLimits limits) {
  if (device == "rehastim2") {
    FakeRehastim2Config c;
    if (limits.watchdog_s > 0) c.watchdog_s = limits.watchdog_s;
    if (limits.max_current_ma > 0) c.max_current_ma = limits.max_current_ma;
    return std::make_unique<FakeRehastim2>(c);
  }
  if (device == "rehamove3") {
    FakeRehamove3Config c;
    if (limits.watchdog_s > 0) c.watchdog_s = limits.watchdog_s;
    if (limits.max_current_ma > 0) c.max_current_ma = limits.max_current_ma;
    return std::make_unique<FakeRehamove3>(c);
  }
  throw std::invalid_argument("unknown fake stimulator '" + device + "' (rehastim2, rehamove3)");
}

}  // namespace rehab::devices
