// IDL parsing and IDL-driven CDR decoding, checked on bytes made by eProsima Fast CDR.
#include <gtest/gtest.h>

#include "rehab/mcap/cdr.hpp"
#include "rehab/mcap/idl.hpp"
#include "test_messages.hpp"

namespace rehab::mcap {
namespace {

using idl::Kind;

std::string parse_error(const std::string& text) {
  try {
    idl::Schema::parse(text, "t.idl");
  } catch (const idl::ParseError& e) {
    return e.what();
  }
  return "";
}

TEST(Idl, ParsesTheTestSchema) {
  const auto schema = idl::Schema::parse(test::kTestIdl, "test.idl");
  const idl::Type* sample = schema->find("rehab::test::Sample");
  ASSERT_NE(sample, nullptr);
  EXPECT_EQ(schema->find("::rehab::test::Sample"), sample);
  EXPECT_EQ(schema->find("Sample"), nullptr);
  ASSERT_EQ(sample->fields.size(), 10u);
  EXPECT_EQ(sample->fields[0].name, "device_id");
  EXPECT_TRUE(sample->fields[0].key);
  EXPECT_FALSE(sample->fields[1].key);
  EXPECT_EQ(idl::resolved(*sample->fields[1].type).kind, Kind::kUint64);
  const idl::Type& phase = idl::resolved(*sample->fields[6].type);
  ASSERT_EQ(phase.kind, Kind::kEnum);
  EXPECT_EQ(phase.name, "rehab::test::Phase");
  ASSERT_EQ(phase.enumerators.size(), 3u);
  EXPECT_EQ(phase.enumerators[2].first, "PHASE_DONE");
  EXPECT_EQ(phase.enumerators[2].second, 2);
  const idl::Type& markers = idl::resolved(*sample->fields[7].type);
  ASSERT_EQ(markers.kind, Kind::kSequence);
  EXPECT_EQ(idl::resolved(*markers.element).name, "rehab::test::Marker");
  const idl::Type* status = schema->find(test::kStatusType);
  ASSERT_NE(status, nullptr);
  EXPECT_EQ(idl::resolved(*status->fields[1].type).bound, 16u);
}

TEST(Idl, ResolvesTypedefsConstantsForwardReferencesAndInheritance) {
  const auto s = idl::Schema::parse(R"(
    module a {
      const long kN = 2 * 3 + 1;
      typedef sequence<double, kN> Values;
      typedef float Vec[kN - 4];
      struct Uses { Later later; Values values; Vec v; ::a::b::Deep deep; };
      enum Color { @value(5) RED, GREEN };
      struct Later { Color c; };
      module b { struct Deep { unsigned long long x; long long y; unsigned short z; }; };
      struct Base { int32 base_field; };
      struct Derived : Base { int8 own; };
    };
  )",
                                    "t.idl");
  const idl::Type* uses = s->find("a::Uses");
  ASSERT_NE(uses, nullptr);
  const idl::Type& values = idl::resolved(*uses->fields[1].type);
  EXPECT_EQ(values.kind, Kind::kSequence);
  EXPECT_EQ(values.bound, 7u);
  const idl::Type& vec = idl::resolved(*uses->fields[2].type);
  EXPECT_EQ(vec.kind, Kind::kArray);
  EXPECT_EQ(vec.bound, 3u);
  const idl::Type& color = idl::resolved(*idl::resolved(*uses->fields[0].type).fields[0].type);
  EXPECT_EQ(color.enumerators[0].second, 5);
  EXPECT_EQ(color.enumerators[1].second, 6);
  const idl::Type& deep = idl::resolved(*uses->fields[3].type);
  EXPECT_EQ(idl::resolved(*deep.fields[0].type).kind, Kind::kUint64);
  EXPECT_EQ(idl::resolved(*deep.fields[1].type).kind, Kind::kInt64);
  EXPECT_EQ(idl::resolved(*deep.fields[2].type).kind, Kind::kUint16);
  EXPECT_NE(s->find("a::Derived")->base, nullptr);
}

TEST(Idl, ErrorsNameLineColumnAndWhat) {
  EXPECT_EQ(parse_error("module m {\n  struct S {\n    Unknown x;\n  };\n};"),
            "t.idl:3:5: unknown type 'Unknown'");
  EXPECT_EQ(parse_error("struct S { long a }; "), "t.idl:1:19: expected ';', found '}'");
  EXPECT_EQ(parse_error("union U switch (long) { case 1: long a; };"),
            "t.idl:1:1: 'union' definitions are not supported");
  EXPECT_EQ(parse_error("struct S { long a; short a; };"), "t.idl:1:26: member 'a' appears twice");
  EXPECT_EQ(parse_error("struct S { wstring w; };"), "t.idl:1:12: type 'wstring' is not supported");
  EXPECT_EQ(parse_error("struct S { @optional long a; };"),
            "t.idl:1:13: @optional members are not supported");
  EXPECT_EQ(parse_error("struct S { long a[0]; };"),
            "t.idl:1:19: bound must be a positive integer, got 0");
  EXPECT_EQ(parse_error("module m { struct S { long a; };"),
            "t.idl:1:33: module 'm' is not closed");
  EXPECT_NE(parse_error("struct S { S inner; };").find("contains itself"), std::string::npos);
}

TEST(Cdr, DecodesFastCdrBytesForManyMessages) {
  const auto schema = idl::Schema::parse(test::kTestIdl, "test.idl");
  const CdrDecoder sample_dec(schema, test::kSampleType);
  const CdrDecoder status_dec(schema, test::kStatusType);
  nlohmann::json v;
  std::string err;
  for (uint32_t seq = 0; seq < 300; ++seq) {
    const auto sample = test::make_sample(seq);
    const auto bytes = test::encode(sample);
    ASSERT_EQ(bytes[0], 0x00);
    ASSERT_EQ(bytes[1], 0x01);  // little-endian plain CDR, as Fast DDS writes it
    ASSERT_TRUE(sample_dec.decode(bytes.data(), bytes.size(), v, err)) << seq << ": " << err;
    ASSERT_EQ(v, test::to_json(sample)) << seq;
    const auto status = test::make_status(seq);
    const auto sb = test::encode(status);
    ASSERT_TRUE(status_dec.decode(sb.data(), sb.size(), v, err)) << seq << ": " << err;
    ASSERT_EQ(v, test::to_json(status)) << seq;
  }
}

TEST(Cdr, AlignsRelativeToThePayloadAndHandlesBigEndian) {
  const auto s =
      idl::Schema::parse("struct P { uint8 a; double b; uint16 c; uint32 d; };", "p.idl");
  const CdrDecoder dec(s, "P");
  // a at 0, b padded to 8, c at 16, d padded to 20; offsets count from after the 4-byte header.
  std::vector<uint8_t> le = {0x00, 0x01, 0x00, 0x00, 7, 0, 0, 0, 0, 0, 0, 0};
  const double b = 2.5;
  const uint8_t* bp = reinterpret_cast<const uint8_t*>(&b);
  le.insert(le.end(), bp, bp + 8);
  le.insert(le.end(), {0x34, 0x12, 0, 0, 0x78, 0x56, 0x34, 0x12});
  nlohmann::json v;
  std::string err;
  ASSERT_TRUE(dec.decode(le.data(), le.size(), v, err)) << err;
  EXPECT_EQ(v, (nlohmann::json{{"a", 7}, {"b", 2.5}, {"c", 0x1234}, {"d", 0x12345678}}));
  std::vector<uint8_t> be = {0x00, 0x00, 0x00, 0x00, 7, 0, 0, 0, 0, 0, 0, 0};
  for (int i = 7; i >= 0; --i) be.push_back(bp[i]);
  be.insert(be.end(), {0x12, 0x34, 0, 0, 0x12, 0x34, 0x56, 0x78});
  ASSERT_TRUE(dec.decode(be.data(), be.size(), v, err)) << err;
  EXPECT_EQ(v["b"], 2.5);
  EXPECT_EQ(v["d"], 0x12345678);
  const std::vector<uint8_t> xcdr2 = {0x00, 0x07, 0x00, 0x00, 1, 2, 3, 4};
  EXPECT_FALSE(dec.decode(xcdr2.data(), xcdr2.size(), v, err));
  EXPECT_NE(err.find("encapsulation 00 07 not supported"), std::string::npos) << err;
}

TEST(Cdr, EveryTruncatedPayloadFailsCleanly) {
  const auto schema = idl::Schema::parse(test::kTestIdl, "test.idl");
  const CdrDecoder dec(schema, test::kSampleType);
  const auto bytes = test::encode(test::make_sample(13));
  nlohmann::json v;
  std::string err;
  for (size_t n = 0; n < bytes.size(); ++n) {
    // The final double may end exactly at the payload end; every shorter cut must fail.
    EXPECT_FALSE(dec.decode(bytes.data(), n, v, err)) << "cut at " << n;
    EXPECT_FALSE(err.empty());
  }
  EXPECT_TRUE(dec.decode(bytes.data(), bytes.size(), v, err)) << err;
  // A corrupt sequence count is refused before any allocation.
  auto bad = bytes;
  // samples count sits after device_id (4+6 bytes incl. NUL -> 10, pad to 16), 3x8 bytes, flags.
  const size_t count_at = 4 + 16 + 24 + 1 + 3;
  bad[count_at + 3] = 0x7f;
  EXPECT_FALSE(dec.decode(bad.data(), bad.size(), v, err));
  EXPECT_NE(err.find("field samples"), std::string::npos) << err;
  EXPECT_NE(err.find("exceeds payload"), std::string::npos) << err;
}

TEST(Cdr, RejectsUnknownRootTypeNamingTheStructs) {
  const auto schema = idl::Schema::parse(test::kTestIdl, "test.idl");
  try {
    CdrDecoder dec(schema, "rehab::test::Nope");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("rehab::test::Sample"), std::string::npos) << e.what();
  }
  SchemaInfo ros{1, "x", "ros2msg", {}};
  EXPECT_THROW(CdrDecoder::from_schema(ros), std::invalid_argument);
}

}  // namespace
}  // namespace rehab::mcap
