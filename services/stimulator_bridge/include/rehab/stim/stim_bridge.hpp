// Stimulator bridge logic: device profile and per-patient envelope, amplitude ramp, and output off
// on its own. Pure (time passed in); the node adapts it to DDS and a Stimulator backend.
//
// Safety rules:
//  - starts disarmed with every output at 0; only a valid command with arm=true arms it;
//  - a command outside the envelope (channel beyond the device, amplitude above the patient's
//    ceiling, frequency or pulse width outside the profile, NaN) → all outputs 0, disarmed;
//  - no valid command for command_timeout, the commander's liveliness lost, an emergency stop
//    (latched until reset) → all outputs 0 at once, disarmed;
//  - a device fault → all outputs 0 at once, disarmed, and no arming while the fault lasts;
//  - amplitude rises at most ramp_rate per second and falls (or switches off) immediately;
//  - the per-patient ceiling of a channel is the configured one, lowered by a calibration
//    (set_patient_ceiling): never above the configured one, and raised again only while a
//    calibration is in progress (its attempts run up to the patient's tolerance).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"
#include "stimulation.h"

namespace rehab::stim {

struct DeviceProfile {
  std::string name;
  std::string amplitude_unit;  // "V" or "mA"
  msg::AmplitudeUnit unit() const {
    return amplitude_unit == "mA" ? msg::AMPLITUDE_MA : msg::AMPLITUDE_V;
  }
  int channels = 4;
  double max_amplitude = 0;
  double min_frequency_hz = 1, max_frequency_hz = 100;
  double min_pulse_width_us = 20, max_pulse_width_us = 300;
};
// "upper_limb_voltage": 4 ch, <= 80 V, 1-100 Hz, 20-300 µs (upper-limb paper, table 2).
// "current_controlled": 8 ch, <= 100 mA, 1-100 Hz, 20-500 µs (a RehaStim-class device).
DeviceProfile device_profile(const std::string& name);

// Parameters of a therapy mode; amplitude is a fraction of each channel's ceiling.
struct ModeParameters {
  double frequency_hz = 0, pulse_width_us = 0, amplitude_fraction = 0;
};

// The real device's link ("device" in the configuration; only for a real backend).
struct DeviceLink {
  std::string port;  // serial port, e.g. /dev/ttyUSB0 (or a fake device's pty)
  // At most a third of the device's watchdog: RehaStim 2 0.4 s (of 1.2 s), RehaMove 3 its
  // Ml_Get_Current_Data while idle, 0.5 s (of 2 s).
  double keepalive_s = 0.4;
};

struct StimBridgeConfig {
  // "simulated", "rehastim2" (ScienceMode 2) or "rehamove3" (ScienceMode 4 mid level)
  std::string backend = "simulated";
  DeviceLink device;
  DeviceProfile profile;
  std::vector<double> amplitude_ceiling;  // per channel, the patient's maximum; 0 = channel unused
  double ramp_rate_per_s = 0;             // amplitude unit per second
  double command_timeout_s = 0.05;
  ModeParameters pain_relief, massage, relax;
};
StimBridgeConfig load_stim_config(config::JsonObject root);

struct ChannelOutput {
  double amplitude = 0, frequency_hz = 0, pulse_width_us = 0;
};

class StimBridgeCore {
 public:
  explicit StimBridgeCore(StimBridgeConfig config);

  bool on_command(const msg::StimulationCommand& command, double now_s, std::string& why);
  void on_emergency_stop(bool engaged, const std::string& reason);
  // The command stream is gone: a missed deadline (SAFE_COMMAND_TIMEOUT), the bound writer's
  // liveliness lost (SAFE_COMMAND_STREAM_LOST), or the bridge stopping (SAFE_SHUTDOWN).
  void on_command_stream_lost(const std::string& reason,
                              msg::SafeCause cause = msg::SAFE_COMMAND_STREAM_LOST);
  // A calibration's ceiling for one channel (SessionCalibration): the ceiling in force becomes
  // min(configured, ceiling); a channel whose target is above it is switched off at once (the
  // others keep running). False (nothing changes, `why` says so) for an unknown channel, a value
  // that is negative or not finite, or one above the ceiling in force unless `calibrating` (a
  // calibration's attempts in progress).
  bool set_patient_ceiling(std::size_t channel, double ceiling, bool calibrating, std::string& why);
  double ceiling(std::size_t channel) const { return ceiling_.at(channel); }
  const std::vector<double>& ceilings() const { return ceiling_; }
  // The device's fault report, every cycle: while `fault`, outputs stay 0 and arming is refused.
  void set_device_fault(bool fault, const std::string& reason);
  // Advances the ramp to now and returns the output of every channel.
  const std::vector<ChannelOutput>& update(double now_s);

  bool armed() const { return armed_; }
  bool estopped() const { return estop_; }
  msg::StimMode mode() const { return mode_; }
  const std::string& safe_reason() const { return safe_reason_; }
  msg::SafeCause safe_cause() const { return safe_cause_; }
  std::uint32_t rejected() const { return rejected_; }
  std::uint64_t last_command_sequence() const { return last_sequence_; }
  const std::vector<ChannelOutput>& outputs() const { return output_; }
  const StimBridgeConfig& config() const { return cfg_; }

 private:
  void all_off(msg::SafeCause cause, const std::string& reason);

  StimBridgeConfig cfg_;
  bool armed_ = false;
  bool estop_ = false;
  bool device_fault_ = false;
  double last_command_time_ = -1e9;
  double last_update_time_ = 0;
  msg::StimMode mode_ = msg::STIM_OFF;
  std::vector<ChannelOutput> target_, output_;
  std::vector<double> ceiling_;  // in force
  std::string safe_reason_ = "disarmed at start";
  msg::SafeCause safe_cause_ = msg::SAFE_DISARMED_AT_START;
  std::uint32_t rejected_ = 0;
  std::uint64_t last_sequence_ = 0;
};

}  // namespace rehab::stim
