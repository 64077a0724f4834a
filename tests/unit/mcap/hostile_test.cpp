// The crafted recordings of ../shared/data/hostile/mcap (its README says what each did before):
// every schema and message of each is read the way `rehab export` and `rehab report` read them,
// and each ends with a clear error naming what is wrong, within bounded memory and stack.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rehab/mcap/cdr.hpp"
#include "rehab/mcap/idl.hpp"
#include "rehab/mcap/reader.hpp"
#include "rehab/mcap/writer.hpp"
#include "test_messages.hpp"

namespace rehab::mcap {
namespace {

struct Outcome {
  std::vector<std::string> schema_errors;  // one per channel whose schema was refused
  std::vector<std::string> decode_errors;  // one per message that could not be decoded
  std::size_t decoded = 0;
};

Outcome read_all(const std::string& name) {
  Outcome o;
  Reader reader;
  reader.open(std::string(MCAP_TEST_HOSTILE_DIR) + "/" + name);
  std::map<std::uint16_t, std::unique_ptr<CdrDecoder>> decoders;
  reader.read_messages([&](const MessageView& m) {
    auto it = decoders.find(m.channel->id);
    if (it == decoders.end()) {
      std::unique_ptr<CdrDecoder> d;
      try {
        d = std::make_unique<CdrDecoder>(CdrDecoder::from_schema(*reader.schema_of(*m.channel)));
      } catch (const std::exception& e) {
        o.schema_errors.push_back(e.what());
      }
      it = decoders.emplace(m.channel->id, std::move(d)).first;
    }
    if (it->second == nullptr) return true;
    nlohmann::json out;
    std::string error;
    if (it->second->decode(m.data, m.size, out, error)) {
      ++o.decoded;
    } else {
      o.decode_errors.push_back(error);
    }
    return true;
  });
  return o;
}

struct Case {
  const char* file;
  bool schema_refused;  // else: the message is refused
  const char* fragment;
};

class Hostile : public ::testing::TestWithParam<Case> {};

TEST_P(Hostile, EndsWithAClearErrorInBoundedMemory) {
  const Case& c = GetParam();
  const Outcome o = read_all(c.file);
  EXPECT_EQ(o.decoded, 0u);
  const auto& errors = c.schema_refused ? o.schema_errors : o.decode_errors;
  ASSERT_EQ(errors.size(), 1u) << "schema errors " << o.schema_errors.size() << ", decode errors "
                               << o.decode_errors.size();
  EXPECT_NE(errors[0].find(c.fragment), std::string::npos) << errors[0];
}

INSTANTIATE_TEST_SUITE_P(
    Fixtures, Hostile,
    ::testing::Values(
        // Was a stack overflow (SIGSEGV) in the IDL parser.
        Case{"schema_nested_sequence_20000.mcap", true, "sequences nested more than 64 deep"},
        // Was std::bad_alloc after exhausting memory: 10^8 empty structs from a 4-byte payload.
        Case{"schema_empty_struct_array_1e8.mcap", false,
             "more than 1024 values in a payload of 0 bytes"},
        // Was an allocation of the declared count.
        Case{"schema_struct_seq_ffffffff.mcap", false, "element count 4294967295 exceeds payload"},
        Case{"schema_string_len_ffffffff.mcap", false, "string length 4294967295 exceeds payload"},
        Case{"schema_self_by_value.mcap", true, "contains itself"},
        Case{"schema_typedef_cycle.mcap", true, "typedef cycle"},
        Case{"schema_array_bound_overflow.mcap", true, "bad integer"},
        Case{"schema_unterminated_comment.mcap", true, "1:12: unterminated comment"},
        Case{"schema_payload_empty.mcap", false, "payload of 0 bytes has no encapsulation header"},
        Case{"schema_payload_xcdr2.mcap", false, "encapsulation 00 07 not supported"}),
    [](const ::testing::TestParamInfo<Case>& info) {
      std::string n = info.param.file;
      n = n.substr(0, n.find('.'));
      for (char& ch : n) {
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
      }
      return n;
    });

TEST(Hostile, AStimulatorStatusWithACorruptCountIsRefusedNotAllocated) {
  // Our own StimulatorStatus schema, its outputs count 0xFFFFFFFF: was std::bad_alloc in report.
  const Outcome o = read_all("replay_stimstatus_ffffffff.mcap");
  EXPECT_TRUE(o.schema_errors.empty());
  ASSERT_EQ(o.decode_errors.size(), 1u);
  EXPECT_NE(o.decode_errors[0].find("(field outputs): element count 4294967295 exceeds payload"),
            std::string::npos)
      << o.decode_errors[0];
}

#ifdef MCAP_TEST_REHAB
TEST(Hostile, ReplayDoesNotWaitForALogTimeJump) {
  // Two session-state messages, the second logged near 2^63 ns (a flipped bit): `rehab replay`
  // once slept for it; it must say so, not wait, and exit 1. The payloads need not decode: the
  // pace comes before the decode (both are then counted as not decodable).
  const std::string dir = test::make_temp_dir("replay_jump");
  const std::string path = dir + "/jump.mcap";
  {
    Writer w;
    w.open(path, {});
    const uint16_t sc =
        w.add_schema("rehab::msg::SessionState", "omgidl", "struct SessionState { long x; };");
    const uint16_t ch = w.add_channel("rehab/session/state", "cdr", sc);
    const std::vector<uint8_t> payload = {0, 1, 0, 0, 1, 0, 0, 0};
    w.write_message(ch, 1, 1000, 1000, payload.data(), payload.size());
    w.write_message(ch, 2, (1ull << 63) + 5, 2000, payload.data(), payload.size());
    w.close();
  }
  const auto t0 = std::chrono::steady_clock::now();
  const std::string cmd =
      std::string(MCAP_TEST_REHAB) + " replay --insecure --domain 232 --bed jump" +
      std::to_string(::getpid()) + " --wait-ms 0 " + path + " > " + dir + "/out.txt 2>&1";
  const int status = std::system(cmd.c_str());
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ifstream in(dir + "/out.txt");
  const std::string out((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_LT(took, 30.0) << out;  // bounded (it would have slept for centuries)
  ASSERT_TRUE(WIFEXITED(status)) << out;
  EXPECT_EQ(WEXITSTATUS(status), 1) << out;
  EXPECT_NE(out.find("more than 60 s after the previous one"), std::string::npos) << out;
  EXPECT_NE(out.find("1 log-time jumps not waited for"), std::string::npos) << out;
}
#endif

TEST(Idl, NestingIsBoundedEverywhereTheParserRecurses) {
  std::string modules, close;
  for (int i = 0; i < 100; ++i) {
    modules += "module m" + std::to_string(i) + " { ";
    close += "}; ";
  }
  try {
    idl::Schema::parse(modules + "struct S { long x; }; " + close, "deep.idl");
    ADD_FAILURE() << "100 nested modules accepted";
  } catch (const idl::ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("modules nested more than 64 deep"), std::string::npos)
        << e.what();
  }
  std::string dims;
  for (int i = 0; i < 65; ++i) dims += "[1]";
  try {
    idl::Schema::parse("struct S { long x" + dims + "; };", "dims.idl");
    ADD_FAILURE() << "65 array dimensions accepted";
  } catch (const idl::ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("more than 64 array dimensions"), std::string::npos)
        << e.what();
  }
  // 64 deep is still a schema.
  std::string seq = "long";
  for (int i = 0; i < 63; ++i) seq = "sequence<" + seq + ">";
  EXPECT_NO_THROW(idl::Schema::parse("struct S { " + seq + " x; };", "ok.idl"));
}

}  // namespace
}  // namespace rehab::mcap
