// The RehaStim 2 PC side (Rehastim2Master) against the fake device (FakeRehastim2) in virtual
// time, byte for byte through both codecs; then the backend (SerialStimulator) on a real
// pseudo-terminal with the fake device on its other end.
#include <gtest/gtest.h>
#include <poll.h>

#include <atomic>
#include <thread>

#include "pty_device.hpp"
#include "rehab/devices/fake_rehastim2.hpp"
#include "rehab/sciencemode/rehastim2_master.hpp"
#include "rehab/stim/serial_stimulator.hpp"

namespace {
namespace sm2 = rehab::sciencemode::sm2;
using rehab::devices::FakeRehastim2;
using rehab::sciencemode::Rehastim2Config;
using rehab::sciencemode::Rehastim2Master;
using rehab::sciencemode::StimOutput;
using State = Rehastim2Master::State;

// Both ends on one virtual clock, stepped by 1 ms; `cut` drops what the PC sends (a broken line).
struct Bench {
  Rehastim2Master pc{Rehastim2Config{}};
  FakeRehastim2 device;
  double t = 0;
  bool cut = false;
  std::vector<std::string> pc_log;

  explicit Bench(rehab::devices::FakeRehastim2Config dc = {}) : device(dc) { pc.on_link_open(t); }
  void step(double seconds = 0.001) {
    for (double end = t + seconds; t < end - 1e-12; t += 0.001) {
      auto to_pc = device.tick(t);
      if (!to_pc.empty()) pc.on_bytes(to_pc.data(), to_pc.size(), t);
      const auto to_device = pc.poll(t);
      if (!to_device.empty() && !cut) {
        const auto answer = device.on_bytes(to_device.data(), to_device.size(), t);
        if (!answer.empty()) pc.on_bytes(answer.data(), answer.size(), t);
      }
      for (auto& l : pc.take_log()) pc_log.push_back(l);
    }
  }
  bool fault(std::string* why = nullptr) const {
    std::string w;
    const bool f = pc.fault(t, w);
    if (why) *why = w;
    return f;
  }
};

std::vector<StimOutput> one(double ma, double hz = 35, double us = 250) {
  std::vector<StimOutput> o(8);
  o[0] = {ma, hz, us};
  return o;
}

TEST(Rehastim2, GreetsThenStimulatesWhatItIsTold) {
  Bench b;
  EXPECT_TRUE(b.fault());  // no greeting yet
  b.step(0.6);
  EXPECT_EQ(b.pc.state(), State::kIdle);
  EXPECT_EQ(b.device.mode(), FakeRehastim2::Mode::kStart);
  EXPECT_FALSE(b.fault());
  b.pc.set_outputs(one(20.4));
  b.step(0.01);
  EXPECT_EQ(b.pc.state(), State::kRunning);
  // Whole mA, never above what was commanded; t1 on the 0.5 ms grid nearest 1/35 s (28.5 ms).
  EXPECT_EQ(b.device.outputs()[0].amplitude_ma, 20);
  EXPECT_NEAR(b.device.outputs()[0].frequency_hz, 1000.0 / 28.5, 1e-9);
  EXPECT_EQ(b.device.outputs()[0].pulse_width_us, 250);
  EXPECT_EQ(b.pc.applied()[0].amplitude_ma, 20);
  for (int ch = 1; ch < 8; ++ch) EXPECT_EQ(b.device.outputs()[ch].amplitude_ma, 0);
}

TEST(Rehastim2, UpdatesAtMostOncePerMainIntervalAndStopsAtOnce) {
  Bench b;
  b.step(0.6);
  b.pc.set_outputs(one(10, 40));  // t1 25 ms
  b.step(0.005);
  const auto updates = b.pc.counters().updates;
  for (int i = 0; i < 100; ++i) {  // a ramp: a new value every millisecond for 100 ms
    b.pc.set_outputs(one(10 + 0.2 * i, 40));
    b.step(0.001);
  }
  b.step(0.03);
  EXPECT_LE(b.pc.counters().updates - updates, 100 / 25 + 2);
  EXPECT_EQ(b.device.outputs()[0].amplitude_ma, 29);  // the last value arrived
  b.pc.set_outputs(one(0));
  b.step(0.001);  // one step: the stop does not wait for t1
  EXPECT_FALSE(b.device.stimulating());
  EXPECT_EQ(b.pc.state(), State::kIdle);
}

TEST(Rehastim2, KeepAliveHoldsTheDeviceWatchdogOff) {
  Bench b;
  b.step(0.6);
  b.pc.set_outputs(one(15));
  b.step(5.0);  // nothing new to say for 5 s
  EXPECT_TRUE(b.device.stimulating());
  EXPECT_FALSE(b.fault());
  EXPECT_GE(b.pc.counters().keepalives, 5.0 / 0.4 - 1);
}

TEST(Rehastim2, ABrokenLineIsAFaultAndTheDeviceStopsOnItsOwn) {
  Bench b;
  b.step(0.6);
  b.pc.set_outputs(one(15));
  b.step(0.05);
  ASSERT_TRUE(b.device.stimulating());
  b.cut = true;
  const double cut_at = b.t;
  while (!b.fault() && b.t < cut_at + 1) b.step();
  std::string why;
  ASSERT_TRUE(b.fault(&why));
  // The next keep-alive goes unanswered: a fault within keep-alive + ack timeout.
  EXPECT_LE(b.t - cut_at, 0.4 + 0.1 + 0.002);
  EXPECT_NE(why.find("no answer"), std::string::npos) << why;
  EXPECT_TRUE(b.pc.wants_reconnect());
  while (b.device.stimulating() && b.t < cut_at + 3) b.step();
  // The device's own watchdog: 1.2 s after the last valid packet it received.
  EXPECT_FALSE(b.device.stimulating());
  EXPECT_LE(b.t - cut_at, 1.2 + 0.002);
  EXPECT_EQ(b.device.mode(), FakeRehastim2::Mode::kGreeting);
}

TEST(Rehastim2, AStimulationErrorIsAFaultHeldThenCleared) {
  Bench b;
  b.step(0.6);
  b.pc.set_outputs(one(15));
  b.step(0.05);
  const auto e = b.device.inject_error(sm2::kErrorElectrode, b.t);
  b.pc.on_bytes(e.data(), e.size(), b.t);
  std::string why;
  ASSERT_TRUE(b.fault(&why));
  EXPECT_NE(why.find("electrode"), std::string::npos) << why;
  EXPECT_FALSE(b.device.stimulating());
  EXPECT_EQ(b.pc.applied()[0].amplitude_ma, 0);
  EXPECT_EQ(b.pc.state(), State::kIdle);
  // The bridge switches off while the fault lasts (its outputs go to 0), then may start again.
  b.pc.set_outputs(one(0));
  b.step(0.9);
  EXPECT_TRUE(b.fault());
  b.step(0.2);
  EXPECT_FALSE(b.fault());
  b.pc.set_outputs(one(12));
  b.step(0.05);
  EXPECT_EQ(b.device.outputs()[0].amplitude_ma, 12);
}

TEST(Rehastim2, RefusalsAndGarbageAreFaults) {
  rehab::devices::FakeRehastim2Config dc;
  dc.max_current_ma = 30;  // this device's own limit, below what is asked
  Bench b(dc);
  b.step(0.6);
  b.pc.set_outputs(one(40));
  b.step(0.02);
  std::string why;
  ASSERT_TRUE(b.fault(&why));
  EXPECT_NE(why.find("refused StartChannelListMode: parameter error"), std::string::npos) << why;
  EXPECT_FALSE(b.device.stimulating());

  Bench g;
  g.step(0.6);
  ASSERT_FALSE(g.fault());
  const std::vector<std::uint8_t> junk{0x13, 0x37, 0xF0, 0x81, 0x00, 0x81, 0x00, 0x99, 0x0F};
  g.pc.on_bytes(junk.data(), junk.size(), g.t);
  ASSERT_TRUE(g.fault(&why));
  EXPECT_NE(why.find("garbage"), std::string::npos) << why;
}

TEST(Rehastim2, ADeviceRestartIsAFault) {
  Bench b;
  b.step(0.6);
  b.pc.set_outputs(one(15));
  b.step(0.05);
  // The device power-cycles: a new one greets on the same line.
  b.device = FakeRehastim2();
  b.step(0.6);
  std::string why;
  ASSERT_TRUE(b.fault(&why));
  EXPECT_NE(why.find("restarted"), std::string::npos) << why;
  EXPECT_EQ(b.pc.applied()[0].amplitude_ma, 0);
  // Nothing starts again while the fault lasts (1 s from the greeting), though 15 mA are still
  // wanted; the bridge has disarmed by then and needs a therapist's arm.
  EXPECT_FALSE(b.device.stimulating());
  b.step(0.3);
  EXPECT_FALSE(b.device.stimulating());
}

TEST(Rehastim2, FrequenciesOfOneChannelList) {
  Rehastim2Master pc{Rehastim2Config{}};
  std::string why;
  auto o = one(10, 20);
  o[1] = {10, 5, 200};  // 20 Hz / 4: a low-frequency channel, factor 3
  auto list = pc.channel_list_for(o, why);
  ASSERT_TRUE(list.has_value()) << why;
  EXPECT_DOUBLE_EQ(list->main_interval_ms, 50);
  EXPECT_EQ(list->low_frequency_mask, 0x02);
  EXPECT_EQ(list->low_frequency_factor, 3);
  o[1].frequency_hz = 13;  // 20 / 13 is no integer
  EXPECT_FALSE(pc.channel_list_for(o, why).has_value());
  EXPECT_NE(why.find("cannot run beside"), std::string::npos) << why;
  EXPECT_FALSE(pc.channel_list_for(one(0), why).has_value());
  EXPECT_TRUE(why.empty());  // all off: no list, and nothing wrong

  Bench b;
  b.step(0.6);
  o[1].frequency_hz = 5;
  b.pc.set_outputs(o);
  b.step(0.02);
  EXPECT_DOUBLE_EQ(b.device.outputs()[0].frequency_hz, 20);
  EXPECT_DOUBLE_EQ(b.device.outputs()[1].frequency_hz, 5);
}

// The backend on a pseudo-terminal: the fake device runs on its master end in a thread.
struct PtyDevice {
  FakeRehastim2 device;
  rehab::testing::PtyDevice link{[this](double now, const std::vector<std::uint8_t>& in) {
    auto out = device.tick(now);
    const auto a = device.on_bytes(in.data(), in.size(), now);
    out.insert(out.end(), a.begin(), a.end());
    return out;
  }};
  rehab::serial::Pty& pty = link.pty;
  std::mutex& mutex = link.mutex;
  double current(int ch) {
    std::lock_guard<std::mutex> lock(mutex);
    return device.outputs()[static_cast<std::size_t>(ch)].amplitude_ma;
  }
  void unplug() { link.unplug(); }
};

std::unique_ptr<rehab::stim::SerialStimulator> rehastim2_on(
    const std::string& port, std::function<void(const std::string&)> log = {}) {
  rehab::stim::SerialStimulatorOptions o;
  o.port = port;
  o.line = rehab::stim::kRehastim2Line;
  o.log = std::move(log);
  return std::make_unique<rehab::stim::SerialStimulator>(
      std::make_unique<Rehastim2Master>(Rehastim2Config{}), std::move(o));
}

using rehab::testing::wait_for;

TEST(Rehastim2Backend, OnAPseudoTerminal) {
  PtyDevice dev;
  std::vector<std::string> log;
  std::mutex log_mutex;
  auto stim = rehastim2_on(dev.pty.slave_path(), [&](const std::string& l) {
    std::lock_guard<std::mutex> lock(log_mutex);
    log.push_back(l);
  });
  std::string why;
  ASSERT_TRUE(wait_for([&] { return !stim->fault(why); }, std::chrono::seconds(3))) << why;
  std::vector<rehab::stim::ChannelOutput> out(8);
  out[2] = {18, 35, 300};
  stim->apply(out);
  ASSERT_TRUE(wait_for([&] { return dev.current(2) == 18; }, std::chrono::seconds(1)));
  out[2] = {};
  stim->apply(out);
  ASSERT_TRUE(wait_for([&] { return dev.current(2) == 0; }, std::chrono::seconds(1)));
  out[2] = {18, 35, 300};
  stim->apply(out);
  ASSERT_TRUE(wait_for([&] { return dev.current(2) == 18; }, std::chrono::seconds(1)));
  // The cable pulled: a fault within 100 ms (the requirement, not a benchmark).
  const auto pulled = std::chrono::steady_clock::now();
  dev.unplug();
  ASSERT_TRUE(wait_for([&] { return stim->fault(why); }, std::chrono::milliseconds(100))) << why;
  const auto ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - pulled);
  EXPECT_EQ(stim->applied()[2].amplitude_ma, 0);
  std::printf("fault %.1f ms after the pty closed: %s\n", ms.count(), why.c_str());
  stim.reset();  // the I/O thread stops without a link
}

