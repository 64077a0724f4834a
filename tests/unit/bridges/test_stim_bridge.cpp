// Stimulator bridge core: device profiles of the papers, disarmed start, the per-channel amplitude
// ceiling and the profile's frequency / pulse-width limits at their boundaries, the ramp, immediate
// falls and off, timeout / lost stream / latched emergency stop, and the therapy-mode table.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "rehab/common/safe_cause.hpp"
#include "rehab/stim/stim_bridge.hpp"

namespace {

using rehab::stim::StimBridgeConfig;
using rehab::stim::StimBridgeCore;
namespace msg = rehab::msg;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTimeout = 0.0625;  // exact in binary
constexpr double kRamp = 100.0;      // V/s

nlohmann::json upper_limb_json() {
  return nlohmann::json::parse(R"({
    "profile": "upper_limb_voltage", "backend": "simulated",
    "amplitude_ceiling": [40, 60, 80, 0],
    "ramp_rate_per_s": 100, "command_timeout_ms": 62.5,
    "modes": {
      "pain_relief": {"frequency_hz": 100, "pulse_width_us": 100, "amplitude_fraction": 0.35},
      "massage": {"frequency_hz": 5, "pulse_width_us": 250, "amplitude_fraction": 0.5},
      "relax": {"frequency_hz": 2, "pulse_width_us": 200, "amplitude_fraction": 0.3}}})");
}

StimBridgeConfig upper_limb() {
  const auto j = upper_limb_json();
  return rehab::stim::load_stim_config(rehab::config::JsonObject(j, "stim.json"));
}

struct Ch {
  unsigned short channel;
  double amplitude, frequency_hz, pulse_width_us;
};

msg::StimulationCommand command(msg::StimMode mode, const std::vector<Ch>& channels,
                                bool arm = false) {
  static unsigned long long sequence = 0;
  msg::StimulationCommand c;
  c.sequence_number(++sequence);
  c.mode(mode);
  for (const auto& ch : channels) {
    msg::StimChannel m;
    m.channel(ch.channel);
    m.amplitude(ch.amplitude);
    m.frequency_hz(ch.frequency_hz);
    m.pulse_width_us(ch.pulse_width_us);
    c.channels().push_back(m);
  }
  c.arm(arm);
  c.amplitude_unit(msg::AMPLITUDE_V);  // the upper-limb profile's unit
  return c;
}

msg::StimulationCommand fes(double amplitude_v, bool arm = false, unsigned short channel = 0) {
  return command(msg::STIM_FES, {{channel, amplitude_v, 30.0, 300.0}}, arm);
}

bool all_zero(const std::vector<rehab::stim::ChannelOutput>& out) {
  return std::all_of(out.begin(), out.end(), [](const auto& o) {
    return o.amplitude == 0.0 && o.frequency_hz == 0.0 && o.pulse_width_us == 0.0;
  });
}

// Armed at t = 0 with FES on channel 0, ramped up to `amplitude` (commands refreshed every 20 ms).
StimBridgeCore ramped_core(double amplitude, double* t_out) {
  StimBridgeCore core(upper_limb());
  std::string why;
  double t = 0.0;
  EXPECT_TRUE(core.on_command(fes(amplitude, true), t, why)) << why;
  for (int i = 0; i < 100 && core.outputs()[0].amplitude < amplitude; ++i) {
    t += 0.02;
    EXPECT_TRUE(core.on_command(fes(amplitude), t, why)) << why;
    core.update(t);
  }
  EXPECT_EQ(core.outputs()[0].amplitude, amplitude);
  *t_out = t;
  return core;
}

TEST(StimProfile, UpperLimbVoltageMatchesThePaper) {
  // Upper-limb paper, table 2: 4 channels, up to 80 V, 1-100 Hz, 20-300 µs.
  const auto p = rehab::stim::device_profile("upper_limb_voltage");
  EXPECT_EQ(p.channels, 4);
  EXPECT_EQ(p.amplitude_unit, "V");
  EXPECT_EQ(p.max_amplitude, 80.0);
  EXPECT_EQ(p.min_frequency_hz, 1.0);
  EXPECT_EQ(p.max_frequency_hz, 100.0);
  EXPECT_EQ(p.min_pulse_width_us, 20.0);
  EXPECT_EQ(p.max_pulse_width_us, 300.0);
}

