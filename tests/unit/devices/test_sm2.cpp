// ScienceMode 2 codec: the sheet's rules and the vectors of ../shared/devices/README.md (A1),
// stuffing of every special byte, round trips, and the receive side resynchronising after noise,
// a cut-off frame, a bad checksum, a wrong length and broken stuffing.
#include <gtest/gtest.h>

#include <random>

#include "rehab/sciencemode/sm2.hpp"

namespace {
namespace sm2 = rehab::sciencemode::sm2;
using Bytes = std::vector<std::uint8_t>;

std::vector<sm2::Packet> decode_all(const Bytes& b,
                                    std::vector<sm2::Decoder::Rejected>* r = nullptr,
                                    std::size_t piece = 0) {
  sm2::Decoder d;
  std::vector<sm2::Packet> out;
  if (piece == 0) {
    d.feed(b.data(), b.size(), out, r);
  } else {
    for (std::size_t i = 0; i < b.size(); i += piece)
      d.feed(b.data() + i, std::min(piece, b.size() - i), out, r);
  }
  return out;
}

TEST(Sm2, SheetVectors) {
  EXPECT_EQ(sm2::encode({5, 4, {}}), (Bytes{0xF0, 0x81, 0x08, 0x81, 0x57, 0x05, 0x04, 0x0F}));
  EXPECT_EQ(sm2::encode({7, 34, {}}), (Bytes{0xF0, 0x81, 0xD0, 0x81, 0x57, 0x07, 0x22, 0x0F}));
}

TEST(Sm2, Crc8IsPolynomial07) {
  // CRC-8 (x^8+x^2+x+1) of "123456789" is 0xF4 (the catalogue's check value of CRC-8/SMBUS).
  const std::string s = "123456789";
  EXPECT_EQ(sm2::crc8(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), 0xF4);
}

TEST(Sm2, SpecialBytesAreStuffedAndCounted) {
  const auto f = sm2::encode({0x81, 32, {0xF0, 0x0F, 0x55, 0x00}});
  // 81 → 81 D4, F0 → 81 A5, 0F → 81 5A; the rest as it is. Length: the stuffed span, 9 bytes.
  const Bytes stuffed{0x81, 0xD4, 0x20, 0x81, 0xA5, 0x81, 0x5A, 0x55, 0x00};
  ASSERT_EQ(f.size(), 5 + stuffed.size() + 1);
  EXPECT_EQ(Bytes(f.begin() + 5, f.end() - 1), stuffed);
  EXPECT_EQ(f[4], 9 ^ 0x55);
  EXPECT_EQ(f[2], sm2::crc8(stuffed.data(), stuffed.size()) ^ 0x55);
  const auto p = decode_all(f);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].number, 0x81);
  EXPECT_EQ(p[0].data, (Bytes{0xF0, 0x0F, 0x55, 0x00}));
}

TEST(Sm2, ChecksumThatStuffsToAStartByteStillDecodes) {
  // A checksum of A5 is sent as 81 F0: the header is read by position, not scanned.
  for (int n = 0; n < 256; ++n) {
    const Bytes payload{static_cast<std::uint8_t>(n), 4};
    if (sm2::crc8(payload.data(), 2) != 0xA5) continue;
    const auto f = sm2::encode({static_cast<std::uint8_t>(n), 4, {}});
    EXPECT_EQ(f[2], 0xF0);
    const auto p = decode_all(f);
    ASSERT_EQ(p.size(), 1u) << "packet number " << n;
    EXPECT_EQ(p[0].number, n);
    return;
  }
  GTEST_FAIL() << "no packet number gives a checksum of A5";
}

TEST(Sm2, RoundTripsInAnyPieces) {
  std::mt19937 rng(3);
  Bytes stream;
  std::vector<sm2::Packet> sent;
  for (int i = 0; i < 300; ++i) {
    sm2::Packet p{static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()), {}};
    p.data.resize(rng() % (sm2::kMaxData + 1));
    for (auto& b : p.data)
      b = static_cast<std::uint8_t>(rng() % 4 == 0 ? 0xF0 + (rng() % 2) * 0x1F : rng());
    const auto f = sm2::encode(p);
    stream.insert(stream.end(), f.begin(), f.end());
    sent.push_back(p);
  }
  for (std::size_t piece : {std::size_t{0}, std::size_t{1}, std::size_t{7}}) {
    std::vector<sm2::Decoder::Rejected> rejected;
    const auto got = decode_all(stream, &rejected, piece);
    ASSERT_EQ(got.size(), sent.size()) << "pieces of " << piece;
    EXPECT_TRUE(rejected.empty());
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].number, sent[i].number);
      EXPECT_EQ(got[i].command, sent[i].command);
      EXPECT_EQ(got[i].data, sent[i].data);
    }
  }
}

TEST(Sm2, TooMuchDataIsRefused) {
  EXPECT_THROW(sm2::encode({0, 32, Bytes(61, 1)}), std::invalid_argument);
  EXPECT_NO_THROW(sm2::encode({0, 32, Bytes(60, 1)}));
}

