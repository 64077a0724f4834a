// ScienceMode 4 mid level: the codec against the vectors of ../shared/devices/README.md (A2),
// computed with the maker's libsmpt and byte-identical here; round trips; resynchronisation; then
// the RehaMove 3 PC side against the fake device in virtual time, and the backend on a pty.
#include <gtest/gtest.h>
#include <poll.h>

#include <atomic>
#include <mutex>
#include <random>
#include <thread>

#include "pty_device.hpp"
#include "rehab/devices/fake_rehamove3.hpp"
#include "rehab/sciencemode/rehamove3_master.hpp"
#include "rehab/stim/serial_stimulator.hpp"

namespace {
namespace sm4 = rehab::sciencemode::sm4;
using Bytes = std::vector<std::uint8_t>;
using rehab::devices::FakeRehamove3;
using rehab::sciencemode::Rehamove3Config;
using rehab::sciencemode::Rehamove3Master;
using rehab::sciencemode::StimOutput;
using State = Rehamove3Master::State;

Bytes hexbytes(const char* s) {
  Bytes b;
  for (const char* p = s; *p;) {
    if (*p == ' ') {
      ++p;
      continue;
    }
    b.push_back(static_cast<std::uint8_t>(std::stoi(std::string(p, 2), nullptr, 16)));
    p += 2;
  }
  return b;
}

TEST(Sm4, LibsmptVectors) {
  EXPECT_EQ(sm4::encode({3, 34, {}}), hexbytes("F0 81 55 81 59 81 14 81 18 0C 22 0F"));
  EXPECT_EQ(sm4::encode({1, 30, {1}}), hexbytes("F0 81 55 81 58 81 B9 81 C8 04 1E 01 0F"));
  EXPECT_EQ(sm4::encode({4, 36, {2}}), hexbytes("F0 81 55 81 58 81 FC 81 56 10 24 02 0F"));
  // Ml_Update pn=2, channel 0, 25 ms, 3 points (200 us +20 mA, 100 us 0, 200 us -20 mA).
  std::vector<sm4::ChannelConfig> ch(1);
  ch[0].enabled = true;
  ch[0].period_ms = 25;
  ch[0].points = {{200, 20, 0}, {100, 0, 0}, {200, -20, 0}};
  EXPECT_EQ(sm4::encode({2, 32, sm4::ml_update_data(ch)}),
            hexbytes("F0 81 55 81 49 81 E3 81 DF 08 20 01 20 00 64 0C 85 50 00 06 44 B0 00 0C 84 "
                     "10 00 0F"));
}

TEST(Sm4, Crc16IsXmodem) {
  const std::string s = "123456789";  // CRC-16/XMODEM check value 0x31C3
  EXPECT_EQ(sm4::crc16(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), 0x31C3);
}

TEST(Sm4, RoundTripsAndResynchronises) {
  std::mt19937 rng(5);
  Bytes stream;
  std::vector<sm4::Packet> sent;
  for (int i = 0; i < 200; ++i) {
    sm4::Packet p{static_cast<std::uint8_t>(rng() % 64), static_cast<std::uint16_t>(rng() % 1024),
                  Bytes(rng() % 80)};
    for (auto& b : p.data) b = static_cast<std::uint8_t>(rng() % 3 == 0 ? 0x81 : rng());
    const auto f = sm4::encode(p);
    if (i % 10 == 3) stream.insert(stream.end(), {0x12, 0xF0, 0x81, 0x55});  // noise, a cut frame
    stream.insert(stream.end(), f.begin(), f.end());
    sent.push_back(p);
  }
  for (std::size_t piece : {std::size_t{1}, std::size_t{13}, stream.size()}) {
    sm4::Decoder d;
    std::vector<sm4::Packet> got;
    std::vector<sm4::Decoder::Rejected> rejected;
    for (std::size_t i = 0; i < stream.size(); i += piece)
      d.feed(stream.data() + i, std::min(piece, stream.size() - i), got, &rejected);
    ASSERT_EQ(got.size(), sent.size()) << "pieces of " << piece;
    EXPECT_FALSE(rejected.empty());
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].number, sent[i].number);
      EXPECT_EQ(got[i].command, sent[i].command);
      EXPECT_EQ(got[i].data, sent[i].data);
    }
  }
  auto bad = sm4::encode({1, 30, {1}});
  bad[6] ^= 0x01;  // the checksum
  sm4::Decoder d;
  std::vector<sm4::Packet> got;
  std::vector<sm4::Decoder::Rejected> rejected;
  d.feed(bad.data(), bad.size(), got, &rejected);
  ASSERT_EQ(rejected.size(), 1u);
  EXPECT_EQ(rejected[0].why, sm4::Decoder::Drop::kChecksum);
  ASSERT_TRUE(rejected[0].unverified);
  EXPECT_EQ(rejected[0].unverified->command, 30);
  EXPECT_THROW(sm4::encode({64, 30, {}}), std::invalid_argument);
  EXPECT_THROW(sm4::encode({0, 1024, {}}), std::invalid_argument);
}

