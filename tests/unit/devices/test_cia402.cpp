// CANopen CiA 402: the master against the fake drive on the in-process fake bus, in virtual time
// (start-up by SDO to operation enabled, CSP following, hold, quick stop for SAFE, the drive's
// reaction to a lost master, an EMCY fault and its reset, a cut bus, an SDO abort), the statusword
// decoding, and SocketCAN where this kernel has it (skipped with a message where it has not).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "rehab/canopen/cia402_master.hpp"
#include "rehab/devices/fake_cia402.hpp"
#include "rehab/robot/cia402_robot.hpp"

namespace {
namespace co = rehab::canopen;
namespace msg = rehab::msg;

struct Bus {
  co::FakeBus bus;
  std::shared_ptr<co::FakeBus::Endpoint> m = bus.connect(), d = bus.connect();
  co::Cia402Master master{co::DriveConfig{}};
  rehab::devices::FakeCia402Drive drive{1};
  double t = 0;
  bool master_silent = false;
  void step(double seconds) {
    for (double end = t + seconds; t < end - 1e-12; t += 0.001) {
      if (!master_silent) {
        for (const auto& f : master.poll(t)) m->send(f);
      }
      co::CanFrame f;
      while (d->poll(f)) {
        for (const auto& r : drive.on_frame(f, t)) d->send(r);
      }
      for (const auto& r : drive.tick(t)) d->send(r);
      while (m->poll(f)) {
        if (!master_silent) master.on_frame(f, t);
      }
    }
  }
  std::string fault() const {
    double p, v, c;
    std::string why;
    master.reading(t, p, v, c, why);
    return why;
  }
  double position() const {
    double p, v, c;
    std::string why;
    master.reading(t, p, v, c, why);
    return p;
  }
};

rehab::robot::DriveSetpoint sp(msg::RobotMode m, double target = 0, double speed = 0.2) {
  rehab::robot::DriveSetpoint s;
  s.mode = m;
  s.target = {target};
  s.max_speed = speed;
  return s;
}

TEST(Cia402, StatuswordStates) {
  EXPECT_EQ(co::decode_statusword(0x0040), co::DriveState::kSwitchOnDisabled);
  EXPECT_EQ(co::decode_statusword(0x0031), co::DriveState::kReadyToSwitchOn);
  EXPECT_EQ(co::decode_statusword(0x0033), co::DriveState::kSwitchedOn);
  EXPECT_EQ(co::decode_statusword(0x1037), co::DriveState::kOperationEnabled);
  EXPECT_EQ(co::decode_statusword(0x0017), co::DriveState::kQuickStopActive);
  EXPECT_EQ(co::decode_statusword(0x0008), co::DriveState::kFault);
  EXPECT_EQ(co::decode_statusword(0x002F), co::DriveState::kFaultReaction);
}

TEST(Cia402, StartsUpToOperationEnabledAndFollowsInCsp) {
  Bus b;
  b.master.set_setpoint(sp(msg::ROBOT_HOLD), 0);
  EXPECT_FALSE(b.fault().empty());  // configuring
  b.step(0.5);
  ASSERT_TRUE(b.master.ready()) << b.fault();
  EXPECT_TRUE(b.drive.operational());
  EXPECT_EQ(b.master.drive_state(), co::DriveState::kOperationEnabled);
  EXPECT_EQ(b.fault(), "");
  const double start = b.position();
  EXPECT_NEAR(start, 12345 / 100000.0, 1e-9);  // where the drive was: no jump at enable
  b.master.set_setpoint(sp(msg::ROBOT_ASSIST, 0.2, 0.2), 0);
  b.step(0.4);  // 0.2 m/s for 0.4 s: half-way from 0.123
  EXPECT_NEAR(b.position(), start + 0.08, 0.004);
  b.step(0.6);
  EXPECT_NEAR(b.position(), 0.2, 1e-4);
  b.master.set_setpoint(sp(msg::ROBOT_HOLD, 0.0), 0);  // the target is ignored while holding
  b.step(0.3);
  EXPECT_NEAR(b.position(), 0.2, 1e-4);
  b.master.set_setpoint(sp(msg::ROBOT_SAFE), 0);
  b.step(0.05);
  EXPECT_EQ(b.master.drive_state(), co::DriveState::kQuickStopActive);
  b.master.set_setpoint(sp(msg::ROBOT_HOLD), 0);
  b.step(0.1);
  EXPECT_EQ(b.master.drive_state(), co::DriveState::kOperationEnabled);
}

TEST(Cia402, TheDriveQuickStopsWhenTheMasterFallsSilent) {
  Bus b;
  b.master.set_setpoint(sp(msg::ROBOT_ASSIST, 0.5, 0.1), 0);
  b.step(0.8);
  ASSERT_EQ(b.master.drive_state(), co::DriveState::kOperationEnabled);
  b.master_silent = true;  // the bridge's process dies: no heartbeat, no PDO, no SYNC
  const auto at = b.drive.position();
  b.step(0.5);
  EXPECT_EQ(b.drive.statusword() & 0x6F, 0x07);  // quick stop active, by 0x6007 = 3
  EXPECT_EQ(b.drive.position(), at);             // no SYNC: it moved no further
  auto events = b.drive.take_events();
  ASSERT_FALSE(events.empty());
  EXPECT_NE(events.back().find("master heartbeat lost"), std::string::npos);
}

TEST(Cia402, AnEmcyFaultIsReportedThenReset) {
  Bus b;
  b.master.set_setpoint(sp(msg::ROBOT_HOLD), 0);
  b.step(0.5);
  for (const auto& f : b.drive.inject_fault(0x2310)) b.d->send(f);  // over-current
  b.step(0.05);
  EXPECT_NE(b.fault().find("error code 0x2310"), std::string::npos) << b.fault();
  b.step(0.5);
  EXPECT_FALSE(b.fault().empty());  // held for 1 s
  b.step(1.0);
  EXPECT_EQ(b.master.drive_state(), co::DriveState::kOperationEnabled) << b.fault();
  EXPECT_EQ(b.fault(), "");
}

TEST(Cia402, ACutBusIsAFaultWithinTheHeartbeatTimeout) {
  Bus b;
  b.master.set_setpoint(sp(msg::ROBOT_HOLD), 0);
  b.step(0.5);
  ASSERT_EQ(b.fault(), "");
  b.bus.cut(true);
  const double at = b.t;
  while (b.fault().empty() && b.t < at + 1) b.step(0.001);
  EXPECT_LE(b.t - at, 0.3 + 0.002);  // the PDOs stop first (3 cycles); the heartbeat at 300 ms
  EXPECT_FALSE(b.fault().empty());
}

TEST(Cia402, AnSdoAbortNamesTheObject) {
  Bus b;
  b.drive.refuse_csp = true;
  b.step(0.1);
  EXPECT_NE(b.fault().find("refused modes of operation (CSP) (0x6060:0): SDO abort 0x06090030"),
            std::string::npos)
      << b.fault();
  EXPECT_FALSE(b.master.ready());
}

TEST(SocketCan, WhereTheKernelHasIt) {
  try {
    co::SocketCan can("vcan0");
    co::CanFrame f = co::frame(0x123, {1, 2, 3});
    can.send(f);  // on a vcan interface, another socket would receive it
    SUCCEED();
  } catch (const co::CanError& e) {
    GTEST_SKIP() << "SocketCAN not available here: " << e.what()
                 << " (every CANopen test runs on the fake bus)";
  }
}

}  // namespace

