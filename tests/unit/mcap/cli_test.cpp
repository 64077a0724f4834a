// The `rehab record|export|report` entry point, driven in-process.
#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "rehab/mcap/reader.hpp"
#include "rehab/mcap/writer.hpp"
#include "test_messages.hpp"

namespace rehab::recording {
int cli_main(int argc, char** argv);
}

namespace rehab::mcap {
namespace {

int run(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  return recording::cli_main(static_cast<int>(args.size()), argv.data());
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string write_test_recording(const std::string& dir, uint32_t n) {
  const std::string path = dir + "/rec.mcap";
  Writer w;
  w.open(path, {});
  const uint16_t s = w.add_schema(test::kSampleType, "omgidl", std::string(test::kTestIdl));
  const uint16_t ch = w.add_channel("rehab/test/sample", "cdr", s);
  w.write_metadata("session", {{"patient", "P-7"}});
  for (uint32_t i = 0; i < n; ++i) {
    const auto b = test::encode(test::make_sample(i));
    w.write_message(ch, i, 1000 + i, 1000 + i, b.data(), b.size());
  }
  w.close();
  return path;
}

TEST(Cli, HelpAndUsageErrors) {
  EXPECT_EQ(run({"record", "--help"}), 0);
  EXPECT_EQ(run({"record", "info", "--help"}), 0);
  EXPECT_EQ(run({"record", "recover", "--help"}), 0);
  EXPECT_EQ(run({"export", "--help"}), 0);
  EXPECT_EQ(run({"report", "--help"}), 0);
  EXPECT_EQ(run({"record"}), 2);
  EXPECT_EQ(run({"record", "frobnicate"}), 2);
  EXPECT_EQ(run({"record", "info", "f.mcap", "--bogus"}), 2);
  EXPECT_EQ(run({"record", "recover", "f.mcap", "--compression", "bz2"}), 2);
  EXPECT_EQ(run({"export", "f.mcap", "--topic", "t", "--csv", "--nope"}), 2);
  EXPECT_EQ(run({"export", "f.mcap", "--topic", "t"}), 2);  // neither --csv nor --json
  EXPECT_EQ(run({"export", "f.mcap", "--topic", "t", "--csv", "--json"}), 2);
  EXPECT_EQ(run({"export", "f.mcap", "--csv", "--topic"}), 2);  // missing value
  EXPECT_EQ(run({"report", "f.mcap", "--format", "gif"}), 2);
  EXPECT_EQ(run({"report", "f.mcap", "--what"}), 2);
  EXPECT_EQ(run({"record", "info", "/nonexistent/f.mcap"}), 1);
}

TEST(Cli, InfoRecoverAndExport) {
  const std::string dir = test::make_temp_dir("cli");
  const std::string path = write_test_recording(dir, 120);
  EXPECT_EQ(run({"record", "info", path}), 0);
  // A truncated copy: info still reads it, recover makes it whole.
  const std::string bytes = slurp(path);
  const std::string cut = dir + "/cut.mcap";
  {
    std::ofstream f(cut, std::ios::binary);
    f << bytes.substr(0, bytes.size() - 100);
  }
  EXPECT_EQ(run({"record", "info", cut}), 0);
  EXPECT_EQ(run({"record", "recover", cut}), 0);
  Reader whole;
  whole.open(dir + "/cut.recovered.mcap");
  EXPECT_TRUE(whole.report().summary_valid);
  EXPECT_EQ(whole.statistics().message_count, 120u);
  EXPECT_EQ(run({"record", "recover", cut, "--out", cut}), 1);  // refuses to overwrite its input

  EXPECT_EQ(run({"export", path, "--topic", "rehab/test/sample", "--csv", "--out", dir + "/s.csv"}),
            0);
  std::istringstream csv(slurp(dir + "/s.csv"));
  std::string header, row;
  std::getline(csv, header);
  EXPECT_EQ(header,
            "log_time_ns,publish_time_ns,sequence,device_id,stamp_ns,offset_ns,gain,flags,samples,"
            "phase,markers,small,trailing");
  int rows = 0;
  std::string row5;
  while (std::getline(csv, row)) {
    if (rows == 5) row5 = row;
    ++rows;
  }
  EXPECT_EQ(rows, 120);
  const auto s5 = test::make_sample(5);
  EXPECT_EQ(row5.rfind("1005,1005,5,emg-2," + std::to_string(s5.stamp_ns) + ",", 0), 0u) << row5;
  EXPECT_NE(row5.find(",PHASE_DONE,"), std::string::npos) << row5;

  EXPECT_EQ(
      run({"export", path, "--topic", "rehab/test/sample", "--json", "--out", dir + "/s.json"}), 0);
  const auto j = nlohmann::json::parse(slurp(dir + "/s.json"));
  ASSERT_EQ(j.size(), 120u);
  EXPECT_EQ(j[77]["sequence"], 77);
  EXPECT_EQ(j[77]["message"], test::to_json(test::make_sample(77)));
  EXPECT_EQ(run({"export", path, "--topic", "rehab/nope", "--json", "--out", dir + "/x.json"}), 1);
}

TEST(Cli, NoReadOfABitFlippedRecordingIsSilent) {
  // 3000 messages in chunks of about 1 KiB (zstd, with CRCs). One bit flipped at 60 places across
  // the file, one copy each: every export either gives back every message unchanged with exit 0,
  // or exits 1 having said on stderr what it skipped or could not read.
  const std::string dir = test::make_temp_dir("bitflip");
  const std::string path = dir + "/rec.mcap";
  {
    Writer w;
    WriterOptions o;
    o.chunk_size_bytes = 1024;
    w.open(path, o);
    const uint16_t sc = w.add_schema(test::kSampleType, "omgidl", std::string(test::kTestIdl));
    const uint16_t ch = w.add_channel("rehab/test/sample", "cdr", sc);
    for (uint32_t i = 0; i < 3000; ++i) {
      const auto b = test::encode(test::make_sample(i));
      w.write_message(ch, i, 1000 + i, 1000 + i, b.data(), b.size());
    }
    w.close();
  }
  const std::string bytes = slurp(path);
  int silent_loss = 0, refused = 0, intact = 0, skipped_named = 0;
  for (int k = 0; k < 60; ++k) {
    std::string copy = bytes;
    const std::size_t at =
        8 + (copy.size() - 16) * static_cast<std::size_t>(k) / 60;  // past the magic
    copy[at] = static_cast<char>(copy[at] ^ (1 << (k % 8)));
    const std::string flipped = dir + "/flip.mcap";
    {
      std::ofstream f(flipped, std::ios::binary | std::ios::trunc);
      f << copy;
    }
    const std::string out = dir + "/flip.json";
    std::remove(out.c_str());
    testing::internal::CaptureStderr();
    const int rc =
        run({"export", flipped, "--topic", "rehab/test/sample", "--json", "--out", out, "--quiet"});
    const std::string err = testing::internal::GetCapturedStderr();
    if (rc == 0) {
      const auto j = nlohmann::json::parse(slurp(out));
      bool whole = j.size() == 3000;
      for (std::size_t i = 0; whole && i < j.size(); ++i) {
        whole = j[i]["message"] == test::to_json(test::make_sample(static_cast<uint32_t>(i)));
      }
      if (whole) {
        ++intact;
      } else {
        ++silent_loss;
        ADD_FAILURE() << "flip at byte " << at << ": exit 0 with " << j.size() << " messages";
      }
    } else {
      ++refused;
      EXPECT_FALSE(err.empty()) << "flip at byte " << at << ": exit " << rc << " without a word";
      if (err.find("skipped bytes ") != std::string::npos) ++skipped_named;
    }
  }
  std::printf(
      "bit flips: %d refused with a message (%d naming the skipped bytes), %d read intact, %d "
      "silent\n",
      refused, skipped_named, intact, silent_loss);
  EXPECT_EQ(silent_loss, 0);
  EXPECT_GT(skipped_named, 30);  // most flips land in a chunk's compressed records
  // --allow-damaged: the same damaged file exports what can be read, exit 0, still saying so.
  std::string copy = bytes;
  copy[bytes.size() / 2] = static_cast<char>(copy[bytes.size() / 2] ^ 0x10);
  {
    std::ofstream f(dir + "/flip.mcap", std::ios::binary | std::ios::trunc);
    f << copy;
  }
  testing::internal::CaptureStderr();
  EXPECT_EQ(run({"export", dir + "/flip.mcap", "--topic", "rehab/test/sample", "--json", "--out",
                 dir + "/a.json", "--quiet", "--allow-damaged"}),
            0);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("skipped bytes "), std::string::npos) << err;
  EXPECT_NE(err.find(" lost"), std::string::npos) << err;
  EXPECT_LT(nlohmann::json::parse(slurp(dir + "/a.json")).size(), 3000u);

  // One record length made huge (the third chunk's): the linear scan cannot get past it, and the
  // summary's chunk index lets the reader resume after it (it once read up to it and said nothing).
  copy = bytes;
  std::size_t at = 8, chunks = 0;
  while (at + 9 <= copy.size()) {
    uint64_t len = 0;
    std::memcpy(&len, copy.data() + at + 1, 8);
    if (static_cast<uint8_t>(copy[at]) == 0x06 && ++chunks == 3) {
      const uint64_t huge = 1ull << 40;
      std::memcpy(copy.data() + at + 1, &huge, 8);
      break;
    }
    at += 9 + len;
  }
  ASSERT_EQ(chunks, 3u);
  {
    std::ofstream f(dir + "/len.mcap", std::ios::binary | std::ios::trunc);
    f << copy;
  }
  testing::internal::CaptureStderr();
  EXPECT_EQ(run({"export", dir + "/len.mcap", "--topic", "rehab/test/sample", "--json", "--out",
                 dir + "/l.json", "--quiet"}),
            1);
  const std::string len_err = testing::internal::GetCapturedStderr();
  EXPECT_NE(len_err.find("unreadable records (a damaged record length?)"), std::string::npos)
      << len_err;
  const auto resumed = nlohmann::json::parse(slurp(dir + "/l.json"));
  EXPECT_GT(resumed.size(), 2800u);  // all but one chunk's messages
  EXPECT_LT(resumed.size(), 3000u);
  EXPECT_EQ(resumed.back()["message"], test::to_json(test::make_sample(2999)));
  testing::internal::CaptureStdout();
  EXPECT_EQ(run({"record", "info", dir + "/len.mcap"}), 1);
  const std::string info = testing::internal::GetCapturedStdout();
  EXPECT_NE(info.find("DAMAGED (summary and footer valid"), std::string::npos) << info;
  EXPECT_NE(info.find("missing:     skipped bytes "), std::string::npos) << info;

  // A crashed recording (no summary: cut at 90 %) whose first chunk's length is damaged: the scan
  // finds the chunks after it by their headers, and recover keeps them (it once kept 0).
  copy = bytes.substr(0, bytes.size() * 9 / 10);
  at = 8;
  while (at + 9 <= copy.size()) {
    uint64_t len = 0;
    std::memcpy(&len, copy.data() + at + 1, 8);
    if (static_cast<uint8_t>(copy[at]) == 0x06) {
      const uint64_t huge = 1ull << 40;
      std::memcpy(copy.data() + at + 1, &huge, 8);
      break;
    }
    at += 9 + len;
  }
  {
    std::ofstream f(dir + "/crashed.mcap", std::ios::binary | std::ios::trunc);
    f << copy;
  }
  EXPECT_EQ(run({"record", "recover", dir + "/crashed.mcap"}), 0);
  Reader recovered;
  recovered.open(dir + "/crashed.recovered.mcap");
  EXPECT_GT(recovered.statistics().message_count, 2000u);
}

// Session topics with the field names the report reads.
const char* const kSessionIdl = R"(
module rehab { module msg {
  enum AanState { VOL, FES_TRIG, FES_AUTO, FES_MECH };
  struct RepetitionOutcome {
    uint32 repetition; AanState final_state; double trigger_time_s; double fes_onset_s;
    double mech_onset_s; double completion_time_s;
  };
  struct SessionState { uint32 repetition; AanState aan_state; double velocity_threshold_m_s; };
  struct JointState { uint64 stamp_ns; double joint_angle_deg; double end_effector_velocity_m_s; };
  struct PainEstimate { uint64 stamp_ns; double pain; };
  struct EmgFrame { uint64 stamp_ns; uint32 channel_count; sequence<float> samples_uv; };
  struct EmgTrigger { uint64 stamp_ns; uint32 channel; };
}; };
)";

template <typename Fn>
std::vector<uint8_t> cdr(Fn fn) {
  std::vector<char> buf(8192);
  eprosima::fastcdr::FastBuffer fb(buf.data(), buf.size());
  eprosima::fastcdr::Cdr c(fb, eprosima::fastcdr::Cdr::LITTLE_ENDIANNESS,
                           eprosima::fastcdr::Cdr::DDS_CDR);
  c.serialize_encapsulation();
  fn(c);
  return std::vector<uint8_t>(buf.begin(),
                              buf.begin() + static_cast<long>(c.getSerializedDataLength()));
}

TEST(Cli, ReportWritesTableAndPlots) {
  const std::string dir = test::make_temp_dir("report");
  const std::string path = dir + "/session.mcap";
  {
    Writer w;
    w.open(path, {});
    auto ch = [&](const char* topic, const char* type) {
      return w.add_channel(topic, "cdr", w.add_schema(type, "omgidl", std::string(kSessionIdl)));
    };
    const uint16_t outcome = ch("rehab/session/outcome", "rehab::msg::RepetitionOutcome");
    const uint16_t state = ch("rehab/session/state", "rehab::msg::SessionState");
    const uint16_t joint = ch("rehab/robot/joint_state", "rehab::msg::JointState");
    const uint16_t pain = ch("rehab/pain/estimate", "rehab::msg::PainEstimate");
    const uint16_t emg = ch("rehab/emg/frames", "rehab::msg::EmgFrame");
    const uint16_t trig = ch("rehab/emg/triggers", "rehab::msg::EmgTrigger");
    const uint64_t t0 = 1'700'000'000'000'000'000ull;
    uint32_t seq = 0;
    for (uint32_t rep = 1; rep <= 4; ++rep) {
      const uint64_t start = t0 + (rep - 1) * 10'000'000'000ull;
      for (uint32_t k = 0; k < 500; ++k) {  // 10 s at 50 Hz
        const uint64_t t = start + k * 20'000'000ull;
        const double ts = k * 0.02;
        const uint32_t st = ts < 2 ? 0 : ts < 4 ? rep % 3 + 1 : 3;
        auto b = cdr([&](auto& c) { c << rep << st << 0.02; });
        w.write_message(state, seq, t, t, b.data(), b.size());
        b = cdr([&](auto& c) { c << t << (rep * 10.0 * std::sin(ts / 3)) << 0.05 * std::sin(ts); });
        w.write_message(joint, seq, t, t, b.data(), b.size());
        b = cdr([&](auto& c) { c << t << (ts > 5 ? 6.0 : 2.0); });
        w.write_message(pain, seq, t, t, b.data(), b.size());
        std::vector<float> samples(40);
        for (size_t i = 0; i < samples.size(); ++i)
          samples[i] = static_cast<float>((k % 50) * std::sin(i));
        b = cdr([&](auto& c) { c << t << uint32_t{2} << samples; });
        w.write_message(emg, seq, t, t, b.data(), b.size());
        if (k == 100) {
          b = cdr([&](auto& c) { c << t << uint32_t{0}; });
          w.write_message(trig, rep, t, t, b.data(), b.size());
        }
        ++seq;
      }
      auto b = cdr(
          [&](auto& c) { c << rep << uint32_t{rep % 3 + 1} << 2.0 << 2.05 << 4.1 << (9.0 + rep); });
      w.write_message(outcome, rep, start + 9'999'000'000ull, start, b.data(), b.size());
    }
    w.close();
  }
  const std::string out = dir + "/rep";
  ASSERT_EQ(run({"report", path, "--out", out, "--quiet"}), 0);
  std::istringstream csv(slurp(out + "/repetitions.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line,
            "repetition,final_state,trigger_time_s,fes_onset_s,mech_onset_s,completion_time_s,"
            "range_of_motion");
  std::getline(csv, line);
  const std::string prefix = "1,FES_AUTO,2.000,2.050,4.100,10.000,";
  ASSERT_EQ(line.rfind(prefix, 0), 0u) << line;
  // RoM of repetition 1, measured from the joint angle 10 sin(t/3) sampled over its 10 s.
  double lo = 1e9, hi = -1e9;
  for (int k = 0; k < 500; ++k) {
    lo = std::min(lo, 10.0 * std::sin(k * 0.02 / 3));
    hi = std::max(hi, 10.0 * std::sin(k * 0.02 / 3));
  }
  EXPECT_NEAR(std::stod(line.substr(prefix.size())), hi - lo, 1e-3);
  int more = 0;
  while (std::getline(csv, line)) ++more;
  EXPECT_EQ(more, 3);
  for (const char* plot : {"emg.svg", "velocity.svg", "aan_state.svg", "pain.svg", "rom.svg"}) {
    const std::string svg = slurp(out + "/" + plot);
    EXPECT_NE(svg.find("<svg"), std::string::npos) << plot;
  }
  // The state timeline is labelled with the enum's names, in declaration order.
  EXPECT_NE(slurp(out + "/report.gp").find("'VOL' 0, 'FES_TRIG' 1, 'FES_AUTO' 2, 'FES_MECH' 3"),
            std::string::npos);
  const std::string md = slurp(out + "/report.md");
  EXPECT_NE(md.find("| FES_AUTO | 2 | 2.00 ± 0.00 | 2.05 ± 0.00 | 4.10 ± 0.00 | 11.50 ± 2.12 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("Range of motion: max - min of joint_state field joint_angle_deg"),
            std::string::npos)
      << md;

  // A recording without the session topics: the report says what it skipped, still succeeds.
  const std::string other = write_test_recording(dir, 10);
  ASSERT_EQ(run({"report", other, "--out", dir + "/rep2", "--quiet", "--format", "png"}), 0);
  const std::string md2 = slurp(dir + "/rep2/report.md");
  EXPECT_NE(md2.find("EMG plot skipped: topic rehab/emg/frames not in the recording"),
            std::string::npos)
      << md2;
  EXPECT_NE(md2.find("pain plot skipped"), std::string::npos);
}

}  // namespace
}  // namespace rehab::mcap
