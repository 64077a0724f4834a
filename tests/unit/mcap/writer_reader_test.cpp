// Writer -> Reader round trips: several channels, every compression, many chunks, metadata,
// attachments, summary and CRCs.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <iterator>

#include "rehab/mcap/cdr.hpp"
#include "rehab/mcap/reader.hpp"
#include "rehab/mcap/writer.hpp"
#include "test_messages.hpp"

namespace rehab::mcap {
namespace {

using test::make_sample;
using test::make_status;

struct Written {
  std::string path;
  uint32_t samples = 0;
  uint32_t statuses = 0;
  uint32_t raw = 0;
};

Written write_file(const std::string& dir, Compression c, uint64_t chunk_size, uint32_t n) {
  Written w;
  w.path =
      dir + "/rt_" + std::string(c == Compression::kNone ? "none" : compression_name(c)) + ".mcap";
  Writer writer;
  WriterOptions o;
  o.compression = c;
  o.chunk_size_bytes = chunk_size;
  writer.open(w.path, o);
  const uint16_t s1 = writer.add_schema(test::kSampleType, "omgidl", std::string(test::kTestIdl));
  const uint16_t s2 = writer.add_schema(test::kStatusType, "omgidl", std::string(test::kTestIdl));
  const uint16_t ch_sample =
      writer.add_channel("rehab/test/sample", "cdr", s1, {{"qos", "reliable"}});
  const uint16_t ch_status = writer.add_channel("rehab/test/status", "cdr", s2);
  EXPECT_EQ(writer.write_metadata("session", {{"patient", "P-0042"}, {"protocol", "aan"}}),
            WriteStatus::kOk);
  uint16_t ch_raw = 0;
  for (uint32_t i = 0; i < n; ++i) {
    const uint64_t t = 1'000'000'000ull + i * 1'000'000ull;
    const auto sample = test::encode(make_sample(i));
    EXPECT_EQ(writer.write_message(ch_sample, i, t, t - 10, sample.data(), sample.size()),
              WriteStatus::kOk);
    ++w.samples;
    if (i % 3 == 0) {
      const auto status = test::encode(make_status(i));
      EXPECT_EQ(writer.write_message(ch_status, i / 3, t + 1, t, status.data(), status.size()),
                WriteStatus::kOk);
      ++w.statuses;
    }
    if (i == n / 2) {  // a channel appearing mid-recording, schemaless
      ch_raw = writer.add_channel("rehab/test/raw", "application/octet-stream", 0);
    }
    if (ch_raw != 0 && i % 10 == 0) {
      const uint8_t bytes[3] = {1, 2, static_cast<uint8_t>(i)};
      EXPECT_EQ(writer.write_message(ch_raw, w.raw, t + 2, t + 2, bytes, 3), WriteStatus::kOk);
      ++w.raw;
    }
  }
  EXPECT_EQ(writer.write_attachment("config.json", "application/json", 5, 6,
                                    std::vector<uint8_t>{'{', '}'}),
            WriteStatus::kOk);
  EXPECT_EQ(writer.close(), WriteStatus::kOk);
  EXPECT_EQ(writer.stats().messages_durable, w.samples + w.statuses + w.raw);
  return w;
}

class RoundTrip : public ::testing::TestWithParam<Compression> {};

TEST_P(RoundTrip, EveryMessageComesBackInOrderWithSummary) {
  const std::string dir = test::make_temp_dir("rt");
  const Written w = write_file(dir, GetParam(), 4096, 2000);
  Reader r;
  r.open(w.path);
  const ScanReport& rep = r.report();
  EXPECT_TRUE(rep.has_footer);
  EXPECT_TRUE(rep.summary_valid);
  EXPECT_TRUE(rep.problems.empty()) << rep.problems.front();
  EXPECT_GT(rep.chunk_count, 20u);  // many chunks at 4 KiB
  std::string crc;
  EXPECT_TRUE(r.check_data_crc(crc)) << crc;
  EXPECT_EQ(crc, "data section CRC ok");
  ASSERT_EQ(r.channels().size(), 3u);
  ASSERT_EQ(r.schemas().size(), 2u);
  const ChannelInfo* sample_ch = r.find_channel("rehab/test/sample");
  ASSERT_NE(sample_ch, nullptr);
  EXPECT_EQ(sample_ch->metadata.at("qos"), "reliable");
  EXPECT_EQ(r.schema_of(*sample_ch)->name, test::kSampleType);
  ASSERT_EQ(r.metadata().size(), 1u);
  EXPECT_EQ(r.metadata()[0].entries.at("patient"), "P-0042");
  ASSERT_EQ(r.attachments().size(), 1u);
  EXPECT_EQ(r.attachments()[0].name, "config.json");

  const Statistics st = r.statistics();
  EXPECT_EQ(st.message_count, w.samples + w.statuses + w.raw);
  EXPECT_EQ(st.channel_message_counts.at(sample_ch->id), w.samples);
  EXPECT_EQ(st.chunk_count, rep.chunk_count);
  EXPECT_EQ(st.metadata_count, 1u);
  EXPECT_EQ(st.message_start_time_ns, 1'000'000'000ull);

  const CdrDecoder sample_dec = CdrDecoder::from_schema(*r.schema_of(*sample_ch));
  const ChannelInfo* status_ch = r.find_channel("rehab/test/status");
  const CdrDecoder status_dec = CdrDecoder::from_schema(*r.schema_of(*status_ch));
  uint32_t next_sample = 0, next_status = 0, raws = 0;
  nlohmann::json v;
  std::string err;
  r.read_messages([&](const MessageView& m) {
    if (m.channel->id == sample_ch->id) {
      EXPECT_EQ(m.sequence, next_sample);
      EXPECT_EQ(m.log_time_ns, 1'000'000'000ull + next_sample * 1'000'000ull);
      EXPECT_EQ(m.publish_time_ns, m.log_time_ns - 10);
      EXPECT_TRUE(sample_dec.decode(m.data, m.size, v, err)) << err;
      EXPECT_EQ(v, test::to_json(make_sample(next_sample)));
      ++next_sample;
    } else if (m.channel->id == status_ch->id) {
      EXPECT_EQ(m.sequence, next_status);
      EXPECT_TRUE(status_dec.decode(m.data, m.size, v, err)) << err;
      EXPECT_EQ(v, test::to_json(make_status(next_status * 3)));
      ++next_status;
    } else {
      EXPECT_EQ(m.size, 3u);
      ++raws;
    }
    return true;
  });
  EXPECT_EQ(next_sample, w.samples);
  EXPECT_EQ(next_status, w.statuses);
  EXPECT_EQ(raws, w.raw);

  // Filtering by channel.
  uint32_t only_status = 0;
  r.read_messages(
      [&](const MessageView& m) {
        EXPECT_EQ(m.channel->id, status_ch->id);
        ++only_status;
        return true;
      },
      {status_ch->id});
  EXPECT_EQ(only_status, w.statuses);
}

INSTANTIATE_TEST_SUITE_P(
    Compressions, RoundTrip,
    ::testing::Values(Compression::kZstd, Compression::kLz4, Compression::kNone),
    [](const auto& info) {
      return std::string(info.param == Compression::kNone ? "none" : compression_name(info.param));
    });

TEST(Writer, CompressionShrinksRepetitiveData) {
  const std::string dir = test::make_temp_dir("size");
  auto size_of = [&](Compression c) {
    const Written w = write_file(dir, c, 64 * 1024, 3000);
    std::ifstream f(w.path, std::ios::binary | std::ios::ate);
    return static_cast<uint64_t>(f.tellg());
  };
  const uint64_t none = size_of(Compression::kNone);
  EXPECT_LT(size_of(Compression::kZstd), none / 2);
  EXPECT_LT(size_of(Compression::kLz4), none);
}

TEST(Writer, RejectsUnknownChannelAndBadOptions) {
  const std::string dir = test::make_temp_dir("bad");
  Writer w;
  WriterOptions o;
  o.flush_interval = std::chrono::milliseconds(1500);
  EXPECT_THROW(w.open(dir + "/x.mcap", o), std::invalid_argument);
  o.flush_interval = std::chrono::milliseconds(100);
  EXPECT_THROW(w.open(dir + "/no/such/dir/x.mcap", o), std::runtime_error);
  w.open(dir + "/x.mcap", o);
  const uint8_t b = 0;
  EXPECT_EQ(w.write_message(7, 0, 0, 0, &b, 1), WriteStatus::kUnknownChannel);
  EXPECT_THROW(w.add_channel("t", "cdr", 9), std::invalid_argument);
  EXPECT_EQ(w.close(), WriteStatus::kOk);
  EXPECT_EQ(w.write_message(1, 0, 0, 0, &b, 1), WriteStatus::kClosed);
}

TEST(Writer, FlushIntervalWritesAPartialChunk) {
  const std::string dir = test::make_temp_dir("flush");
  Writer w;
  WriterOptions o;
  o.flush_interval = std::chrono::milliseconds(50);
  o.chunk_size_bytes = 1 << 20;
  w.open(dir + "/f.mcap", o);
  const uint16_t ch = w.add_channel("t", "x", 0);
  const uint8_t b[4] = {1, 2, 3, 4};
  ASSERT_EQ(w.write_message(ch, 0, 1, 1, b, 4), WriteStatus::kOk);
  EXPECT_EQ(w.stats().messages_durable, 0u);  // still in the open chunk
  const auto deadline = w.flush_deadline();
  EXPECT_EQ(w.poll(deadline - std::chrono::milliseconds(1)), WriteStatus::kOk);
  EXPECT_EQ(w.stats().messages_durable, 0u);
  EXPECT_EQ(w.poll(deadline), WriteStatus::kOk);
  EXPECT_EQ(w.stats().messages_durable, 1u);
  // The file already reads without the summary.
  Reader r;
  r.open(dir + "/f.mcap");
  EXPECT_FALSE(r.report().has_footer);
  EXPECT_EQ(r.statistics().message_count, 1u);
  w.close();
}

TEST(Reader, RejectsFilesThatAreNotMcap) {
  const std::string dir = test::make_temp_dir("notmcap");
  {
    std::ofstream f(dir + "/a.mcap");
    f << "hello world, not an mcap file";
  }
  Reader r;
  try {
    r.open(dir + "/a.mcap");
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("a.mcap: not an MCAP file"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(r.open(dir + "/missing.mcap"), std::runtime_error);
}

TEST(Reader, DetectsACorruptedChunkAndKeepsTheRest) {
  const std::string dir = test::make_temp_dir("corrupt");
  const Written w = write_file(dir, Compression::kNone, 4096, 500);
  std::ifstream f(w.path, std::ios::binary);
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  // Walk the records and flip a byte near the end of the fifth chunk (inside its records).
  size_t pos = 8, chunks = 0;
  while (pos + 9 <= bytes.size()) {
    uint64_t len = 0;
    std::memcpy(&len, bytes.data() + pos + 1, 8);
    if (bytes[pos] == 0x06 && ++chunks == 5) {
      bytes[pos + 9 + len - 10] ^= 0x5a;
      break;
    }
    pos += 9 + len;
  }
  ASSERT_EQ(chunks, 5u);
  Reader r;
  r.open_memory(bytes, "flipped");
  uint64_t n = 0;
  r.read_messages([&](const MessageView&) {
    ++n;
    return true;
  });
  EXPECT_EQ(r.report().damaged_chunks, 1u);
  EXPECT_LT(n, w.samples + w.statuses + w.raw);
  EXPECT_GT(n, (w.samples + w.statuses + w.raw) * 9 / 10);
  std::string msg;
  EXPECT_FALSE(r.check_data_crc(msg));
  EXPECT_NE(msg.find("mismatch"), std::string::npos);
}

}  // namespace
}  // namespace rehab::mcap
