// Robot bridge core: starts disarmed and holding, arms only on request, rejects every command
// outside the envelope (and holds), holds on its own on a timeout, a lost stream or an emergency
// stop (latched), goes SAFE on high torque or a device fault; and the 50 Hz end-effector velocity.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "rehab/common/safe_cause.hpp"
#include "rehab/robot/robot_bridge.hpp"

namespace {

using rehab::robot::DeviceReading;
using rehab::robot::DriveSetpoint;
using rehab::robot::EndEffectorVelocity;
using rehab::robot::RobotBridgeConfig;
using rehab::robot::RobotBridgeCore;
namespace msg = rehab::msg;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// 62.5 ms is exact in binary, so "exactly at the timeout" is a well-defined instant.
constexpr double kTimeout = 0.0625;

// deploy/robot/lower_limb.json with a binary-exact timeout; read through the real loader.
nlohmann::json lower_limb_json() {
  return nlohmann::json::parse(R"({
    "device": "lower_limb_end_effector", "backend": "simulated",
    "joints": [{"name": "knee_extension_path", "min_position": 0.0, "max_position": 0.25,
                "max_speed": 0.15, "kt_calibration": 20.0, "safe_torque": 180.0}],
    "path_scale": 1.0, "max_resistance": 300, "at_target_tolerance": 0.005,
    "command_timeout_ms": 62.5, "joint_state_rate_hz": 100})");
}

RobotBridgeConfig lower_limb() {
  const auto j = lower_limb_json();
  return rehab::robot::load_robot_config(rehab::config::JsonObject(j, "robot.json"));
}

RobotBridgeConfig exoskeleton() {
  const auto j = nlohmann::json::parse(R"({
    "device": "upper_limb_exoskeleton", "backend": "simulated",
    "joints": [{"name": "elbow_flexion", "min_position": 0.0, "max_position": 2.2689280275926285,
                "max_speed": 1.0, "kt_calibration": 6.5, "safe_torque": 65.0},
               {"name": "forearm_pronation", "min_position": -1.5707963267948966,
                "max_position": 1.5707963267948966, "max_speed": 1.0, "kt_calibration": 1.6,
                "safe_torque": 8.0}],
    "path_scale": 0.3, "max_resistance": 5, "at_target_tolerance": 0.01,
    "command_timeout_ms": 50, "joint_state_rate_hz": 100})");
  return rehab::robot::load_robot_config(rehab::config::JsonObject(j, "exo.json"));
}

msg::RobotCommand command(msg::RobotMode mode, std::vector<double> target, bool arm = false,
                          double speed = 0.5, double resistance = 0.3) {
  static unsigned long long sequence = 0;
  msg::RobotCommand c;
  c.sequence_number(++sequence);
  c.mode(mode);
  c.target_position(target);
  c.speed_fraction(speed);
  c.resistance_fraction(resistance);
  c.arm(arm);
  return c;
}

DeviceReading reading(double position = 0.0, double current_a = 0.0) {
  DeviceReading r;
  r.position = {position};
  r.velocity = {0.0};
  r.motor_current_a = {current_a};
  return r;
}

// An armed core in RESIST, last command at t = 1 s.
RobotBridgeCore armed_core() {
  RobotBridgeCore core(lower_limb());
  std::string why;
  EXPECT_TRUE(core.on_command(command(msg::ROBOT_RESIST, {}, true), 1.0, why)) << why;
  return core;
}

bool holding(const DriveSetpoint& sp) {
  return sp.mode == msg::ROBOT_HOLD || sp.mode == msg::ROBOT_SAFE;
}

TEST(RobotConfig, LoadsTheDeviceProfile) {
  const auto c = lower_limb();
  ASSERT_EQ(c.joints.size(), 1u);
  EXPECT_EQ(c.joints[0].name, "knee_extension_path");
  EXPECT_EQ(c.joints[0].max_position, 0.25);
  EXPECT_EQ(c.joints[0].kt_calibration, 20.0);
  EXPECT_EQ(c.command_timeout_s, kTimeout);
  EXPECT_EQ(c.max_resistance, 300.0);
  EXPECT_EQ(exoskeleton().joints.size(), 2u);
}

