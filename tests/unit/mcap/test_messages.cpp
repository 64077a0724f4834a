#include "test_messages.hpp"

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace rehab::mcap::test {

const char* const kTestIdl = R"IDL(
// Test types: exercise alignment (uint8 before 8-byte fields), nesting and every construct the
// system's own types use.
module rehab {
  module test {
    enum Phase {
      PHASE_REST,
      PHASE_ACTIVE,
      PHASE_DONE
    };

    struct Marker {
      string label;
      double value;
    };

    @extensibility(APPENDABLE)
    struct Sample {
      @key string device_id;
      uint64 stamp_ns;
      int64 offset_ns;
      double gain;
      uint8 flags;
      sequence<float> samples;
      Phase phase;
      sequence<Marker> markers;
      int16 small;
      double trailing;
    };

    struct Pose {
      double position[3];
      float yaw;
    };

    /* Second channel's type: bool, bounded string, nested struct by value, fixed arrays. */
    struct Status {
      boolean ok;
      string<16> note;
      Pose pose;
      uint32 counts[2];
      char grade;
      uint16 u16;
      int32 i32;
    };
  };
};
)IDL";

const char* const kPhaseNames[3] = {"PHASE_REST", "PHASE_ACTIVE", "PHASE_DONE"};

Sample make_sample(uint32_t seq) {
  Sample s;
  s.device_id = "emg-" + std::to_string(seq % 3);
  s.stamp_ns = 1700000000000000000ull + seq * 1000000ull;  // > 2^53: checks 64-bit exactness
  s.offset_ns = -static_cast<int64_t>(seq) * 12345 - 7;
  s.gain = 1000.0 + seq * 0.25;
  s.flags = static_cast<uint8_t>(seq & 0xff);
  const size_t n = seq % 7 == 0 ? 0 : 5 + seq % 11;  // some empty sequences
  for (size_t i = 0; i < n; ++i) s.samples.push_back(static_cast<float>(std::sin(seq + i * 0.1)));
  s.phase = seq % 3;
  for (uint32_t k = 0; k < seq % 3; ++k)
    s.markers.push_back({"m" + std::to_string(k), seq + k * 0.5});
  s.small = static_cast<int16_t>(-(static_cast<int32_t>(seq % 30000)));
  s.trailing = seq * -1.5;
  return s;
}

Status make_status(uint32_t seq) {
  Status s;
  s.ok = seq % 2 == 0;
  s.note = seq % 5 == 0 ? "" : "note " + std::to_string(seq);
  s.position[0] = seq * 0.001;
  s.position[1] = -1.0 * seq;
  s.position[2] = 3.5;
  s.yaw = static_cast<float>(seq) * 0.01f;
  s.counts[0] = seq;
  s.counts[1] = seq * 2;
  s.grade = static_cast<char>('A' + seq % 5);
  s.u16 = static_cast<uint16_t>(seq * 3);
  s.i32 = -static_cast<int32_t>(seq);
  return s;
}

namespace {

template <typename Fn>
std::vector<uint8_t> with_cdr(Fn fn) {
  std::vector<char> buf(64 * 1024);
  eprosima::fastcdr::FastBuffer fb(buf.data(), buf.size());
  eprosima::fastcdr::Cdr cdr(fb, eprosima::fastcdr::Cdr::LITTLE_ENDIANNESS,
                             eprosima::fastcdr::Cdr::DDS_CDR);
  cdr.serialize_encapsulation();
  fn(cdr);
  const size_t n = cdr.getSerializedDataLength();
  return std::vector<uint8_t>(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
}

double shortest(float f) {
  char b[32];
  const auto r = std::to_chars(b, b + 31, f);
  *r.ptr = 0;
  return std::strtod(b, nullptr);
}

}  // namespace

std::vector<uint8_t> encode(const Sample& s) {
  return with_cdr([&](eprosima::fastcdr::Cdr& cdr) {
    cdr << s.device_id << s.stamp_ns << s.offset_ns << s.gain << s.flags << s.samples;
    cdr << s.phase;
    cdr << static_cast<uint32_t>(s.markers.size());
    for (const auto& m : s.markers) cdr << m.label << m.value;
    cdr << s.small << s.trailing;
  });
}

std::vector<uint8_t> encode(const Status& s) {
  return with_cdr([&](eprosima::fastcdr::Cdr& cdr) {
    cdr << s.ok << s.note;
    cdr.serializeArray(s.position, 3);
    cdr << s.yaw;
    cdr.serializeArray(s.counts, 2);
    cdr << s.grade << s.u16 << s.i32;
  });
}

nlohmann::json to_json(const Sample& s) {
  nlohmann::json j;
  j["device_id"] = s.device_id;
  j["stamp_ns"] = s.stamp_ns;
  j["offset_ns"] = s.offset_ns;
  j["gain"] = s.gain;
  j["flags"] = s.flags;
  j["samples"] = nlohmann::json::array();
  for (float f : s.samples) j["samples"].push_back(shortest(f));
  j["phase"] = kPhaseNames[s.phase];
  j["markers"] = nlohmann::json::array();
  for (const auto& m : s.markers) j["markers"].push_back({{"label", m.label}, {"value", m.value}});
  j["small"] = s.small;
  j["trailing"] = s.trailing;
  return j;
}

nlohmann::json to_json(const Status& s) {
  nlohmann::json j;
  j["ok"] = s.ok;
  j["note"] = s.note;
  j["pose"] = {{"position", {s.position[0], s.position[1], s.position[2]}},
               {"yaw", shortest(s.yaw)}};
  j["counts"] = {s.counts[0], s.counts[1]};
  j["grade"] = std::string(1, s.grade);
  j["u16"] = s.u16;
  j["i32"] = s.i32;
  return j;
}

std::string make_temp_dir(const std::string& tag) {
  const char* base = std::getenv("TMPDIR");
  std::string tmpl =
      std::string(base != nullptr ? base : "/tmp") + "/rehab-mcap-" + tag + "-XXXXXX";
  if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + tmpl);
  return tmpl;
}

}  // namespace rehab::mcap::test
