// OpenBCI Cyton: the 33-byte packet and its scale as OpenBCI documents them, the parser's
// resynchronisation, the link's reset / start handshake and counter gaps in virtual time against
// the fake board, and the EMG source on a pty (blocks of µV at 250 Hz, a pulled cable).
#include <gtest/gtest.h>

#include <cmath>

#include "pty_device.hpp"
#include "rehab/devices/fake_cyton.hpp"
#include "rehab/gateway/cyton.hpp"
#include "rehab/gateway/gateway.hpp"

namespace {
namespace cy = rehab::gateway::cyton;
using Bytes = std::vector<std::uint8_t>;

TEST(Cyton, PacketAndScale) {
  // 4.5 V / 24 / (2^23 - 1) = 0.02235 µV per count at the default gain.
  EXPECT_NEAR(cy::uv_per_count(24), 0.02235, 0.00001);
  EXPECT_THROW(cy::uv_per_count(3), std::invalid_argument);
  cy::Packet p;
  p.counter = 7;
  p.counts = {1, -1, 0x7FFFFF, -0x800000, 0x123456, 0, 0, 2};
  const auto b = cy::encode(p);
  EXPECT_EQ(b[0], 0xA0);
  EXPECT_EQ(b[1], 7);
  EXPECT_EQ((Bytes{b[5], b[6], b[7]}), (Bytes{0xFF, 0xFF, 0xFF}));  // -1, MSB first
  EXPECT_EQ((Bytes{b[14], b[15], b[16]}), (Bytes{0x12, 0x34, 0x56}));
  EXPECT_EQ(b[32], 0xC0);
  cy::Parser parser;
  std::vector<cy::Packet> out;
  Bytes stream{0x01, 0xA0, 0x33};  // noise, and a header that is not one
  stream.insert(stream.end(), b.begin(), b.end());
  stream.insert(stream.end(), b.begin(), b.begin() + 10);  // a packet cut off
  for (auto x : stream) parser.feed(&x, 1, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].counts, p.counts);
  EXPECT_EQ(parser.dropped_bytes(), 3u);
}

struct Board {
  cy::CytonLink link{[] {
    cy::CytonConfig c;
    c.channels = 2;
    return c;
  }()};
  rehab::devices::FakeCyton board;
  double t = 0;
  void step(double seconds) {
    for (double end = t + seconds; t < end - 1e-12; t += 0.001) {
      auto out = link.poll(t);
      if (!out.empty()) {
        const auto a = board.on_bytes(out.data(), out.size(), t);
        if (!a.empty()) link.on_bytes(a.data(), a.size(), t);
      }
      const auto p = board.tick(t);
      if (!p.empty()) link.on_bytes(p.data(), p.size(), t);
    }
  }
};

TEST(CytonLink, ResetsStartsAndCountsWhatTheCounterLost) {
  Board b;
  b.link.on_link_open(0);
  b.step(0.05);
  ASSERT_TRUE(b.link.streaming()) << b.link.problem();
  ASSERT_TRUE(b.board.streaming());
  b.link.take_samples();
  b.step(1.0);
  auto s = b.link.take_samples();
  EXPECT_NEAR(static_cast<double>(s.size()), 250, 2);
  // The square wave: +100 µV on channel 0 for the first 25 samples (to the count's resolution).
  EXPECT_NEAR(s[0].uv[0], (s[0].index % 50) < 25 ? 100 : -100, 0.03);
  EXPECT_NEAR(s[0].uv[1], (s[0].index % 50) < 25 ? 200 : -200, 0.03);
  const auto last = s.back().index;
  b.board.skip(3);
  b.step(0.2);
  s = b.link.take_samples();
  EXPECT_EQ(b.link.missing_samples(), 3u);
  ASSERT_FALSE(s.empty());
  EXPECT_EQ(s.front().index, last + 4);  // the three lost samples keep their places
}

TEST(CytonLink, AStalledStreamIsSeen) {
  Board b;
  b.link.on_link_open(0);
  b.step(0.05);
  ASSERT_TRUE(b.link.streaming());
  const std::uint8_t stop = 's';
  b.board.on_bytes(&stop, 1, b.t);  // the board goes quiet
  b.step(0.15);
  EXPECT_TRUE(b.link.wants_reconnect());
  EXPECT_NE(b.link.problem().find("stalled"), std::string::npos) << b.link.problem();
}

TEST(CytonSource, OnAPseudoTerminal) {
  rehab::devices::FakeCyton board;
  rehab::testing::PtyDevice dev([&](double now, const Bytes& in) {
    auto out = board.on_bytes(in.data(), in.size(), now);
    const auto p = board.tick(now);
    out.insert(out.end(), p.begin(), p.end());
    return out;
  });
  cy::CytonConfig c;
  c.port = dev.pty.slave_path();
  c.channels = 2;
  c.block_samples = 5;
  cy::CytonEmgSource source(c);
  rehab::gateway::SourceBlock block;
  ASSERT_TRUE(source.next(block, std::chrono::seconds(3))) << source.health_detail();
  EXPECT_EQ(block.channels, 2);
  EXPECT_DOUBLE_EQ(block.sample_rate_hz, 250);
  EXPECT_EQ(block.samples.size(), 10u);
  std::uint64_t index = block.first_index + 5;
  for (int i = 0; i < 49; ++i) {
    ASSERT_TRUE(source.next(block, std::chrono::seconds(1)));
    EXPECT_EQ(block.first_index, index);  // continuous
    index += 5;
  }
  // The gateway's checks take it as it is: 2 channels at 250 Hz, within the input range.
  rehab::gateway::GatewayConfig gc;
  gc.source = "cyton";
  gc.channels = 2;
  gc.sample_rate_hz = 250;
  gc.frame_samples = 5;
  gc.input_range_uv = 187500;
  rehab::gateway::Gateway gw(gc);
  int frames = 0;
  EXPECT_EQ(gw.push(block, [&](const rehab::gateway::Frame&) { ++frames; }), "");
  EXPECT_EQ(frames, 1);
  // While it streams, the detail names no problem; the cable pulled, it says why within 100 ms
  // (the link gone, then the port it cannot open again).
  EXPECT_EQ(source.health_detail().find(';'), std::string::npos) << source.health_detail();
  dev.unplug();
  EXPECT_TRUE(rehab::testing::wait_for(
      [&] { return source.health_detail().find(';') != std::string::npos; },
      std::chrono::milliseconds(100)))
      << source.health_detail();
}

}  // namespace
