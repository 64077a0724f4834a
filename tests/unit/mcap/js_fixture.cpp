// Writes the recordings the independent reader (js/verify.mjs) checks, and expected.json with each
// channel's message count and sampled field values, as published (built by the test generator).
//
// Files: one per compression, written by Writer; one written by a recorder process killed with
// SIGKILL (read as it is, cut short) and its recovered copy.
#include <cstdio>
#include <fstream>
#include <iostream>

#include "crash_safety.hpp"
#include "rehab/mcap/cdr.hpp"
#include "rehab/mcap/reader.hpp"
#include "rehab/mcap/recover.hpp"
#include "rehab/mcap/writer.hpp"
#include "test_messages.hpp"

using namespace rehab::mcap;
using nlohmann::json;

namespace {

// Published values in the conventions of the JS decoder: 64-bit integers as decimal strings
// (JS BigInt), enums as numbers.
json js_view(const idl::Type& type, const json& v) {
  const idl::Type& t = idl::resolved(type);
  switch (t.kind) {
    case idl::Kind::kStruct: {
      json out = json::object();
      if (t.base != nullptr) out = js_view(*t.base, v);
      for (const auto& f : t.fields) out[f.name] = js_view(*f.type, v.at(f.name));
      return out;
    }
    case idl::Kind::kSequence:
    case idl::Kind::kArray: {
      json out = json::array();
      for (const auto& e : v) out.push_back(js_view(*t.element, e));
      return out;
    }
    case idl::Kind::kInt64:
    case idl::Kind::kUint64:
      return v.dump();
    case idl::Kind::kChar:
      return static_cast<int>(v.get<std::string>().at(0));  // JS: a number
    case idl::Kind::kEnum:
      for (const auto& [name, value] : t.enumerators) {
        if (v == name) return value;
      }
      return v;
    default:
      return v;
  }
}

struct Published {
  uint32_t sample_count = 0;
  uint32_t status_count = 0;
};

Published write_whole(const std::string& path, Compression c) {
  Writer w;
  WriterOptions o;
  o.compression = c;
  o.chunk_size_bytes = 16 * 1024;
  w.open(path, o);
  const uint16_t s1 = w.add_schema(test::kSampleType, "omgidl", std::string(test::kTestIdl));
  const uint16_t s2 = w.add_schema(test::kStatusType, "omgidl", std::string(test::kTestIdl));
  const uint16_t a = w.add_channel("rehab/test/sample", "cdr", s1);
  const uint16_t b = w.add_channel("rehab/test/status", "cdr", s2);
  w.write_metadata("session", {{"patient", "P-0042"}, {"software_version", "0.1.0"}});
  Published p;
  for (uint32_t i = 0; i < 1500; ++i) {
    const uint64_t t = 1'700'000'000'000'000'000ull + i * 1'000'000ull;
    const auto m = test::encode(test::make_sample(i));
    w.write_message(a, i, t, t, m.data(), m.size());
    ++p.sample_count;
    if (i % 3 == 0) {
      const auto s = test::encode(test::make_status(p.status_count));
      w.write_message(b, p.status_count, t, t, s.data(), s.size());
      ++p.status_count;
    }
  }
  if (w.close() != WriteStatus::kOk) throw std::runtime_error(w.last_error());
  return p;
}

json samples_for(uint32_t count, const std::shared_ptr<const idl::Schema>& schema, bool status) {
  json out = json::array();
  const idl::Type& t = *schema->find(status ? test::kStatusType : test::kSampleType);
  for (uint32_t i = 0; i < count; i += (i == 0 ? 1 : 97)) {
    const json v =
        status ? test::to_json(test::make_status(i)) : test::to_json(test::make_sample(i));
    out.push_back({{"index", i}, {"sequence", i}, {"value", js_view(t, v)}});
  }
  if (count > 0) {
    const uint32_t last = count - 1;
    const json v =
        status ? test::to_json(test::make_status(last)) : test::to_json(test::make_sample(last));
    out.push_back({{"index", last}, {"sequence", last}, {"value", js_view(t, v)}});
  }
  return out;
}

// Messages in a file as our own reader sees them, and a check that each decodes to what was
// published: the fixture refuses to hand the JS side a file it could not read itself.
uint64_t own_count(const std::string& path, const std::string& topic, bool status) {
  Reader r;
  r.open(path);
  const ChannelInfo* ch = r.find_channel(topic);
  if (ch == nullptr) return 0;
  const CdrDecoder dec = CdrDecoder::from_schema(*r.schema_of(*ch));
  uint64_t n = 0;
  json v;
  std::string err;
  r.read_messages(
      [&](const MessageView& m) {
        if (!dec.decode(m.data, m.size, v, err)) throw std::runtime_error(path + ": " + err);
        const json want = status ? test::to_json(test::make_status(m.sequence))
                                 : test::to_json(test::make_sample(m.sequence));
        if (v != want)
          throw std::runtime_error(path + ": message " + std::to_string(m.sequence) + " differs");
        ++n;
        return true;
      },
      {ch->id});
  return n;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: mcap_js_fixture OUTPUT_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  try {
    std::system(("mkdir -p '" + dir + "'").c_str());
    const auto schema = idl::Schema::parse(test::kTestIdl, "test idl");
    json files = json::array();
    for (Compression c : {Compression::kZstd, Compression::kLz4, Compression::kNone}) {
      const std::string name = std::string("whole_") +
                               (c == Compression::kNone ? "none" : compression_name(c)) + ".mcap";
      const Published p = write_whole(dir + "/" + name, c);
      if (own_count(dir + "/" + name, "rehab/test/sample", false) != p.sample_count ||
          own_count(dir + "/" + name, "rehab/test/status", true) != p.status_count) {
        throw std::runtime_error(name + ": own reader disagrees with what was written");
      }
      files.push_back(
          {{"path", dir + "/" + name},
           {"complete", true},
           {"metadata", {{"session", {{"patient", "P-0042"}, {"software_version", "0.1.0"}}}}},
           {"channels",
            {{"rehab/test/sample",
              {{"schema", test::kSampleType},
               {"count", p.sample_count},
               {"samples", samples_for(p.sample_count, schema, false)}}},
             {"rehab/test/status",
              {{"schema", test::kStatusType},
               {"count", p.status_count},
               {"samples", samples_for(p.status_count, schema, true)}}}}}});
    }
    // Killed recorder: the cut file as it is, then recovered.
    const std::string killed = dir + "/killed.mcap";
    const test::CrashRun run = test::run_and_kill_recorder(killed, 1200);
    const uint64_t n = own_count(killed, "rehab/test/sample", false);
    if (static_cast<int64_t>(n) <= run.last_reported_durable) {
      throw std::runtime_error("killed.mcap lost messages the recorder reported durable");
    }
    recover(killed, dir + "/killed.recovered.mcap");
    if (own_count(dir + "/killed.recovered.mcap", "rehab/test/sample", false) != n) {
      throw std::runtime_error("recovery changed the message count");
    }
    const json chans = {{"rehab/test/sample",
                         {{"schema", test::kSampleType},
                          {"count", n},
                          {"min_count", run.last_reported_durable + 1},
                          {"samples", samples_for(static_cast<uint32_t>(n), schema, false)}}}};
    files.push_back({{"path", killed},
                     {"complete", false},
                     {"channels", chans},
                     {"metadata", {{"session", {{"patient", "P-crash"}}}}}});
    files.push_back({{"path", dir + "/killed.recovered.mcap"},
                     {"complete", true},
                     {"channels", chans},
                     {"metadata", {{"session", {{"patient", "P-crash"}}}}}});
    std::ofstream(dir + "/expected.json") << json{{"files", files}}.dump(1) << "\n";
    std::printf("wrote %zu recordings and %s/expected.json (killed recorder kept %llu messages)\n",
                files.size(), dir.c_str(), static_cast<unsigned long long>(n));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mcap_js_fixture: %s\n", e.what());
    return 1;
  }
}
