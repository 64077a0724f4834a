// Dynamixel Protocol 2.0: the e-manual's examples byte for byte, stuffing, round trips and
// resynchronisation; the servo master against the fake servo bus in virtual time (start-up,
// moving, holding, SAFE as torque off, the bus watchdog, a hardware error, a cut line); and the
// backend on a pty.
#include <gtest/gtest.h>
#include <poll.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "pty_device.hpp"
#include "rehab/devices/fake_dynamixel.hpp"
#include "rehab/dynamixel/servo_master.hpp"
#include "rehab/robot/dynamixel_robot.hpp"

namespace {
namespace dx = rehab::dynamixel;
namespace msg = rehab::msg;
using Bytes = std::vector<std::uint8_t>;

TEST(Dynamixel, EmanualExamples) {
  EXPECT_EQ(dx::encode({1, 0x01, 0, {}}),
            (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E}));
  EXPECT_EQ(
      dx::encode({1, 0x02, 0, dx::read_params(132, 4)}),
      (Bytes{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15}));
}

TEST(Dynamixel, StuffingRoundTripAndResync) {
  // A goal position whose bytes hold FF FF FD: sent as FF FF FD FD, LEN counts the extra byte.
  const dx::Packet w{1, 0x03, 0, {116, 0, 0xFF, 0xFF, 0xFD, 0x00}};
  const auto f = dx::encode(w);
  EXPECT_EQ(f[5], 6 + 3 + 1);  // params 6 + INST + CRC 2, plus the stuffed FD
  EXPECT_EQ((Bytes(f.begin() + 8, f.end() - 2)), (Bytes{116, 0, 0xFF, 0xFF, 0xFD, 0xFD, 0x00}));
  Bytes stream{0x00, 0x13, 0xFF};  // noise first
  stream.insert(stream.end(), f.begin(), f.end());
  auto bad = dx::encode({1, 0x55, 0, {1, 2, 3}});
  bad[9] ^= 0x40;  // a damaged status
  stream.insert(stream.end(), bad.begin(), bad.end());
  const auto status = dx::encode({7, dx::kStatus, 0x80, {0x2A}});
  stream.insert(stream.end(), status.begin(), status.end());
  for (std::size_t piece : {std::size_t{1}, std::size_t{5}, stream.size()}) {
    dx::Decoder d;
    std::vector<dx::Packet> out;
    std::vector<dx::Decoder::Drop> dropped;
    for (std::size_t i = 0; i < stream.size(); i += piece)
      d.feed(stream.data() + i, std::min(piece, stream.size() - i), out, &dropped);
    ASSERT_EQ(out.size(), 2u) << "pieces of " << piece;
    EXPECT_EQ(out[0].params, w.params);
    EXPECT_EQ(out[1].id, 7);
    EXPECT_EQ(out[1].error, 0x80);
    EXPECT_EQ(out[1].params, Bytes{0x2A});
    EXPECT_NE(std::find(dropped.begin(), dropped.end(), dx::Decoder::Drop::kChecksum),
              dropped.end());
  }
  EXPECT_EQ(dx::little_endian(Bytes{0xFE, 0xFF}.data(), 2, true), -2);
}

struct Bus {
  dx::ServoMaster pc;
  rehab::devices::FakeDynamixel servos{{1}};
  double t = 0;
  bool cut = false, quiet = false;
  explicit Bus(dx::ServoConfig c = config()) : pc(c) { pc.on_link_open(0); }
  static dx::ServoConfig config() {
    dx::ServoConfig c;
    c.ids = {1};
    return c;
  }
  void step(double seconds = 0.001) {
    for (double end = t + seconds; t < end - 1e-12; t += 0.001) {
      servos.tick(t);
      if (quiet) continue;  // the bridge went silent
      const auto out = pc.poll(t);
      if (out.empty() || cut) continue;
      const auto a = servos.on_bytes(out.data(), out.size(), t);
      if (!a.empty()) pc.on_bytes(a.data(), a.size(), t);
    }
  }
  rehab::robot::DeviceReading read() const {
    rehab::robot::DeviceReading r;
    pc.reading(t, r);
    return r;
  }
};

rehab::robot::DriveSetpoint setpoint(msg::RobotMode m, double target = 0, double speed = 1) {
  rehab::robot::DriveSetpoint s;
  s.mode = m;
  s.target = {target};
  s.max_speed = speed;
  return s;
}

TEST(DynamixelMaster, StartsUpArmsTheWatchdogThenMovesAndHolds) {
  Bus b;
  EXPECT_TRUE(b.read().fault);  // initialising
  b.step(0.05);
  ASSERT_TRUE(b.pc.ready());
  EXPECT_TRUE(b.servos.torque_on(1));
  EXPECT_FALSE(b.read().fault) << b.read().fault_reason;
  b.pc.set_setpoint(setpoint(msg::ROBOT_ASSIST, 0.5, 2.0));
  b.step(1.0);  // 0.5 rad at 2 rad/s
  EXPECT_NEAR(b.read().position[0], 0.5, 0.01);
  EXPECT_NEAR(b.servos.position(1), 2048 + 0.5 / (2 * M_PI / 4096), 2);
  b.pc.set_setpoint(setpoint(msg::ROBOT_HOLD, 1.5));  // the target is ignored while holding
  b.step(0.5);
  EXPECT_NEAR(b.read().position[0], 0.5, 0.01);
  b.pc.set_setpoint(setpoint(msg::ROBOT_SAFE));
  b.step(0.05);
  EXPECT_FALSE(b.servos.torque_on(1));  // a bench-top servo's SAFE: torque off
  b.pc.set_setpoint(setpoint(msg::ROBOT_HOLD));
  b.step(0.05);
  EXPECT_TRUE(b.servos.torque_on(1));
}