TEST(RobotConfig, ErrorsNameFileKeyAndRange) {
  const auto error = [](const std::function<void(nlohmann::json&)>& edit) {
    auto j = lower_limb_json();
    edit(j);
    try {
      rehab::robot::load_robot_config(rehab::config::JsonObject(j, "robot.json"));
    } catch (const rehab::config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(error([](auto& j) { j["joints"][0]["max_position"] = 0.0; }),
            "robot.json: at joints[0].max_position: must be greater than min_position");
  EXPECT_EQ(error([](auto& j) {
              j["joints"][0]["safe_torque"] = 0.0;
            }).rfind("robot.json: at joints[0].safe_torque: value 0", 0),
            0u);
  EXPECT_NE(
      error([](auto& j) { j["joints"][0]["gear"] = 3; }).find("at joints[0].gear: unknown key"),
      std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j["command_timeout_ms"] = 4.9;
            }).find("at command_timeout_ms: value 4.9 is out of range; allowed [5, 1000]"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) { j["joint_state_rate_hz"] = 50; }).find("at joint_state_rate_hz"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j["backend"] = "ethercat";
            }).find("at backend: value \"ethercat\" is not allowed"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j["joints"] = nlohmann::json::array();
            }).find("at joints: has 0 entries; allowed 1 to 8"),
            std::string::npos);
  EXPECT_NE(error([](auto& j) {
              j.erase("max_resistance");
            }).find("at max_resistance: missing required key"),
            std::string::npos);
}

TEST(RobotBridge, StartsDisarmedAndHolding) {
  RobotBridgeCore core(lower_limb());
  EXPECT_FALSE(core.armed());
  EXPECT_FALSE(core.estopped());
  EXPECT_EQ(core.mode(), msg::ROBOT_HOLD);
  EXPECT_EQ(core.safe_reason(), "disarmed at start");
  const auto sp = core.update(0.0, reading());
  EXPECT_EQ(sp.mode, msg::ROBOT_HOLD);
  EXPECT_EQ(sp.max_speed, 0.0);
  EXPECT_EQ(sp.resistance, 0.0);
}

TEST(RobotBridge, ArmsOnlyWithAnArmRequest) {
  RobotBridgeCore core(lower_limb());
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_RESIST, {}, false), 0.0, why));
  EXPECT_EQ(why, "disarmed: command without arm request");
  EXPECT_EQ(core.rejected(), 0u)
      << "a valid command without arm is refused, not an envelope violation";
  EXPECT_EQ(core.update(0.01, reading()).mode, msg::ROBOT_HOLD);
  EXPECT_FALSE(core.armed());

  const auto c = command(msg::ROBOT_RESIST, {}, true, 0.5, 0.3);
  EXPECT_TRUE(core.on_command(c, 0.02, why));
  EXPECT_TRUE(core.armed());
  EXPECT_EQ(core.safe_reason(), "");
  EXPECT_EQ(core.last_command_sequence(), c.sequence_number());
  const auto sp = core.update(0.03, reading());
  EXPECT_EQ(sp.mode, msg::ROBOT_RESIST);
  EXPECT_DOUBLE_EQ(sp.resistance, 0.3 * 300.0);
  EXPECT_DOUBLE_EQ(sp.max_speed, 0.5 * 0.15);
  // Once armed, later commands need no arm flag.
  EXPECT_TRUE(core.on_command(command(msg::ROBOT_ASSIST, {0.2}, false, 1.0, 0.0), 0.04, why))
      << why;
  const auto sp2 = core.update(0.05, reading());
  EXPECT_EQ(sp2.mode, msg::ROBOT_ASSIST);
  EXPECT_EQ(sp2.target, (std::vector<double>{0.2}));
  EXPECT_DOUBLE_EQ(sp2.max_speed, 0.15);
}

