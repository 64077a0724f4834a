#include "rehab/stim/stim_bridge.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace rehab::stim {

DeviceProfile device_profile(const std::string& name) {
  if (name == "upper_limb_voltage") return {name, "V", 4, 80.0, 1, 100, 20, 300};
  if (name == "current_controlled") return {name, "mA", 8, 100.0, 1, 100, 20, 500};
  throw std::invalid_argument("unknown stimulator profile '" + name + "'");
}

namespace {
ModeParameters load_mode(config::JsonObject o, const DeviceProfile& p) {
  ModeParameters m;
  m.frequency_hz = o.number("frequency_hz", p.min_frequency_hz, p.max_frequency_hz);
  m.pulse_width_us = o.number("pulse_width_us", p.min_pulse_width_us, p.max_pulse_width_us);
  m.amplitude_fraction = o.number("amplitude_fraction", 0, 1);
  o.finish();
  return m;
}
}  // namespace

StimBridgeConfig load_stim_config(config::JsonObject root) {
  StimBridgeConfig c;
  c.profile = device_profile(root.choice("profile", {"upper_limb_voltage", "current_controlled"}));
  c.backend = root.choice("backend", {"simulated", "rehastim2", "rehamove3"});
  if (c.backend == "simulated" && root.has("device")) {
    root.fail("device", "a device link is for a real backend, not \"simulated\"");
  }
  if (c.backend != "simulated") {
    const auto device = c.backend == "rehastim2" ? "RehaStim 2" : "RehaMove 3";
    if (c.profile.amplitude_unit != "mA") {
      root.fail("backend", std::string("the ") + device + " is current-controlled: profile \"" +
                               c.profile.name + "\" drives volts (take \"current_controlled\")");
    }
    auto dev = root.object("device");
    c.device.port = dev.string("port");
    if (c.device.port.empty()) dev.fail("port", "empty");
    // At most a third of the device's watchdog: 1.2 s (RehaStim 2), 2 s (RehaMove 3).
    const double max_ms = c.backend == "rehastim2" ? 400 : 666;
    c.device.keepalive_s = dev.optional_number("keepalive_ms", 50, max_ms)
                               .value_or(c.backend == "rehastim2" ? 400 : 500) /
                           1000.0;
    dev.finish();
  }
  c.amplitude_ceiling =
      root.numbers("amplitude_ceiling", 1, static_cast<std::size_t>(c.profile.channels), 0,
                   c.profile.max_amplitude);
  c.amplitude_ceiling.resize(static_cast<std::size_t>(c.profile.channels), 0.0);
  if (c.backend == "rehamove3") {
    for (std::size_t ch = 4; ch < c.amplitude_ceiling.size(); ++ch) {
      if (c.amplitude_ceiling[ch] > 0) {
        root.fail("amplitude_ceiling", "channel " + std::to_string(ch) +
                                           " has a ceiling, but the RehaMove 3 has 4 channels");
      }
    }
  }
  c.ramp_rate_per_s = root.number("ramp_rate_per_s", 0.1, 1000);
  c.command_timeout_s = root.number("command_timeout_ms", 5, 1000) / 1000.0;
  auto modes = root.object("modes");
  c.pain_relief = load_mode(modes.object("pain_relief"), c.profile);
  c.massage = load_mode(modes.object("massage"), c.profile);
  c.relax = load_mode(modes.object("relax"), c.profile);
  modes.finish();
  root.finish();
  return c;
}

StimBridgeCore::StimBridgeCore(StimBridgeConfig config) : cfg_(std::move(config)) {
  target_.assign(static_cast<std::size_t>(cfg_.profile.channels), {});
  output_ = target_;
  ceiling_ = cfg_.amplitude_ceiling;
}