TEST(DynamixelMaster, TheServoStopsOnItsOwnWhenTheBridgeGoesQuiet) {
  Bus b;
  b.step(0.05);
  b.pc.set_setpoint(setpoint(msg::ROBOT_ASSIST, 3.0, 1.0));
  b.step(0.2);
  b.quiet = true;
  const auto at = b.servos.position(1);
  b.step(0.5);
  EXPECT_TRUE(b.servos.watchdog_fired(1));
  // Stopped within the 100 ms watchdog: at most 0.1 s more at 1 rad/s (65 ticks), not 0.5 s.
  EXPECT_LT(std::abs(b.servos.position(1) - at), 0.11 / (2 * M_PI / 4096));
  // The bridge back: its goal writes are refused (access error) → a fault, then a new start-up.
  b.quiet = false;
  b.step(0.02);
  EXPECT_TRUE(b.read().fault);
  EXPECT_NE(b.read().fault_reason.find("access error"), std::string::npos) << b.read().fault_reason;
  b.step(0.1);
  EXPECT_FALSE(b.servos.watchdog_fired(1));  // written 0 by the new start-up
}

TEST(DynamixelMaster, AHardwareErrorIsNamed) {
  Bus b;
  b.step(0.05);
  b.servos.inject_overload(1);
  b.step(0.05);
  const auto r = b.read();
  ASSERT_TRUE(r.fault);
  EXPECT_NE(r.fault_reason.find("hardware error: overload"), std::string::npos) << r.fault_reason;
  EXPECT_FALSE(b.servos.torque_on(1));
}

TEST(DynamixelMaster, ACutLineIsAFaultWithinTheAnswerTimeout) {
  Bus b;
  b.step(0.05);
  b.cut = true;
  const double at = b.t;
  while (!b.read().fault && b.t < at + 1) b.step();
  EXPECT_LE(b.t - at, 0.01 + 0.02 + 0.002);  // the next cycle's instruction unanswered
  EXPECT_NE(b.read().fault_reason.find("no status from servo 1"), std::string::npos);
  EXPECT_TRUE(b.pc.wants_reconnect());
}

// The fake servos on a pty, stepped by the test's device thread.
struct ServosOnPty {
  explicit ServosOnPty(std::uint8_t id) : servos({id}) {}
  rehab::devices::FakeDynamixel servos;
  rehab::testing::PtyDevice dev{[this](double now, const Bytes& in) {
    servos.tick(now);
    return servos.on_bytes(in.data(), in.size(), now);
  }};
  bool torque_on(std::uint8_t id) {
    std::lock_guard<std::mutex> lock(dev.mutex);
    return servos.torque_on(id);
  }
};

TEST(DynamixelRobotBackend, OnAPseudoTerminal) {
  using rehab::testing::wait_for;
  ServosOnPty bus(3);
  rehab::robot::ServoLink link;
  link.port = bus.dev.pty.slave_path();
  link.ids = {3};
  rehab::robot::DynamixelRobot robot(link, {});
  rehab::robot::DeviceReading r;
  ASSERT_TRUE(wait_for([&] { return robot.read(r) && !r.fault && !r.position.empty(); },
                       std::chrono::seconds(2)))
      << r.fault_reason;
  robot.apply(setpoint(msg::ROBOT_ASSIST, 0.3, 3.0));
  ASSERT_TRUE(wait_for([&] { return robot.read(r) && std::fabs(r.position[0] - 0.3) < 0.01; },
                       std::chrono::seconds(2)));
  bus.dev.unplug();
  ASSERT_TRUE(wait_for([&] { return robot.read(r) && r.fault; }, std::chrono::milliseconds(100)));
  std::printf("unplugged: %s\n", r.fault_reason.c_str());
}

TEST(DynamixelRobotBackend, ShutdownTurnsTorqueOff) {
  using rehab::testing::wait_for;
  ServosOnPty bus(1);
  rehab::robot::ServoLink link;
  link.port = bus.dev.pty.slave_path();
  link.ids = {1};
  auto robot = std::make_unique<rehab::robot::DynamixelRobot>(link, nullptr);
  rehab::robot::DeviceReading r;
  ASSERT_TRUE(wait_for([&] { return robot->read(r) && !r.fault && !r.position.empty(); },
                       std::chrono::seconds(2)));
  ASSERT_TRUE(bus.torque_on(1));
  robot.reset();
  EXPECT_FALSE(bus.torque_on(1));  // at once, not when the bus watchdog would have stopped it
}

}  // namespace
