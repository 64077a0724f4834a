// Test message types, built as Fast DDS builds them (eProsima Fast CDR, DDS_CDR encapsulation),
// and the JSON our decoder is expected to produce for them.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rehab::mcap::test {

// One self-contained IDL text holding both test types (nested modules, @key, enum, typedef, ...).
extern const char* const kTestIdl;
constexpr const char* kSampleType = "rehab::test::Sample";
constexpr const char* kStatusType = "rehab::test::Status";

struct Marker {
  std::string label;
  double value = 0;
};

struct Sample {
  std::string device_id;  // @key
  uint64_t stamp_ns = 0;
  int64_t offset_ns = 0;
  double gain = 0;
  uint8_t flags = 0;
  std::vector<float> samples;
  uint32_t phase = 0;  // enum Phase
  std::vector<Marker> markers;
  int16_t small = 0;
  double trailing = 0;
};

struct Status {
  bool ok = false;
  std::string note;  // string<16>
  double position[3] = {0, 0, 0};
  float yaw = 0;
  uint32_t counts[2] = {0, 0};
  char grade = 'A';
  uint16_t u16 = 0;
  int32_t i32 = 0;
};

// Deterministic content for message number seq (so any reader can be checked against it).
Sample make_sample(uint32_t seq);
Status make_status(uint32_t seq);

std::vector<uint8_t> encode(const Sample& s);
std::vector<uint8_t> encode(const Status& s);

// What CdrDecoder returns (enum as name, float as its shortest decimal).
nlohmann::json to_json(const Sample& s);
nlohmann::json to_json(const Status& s);

extern const char* const kPhaseNames[3];

// A fresh directory under the system temp folder.
std::string make_temp_dir(const std::string& tag);

}  // namespace rehab::mcap::test