TEST(RobotBridge, TargetAtExactlyTheJointLimitsIsAccepted) {
  for (const double t : {0.0, 0.25}) {
    auto core = armed_core();
    std::string why;
    EXPECT_TRUE(core.on_command(command(msg::ROBOT_ASSIST, {t}), 1.01, why)) << t << ": " << why;
    EXPECT_EQ(core.update(1.02, reading()).target, (std::vector<double>{t}));
    EXPECT_TRUE(core.armed());
  }
}

TEST(RobotBridge, TargetJustBeyondTheLimitsHoldsAndDisarms) {
  for (const double t : {std::nextafter(0.25, 1.0), std::nextafter(0.0, -1.0), 3.0, kNaN,
                         std::numeric_limits<double>::infinity()}) {
    auto core = armed_core();
    std::string why;
    EXPECT_FALSE(core.on_command(command(msg::ROBOT_ASSIST, {t}), 1.01, why)) << t;
    EXPECT_NE(why.find("target of knee_extension_path outside [0.000000, 0.250000]"),
              std::string::npos)
        << why;
    EXPECT_FALSE(core.armed());
    EXPECT_EQ(core.rejected(), 1u);
    EXPECT_NE(core.safe_reason().find("out of envelope"), std::string::npos) << core.safe_reason();
    EXPECT_EQ(core.update(1.02, reading()).mode, msg::ROBOT_HOLD);
    // Disarmed: the next valid command needs an explicit arm again.
    EXPECT_FALSE(core.on_command(command(msg::ROBOT_ASSIST, {0.1}), 1.03, why));
    EXPECT_EQ(why, "disarmed: command without arm request");
  }
}

TEST(RobotBridge, TargetCheckedInEveryModeThatCarriesOne) {
  auto core = armed_core();
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_HOLD, {0.3}), 1.01, why));
  EXPECT_EQ(core.update(1.02, reading()).mode, msg::ROBOT_HOLD);
  EXPECT_FALSE(core.armed());
}

TEST(RobotBridge, NaNAnywhereInTheTargetIsRejected) {
  // Entries beyond the robot's joints are not used, but a NaN there is still a broken commander.
  auto core = armed_core();
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_RESIST, {0.1, kNaN}), 1.01, why));
  EXPECT_FALSE(core.armed());
}

TEST(RobotBridge, AssistNeedsOneTargetPerJoint) {
  auto core = armed_core();
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_ASSIST, {}), 1.01, why));
  EXPECT_EQ(why, "target_position has 0 values for 1 joints");
  EXPECT_FALSE(core.armed());
}

TEST(RobotBridge, SpeedAndResistanceFractionsBoundaries) {
  struct Case {
    double speed, resistance;
    bool ok;
  };
  const double above = std::nextafter(1.0, 2.0), below = std::nextafter(0.0, -1.0);
  for (const auto& c : {Case{0, 0, true}, Case{1, 1, true}, Case{above, 0.5, false},
                        Case{below, 0.5, false}, Case{0.5, above, false}, Case{0.5, below, false},
                        Case{kNaN, 0.5, false}, Case{0.5, kNaN, false}}) {
    auto core = armed_core();
    std::string why;
    const bool accepted =
        core.on_command(command(msg::ROBOT_RESIST, {}, false, c.speed, c.resistance), 1.01, why);
    EXPECT_EQ(accepted, c.ok) << c.speed << " " << c.resistance << ": " << why;
    EXPECT_EQ(core.armed(), c.ok);
    if (!c.ok) {
      EXPECT_NE(why.find("fraction outside [0, 1]"), std::string::npos) << why;
      EXPECT_EQ(core.update(1.02, reading()).mode, msg::ROBOT_HOLD);
    }
  }
}

TEST(RobotBridge, UnknownModeIsRejected) {
  auto core = armed_core();
  std::string why;
  EXPECT_FALSE(core.on_command(command(static_cast<msg::RobotMode>(9), {}), 1.01, why));
  EXPECT_EQ(why, "unknown mode");
  EXPECT_FALSE(core.armed());
}