bool StimBridgeCore::set_patient_ceiling(std::size_t channel, double ceiling, bool calibrating,
                                         std::string& why) {
  if (channel >= ceiling_.size()) {
    why = "channel " + std::to_string(channel) + " does not exist";
    return false;
  }
  if (!std::isfinite(ceiling) || ceiling < 0) {
    why = "ceiling " + std::to_string(ceiling) + " is not a finite amplitude >= 0";
    return false;
  }
  const double next = std::min(ceiling, cfg_.amplitude_ceiling[channel]);
  if (!calibrating && next > ceiling_[channel]) {
    why = "would raise the ceiling from " + std::to_string(ceiling_[channel]) + " to " +
          std::to_string(next) +
          " outside a calibration: refused (only a calibration in progress may raise it)";
    return false;
  }
  ceiling_[channel] = next;
  why = ceiling > cfg_.amplitude_ceiling[channel]
            ? "above the configured ceiling " + std::to_string(cfg_.amplitude_ceiling[channel]) +
                  ": the configured one stays"
            : "";
  if (target_[channel].amplitude > ceiling_[channel]) {
    target_[channel] = {};
    output_[channel] = {};
  }
  return true;
}

void StimBridgeCore::all_off(msg::SafeCause cause, const std::string& reason) {
  if (armed_ || mode_ != msg::STIM_OFF) {
    safe_reason_ = reason;
    safe_cause_ = cause;
  }
  armed_ = false;
  mode_ = msg::STIM_OFF;
  for (auto& t : target_) t = {};
  for (auto& o : output_) o = {};
}

bool StimBridgeCore::on_command(const msg::StimulationCommand& c, double now_s, std::string& why) {
  const auto& p = cfg_.profile;
  const auto reject = [&](const std::string& w) {
    why = w;
    ++rejected_;
    all_off(msg::SAFE_ENVELOPE_VIOLATION,
            "command " + std::to_string(c.sequence_number()) + " out of envelope: " + w);
    return false;
  };
  if (c.mode() < msg::STIM_OFF || c.mode() > msg::STIM_FES) return reject("unknown mode");
  // Amplitudes in another unit than the device's (or in none said) would be read wrongly.
  if (c.amplitude_unit() != p.unit()) {
    return reject(std::string("amplitudes in ") +
                  (c.amplitude_unit() == msg::AMPLITUDE_MA  ? "mA"
                   : c.amplitude_unit() == msg::AMPLITUDE_V ? "V"
                                                            : "no unit") +
                  ", the device's unit is " + p.amplitude_unit);
  }
  std::vector<ChannelOutput> next(static_cast<std::size_t>(p.channels));
  const ModeParameters* therapy = nullptr;
  if (c.mode() == msg::STIM_PAIN_RELIEF) therapy = &cfg_.pain_relief;
  if (c.mode() == msg::STIM_MASSAGE) therapy = &cfg_.massage;
  if (c.mode() == msg::STIM_RELAX) therapy = &cfg_.relax;
  for (const auto& ch : c.channels()) {
    if (ch.channel() >= p.channels) {
      return reject("channel " + std::to_string(ch.channel()) + " does not exist (device has " +
                    std::to_string(p.channels) + ")");
    }
    if (c.mode() != msg::STIM_FES &&
        (!std::isfinite(ch.amplitude()) || !std::isfinite(ch.frequency_hz()) ||
         !std::isfinite(ch.pulse_width_us()))) {
      // The values are not used outside FES, but a NaN anywhere means the commander is broken.
      return reject("channel " + std::to_string(ch.channel()) + " carries a non-finite value");
    }
    auto& out = next[ch.channel()];
    const double ceiling = ceiling_[ch.channel()];
    if (therapy != nullptr) {
      // Therapy modes take their parameters from the bridge's documented table.
      out = {therapy->amplitude_fraction * ceiling, therapy->frequency_hz, therapy->pulse_width_us};
      continue;
    }
    if (c.mode() != msg::STIM_FES) continue;
    std::ostringstream bad;
    if (!std::isfinite(ch.amplitude()) || ch.amplitude() < 0 || ch.amplitude() > ceiling) {
      bad << "channel " << ch.channel() << " amplitude " << ch.amplitude() << " "
          << p.amplitude_unit << " outside [0, " << ceiling << "] (patient ceiling)";
    } else if (!std::isfinite(ch.frequency_hz()) || ch.frequency_hz() < p.min_frequency_hz ||
               ch.frequency_hz() > p.max_frequency_hz) {
      bad << "channel " << ch.channel() << " frequency " << ch.frequency_hz() << " Hz outside ["
          << p.min_frequency_hz << ", " << p.max_frequency_hz << "]";
    } else if (!std::isfinite(ch.pulse_width_us()) || ch.pulse_width_us() < p.min_pulse_width_us ||
               ch.pulse_width_us() > p.max_pulse_width_us) {
      bad << "channel " << ch.channel() << " pulse width " << ch.pulse_width_us() << " us outside ["
          << p.min_pulse_width_us << ", " << p.max_pulse_width_us << "]";
    }
    if (!bad.str().empty()) return reject(bad.str());
    out = {ch.amplitude(), ch.frequency_hz(), ch.pulse_width_us()};
  }
  if (estop_) {
    why = "emergency stop engaged";
    return false;
  }
  if (device_fault_) {
    why = "device fault";
    return false;
  }
  if (!armed_) {
    if (!c.arm()) {
      why = "disarmed: command without arm request";
      return false;
    }
    armed_ = true;
    safe_reason_.clear();
    safe_cause_ = msg::SAFE_NONE;
    last_update_time_ = now_s;
  }
  mode_ = c.mode();
  target_ = next;
  last_command_time_ = now_s;
  last_sequence_ = c.sequence_number();
  // Lower amplitudes and off apply at once; only rises wait for the ramp.
  for (std::size_t i = 0; i < output_.size(); ++i) {
    if (target_[i].amplitude <= output_[i].amplitude) output_[i] = target_[i];
    output_[i].frequency_hz = target_[i].frequency_hz;
    output_[i].pulse_width_us = target_[i].pulse_width_us;
    if (target_[i].amplitude == 0) output_[i] = {};
  }
  return true;
}