TEST(StimProfile, CurrentControlledAndUnknown) {
  const auto p = rehab::stim::device_profile("current_controlled");
  EXPECT_EQ(p.amplitude_unit, "mA");
  EXPECT_EQ(p.channels, 8);
  EXPECT_EQ(p.max_amplitude, 100.0);
  EXPECT_EQ(p.max_pulse_width_us, 500.0);
  EXPECT_THROW(rehab::stim::device_profile("tens_unit"), std::invalid_argument);
}

TEST(StimConfig, LoadsCeilingsAndModes) {
  const auto c = upper_limb();
  EXPECT_EQ(c.amplitude_ceiling, (std::vector<double>{40, 60, 80, 0}));
  EXPECT_EQ(c.command_timeout_s, kTimeout);
  EXPECT_EQ(c.massage.frequency_hz, 5.0);
  EXPECT_EQ(c.relax.pulse_width_us, 200.0);
  // Fewer ceilings than channels: the rest are unused (0).
  auto j = upper_limb_json();
  j["amplitude_ceiling"] = {30};
  const auto d = rehab::stim::load_stim_config(rehab::config::JsonObject(j, "stim.json"));
  EXPECT_EQ(d.amplitude_ceiling, (std::vector<double>{30, 0, 0, 0}));
}

TEST(StimConfig, ErrorsNameFileKeyAndRange) {
  const auto error = [](const std::function<void(nlohmann::json&)>& edit) {
    auto j = upper_limb_json();
    edit(j);
    try {
      rehab::stim::load_stim_config(rehab::config::JsonObject(j, "stim.json"));
    } catch (const rehab::config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(error([](auto& j) { j["amplitude_ceiling"][1] = 80.5; }),
            "stim.json: at amplitude_ceiling[1]: value 80.5 is out of range; allowed [0, 80]");
  EXPECT_EQ(error([](auto& j) {
              j["amplitude_ceiling"] = {1, 2, 3, 4, 5};
            }),
            "stim.json: at amplitude_ceiling: has 5 entries; allowed 1 to 4");
  EXPECT_EQ(
      error([](auto& j) { j["modes"]["pain_relief"]["frequency_hz"] = 101; }),
      "stim.json: at modes.pain_relief.frequency_hz: value 101 is out of range; allowed [1, 100]");
  EXPECT_EQ(
      error([](auto& j) { j["modes"]["relax"]["pulse_width_us"] = 19; }),
      "stim.json: at modes.relax.pulse_width_us: value 19 is out of range; allowed [20, 300]");
  EXPECT_NE(error([](auto& j) {
              j["modes"]["tens"] = nlohmann::json::object();
            }).find("at modes.tens: unknown key"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j["profile"] = "tens";
            }).find("at profile: value \"tens\" is not allowed"),
            std::string::npos);
}

TEST(StimBridge, StartsDisarmedWithEveryOutputOff) {
  StimBridgeCore core(upper_limb());
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.mode(), msg::STIM_OFF);
  EXPECT_EQ(core.safe_reason(), "disarmed at start");
  ASSERT_EQ(core.outputs().size(), 4u);
  EXPECT_TRUE(all_zero(core.outputs()));
  EXPECT_TRUE(all_zero(core.update(1.0)));
}

TEST(StimBridge, ArmsOnlyWithAnArmRequest) {
  StimBridgeCore core(upper_limb());
  std::string why;
  EXPECT_FALSE(core.on_command(fes(20.0), 0.0, why));
  EXPECT_EQ(why, "disarmed: command without arm request");
  EXPECT_EQ(core.rejected(), 0u);
  EXPECT_TRUE(all_zero(core.update(0.5)));
  EXPECT_TRUE(core.on_command(fes(20.0, true), 0.5, why)) << why;
  EXPECT_TRUE(core.armed());
  EXPECT_EQ(core.mode(), msg::STIM_FES);
  EXPECT_EQ(core.safe_reason(), "");
}

