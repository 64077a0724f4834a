// The fault hook's spec parsing and its corruption functions: every corrupted robot or
// stimulation command must be one the bridges reject (checked against the bridge cores in the
// fault matrix; here against the documented ranges).
#include <gtest/gtest.h>

#include <cmath>

#include "rehab/common/cli.hpp"
#include "rehab/common/fault_hook.hpp"

namespace {
namespace fault = rehab::fault;

TEST(FaultHook, ParsesEachKind) {
  auto s = fault::parse_spec("delay_ms=200");
  EXPECT_EQ(s.kind, fault::Kind::kDelay);
  EXPECT_EQ(s.delay.count(), 200);
  EXPECT_FALSE(s.armed);
  EXPECT_TRUE(s.topics.empty());
  s = fault::parse_spec("corrupt=range,topics=rehab/robot/command+rehab/stim/command,armed");
  EXPECT_EQ(s.kind, fault::Kind::kCorrupt);
  EXPECT_EQ(s.corruption, fault::Corruption::kRange);
  EXPECT_EQ(s.topics.size(), 2u);
  EXPECT_TRUE(s.armed);
  EXPECT_EQ(fault::parse_spec("device_fault").kind, fault::Kind::kDeviceFault);
}

void expect_usage_error(const std::string& spec, const std::string& fragment) {
  try {
    fault::parse_spec(spec);
    FAIL() << spec << " accepted";
  } catch (const rehab::cli::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(FaultHook, RejectsBadSpecsNamingThePart) {
  expect_usage_error("delay_ms=0", "delay_ms=0 is not an integer in [1, 10000]");
  expect_usage_error("delay_ms=20x", "delay_ms=20x");
  expect_usage_error("corrupt=zero", "corrupt=zero: allowed nan, range");
  expect_usage_error("delay_ms=5,corrupt=nan", "exactly one of");
  expect_usage_error("armed", "exactly one of");
  expect_usage_error("corrupt=nan,topics=rehab/nowhere", "unknown topic 'rehab/nowhere'");
  expect_usage_error("corrupt=nan,topics=rehab/safety/estop", "is protected");
  expect_usage_error("corrupt=nan,topics=rehab/sim/stim_output", "is protected");
  expect_usage_error("device_fault,topics=rehab/robot/command", "device_fault takes no topics");
  expect_usage_error("sometimes", "unknown item 'sometimes'");
}

TEST(FaultHook, ProtectsSafetyAndDeviceLinks) {
  for (const char* t :
       {"rehab/health/heartbeat", "rehab/safety/events", "rehab/safety/estop",
        "rehab/session/control", "rehab/sim/robot_drive", "rehab/sim/stim_output"}) {
    EXPECT_TRUE(fault::is_protected(t)) << t;
  }
  EXPECT_FALSE(fault::is_protected("rehab/robot/command"));
  EXPECT_FALSE(fault::installed());
  EXPECT_FALSE(fault::selects("rehab/robot/command"));  // nothing installed: nothing selected
  EXPECT_FALSE(fault::armed());
}

TEST(FaultHook, CorruptedCommandsLeaveEveryEnvelope) {
  for (auto c : {fault::Corruption::kNan, fault::Corruption::kRange}) {
    rehab::msg::RobotCommand rc;
    rc.mode(rehab::msg::ROBOT_ASSIST);
    rc.target_position({0.1});
    rc.speed_fraction(0.5);
    fault::corrupt(rc, c);
    EXPECT_TRUE(!std::isfinite(rc.target_position()[0]) ||
                std::abs(rc.target_position()[0]) >= 1e3);
    EXPECT_TRUE(!std::isfinite(rc.speed_fraction()) || rc.speed_fraction() > 1);
    rehab::msg::StimulationCommand sc;
    sc.mode(rehab::msg::STIM_OFF);  // even an "off" command must become one the bridge rejects
    fault::corrupt(sc, c);
    ASSERT_FALSE(sc.channels().empty());
    const auto& ch = sc.channels().back();
    EXPECT_TRUE(c == fault::Corruption::kNan ? std::isnan(ch.amplitude()) : ch.channel() >= 16);
  }
}

}  // namespace