void StimBridgeCore::on_emergency_stop(bool engaged, const std::string& reason) {
  if (engaged) {
    estop_ = true;
    all_off(msg::SAFE_EMERGENCY_STOP, "emergency stop: " + reason);
    // Also when it was off already: while the stop is latched, the status says why.
    safe_reason_ = "emergency stop: " + reason;
    safe_cause_ = msg::SAFE_EMERGENCY_STOP;
  } else if (estop_) {
    estop_ = false;
    safe_reason_ = "emergency stop reset; disarmed until armed";
    safe_cause_ = msg::SAFE_EMERGENCY_STOP_RESET;
  }
}

void StimBridgeCore::on_command_stream_lost(const std::string& reason, msg::SafeCause cause) {
  if (armed_) all_off(cause, reason);
}

void StimBridgeCore::set_device_fault(bool fault, const std::string& reason) {
  if (fault) all_off(msg::SAFE_DEVICE_FAULT, "device fault: " + reason);
  device_fault_ = fault;
}

const std::vector<ChannelOutput>& StimBridgeCore::update(double now_s) {
  if (armed_ && now_s - last_command_time_ > cfg_.command_timeout_s) {
    all_off(msg::SAFE_COMMAND_TIMEOUT,
            "no valid command for " +
                std::to_string(static_cast<int>((now_s - last_command_time_) * 1000)) +
                " ms (timeout " + std::to_string(static_cast<int>(cfg_.command_timeout_s * 1000)) +
                " ms)");
  }
  const double dt = std::max(0.0, now_s - last_update_time_);
  last_update_time_ = now_s;
  if (!armed_) return output_;
  const double step = cfg_.ramp_rate_per_s * dt;
  for (std::size_t i = 0; i < output_.size(); ++i) {
    auto& o = output_[i];
    const auto& t = target_[i];
    o.amplitude =
        t.amplitude <= o.amplitude ? t.amplitude : std::min(t.amplitude, o.amplitude + step);
    o.frequency_hz = o.amplitude > 0 ? t.frequency_hz : 0;
    o.pulse_width_us = o.amplitude > 0 ? t.pulse_width_us : 0;
  }
  return output_;
}

}  // namespace rehab::stim