TEST(RobotBridge, CommandTimeoutBoundary) {
  auto core = armed_core();  // last command at 1.0 s
  EXPECT_EQ(core.update(1.0 + kTimeout, reading()).mode, msg::ROBOT_RESIST)
      << "exactly at the timeout: still valid";
  EXPECT_TRUE(core.armed());
  const auto sp = core.update(std::nextafter(1.0 + kTimeout, 2.0), reading());
  EXPECT_EQ(sp.mode, msg::ROBOT_HOLD);
  EXPECT_FALSE(core.armed());
  EXPECT_NE(core.safe_reason().find("no valid command for 62 ms (timeout 62 ms)"),
            std::string::npos)
      << core.safe_reason();
  // A late command does not silently resume: it must arm again.
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_RESIST, {}), 1.2, why));
  EXPECT_TRUE(core.on_command(command(msg::ROBOT_RESIST, {}, true), 1.2, why));
  EXPECT_EQ(core.update(1.21, reading()).mode, msg::ROBOT_RESIST);
}

TEST(RobotBridge, RefreshedCommandsKeepItArmed) {
  auto core = armed_core();
  std::string why;
  for (int i = 1; i <= 100; ++i) {
    const double t = 1.0 + 0.02 * i;
    ASSERT_TRUE(core.on_command(command(msg::ROBOT_RESIST, {}), t, why)) << why;
    ASSERT_EQ(core.update(t + 0.01, reading()).mode, msg::ROBOT_RESIST);
  }
}

TEST(RobotBridge, StreamLostHoldsAndDisarms) {
  auto core = armed_core();
  core.on_command_stream_lost("command writer liveliness lost");
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.safe_reason(), "command writer liveliness lost");
  EXPECT_EQ(core.update(1.01, reading()).mode, msg::ROBOT_HOLD);
  // Lost again while disarmed: the first reason stays.
  core.on_command_stream_lost("deadline missed");
  EXPECT_EQ(core.safe_reason(), "command writer liveliness lost");
}

TEST(RobotBridge, EmergencyStopIsLatchedAndResetLeavesItDisarmed) {
  auto core = armed_core();
  core.on_emergency_stop(true, "therapist: button");
  EXPECT_TRUE(core.estopped());
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.safe_reason(), "emergency stop: therapist: button");
  EXPECT_EQ(core.update(1.01, reading()).mode, msg::ROBOT_SAFE);
  std::string why;
  // Latched: neither a valid armed command nor time releases it.
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_RESIST, {}, true), 1.02, why));
  EXPECT_EQ(why, "emergency stop engaged");
  EXPECT_EQ(core.update(5.0, reading()).mode, msg::ROBOT_SAFE);
  // An out-of-envelope command while stopped keeps it SAFE (not downgraded to HOLD).
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_ASSIST, {9.0}, true), 5.01, why));
  EXPECT_EQ(core.update(5.02, reading()).mode, msg::ROBOT_SAFE);

  core.on_emergency_stop(false, "therapist: reset");
  EXPECT_FALSE(core.estopped());
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.safe_reason(), "emergency stop reset; disarmed until armed");
  EXPECT_TRUE(holding(core.update(5.03, reading())));
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_RESIST, {}), 5.04, why));
  EXPECT_EQ(why, "disarmed: command without arm request");
  EXPECT_TRUE(holding(core.update(5.05, reading())));
  EXPECT_TRUE(core.on_command(command(msg::ROBOT_RESIST, {}, true), 5.06, why)) << why;
  EXPECT_EQ(core.update(5.07, reading()).mode, msg::ROBOT_RESIST);
}

TEST(RobotBridge, TorqueIsKtTimesCurrent) {
  RobotBridgeCore core(exoskeleton());
  EXPECT_DOUBLE_EQ(core.torque(0, 2.5), 6.5 * 2.5);
  EXPECT_DOUBLE_EQ(core.torque(1, -3.0), 1.6 * -3.0);
  EXPECT_THROW(core.torque(2, 1.0), std::out_of_range);
}