TEST(Sm4, MlUpdateFieldsAndLimits) {
  std::vector<sm4::ChannelConfig> ch(4);
  ch[2].enabled = true;
  ch[2].period_ms = 1000;
  ch[2].points = {{300, 30.5, 0}, {100, 0, 0}, {300, -30.5, 0}};
  const auto d = sm4::ml_update_data(ch);
  EXPECT_EQ(d[0], 0x04);
  std::string why;
  const auto back = sm4::parse_ml_update_data(d, why);
  ASSERT_TRUE(back) << why;
  EXPECT_TRUE((*back)[2].enabled);
  EXPECT_DOUBLE_EQ((*back)[2].period_ms, 1000);
  EXPECT_DOUBLE_EQ((*back)[2].points[0].current_ma, 30.5);
  EXPECT_DOUBLE_EQ((*back)[2].points[2].current_ma, -30.5);
  ch[2].points[0].current_ma = 150.5;
  EXPECT_THROW(sm4::ml_update_data(ch), std::invalid_argument);
  ch[2].points[0].current_ma = 30.25;  // off the 0.5 mA grid
  EXPECT_THROW(sm4::ml_update_data(ch), std::invalid_argument);
  ch[2].points[0].current_ma = 30;
  ch[2].period_ms = 0.25;
  EXPECT_THROW(sm4::ml_update_data(ch), std::invalid_argument);
  EXPECT_FALSE(sm4::parse_ml_update_data(Bytes{0x01, 0x20}, why));
  EXPECT_NE(why.find("cut off"), std::string::npos) << why;
}

struct Bench {
  Rehamove3Master pc{Rehamove3Config{}};
  FakeRehamove3 device;
  double t = 0;
  bool cut = false;
  Bench() { pc.on_link_open(0); }
  void step(double seconds = 0.001) {
    for (double end = t + seconds; t < end - 1e-12; t += 0.001) {
      device.tick(t);
      const auto to_device = pc.poll(t);
      if (!to_device.empty() && !cut) {
        const auto a = device.on_bytes(to_device.data(), to_device.size(), t);
        if (!a.empty()) pc.on_bytes(a.data(), a.size(), t);
      }
      pc.take_log();
    }
  }
  bool fault(std::string* why = nullptr) const {
    std::string w;
    const bool f = pc.fault(t, w);
    if (why) *why = w;
    return f;
  }
};

std::vector<StimOutput> on1(double ma, double hz = 30, double us = 300) {
  std::vector<StimOutput> o(4);
  o[1] = {ma, hz, us};
  return o;
}

TEST(Rehamove3, InitialisesThenStimulatesBiphasic) {
  Bench b;
  EXPECT_TRUE(b.fault());
  b.step(0.01);
  EXPECT_EQ(b.pc.state(), State::kReady);
  EXPECT_FALSE(b.fault());
  b.pc.set_outputs(on1(20.7));
  b.step(0.01);
  EXPECT_EQ(b.pc.state(), State::kRunning);
  EXPECT_DOUBLE_EQ(b.device.outputs()[1].amplitude_ma, 20.5);  // 0.5 mA steps, rounded down
  EXPECT_NEAR(b.device.outputs()[1].frequency_hz, 1000.0 / 33.5, 1e-9);
  EXPECT_DOUBLE_EQ(b.device.outputs()[1].pulse_width_us, 300);
  EXPECT_DOUBLE_EQ(b.pc.applied()[1].amplitude_ma, 20.5);
  b.pc.set_outputs(on1(0));
  b.step(0.002);
  EXPECT_FALSE(b.device.stimulating());
  EXPECT_NE(b.pc.state(), State::kRunning);  // Ml_Stop, then Ml_Init again before the next
  b.pc.set_outputs(on1(10));
  b.step(0.01);
  EXPECT_DOUBLE_EQ(b.device.outputs()[1].amplitude_ma, 10);
}

