// A file cut at any byte, or with bytes flipped, never crashes the reader or recovery; what is
// read is always a prefix of what was written, and recovery makes it whole.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <random>

#include "rehab/mcap/reader.hpp"
#include "rehab/mcap/recover.hpp"
#include "rehab/mcap/writer.hpp"
#include "test_messages.hpp"

namespace rehab::mcap {
namespace {

std::vector<uint8_t> small_file(const std::string& path, Compression c) {
  Writer w;
  WriterOptions o;
  o.compression = c;
  o.chunk_size_bytes = 1024;
  w.open(path, o);
  const uint16_t s = w.add_schema(test::kSampleType, "omgidl", std::string(test::kTestIdl));
  const uint16_t a = w.add_channel("rehab/test/sample", "cdr", s);
  w.write_metadata("session", {{"k", "v"}});
  const uint16_t b = w.add_channel("rehab/test/raw", "bytes", 0);
  for (uint32_t i = 0; i < 40; ++i) {
    const auto m = test::encode(test::make_sample(i));
    w.write_message(a, i, 1000 + i, 1000 + i, m.data(), m.size());
    const uint8_t raw[2] = {static_cast<uint8_t>(i), 0};
    w.write_message(b, i, 1000 + i, 1000 + i, raw, 2);
  }
  EXPECT_EQ(w.close(), WriteStatus::kOk);
  std::ifstream f(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)),
                              std::istreambuf_iterator<char>());
}

// (channel topic, sequence) of every message readable from bytes; false when open() refused.
bool read_all(const std::vector<uint8_t>& bytes,
              std::vector<std::pair<std::string, uint32_t>>& out) {
  Reader r;
  try {
    r.open_memory(bytes, "cut");
  } catch (const std::runtime_error&) {
    return false;
  }
  out.clear();
  r.read_messages([&](const MessageView& m) {
    out.emplace_back(m.channel->topic, m.sequence);
    return true;
  });
  r.statistics();
  return true;
}

class Truncation : public ::testing::TestWithParam<Compression> {};

TEST_P(Truncation, EveryCutReadsAPrefixAndRecovers) {
  const std::string dir = test::make_temp_dir("cut");
  const std::vector<uint8_t> full = small_file(dir + "/full.mcap", GetParam());
  std::vector<std::pair<std::string, uint32_t>> all;
  ASSERT_TRUE(read_all(full, all));
  ASSERT_EQ(all.size(), 80u);
  size_t previous = 0;
  size_t recovered_runs = 0;
  for (size_t len = 0; len <= full.size(); ++len) {
    const std::vector<uint8_t> cut(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(len));
    std::vector<std::pair<std::string, uint32_t>> got;
    if (!read_all(cut, got)) {
      EXPECT_LT(len, 41u) << "only a cut inside magic+header may be refused";
      continue;
    }
    ASSERT_LE(got.size(), all.size());
    for (size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i], all[i]) << "cut at " << len;
    EXPECT_GE(got.size(), previous) << "cut at " << len;
    previous = got.size();
    // Recovery on every 7th cut and on all cuts of the last 200 bytes (summary and footer).
    if (len % 7 == 0 || len + 200 > full.size()) {
      const std::string in = dir + "/cut.mcap", out = dir + "/cut.recovered.mcap";
      {
        std::ofstream f(in, std::ios::binary | std::ios::trunc);
        f.write(reinterpret_cast<const char*>(cut.data()),
                static_cast<std::streamsize>(cut.size()));
      }
      const RecoverResult rr = recover(in, out);
      EXPECT_EQ(rr.messages, got.size());
      Reader whole;
      whole.open(out);
      EXPECT_TRUE(whole.report().has_footer && whole.report().summary_valid) << "cut at " << len;
      EXPECT_EQ(whole.statistics().message_count, got.size());
      ++recovered_runs;
    }
  }
  EXPECT_EQ(previous, all.size());
  EXPECT_GT(recovered_runs, 300u);
}

INSTANTIATE_TEST_SUITE_P(
    Compressions, Truncation,
    ::testing::Values(Compression::kZstd, Compression::kLz4, Compression::kNone),
    [](const auto& info) {
      return std::string(info.param == Compression::kNone ? "none" : compression_name(info.param));
    });

TEST(Corruption, RandomByteFlipsNeverCrash) {
  const std::string dir = test::make_temp_dir("flip");
  const std::vector<uint8_t> full = small_file(dir + "/full.mcap", Compression::kZstd);
  std::mt19937 rng(1234);
  std::uniform_int_distribution<size_t> at(0, full.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  size_t opened = 0;
  for (int iter = 0; iter < 3000; ++iter) {
    std::vector<uint8_t> bad = full;
    const int flips = 1 + iter % 4;
    for (int k = 0; k < flips; ++k) bad[at(rng)] = static_cast<uint8_t>(byte(rng));
    std::vector<std::pair<std::string, uint32_t>> got;
    if (read_all(bad, got)) ++opened;
    EXPECT_LE(got.size(), 80u + 80u);
  }
  EXPECT_GT(opened, 2500u);
}

}  // namespace
}  // namespace rehab::mcap