TEST(StimBridge, AmplitudeCeilingBoundaryPerChannel) {
  const std::vector<double> ceiling{40, 60, 80, 0};
  for (unsigned short ch = 0; ch < 4; ++ch) {
    {
      StimBridgeCore core(upper_limb());
      std::string why;
      EXPECT_TRUE(core.on_command(fes(ceiling[ch], true, ch), 0.0, why))
          << "channel " << ch << ": " << why;
    }
    {
      StimBridgeCore core(upper_limb());
      std::string why;
      const double above = std::nextafter(ceiling[ch], 1000.0);
      EXPECT_FALSE(core.on_command(fes(above, true, ch), 0.0, why)) << "channel " << ch;
      EXPECT_NE(why.find("channel " + std::to_string(ch) + " amplitude"), std::string::npos) << why;
      EXPECT_NE(why.find("(patient ceiling)"), std::string::npos) << why;
      EXPECT_EQ(core.rejected(), 1u);
    }
  }
}

TEST(StimBridge, CalibrationLowersTheCeilingNeverAboveTheConfiguredOne) {
  StimBridgeCore core(upper_limb());  // channel 0: 40 V configured
  std::string why;
  ASSERT_TRUE(core.set_patient_ceiling(0, 24.0, false, why));
  EXPECT_EQ(why, "");
  EXPECT_DOUBLE_EQ(core.ceiling(0), 24.0);
  EXPECT_DOUBLE_EQ(core.ceiling(1), 60.0);  // other channels unchanged
  EXPECT_TRUE(core.on_command(fes(24.0, true), 0.0, why)) << why;
  EXPECT_FALSE(core.on_command(fes(std::nextafter(24.0, 100.0)), 0.01, why));
  EXPECT_NE(why.find("outside [0, 24] (patient ceiling)"), std::string::npos) << why;
  // A ceiling above the configured one leaves the configured one.
  StimBridgeCore other(upper_limb());
  ASSERT_TRUE(other.set_patient_ceiling(0, 55.0, true, why));
  EXPECT_NE(why.find("configured one stays"), std::string::npos);
  EXPECT_DOUBLE_EQ(other.ceiling(0), 40.0);
  // Never raised by a record that is not a calibration in progress (a forged "succeeded" record).
  EXPECT_FALSE(core.set_patient_ceiling(0, 40.0, false, why));
  EXPECT_NE(why.find("outside a calibration: refused"), std::string::npos) << why;
  EXPECT_DOUBLE_EQ(core.ceiling(0), 24.0);
  // Raised again (a new calibration) up to the configured one.
  ASSERT_TRUE(core.set_patient_ceiling(0, 36.0, true, why));
  EXPECT_DOUBLE_EQ(core.ceiling(0), 36.0);
  // Nonsense is refused and changes nothing.
  EXPECT_FALSE(core.set_patient_ceiling(0, kNaN, true, why));
  EXPECT_FALSE(core.set_patient_ceiling(0, -1.0, true, why));
  EXPECT_FALSE(core.set_patient_ceiling(9, 10.0, true, why));
  EXPECT_DOUBLE_EQ(core.ceiling(0), 36.0);
}

TEST(StimBridge, CeilingLoweredBelowTheOutputSwitchesThatChannelOffAtOnce) {
  double t = 0;
  auto core = ramped_core(30.0, &t);
  std::string why;
  ASSERT_TRUE(core.set_patient_ceiling(0, 0.0, false, why));  // a failed calibration
  EXPECT_EQ(core.outputs()[0].amplitude, 0.0);
  EXPECT_EQ(core.update(t + 0.01)[0].amplitude, 0.0);
  EXPECT_FALSE(core.on_command(fes(10.0), t + 0.015, why));
}