namespace {

// The backend with its I/O thread on the fake bus; the fake drive stepped by a thread of the test.
struct DriveOnBus {
  co::FakeBus bus;
  std::shared_ptr<co::FakeBus::Endpoint> end = bus.connect();
  rehab::devices::FakeCia402Drive drive{1};
  std::mutex mutex;
  std::atomic<bool> stop{false};
  std::thread thread{[this] {
    const auto t0 = std::chrono::steady_clock::now();
    while (!stop) {
      co::CanFrame f;
      const bool got = end->receive(f, std::chrono::milliseconds(1));
      std::lock_guard<std::mutex> lock(mutex);
      const double now =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (got) {
        for (const auto& r : drive.on_frame(f, now)) end->send(r);
      }
      for (const auto& r : drive.tick(now)) end->send(r);
    }
  }};
  ~DriveOnBus() {
    stop = true;
    thread.join();
  }
  std::uint16_t statusword() {
    std::lock_guard<std::mutex> lock(mutex);
    return drive.statusword();
  }
};

template <typename F>
bool wait_for(F f, std::chrono::milliseconds limit) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (!f() && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return f();
}

TEST(Cia402RobotBackend, MovesThenQuickStopsAtShutdown) {
  DriveOnBus d;
  {
    rehab::robot::Cia402Robot robot(co::FakeBus::own(d.bus.connect()), {co::DriveConfig{}}, {});
    robot.apply(sp(msg::ROBOT_HOLD));
    rehab::robot::DeviceReading r;
    ASSERT_TRUE(wait_for([&] { return robot.read(r) && !r.fault; }, std::chrono::seconds(2)))
        << r.fault_reason;
    robot.apply(sp(msg::ROBOT_ASSIST, 0.15, 0.5));
    ASSERT_TRUE(wait_for([&] { return robot.read(r) && std::fabs(r.position[0] - 0.15) < 1e-4; },
                         std::chrono::seconds(2)));
    EXPECT_EQ(d.statusword() & 0x6F, 0x27);
  }
  // The backend gone: its quick stop, applied with its SYNC.
  EXPECT_TRUE(
      wait_for([&] { return (d.statusword() & 0x6F) == 0x07; }, std::chrono::milliseconds(200)));
}

TEST(Cia402RobotBackend, ACutBusIsAFault) {
  DriveOnBus d;
  rehab::robot::Cia402Robot robot(co::FakeBus::own(d.bus.connect()), {co::DriveConfig{}}, {});
  robot.apply(sp(msg::ROBOT_HOLD));
  rehab::robot::DeviceReading r;
  ASSERT_TRUE(wait_for([&] { return robot.read(r) && !r.fault && (d.statusword() & 0x6F) == 0x27; },
                       std::chrono::seconds(2)));
  d.bus.cut(true);
  const auto at = std::chrono::steady_clock::now();
  ASSERT_TRUE(wait_for([&] { return robot.read(r) && r.fault; }, std::chrono::milliseconds(400)));
  std::printf(
      "bus cut: fault after %.0f ms: %s\n",
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - at).count(),
      r.fault_reason.c_str());
  // The drive, hearing no master, quick-stops on its own (0x6007 = 3) within its 300 ms.
  EXPECT_TRUE(
      wait_for([&] { return (d.statusword() & 0x6F) == 0x07; }, std::chrono::milliseconds(500)));
}

}  // namespace
