// Records of an MCAP recording as the rest of the system sees them.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace rehab::mcap {

enum class Compression { kNone, kZstd, kLz4 };

// MCAP's names for the chunk compressions ("" means none).
const char* compression_name(Compression c);
// Parses "zstd", "lz4" or "none"; returns false for anything else.
bool parse_compression(const std::string& text, Compression& out);

struct SchemaInfo {
  uint16_t id = 0;
  std::string name;      // e.g. "rehab::msg::EmgFrame"
  std::string encoding;  // e.g. "omgidl"
  std::vector<uint8_t> data;
};

struct ChannelInfo {
  uint16_t id = 0;
  uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;  // e.g. "cdr"
  std::map<std::string, std::string> metadata;
};

struct MetadataInfo {
  std::string name;
  std::map<std::string, std::string> entries;
};

struct AttachmentInfo {
  std::string name;
  std::string media_type;
  uint64_t log_time_ns = 0;
  uint64_t create_time_ns = 0;
  std::vector<uint8_t> data;
};

struct Statistics {
  uint64_t message_count = 0;
  uint16_t schema_count = 0;
  uint32_t channel_count = 0;
  uint32_t attachment_count = 0;
  uint32_t metadata_count = 0;
  uint32_t chunk_count = 0;
  uint64_t message_start_time_ns = 0;
  uint64_t message_end_time_ns = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;
};

}  // namespace rehab::mcap