TEST(StimBridge, OutOfEnvelopeWhileStimulatingTurnsEverythingOffAtOnce) {
  double t = 0;
  auto core = ramped_core(30.0, &t);
  std::string why;
  // Channel 1 asked for more than its 60 V ceiling while channel 0 is at 30 V.
  EXPECT_FALSE(core.on_command(command(msg::STIM_FES, {{0, 30, 30, 300}, {1, 60.5, 30, 300}}),
                               t + 0.01, why));
  EXPECT_TRUE(all_zero(core.outputs())) << "off before any update";
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.mode(), msg::STIM_OFF);
  EXPECT_NE(core.safe_reason().find("out of envelope: channel 1 amplitude 60.5 V outside [0, 60]"),
            std::string::npos)
      << core.safe_reason();
  EXPECT_TRUE(all_zero(core.update(t + 0.02)));
  // Never silently resumed: a valid command now needs an arm.
  EXPECT_FALSE(core.on_command(fes(10.0), t + 0.03, why));
  EXPECT_EQ(why, "disarmed: command without arm request");
}

TEST(StimBridge, NegativeAndNaNAmplitudeRejected) {
  for (const double a : {-0.001, kNaN, std::numeric_limits<double>::infinity()}) {
    StimBridgeCore core(upper_limb());
    std::string why;
    EXPECT_FALSE(core.on_command(fes(a, true), 0.0, why)) << a;
    EXPECT_FALSE(core.armed());
  }
}

TEST(StimBridge, FrequencyBoundaries) {
  struct Case {
    double f;
    bool ok;
  };
  for (const auto& c :
       {Case{1.0, true}, Case{100.0, true}, Case{std::nextafter(1.0, 0.0), false},
        Case{std::nextafter(100.0, 200.0), false}, Case{0.0, false}, Case{kNaN, false}}) {
    StimBridgeCore core(upper_limb());
    std::string why;
    EXPECT_EQ(core.on_command(command(msg::STIM_FES, {{0, 10, c.f, 300}}, true), 0.0, why), c.ok)
        << c.f << ": " << why;
    if (!c.ok) {
      EXPECT_NE(why.find("Hz outside [1, 100]"), std::string::npos) << why;
    }
  }
}

TEST(StimBridge, PulseWidthBoundaries) {
  struct Case {
    double pw;
    bool ok;
  };
  for (const auto& c : {Case{20.0, true}, Case{300.0, true}, Case{std::nextafter(20.0, 0.0), false},
                        Case{std::nextafter(300.0, 400.0), false}, Case{kNaN, false}}) {
    StimBridgeCore core(upper_limb());
    std::string why;
    EXPECT_EQ(core.on_command(command(msg::STIM_FES, {{2, 10, 30, c.pw}}, true), 0.0, why), c.ok)
        << c.pw << ": " << why;
    if (!c.ok) {
      EXPECT_NE(why.find("us outside [20, 300]"), std::string::npos) << why;
    }
  }
}

TEST(StimBridge, UnknownChannelRejected) {
  double t = 0;
  auto core = ramped_core(20.0, &t);
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::STIM_FES, {{4, 1, 30, 300}}), t, why));
  EXPECT_EQ(why, "channel 4 does not exist (device has 4)");
  EXPECT_TRUE(all_zero(core.outputs()));
  EXPECT_FALSE(core.armed());
}

TEST(StimBridge, NaNInATherapyModeCommandIsRejected) {
  StimBridgeCore core(upper_limb());
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::STIM_MASSAGE, {{0, kNaN, 5, 250}}, true), 0.0, why));
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.rejected(), 1u);
}

TEST(StimBridge, RampRisesAtTheConfiguredRate) {
  StimBridgeCore core(upper_limb());
  std::string why;
  const double target = 30.0;
  ASSERT_TRUE(core.on_command(fes(target, true), 0.0, why)) << why;
  EXPECT_EQ(core.outputs()[0].amplitude, 0.0) << "a rise waits for the ramp";
  // Irregular update times: the amplitude after t seconds is min(target, rate·t).
  for (const double t : {0.013, 0.05, 0.051, 0.09, 0.1, 0.14, 0.19, 0.23, 0.27, 0.3, 0.31, 0.35}) {
    ASSERT_TRUE(core.on_command(fes(target), t, why)) << why;
    const auto& out = core.update(t);
    EXPECT_NEAR(out[0].amplitude, std::min(target, kRamp * t), 1e-9) << "t = " << t;
    EXPECT_EQ(out[0].frequency_hz, 30.0);
    EXPECT_EQ(out[0].pulse_width_us, 300.0);
    EXPECT_EQ(out[1].amplitude, 0.0);
  }
  EXPECT_EQ(core.outputs()[0].amplitude, target);
}

