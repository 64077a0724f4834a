// MCAP reader that works on whole files and on files cut short by a crash.
//
// open() always scans the data section record by record (chunk contents are not touched), so a file
// without summary or footer is read as far as its last complete record. When the footer and summary
// are present and their CRC matches, the summary's statistics are used as well.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rehab/mcap/types.hpp"

namespace rehab::mcap {

struct ScanReport {
  uint64_t file_size = 0;
  bool has_footer = false;     // closing magic and footer present
  bool summary_valid = false;  // summary present and its CRC matches
  bool data_end_found = false;
  // Offset just past the last complete record of the data section.
  uint64_t data_end_offset = 0;
  uint64_t chunk_count = 0;
  uint64_t damaged_chunks = 0;  // CRC mismatch or failed decompression, skipped when reading
  // Each names the byte offset and what was wrong; capped so a garbage file cannot flood it.
  std::vector<std::string> problems;
  // What the last read_messages() could not deliver: byte ranges of the data section whose
  // messages were skipped (a damaged chunk, a malformed record), with the time span the chunk's
  // header declares when it could be read. Capped like problems (skipped_ranges counts them all).
  struct Skipped {
    uint64_t offset = 0;
    uint64_t length = 0;
    bool times_known = false;
    uint64_t start_ns = 0, end_ns = 0;  // message log times the range held (times_known)
    std::string reason;
  };
  std::vector<Skipped> skipped;
  uint64_t skipped_ranges = 0;
};

struct MessageView {
  const ChannelInfo* channel = nullptr;
  uint32_t sequence = 0;
  uint64_t log_time_ns = 0;
  uint64_t publish_time_ns = 0;
  const uint8_t* data = nullptr;
  size_t size = 0;
};

class Reader {
 public:
  Reader();
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  // Throws std::runtime_error naming the file when it cannot be opened or is not MCAP.
  void open(const std::string& path);
  // Same, on bytes already in memory (name is used in messages).
  void open_memory(std::vector<uint8_t> bytes, const std::string& name);

  const std::string& name() const;
  const std::string& profile() const;
  const std::string& library() const;
  const std::map<uint16_t, SchemaInfo>& schemas() const;
  // Channels defined inside chunks are added as read_messages() meets them.
  const std::map<uint16_t, ChannelInfo>& channels() const;
  const std::vector<MetadataInfo>& metadata() const;
  const std::vector<AttachmentInfo>& attachments() const;
  const ScanReport& report() const;

  const ChannelInfo* find_channel(const std::string& topic) const;
  const SchemaInfo* schema_of(const ChannelInfo& channel) const;

  // The summary's statistics when it is valid; otherwise counted by reading every message.
  Statistics statistics();
  // Recomputes the data section CRC (when DataEnd holds one) and compares. Returns false with a
  // message on mismatch; true with "not available" when there is nothing to compare.
  bool check_data_crc(std::string& message) const;

  // Calls back for messages in file order, of the given channel ids only (all when empty); returns
  // false when the callback returned false. Damaged chunks are skipped and described in report().
  // progress (optional) receives data-section bytes done and the total.
  using MessageCallback = std::function<bool(const MessageView&)>;
  using ProgressCallback = std::function<void(uint64_t done, uint64_t total)>;
  bool read_messages(const MessageCallback& callback, const std::vector<uint16_t>& channel_ids = {},
                     const ProgressCallback& progress = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rehab::mcap