TEST(Rehamove3, PollsKeepTheDeviceStimulating) {
  Bench b;
  b.step(0.01);
  b.pc.set_outputs(on1(15));
  b.step(6.0);  // three of the device's 2 s watchdogs
  EXPECT_TRUE(b.device.stimulating());
  EXPECT_FALSE(b.fault());
}

TEST(Rehamove3, ACutLineIsAFaultAndTheDeviceStopsOnItsOwn) {
  Bench b;
  b.step(0.01);
  b.pc.set_outputs(on1(15));
  b.step(0.05);
  b.cut = true;
  const double at = b.t;
  while (!b.fault() && b.t < at + 1) b.step();
  std::string why;
  ASSERT_TRUE(b.fault(&why));
  EXPECT_LE(b.t - at, 0.1 + 0.1 + 0.002);  // the next poll (100 ms while running) unanswered
  EXPECT_NE(why.find("no answer"), std::string::npos) << why;
  EXPECT_TRUE(b.pc.wants_reconnect());
  while (b.device.stimulating() && b.t < at + 4) b.step();
  EXPECT_FALSE(b.device.stimulating());
  EXPECT_LE(b.t - at, 2.0 + 0.1 + 0.002);  // 2 s after the last poll it answered
}

TEST(Rehamove3, AnElectrodeErrorIsAFault) {
  Bench b;
  b.step(0.01);
  b.pc.set_outputs(on1(15));
  b.step(0.05);
  b.device.inject("electrode", b.t);
  const double at = b.t;
  while (!b.fault() && b.t < at + 1) b.step();
  std::string why;
  ASSERT_TRUE(b.fault(&why));
  EXPECT_LE(b.t - at, 0.1 + 0.002);  // at the next poll
  EXPECT_NE(why.find("electrode error on channel 1"), std::string::npos) << why;
  EXPECT_FALSE(b.device.stimulating());
  b.step(0.5);
  EXPECT_FALSE(b.device.stimulating());  // nothing restarts while the fault lasts
}

TEST(Rehamove3, RefusalsAreFaults) {
  rehab::devices::FakeRehamove3Config dc;
  dc.max_current_ma = 20;
  Bench b;
  b.device = FakeRehamove3(dc);
  b.step(0.01);
  b.pc.set_outputs(on1(25));
  b.step(0.01);
  std::string why;
  ASSERT_TRUE(b.fault(&why));
  EXPECT_NE(why.find("refused Ml_Update: parameter error"), std::string::npos) << why;
  // A pulse that does not fit its period is refused before it is sent.
  Rehamove3Master pc{Rehamove3Config{}};
  EXPECT_TRUE(pc.channels_for(on1(10, 200, 4000), why).empty());
  EXPECT_NE(why.find("cannot be shaped"), std::string::npos) << why;
}

TEST(Rehamove3Backend, OnAPseudoTerminal) {
  FakeRehamove3 device;
  rehab::testing::PtyDevice dev([&](double now, const Bytes& in) {
    device.tick(now);
    return device.on_bytes(in.data(), in.size(), now);
  });
  const auto current = [&](int ch) {
    std::lock_guard<std::mutex> lock(dev.mutex);
    return device.outputs()[static_cast<std::size_t>(ch)].amplitude_ma;
  };
  using rehab::testing::wait_for;
  rehab::stim::SerialStimulatorOptions o;
  o.port = dev.pty.slave_path();
  o.line = rehab::stim::kRehamove3Line;
  rehab::stim::SerialStimulator stim(std::make_unique<Rehamove3Master>(Rehamove3Config{}), o);
  std::string why;
  ASSERT_TRUE(wait_for([&] { return !stim.fault(why); }, std::chrono::seconds(2))) << why;
  std::vector<rehab::stim::ChannelOutput> out(8);
  out[0] = {12, 40, 250};
  stim.apply(out);
  ASSERT_TRUE(wait_for([&] { return current(0) == 12; }, std::chrono::seconds(1)));
  dev.unplug();
  ASSERT_TRUE(wait_for([&] { return stim.fault(why); }, std::chrono::milliseconds(100)));
  EXPECT_EQ(stim.applied()[0].amplitude_ma, 0);
}

}  // namespace