TEST(StimBridge, RaisingTheTargetRampsFromTheCurrentAmplitude) {
  double t = 0;
  auto core = ramped_core(10.0, &t);
  std::string why;
  ASSERT_TRUE(core.on_command(fes(35.0), t, why));
  EXPECT_EQ(core.outputs()[0].amplitude, 10.0);
  ASSERT_TRUE(core.on_command(fes(35.0), t + 0.05, why));
  EXPECT_NEAR(core.update(t + 0.05)[0].amplitude, 10.0 + kRamp * 0.05, 1e-9);
}

TEST(StimBridge, FallsAndOffApplyImmediately) {
  double t = 0;
  auto core = ramped_core(30.0, &t);
  std::string why;
  ASSERT_TRUE(core.on_command(fes(12.5), t + 0.001, why));
  EXPECT_EQ(core.outputs()[0].amplitude, 12.5)
      << "lower amplitude applied without waiting for an update";
  EXPECT_EQ(core.update(t + 0.002)[0].amplitude, 12.5);
  // A channel left out of the command is off at once.
  ASSERT_TRUE(core.on_command(command(msg::STIM_FES, {{1, 5, 30, 300}}), t + 0.003, why));
  EXPECT_EQ(core.outputs()[0].amplitude, 0.0);
  EXPECT_EQ(core.outputs()[0].frequency_hz, 0.0);
  // Mode off: every channel at 0 at once, still armed (a valid command).
  ASSERT_TRUE(core.on_command(fes(30.0), t + 0.004, why));
  ASSERT_TRUE(core.on_command(command(msg::STIM_OFF, {}), t + 0.005, why));
  EXPECT_TRUE(all_zero(core.outputs()));
  EXPECT_TRUE(core.armed());
  EXPECT_EQ(core.mode(), msg::STIM_OFF);
  EXPECT_TRUE(all_zero(core.update(t + 0.006)));
}

TEST(StimBridge, CommandTimeoutBoundary) {
  StimBridgeCore core(upper_limb());
  std::string why;
  ASSERT_TRUE(core.on_command(fes(30.0, true), 1.0, why));
  EXPECT_NEAR(core.update(1.0 + kTimeout)[0].amplitude, kRamp * kTimeout, 1e-9)
      << "exactly at the timeout: on";
  EXPECT_TRUE(core.armed());
  EXPECT_TRUE(all_zero(core.update(std::nextafter(1.0 + kTimeout, 2.0))));
  EXPECT_FALSE(core.armed());
  EXPECT_NE(core.safe_reason().find("no valid command for 62 ms (timeout 62 ms)"),
            std::string::npos)
      << core.safe_reason();
  EXPECT_FALSE(core.on_command(fes(30.0), 1.1, why));
  EXPECT_TRUE(all_zero(core.update(1.2)));
}

TEST(StimBridge, StreamLostTurnsOffAndDisarms) {
  double t = 0;
  auto core = ramped_core(25.0, &t);
  core.on_command_stream_lost("command writer liveliness lost");
  EXPECT_TRUE(all_zero(core.outputs()));
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.safe_reason(), "command writer liveliness lost");
  EXPECT_TRUE(all_zero(core.update(t + 0.01)));
}

