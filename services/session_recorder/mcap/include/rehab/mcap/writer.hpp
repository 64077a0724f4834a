// Chunked, compressed, CRC-protected MCAP writer that stays readable when the process dies.
//
// Crash safety: messages are collected in one in-memory chunk which is closed, compressed and
// handed to the OS with write(2) when it is full or when its oldest message is flush_interval old.
// A kill -9 therefore loses at most the open chunk; the file on disk is always a valid MCAP prefix
// that the Reader scans and recover() completes. On a write error (disk full) the file is cut back
// to the last complete record, the chunk's messages are counted as lost, and later writes are tried
// again.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rehab/mcap/types.hpp"

namespace rehab::mcap {

struct WriterOptions {
  Compression compression = Compression::kZstd;
  // Uncompressed size of a chunk's records at which it is closed.
  uint64_t chunk_size_bytes = 1024 * 1024;
  // Longest time a message may wait in memory before its chunk is written (at most 1 s).
  std::chrono::milliseconds flush_interval{500};
  // Also fdatasync() on each flush: survives power loss, not only a process crash (slower).
  bool sync_on_flush = false;
  // Refuse a file that already exists (O_EXCL) instead of truncating it: the recorder never
  // overwrites a recording (two restarts in one second once gave two files one name).
  bool exclusive = false;
  int zstd_level = 3;
  std::string profile;  // MCAP header profile; empty for plain omgidl/cdr recordings
  std::string library = "rehab-mcap 0.1.0";
};

enum class WriteStatus {
  kOk,
  kDiskFull,        // ENOSPC/EDQUOT/EFBIG: the affected chunk was lost and counted
  kIoError,         // another write(2) error: the affected chunk was lost and counted
  kUnknownChannel,  // channel id never added
  kClosed,          // writer not open
};

const char* write_status_name(WriteStatus s);

struct WriterStats {
  uint64_t messages_written = 0;       // accepted into a chunk
  uint64_t messages_durable = 0;       // in chunks handed to the OS
  uint64_t messages_lost = 0;          // in chunks whose write failed
  uint64_t last_durable_sequence = 0;  // sequence field of the newest durable message
  uint64_t chunks_written = 0;
  uint64_t chunks_failed = 0;
  uint64_t bytes_written = 0;  // file size so far
  uint64_t uncompressed_bytes = 0;
  int last_errno = 0;
};

class Writer {
 public:
  Writer();
  ~Writer();  // closes (writes the summary) if still open
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Creates/truncates path and writes magic + header. Throws std::runtime_error naming the file
  // and the system error, or std::invalid_argument for bad options.
  void open(const std::string& path, const WriterOptions& options);
  bool is_open() const;

  // Schemas and channels are written at once (outside chunks) so every later chunk can be decoded
  // on its own. Ids start at 1. Throw std::invalid_argument for an unknown schema id.
  uint16_t add_schema(const std::string& name, const std::string& encoding,
                      const std::vector<uint8_t>& data);
  uint16_t add_schema(const std::string& name, const std::string& encoding,
                      const std::string& data);
  uint16_t add_channel(const std::string& topic, const std::string& message_encoding,
                       uint16_t schema_id, const std::map<std::string, std::string>& metadata = {});

  // Per-sample path: no allocation once the chunk buffers have grown to their working size.
  WriteStatus write_message(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns,
                            uint64_t publish_time_ns, const uint8_t* data, size_t size);

  // Metadata and attachments go to the file at once (after closing the open chunk).
  WriteStatus write_metadata(const std::string& name,
                             const std::map<std::string, std::string>& entries);
  WriteStatus write_attachment(const std::string& name, const std::string& media_type,
                               uint64_t log_time_ns, uint64_t create_time_ns,
                               const std::vector<uint8_t>& data);

  // Closes the open chunk (if any) and writes it.
  WriteStatus flush();
  // Flushes when the open chunk's oldest message is older than flush_interval.
  WriteStatus poll(std::chrono::steady_clock::time_point now);
  // Time at which poll() will next flush (max() when nothing is pending).
  std::chrono::steady_clock::time_point flush_deadline() const;

  // Flushes, then writes DataEnd, the summary (schemas, channels, statistics, metadata, attachment
  // and chunk indexes), summary offsets, footer and closing magic.
  WriteStatus close();

  const WriterStats& stats() const;
  const std::string& path() const;
  // Text of the last error, naming the file and the system error.
  const std::string& last_error() const;

  // For recovery: reproduce a file's ids exactly. Throws std::invalid_argument on an id clash.
  void add_schema_with_id(const SchemaInfo& schema);
  void add_channel_with_id(const ChannelInfo& channel);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rehab::mcap