TEST(Sm2, ResynchronisesAfterEveryKindOfDamage) {
  const auto good = sm2::encode({9, 11, {0, 2}});
  struct Case {
    const char* name;
    Bytes damaged;
    sm2::Decoder::Drop why;
  };
  auto bad_crc = good;
  bad_crc[2] ^= 0x01;
  auto bad_len = good;
  bad_len[4] ^= 0x01;
  auto bad_stuff = good;
  bad_stuff[5] = 0x81;  // 81 followed by a byte that is no escaped special
  Bytes too_long{0xF0, 0x81, 0x00, 0x81, 0x00};
  too_long.insert(too_long.end(), 200, 0x11);
  const std::vector<Case> cases{
      {"noise", {0x00, 0x12, 0x34}, sm2::Decoder::Drop::kNoise},
      {"cut off", Bytes(good.begin(), good.end() - 3), sm2::Decoder::Drop::kTruncated},
      {"checksum", bad_crc, sm2::Decoder::Drop::kChecksum},
      {"length", bad_len, sm2::Decoder::Drop::kLength},
      {"stuffing", bad_stuff, sm2::Decoder::Drop::kStuffing},
      {"too long", too_long, sm2::Decoder::Drop::kTooLong},
      {"short", {0xF0, 0x81, 0x00, 0x81, 0x55, 0x0F}, sm2::Decoder::Drop::kShort},
  };
  for (const auto& c : cases) {
    Bytes stream = c.damaged;
    stream.insert(stream.end(), good.begin(), good.end());
    std::vector<sm2::Decoder::Rejected> rejected;
    const auto got = decode_all(stream, &rejected);
    ASSERT_EQ(got.size(), 1u) << c.name;
    EXPECT_EQ(got[0].command, 11) << c.name;
    ASSERT_FALSE(rejected.empty()) << c.name;
    EXPECT_EQ(rejected[0].why, c.why) << c.name << ": " << sm2::Decoder::drop_name(rejected[0].why);
  }
  // A bad checksum still names the command it carried (the device answers it with -1).
  std::vector<sm2::Decoder::Rejected> rejected;
  decode_all(bad_crc, &rejected);
  ASSERT_EQ(rejected.size(), 1u);
  ASSERT_TRUE(rejected[0].unverified.has_value());
  EXPECT_EQ(rejected[0].unverified->command, 11);
}

TEST(Sm2, ChannelListData) {
  sm2::ChannelListConfig c;
  c.active_mask = 0x03;
  c.main_interval_ms = 25.0;        // (25 - 1) / 0.5 = 48
  c.inter_pulse_interval_ms = 8.0;  // (8 - 1.5) / 0.5 = 13
  EXPECT_EQ(sm2::init_channel_list_data(c), (Bytes{0, 0x03, 0, 13, 0x00, 48, 0}));
  c.main_interval_ms = 1000.0;  // 1998 = 0x7CE
  const auto d = sm2::init_channel_list_data(c);
  EXPECT_EQ(d[4], 0x07);
  EXPECT_EQ(d[5], 0xCE);
  std::string why;
  const auto back = sm2::parse_init_channel_list_data(d, why);
  ASSERT_TRUE(back.has_value()) << why;
  EXPECT_DOUBLE_EQ(back->main_interval_ms, 1000.0);
  for (double bad : {7.5, 25.25, 1025.0}) {
    c.main_interval_ms = bad;
    try {
      sm2::init_channel_list_data(c);
      ADD_FAILURE() << "t1 " << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("main interval"), std::string::npos) << e.what();
    }
  }
  c.main_interval_ms = 25;
  c.low_frequency_mask = 0x04;  // not active
  EXPECT_THROW(sm2::init_channel_list_data(c), std::invalid_argument);
  EXPECT_FALSE(sm2::parse_init_channel_list_data(Bytes{0, 1, 0, 13, 0}, why));
  EXPECT_NE(why.find("7"), std::string::npos);
}

TEST(Sm2, StartData) {
  const auto d = sm2::start_channel_list_data({{0, 300, 20}, {0, 0, 0}});
  // Pulse width MSB first: 300 = 01 2C.
  EXPECT_EQ(d, (Bytes{0, 0x01, 0x2C, 20, 0, 0, 0, 0}));
  std::string why;
  const auto back = sm2::parse_start_channel_list_data(d, 2, why);
  ASSERT_TRUE(back.has_value()) << why;
  EXPECT_EQ((*back)[0].pulse_width_us, 300);
  EXPECT_FALSE(sm2::parse_start_channel_list_data(d, 3, why));
  EXPECT_THROW(sm2::start_channel_list_data({{0, 501, 20}}), std::invalid_argument);
  EXPECT_THROW(sm2::start_channel_list_data({{0, 300, 131}}), std::invalid_argument);
  EXPECT_THROW(sm2::start_channel_list_data({{3, 300, 10}}), std::invalid_argument);
}

}  // namespace