TEST(StimBridge, EmergencyStopIsLatchedAndResetLeavesItDisarmed) {
  double t = 0;
  auto core = ramped_core(30.0, &t);
  core.on_emergency_stop(true, "therapist: button");
  EXPECT_TRUE(all_zero(core.outputs()));
  EXPECT_TRUE(core.estopped());
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.safe_reason(), "emergency stop: therapist: button");
  std::string why;
  EXPECT_FALSE(core.on_command(fes(30.0, true), t + 0.01, why));
  EXPECT_EQ(why, "emergency stop engaged");
  EXPECT_TRUE(all_zero(core.update(t + 1.0)));

  core.on_emergency_stop(false, "therapist: reset");
  EXPECT_FALSE(core.estopped());
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.safe_reason(), "emergency stop reset; disarmed until armed");
  EXPECT_FALSE(core.on_command(fes(30.0), t + 1.01, why));
  EXPECT_TRUE(all_zero(core.update(t + 1.02)));
  // Re-armed: ramps from zero again, not back to the old 30 V at once.
  const double t_arm = t + 1.03;
  ASSERT_TRUE(core.on_command(fes(30.0, true), t_arm, why)) << why;
  EXPECT_EQ(core.outputs()[0].amplitude, 0.0);
  ASSERT_TRUE(core.on_command(fes(30.0), t_arm + 0.05, why));
  EXPECT_NEAR(core.update(t_arm + 0.05)[0].amplitude, kRamp * 0.05, 1e-9);
}

TEST(StimBridge, TherapyModesTakeTheirParametersFromTheTable) {
  struct Case {
    msg::StimMode mode;
    double f, pw, fraction;
  };
  const std::vector<double> ceiling{40, 60, 80, 0};
  for (const auto& c : {Case{msg::STIM_PAIN_RELIEF, 100, 100, 0.35},
                        Case{msg::STIM_MASSAGE, 5, 250, 0.5}, Case{msg::STIM_RELAX, 2, 200, 0.3}}) {
    StimBridgeCore core(upper_limb());
    std::string why;
    // The command's own amplitude, frequency and pulse width are not used: 79 V would be over the
    // ceiling of channels 0 and 1 and 1000 Hz outside the profile.
    const auto cmd = command(c.mode, {{0, 79, 1000, 5}, {1, 0, 0, 0}, {3, 5, 5, 5}}, true);
    ASSERT_TRUE(core.on_command(cmd, 0.0, why)) << why;
    EXPECT_EQ(core.mode(), c.mode);
    double t = 0.0;
    for (int i = 0; i < 60; ++i) {
      t += 0.02;
      ASSERT_TRUE(
          core.on_command(command(c.mode, {{0, 0, 0, 0}, {1, 0, 0, 0}, {3, 0, 0, 0}}), t, why));
      core.update(t);
    }
    const auto& out = core.outputs();
    EXPECT_DOUBLE_EQ(out[0].amplitude, c.fraction * ceiling[0]);
    EXPECT_DOUBLE_EQ(out[1].amplitude, c.fraction * ceiling[1]);
    EXPECT_EQ(out[0].frequency_hz, c.f);
    EXPECT_EQ(out[0].pulse_width_us, c.pw);
    EXPECT_EQ(out[1].frequency_hz, c.f);
    EXPECT_EQ(out[2].amplitude, 0.0) << "not listed";
    EXPECT_EQ(out[3].amplitude, 0.0) << "ceiling 0: channel unused";
    EXPECT_EQ(out[3].frequency_hz, 0.0);
  }
}

TEST(StimBridge, TherapyAmplitudeRampsToo) {
  StimBridgeCore core(upper_limb());
  std::string why;
  ASSERT_TRUE(core.on_command(command(msg::STIM_MASSAGE, {{2, 0, 0, 0}}, true), 0.0, why));
  ASSERT_TRUE(core.on_command(command(msg::STIM_MASSAGE, {{2, 0, 0, 0}}), 0.04, why));
  // Target 0.5·80 = 40 V; after 40 ms at 100 V/s: 4 V.
  EXPECT_NEAR(core.update(0.04)[2].amplitude, 4.0, 1e-9);
}

}  // namespace

TEST(StimBridge, DeviceFaultSwitchesOffAndBlocksArmingWhileItLasts) {
  double t = 0;
  auto core = ramped_core(30, &t);
  core.set_device_fault(true, "output stage fault");
  EXPECT_FALSE(core.armed());
  EXPECT_TRUE(all_zero(core.update(t)));
  EXPECT_EQ(core.safe_reason(), "device fault: output stage fault");
  std::string why;
  EXPECT_FALSE(core.on_command(fes(30, true), t + 0.02, why));
  EXPECT_EQ(why, "device fault");
  EXPECT_TRUE(all_zero(core.update(t + 0.02)));
  // Once the device no longer reports it, an explicit arm is needed again.
  core.set_device_fault(false, "");
  EXPECT_FALSE(core.on_command(fes(30), t + 0.04, why));
  EXPECT_TRUE(core.on_command(fes(30, true), t + 0.06, why)) << why;
  EXPECT_TRUE(core.armed());
}