TEST(RobotBridge, TorqueAtTheSafeLimitIsAllowedAboveItGoesSafe) {
  // safe_torque 180 N with Kt 20 N/A: 9 A is exactly at the limit.
  {
    auto core = armed_core();
    EXPECT_EQ(core.update(1.01, reading(0.1, 9.0)).mode, msg::ROBOT_RESIST);
    EXPECT_EQ(core.update(1.02, reading(0.1, -9.0)).mode, msg::ROBOT_RESIST);
    EXPECT_TRUE(core.armed());
  }
  for (const double current : {9.001, -9.001}) {
    auto core = armed_core();
    const auto sp = core.update(1.01, reading(0.1, current));
    EXPECT_EQ(sp.mode, msg::ROBOT_SAFE) << current;
    EXPECT_FALSE(core.armed());
    EXPECT_NE(core.safe_reason().find("knee_extension_path torque"), std::string::npos)
        << core.safe_reason();
    EXPECT_NE(core.safe_reason().find("above safe limit 180"), std::string::npos)
        << core.safe_reason();
    EXPECT_EQ(core.update(1.02, reading(0.1, 0.0)).mode, msg::ROBOT_SAFE)
        << "stays safe until re-armed";
  }
}

TEST(RobotBridge, SecondJointTorqueIsCheckedAgainstItsOwnLimit) {
  RobotBridgeCore core(exoskeleton());
  std::string why;
  ASSERT_TRUE(core.on_command(command(msg::ROBOT_RESIST, {}, true), 0.0, why)) << why;
  DeviceReading r;
  r.position = {0.5, 0.0};
  r.velocity = {0.0, 0.0};
  r.motor_current_a = {
      1.0, 5.001};  // 6.5 N·m is fine for the elbow; 8.0016 N·m is over 8 for the forearm
  EXPECT_EQ(core.update(0.01, r).mode, msg::ROBOT_SAFE);
  EXPECT_NE(core.safe_reason().find("forearm_pronation"), std::string::npos) << core.safe_reason();
}

TEST(RobotBridge, NonFiniteDeviceReadingGoesSafe) {
  // A NaN current would pass any "above the limit" comparison: the torque check must not be blind.
  for (int field = 0; field < 3; ++field) {
    auto core = armed_core();
    auto r = reading(0.1, 1.0);
    if (field == 0) r.motor_current_a[0] = kNaN;
    if (field == 1) r.position[0] = kNaN;
    if (field == 2) r.velocity[0] = std::numeric_limits<double>::infinity();
    EXPECT_EQ(core.update(1.01, r).mode, msg::ROBOT_SAFE) << "field " << field;
    EXPECT_FALSE(core.armed());
  }
}

TEST(RobotBridge, DeviceFaultGoesSafe) {
  auto core = armed_core();
  auto r = reading(0.1, 0.0);
  r.fault = true;
  r.fault_reason = "encoder lost";
  EXPECT_EQ(core.update(1.01, r).mode, msg::ROBOT_SAFE);
  EXPECT_FALSE(core.armed());
  EXPECT_EQ(core.safe_reason(), "device fault: encoder lost");
}

TEST(RobotBridge, ReturnToStartTargetsZeroAndAtStartAtTargetUseTheTolerance) {
  auto core = armed_core();
  std::string why;
  ASSERT_TRUE(core.on_command(command(msg::ROBOT_RETURN_TO_START, {0.2}), 1.01, why)) << why;
  EXPECT_EQ(core.update(1.02, reading(0.1)).target, (std::vector<double>{0.0}));
  EXPECT_TRUE(core.at_start(reading(0.004)));
  EXPECT_FALSE(core.at_start(reading(0.006)));
  EXPECT_FALSE(core.at_start(DeviceReading{}));
  ASSERT_TRUE(core.on_command(command(msg::ROBOT_ASSIST, {0.2}), 1.03, why)) << why;
  core.update(1.04, reading(0.1));
  EXPECT_TRUE(core.at_target(reading(0.196)));
  EXPECT_TRUE(core.at_target(reading(0.204)));
  EXPECT_FALSE(core.at_target(reading(0.194)));
  EXPECT_FALSE(core.at_target(reading(0.206)));
}

// ---------------------------------------------------------------------------------------------
// EndEffectorVelocity: differentiate the 50 Hz position, then a 10-sample moving average.