TEST(Rehastim2Backend, ShutdownSendsAStop) {
  PtyDevice dev;
  auto stim = rehastim2_on(dev.pty.slave_path());
  std::string why;
  ASSERT_TRUE(wait_for([&] { return !stim->fault(why); }, std::chrono::seconds(3))) << why;
  std::vector<rehab::stim::ChannelOutput> out(8);
  out[0] = {25, 50, 200};
  stim->apply(out);
  ASSERT_TRUE(wait_for([&] { return dev.current(0) == 25; }, std::chrono::seconds(1)));
  stim.reset();
  EXPECT_EQ(dev.current(0), 0);  // at once, not the device watchdog's 1.2 s later
  std::lock_guard<std::mutex> lock(dev.mutex);
  EXPECT_EQ(dev.device.mode(), FakeRehastim2::Mode::kStart);
}

TEST(Rehastim2Backend, AMissingPortIsAFaultNamingIt) {
  auto stim = rehastim2_on("/nonexistent/ttyUSB9");
  std::string why;
  ASSERT_TRUE(wait_for([&] { return stim->fault(why) && why.find("ttyUSB9") != std::string::npos; },
                       std::chrono::seconds(1)))
      << why;
  EXPECT_NE(why.find("No such file"), std::string::npos) << why;
}

}  // namespace