// The cause of every safe state is a typed field, and the safety event kind follows from it alone
// (an E-stop reset is SAFETY_CLEARED, a lost writer SAFETY_LIVELINESS_LOST).
TEST(StimBridge, EverySafeStateCarriesItsTypedCauseAndEventKind) {
  using rehab::safety::event_kind;
  StimBridgeCore core(upper_limb());
  std::string why;
  EXPECT_EQ(core.safe_cause(), msg::SAFE_DISARMED_AT_START);
  EXPECT_FALSE(event_kind(core.safe_cause()));
  const auto arm = [&](double t) {
    ASSERT_TRUE(core.on_command(fes(10.0, true), t, why)) << why;
    EXPECT_EQ(core.safe_cause(), msg::SAFE_NONE);
  };
  arm(0.0);
  core.update(1.0);  // no command for 1 s
  EXPECT_EQ(core.safe_cause(), msg::SAFE_COMMAND_TIMEOUT);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_DEADLINE_MISSED);
  arm(1.0);
  core.on_command_stream_lost("command writer liveliness lost", msg::SAFE_COMMAND_STREAM_LOST);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_LIVELINESS_LOST);
  arm(1.1);
  EXPECT_FALSE(core.on_command(fes(1000.0), 1.11, why));
  EXPECT_EQ(core.safe_cause(), msg::SAFE_ENVELOPE_VIOLATION);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_ENVELOPE_VIOLATION);
  arm(1.2);
  core.set_device_fault(true, "electrode");
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_DEVICE_FAULT);
  core.set_device_fault(false, "");
  arm(1.3);
  core.on_emergency_stop(true, "station");
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_EMERGENCY_STOP);
  core.on_emergency_stop(false, "coordinator");
  EXPECT_EQ(core.safe_cause(), msg::SAFE_EMERGENCY_STOP_RESET);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_CLEARED);
  arm(1.4);
  core.on_command_stream_lost("bridge shutting down", msg::SAFE_SHUTDOWN);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_SERVICE_LOST);
  // Lost again while already off: the first cause stays.
  core.on_command_stream_lost("deadline", msg::SAFE_COMMAND_TIMEOUT);
  EXPECT_EQ(core.safe_cause(), msg::SAFE_SHUTDOWN);
}

TEST(StimBridge, ACommandInAnotherUnitThanTheDevicesOrInNoneIsRefused) {
  StimBridgeCore volts(upper_limb());
  std::string why;
  auto c = fes(10.0, true);
  c.amplitude_unit(msg::AMPLITUDE_MA);
  EXPECT_FALSE(volts.on_command(c, 0.0, why));
  EXPECT_EQ(why, "amplitudes in mA, the device's unit is V");
  EXPECT_EQ(volts.rejected(), 1u);
  c.amplitude_unit(msg::AMPLITUDE_UNIT_UNSET);
  EXPECT_FALSE(volts.on_command(c, 0.0, why));
  EXPECT_EQ(why, "amplitudes in no unit, the device's unit is V");
  c.amplitude_unit(msg::AMPLITUDE_V);
  EXPECT_TRUE(volts.on_command(c, 0.0, why)) << why;
  // Refused while stimulating: everything off at once, an envelope violation.
  auto ma = fes(10.0);
  ma.amplitude_unit(msg::AMPLITUDE_MA);
  EXPECT_FALSE(volts.on_command(ma, 0.01, why));
  EXPECT_FALSE(volts.armed());
  EXPECT_EQ(volts.safe_cause(), msg::SAFE_ENVELOPE_VIOLATION);
  EXPECT_TRUE(all_zero(volts.outputs()));
}