TEST(EndEffectorVelocity, MatchesAHandComputation) {
  // p_k = 0.001·k² m every 20 ms → v_k = (p_k − p_{k−1}) / 0.02 = 0.05·(2k − 1) m/s.
  EndEffectorVelocity v;
  const double dt = 0.02;
  EXPECT_EQ(v.push(0.0, dt), 0.0) << "one sample: no derivative yet";
  const auto p = [](int k) { return 0.001 * k * k; };
  // k = 1..3: the average of the available differences, 0.05·(1+3+5)/3 = 0.15 m/s.
  v.push(p(1), dt);
  v.push(p(2), dt);
  EXPECT_NEAR(v.push(p(3), dt), 0.15, 1e-12);
  for (int k = 4; k <= 10; ++k) v.push(p(k), dt);
  // k = 10: all ten differences 0.05·(1+3+…+19)/10 = 0.5 m/s.
  EXPECT_NEAR(v.value(), 0.5, 1e-12);
  // k = 11: the window slides to k = 2..11, 0.05·(3+…+21)/10 = 0.6 m/s.
  EXPECT_NEAR(v.push(p(11), dt), 0.6, 1e-12);
  // k = 25: differences k = 16..25, mean of 2k − 1 = 40 → 2.0 m/s.
  for (int k = 12; k <= 25; ++k) v.push(p(k), dt);
  EXPECT_NEAR(v.value(), 2.0, 1e-12);
}

TEST(EndEffectorVelocity, AStepSpreadsOverExactlyTenSamples) {
  EndEffectorVelocity v;
  const double dt = 0.02;
  for (int i = 0; i < 15; ++i) v.push(0.1, dt);
  EXPECT_EQ(v.value(), 0.0);
  // A 10 mm jump is 0.5 m/s for one sample → 0.05 m/s on average for the next ten.
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(v.push(0.11, dt), 0.05, 1e-12) << i;
  EXPECT_NEAR(v.push(0.11, dt), 0.0, 1e-12);
}

TEST(EndEffectorVelocity, ConstantSpeedIsReproducedAndZeroDtIsIgnored) {
  EndEffectorVelocity v;
  for (int i = 0; i <= 20; ++i) v.push(-0.02 * 0.02 * i, 0.02);  // −20 mm/s
  EXPECT_NEAR(v.value(), -0.02, 1e-12);
  EXPECT_NEAR(v.push(5.0, 0.0), -0.02, 1e-12)
      << "a sample with no elapsed time is not a derivative";
}

}  // namespace

// The cause of every safe state is a typed field; the safety event kind follows from it alone.
TEST(RobotBridge, EverySafeStateCarriesItsTypedCauseAndEventKind) {
  using rehab::safety::event_kind;
  {
    RobotBridgeCore core(lower_limb());
    EXPECT_EQ(core.safe_cause(), msg::SAFE_DISARMED_AT_START);
  }
  auto core = armed_core();
  EXPECT_EQ(core.safe_cause(), msg::SAFE_NONE);
  core.update(2.0, reading());  // no command for 1 s
  EXPECT_EQ(core.safe_cause(), msg::SAFE_COMMAND_TIMEOUT);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_DEADLINE_MISSED);
  core = armed_core();
  std::string why;
  EXPECT_FALSE(core.on_command(command(msg::ROBOT_RESIST, {}, false, 2.0), 1.01, why));
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_ENVELOPE_VIOLATION);
  core = armed_core();
  auto bad = reading();
  bad.position = {std::nan("")};
  core.update(1.01, bad);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_DEVICE_FAULT);
  core = armed_core();
  core.on_command_stream_lost("command writer liveliness lost", msg::SAFE_COMMAND_STREAM_LOST);
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_LIVELINESS_LOST);
  core = armed_core();
  core.on_emergency_stop(true, "station");
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_EMERGENCY_STOP);
  core.on_emergency_stop(false, "coordinator");
  EXPECT_EQ(event_kind(core.safe_cause()), msg::SAFETY_CLEARED);
}
