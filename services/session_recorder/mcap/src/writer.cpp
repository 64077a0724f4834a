#include "rehab/mcap/writer.hpp"

#include <fcntl.h>
#include <lz4frame.h>
#include <unistd.h>
#include <zstd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "records.hpp"

namespace rehab::mcap {

using detail::ByteBuilder;

const char* compression_name(Compression c) {
  switch (c) {
    case Compression::kZstd:
      return "zstd";
    case Compression::kLz4:
      return "lz4";
    case Compression::kNone:
      return "";
  }
  return "";
}

bool parse_compression(const std::string& text, Compression& out) {
  if (text == "zstd") {
    out = Compression::kZstd;
  } else if (text == "lz4") {
    out = Compression::kLz4;
  } else if (text == "none") {
    out = Compression::kNone;
  } else {
    return false;
  }
  return true;
}

const char* write_status_name(WriteStatus s) {
  switch (s) {
    case WriteStatus::kOk:
      return "ok";
    case WriteStatus::kDiskFull:
      return "disk full";
    case WriteStatus::kIoError:
      return "write error";
    case WriteStatus::kUnknownChannel:
      return "unknown channel";
    case WriteStatus::kClosed:
      return "writer closed";
  }
  return "?";
}

namespace {

struct ChunkIndexEntry {
  uint64_t start_time = 0;
  uint64_t end_time = 0;
  uint64_t offset = 0;
  uint64_t length = 0;
  std::map<uint16_t, uint64_t> message_index_offsets;
  uint64_t message_index_length = 0;
  uint64_t compressed_size = 0;
  uint64_t uncompressed_size = 0;
};

struct OffsetEntry {
  uint64_t offset = 0;
  uint64_t length = 0;
  std::string name;
  // Attachment index only.
  uint64_t log_time = 0;
  uint64_t create_time = 0;
  uint64_t data_size = 0;
  std::string media_type;
};

bool is_disk_full(int err) { return err == ENOSPC || err == EDQUOT || err == EFBIG; }

}  // namespace

struct Writer::Impl {
  // parameters
  WriterOptions opts;
  std::string path;
  // file state
  int fd = -1;
  uint64_t file_offset = 0;  // bytes committed (every byte before it is a complete record)
  uint32_t data_crc = 0;
  std::string last_error;
  WriterStats stats;
  // definitions
  std::map<uint16_t, SchemaInfo> schemas;
  std::map<uint16_t, ChannelInfo> channels;
  std::vector<uint8_t> pending_defs;  // schema/channel records not yet on disk
  uint16_t next_schema_id = 1;
  uint16_t next_channel_id = 1;
  // open chunk
  std::vector<uint8_t> chunk;
  std::vector<std::vector<std::pair<uint64_t, uint64_t>>> message_index;  // by channel id
  std::vector<uint16_t> chunk_channels;  // channels with messages in the open chunk
  uint64_t chunk_messages = 0;
  uint64_t chunk_start_time = 0;
  uint64_t chunk_end_time = 0;
  uint32_t chunk_last_sequence = 0;
  std::chrono::steady_clock::time_point chunk_opened;
  // output buffers, kept between chunks so steady state does not allocate
  std::vector<uint8_t> compressed;
  std::vector<uint8_t> out;
  ZSTD_CCtx* zstd = nullptr;
  LZ4F_cctx* lz4 = nullptr;
  // summary material
  std::vector<ChunkIndexEntry> chunk_indexes;
  std::vector<OffsetEntry> metadata_indexes;
  std::vector<OffsetEntry> attachment_indexes;
  std::vector<uint64_t> channel_counts;  // by channel id
  uint64_t message_count = 0;
  uint64_t start_time = UINT64_MAX;
  uint64_t end_time = 0;

  ~Impl() {
    if (zstd != nullptr) ZSTD_freeCCtx(zstd);
    if (lz4 != nullptr) LZ4F_freeCompressionContext(lz4);
    if (fd >= 0) ::close(fd);
  }

  void set_error(const char* what, int err) {
    stats.last_errno = err;
    last_error = path + ": " + what + ": " + std::strerror(err);
  }

  // Writes buf at the committed end. On failure the file is cut back to the committed end, so a
  // failed write never leaves half a record in the middle of the file.
  WriteStatus commit(const std::vector<uint8_t>& buf) {
    size_t done = 0;
    while (done < buf.size()) {
      const ssize_t n = ::pwrite(fd, buf.data() + done, buf.size() - done,
                                 static_cast<off_t>(file_offset + done));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int err = n < 0 ? errno : ENOSPC;
        set_error("write failed", err);
        if (::ftruncate(fd, static_cast<off_t>(file_offset)) != 0) {
          // Keep the first error; the reader stops at the torn record anyway.
        }
        return is_disk_full(err) ? WriteStatus::kDiskFull : WriteStatus::kIoError;
      }
      done += static_cast<size_t>(n);
    }
    if (opts.sync_on_flush) ::fdatasync(fd);
    data_crc = detail::crc32_update(data_crc, buf.data(), buf.size());
    file_offset += buf.size();
    stats.bytes_written = file_offset;
    return WriteStatus::kOk;
  }

  WriteStatus write_pending_defs() {
    if (pending_defs.empty()) return WriteStatus::kOk;
    const WriteStatus st = commit(pending_defs);
    if (st == WriteStatus::kOk) pending_defs.clear();
    return st;
  }

  const uint8_t* compress(size_t& out_size) {
    const size_t n = chunk.size();
    switch (opts.compression) {
      case Compression::kNone:
        out_size = n;
        return chunk.data();
      case Compression::kZstd: {
        const size_t bound = ZSTD_compressBound(n);
        if (compressed.size() < bound) compressed.resize(bound);
        const size_t r =
            ZSTD_compressCCtx(zstd, compressed.data(), bound, chunk.data(), n, opts.zstd_level);
        if (ZSTD_isError(r)) return nullptr;
        out_size = r;
        return compressed.data();
      }
      case Compression::kLz4: {
        LZ4F_preferences_t prefs{};
        prefs.frameInfo.contentSize = n;
        const size_t bound = LZ4F_compressFrameBound(n, &prefs);
        if (compressed.size() < bound) compressed.resize(bound);
        size_t pos = LZ4F_compressBegin(lz4, compressed.data(), bound, &prefs);
        if (LZ4F_isError(pos)) return nullptr;
        size_t r = LZ4F_compressUpdate(lz4, compressed.data() + pos, bound - pos, chunk.data(), n,
                                       nullptr);
        if (LZ4F_isError(r)) return nullptr;
        pos += r;
        r = LZ4F_compressEnd(lz4, compressed.data() + pos, bound - pos, nullptr);
        if (LZ4F_isError(r)) return nullptr;
        out_size = pos + r;
        return compressed.data();
      }
    }
    return nullptr;
  }

  void reset_chunk() {
    chunk.clear();
    for (uint16_t ch : chunk_channels) message_index[ch].clear();
    chunk_channels.clear();
    chunk_messages = 0;
  }

  WriteStatus flush_chunk() {
    if (chunk_messages == 0) return write_pending_defs();
    size_t csize = 0;
    const uint8_t* cdata = compress(csize);
    if (cdata == nullptr) {
      last_error = path + ": chunk compression failed";
      stats.messages_lost += chunk_messages;
      ++stats.chunks_failed;
      reset_chunk();
      return WriteStatus::kIoError;
    }
    out.clear();
    ByteBuilder b(out);
    // Definitions written late (after an earlier write error) must precede the chunk using them.
    b.bytes(pending_defs.data(), pending_defs.size());
    const uint64_t chunk_offset = file_offset + out.size();
    const size_t len_at = b.begin_record(detail::kOpChunk);
    b.u64(chunk_start_time);
    b.u64(chunk_end_time);
    b.u64(chunk.size());
    b.u32(detail::crc32_update(0, chunk.data(), chunk.size()));
    b.str(compression_name(opts.compression));
    b.u64(csize);
    b.bytes(cdata, csize);
    b.end_record(len_at);
    ChunkIndexEntry ci;
    ci.start_time = chunk_start_time;
    ci.end_time = chunk_end_time;
    ci.offset = chunk_offset;
    ci.length = file_offset + out.size() - chunk_offset;
    ci.compressed_size = csize;
    ci.uncompressed_size = chunk.size();
    const uint64_t index_start = file_offset + out.size();
    for (uint16_t ch : chunk_channels) {
      ci.message_index_offsets[ch] = file_offset + out.size();
      const size_t at = b.begin_record(detail::kOpMessageIndex);
      b.u16(ch);
      const auto& entries = message_index[ch];
      b.u32(static_cast<uint32_t>(entries.size() * 16));
      for (const auto& [t, off] : entries) {
        b.u64(t);
        b.u64(off);
      }
      b.end_record(at);
    }
    ci.message_index_length = file_offset + out.size() - index_start;

    const WriteStatus st = commit(out);
    if (st != WriteStatus::kOk) {
      stats.messages_lost += chunk_messages;
      ++stats.chunks_failed;
      reset_chunk();
      return st;
    }
    pending_defs.clear();
    for (uint16_t ch : chunk_channels) channel_counts[ch] += message_index[ch].size();
    message_count += chunk_messages;
    start_time = std::min(start_time, chunk_start_time);
    end_time = std::max(end_time, chunk_end_time);
    stats.messages_durable += chunk_messages;
    stats.last_durable_sequence = chunk_last_sequence;
    stats.uncompressed_bytes += chunk.size();
    ++stats.chunks_written;
    chunk_indexes.push_back(std::move(ci));
    reset_chunk();
    return WriteStatus::kOk;
  }

  void add_schema_record(const SchemaInfo& s) {
    ByteBuilder b(pending_defs);
    const size_t at = b.begin_record(detail::kOpSchema);
    b.u16(s.id);
    b.str(s.name);
    b.str(s.encoding);
    b.u32(static_cast<uint32_t>(s.data.size()));
    b.bytes(s.data.data(), s.data.size());
    b.end_record(at);
    schemas[s.id] = s;
    write_pending_defs();
  }

  void add_channel_record(const ChannelInfo& c) {
    if (c.schema_id != 0 && schemas.count(c.schema_id) == 0) {
      throw std::invalid_argument(path + ": channel '" + c.topic +
                                  "' refers to unknown schema id " + std::to_string(c.schema_id));
    }
    ByteBuilder b(pending_defs);
    const size_t at = b.begin_record(detail::kOpChannel);
    b.u16(c.id);
    b.u16(c.schema_id);
    b.str(c.topic);
    b.str(c.message_encoding);
    b.string_map(c.metadata);
    b.end_record(at);
    channels[c.id] = c;
    if (message_index.size() <= c.id) {
      message_index.resize(c.id + 1u);
      channel_counts.resize(c.id + 1u, 0);
    }
    // Size the index for a full chunk of small messages so the per-sample path does not grow it.
    message_index[c.id].reserve(256);
    write_pending_defs();
  }

  WriteStatus write_summary() {
    out.clear();
    ByteBuilder b(out);
    {
      const size_t at = b.begin_record(detail::kOpDataEnd);
      b.u32(data_crc);
      b.end_record(at);
    }
    const uint64_t summary_start = file_offset + out.size();
    struct Group {
      uint8_t op;
      uint64_t start;
      uint64_t length;
    };
    std::vector<Group> groups;
    auto begin_group = [&](uint8_t op) { groups.push_back({op, file_offset + out.size(), 0}); };
    auto end_group = [&]() {
      groups.back().length = file_offset + out.size() - groups.back().start;
      if (groups.back().length == 0) groups.pop_back();
    };
    begin_group(detail::kOpSchema);
    for (const auto& [id, s] : schemas) {
      const size_t at = b.begin_record(detail::kOpSchema);
      b.u16(id);
      b.str(s.name);
      b.str(s.encoding);
      b.u32(static_cast<uint32_t>(s.data.size()));
      b.bytes(s.data.data(), s.data.size());
      b.end_record(at);
    }
    end_group();
    begin_group(detail::kOpChannel);
    for (const auto& [id, c] : channels) {
      const size_t at = b.begin_record(detail::kOpChannel);
      b.u16(id);
      b.u16(c.schema_id);
      b.str(c.topic);
      b.str(c.message_encoding);
      b.string_map(c.metadata);
      b.end_record(at);
    }
    end_group();
    begin_group(detail::kOpStatistics);
    {
      const size_t at = b.begin_record(detail::kOpStatistics);
      b.u64(message_count);
      b.u16(static_cast<uint16_t>(schemas.size()));
      b.u32(static_cast<uint32_t>(channels.size()));
      b.u32(static_cast<uint32_t>(attachment_indexes.size()));
      b.u32(static_cast<uint32_t>(metadata_indexes.size()));
      b.u32(static_cast<uint32_t>(chunk_indexes.size()));
      b.u64(message_count == 0 ? 0 : start_time);
      b.u64(message_count == 0 ? 0 : end_time);
      const size_t map_at = out.size();
      b.u32(0);
      for (const auto& [id, c] : channels) {
        (void)c;
        b.u16(id);
        b.u64(channel_counts[id]);
      }
      const auto map_len = static_cast<uint32_t>(out.size() - map_at - 4);
      std::memcpy(out.data() + map_at, &map_len, 4);
      b.end_record(at);
    }
    end_group();
    begin_group(detail::kOpMetadataIndex);
    for (const auto& m : metadata_indexes) {
      const size_t at = b.begin_record(detail::kOpMetadataIndex);
      b.u64(m.offset);
      b.u64(m.length);
      b.str(m.name);
      b.end_record(at);
    }
    end_group();
    begin_group(detail::kOpAttachmentIndex);
    for (const auto& a : attachment_indexes) {
      const size_t at = b.begin_record(detail::kOpAttachmentIndex);
      b.u64(a.offset);
      b.u64(a.length);
      b.u64(a.log_time);
      b.u64(a.create_time);
      b.u64(a.data_size);
      b.str(a.name);
      b.str(a.media_type);
      b.end_record(at);
    }
    end_group();
    begin_group(detail::kOpChunkIndex);
    for (const auto& c : chunk_indexes) {
      const size_t at = b.begin_record(detail::kOpChunkIndex);
      b.u64(c.start_time);
      b.u64(c.end_time);
      b.u64(c.offset);
      b.u64(c.length);
      b.u32(static_cast<uint32_t>(c.message_index_offsets.size() * 10));
      for (const auto& [ch, off] : c.message_index_offsets) {
        b.u16(ch);
        b.u64(off);
      }
      b.u64(c.message_index_length);
      b.str(compression_name(opts.compression));
      b.u64(c.compressed_size);
      b.u64(c.uncompressed_size);
      b.end_record(at);
    }
    end_group();
    const uint64_t summary_offset_start = file_offset + out.size();
    for (const auto& g : groups) {
      const size_t at = b.begin_record(detail::kOpSummaryOffset);
      b.u8(g.op);
      b.u64(g.start);
      b.u64(g.length);
      b.end_record(at);
    }
    const size_t footer_at = out.size();
    b.u8(detail::kOpFooter);
    b.u64(8 + 8 + 4);
    b.u64(summary_start);
    b.u64(summary_offset_start);
    const size_t crc_from = static_cast<size_t>(summary_start - file_offset);
    b.u32(detail::crc32_update(0, out.data() + crc_from, out.size() - crc_from));
    (void)footer_at;
    b.bytes(detail::kMagic, detail::kMagicSize);
    return commit(out);
  }
};

Writer::Writer() = default;

Writer::~Writer() {
  if (is_open()) close();
}

void Writer::open(const std::string& path, const WriterOptions& options) {
  if (is_open()) throw std::logic_error(impl_->path + ": writer already open");
  if (options.flush_interval <= std::chrono::milliseconds(0) ||
      options.flush_interval > std::chrono::seconds(1)) {
    throw std::invalid_argument(path + ": flush_interval must be in (0, 1000] ms, got " +
                                std::to_string(options.flush_interval.count()) + " ms");
  }
  if (options.chunk_size_bytes < 1024 || options.chunk_size_bytes > (1ull << 31)) {
    throw std::invalid_argument(path + ": chunk_size_bytes must be in [1 KiB, 2 GiB], got " +
                                std::to_string(options.chunk_size_bytes));
  }
  auto impl = std::make_unique<Impl>();
  impl->opts = options;
  impl->path = path;
  impl->fd = ::open(path.c_str(),
                    O_WRONLY | O_CREAT | (options.exclusive ? O_EXCL : O_TRUNC) | O_CLOEXEC, 0644);
  if (impl->fd < 0) {
    throw std::runtime_error(path + ": cannot create recording: " +
                             (errno == EEXIST && options.exclusive
                                  ? std::string("a file of that name exists "
                                                "(never overwritten)")
                                  : std::string(std::strerror(errno))));
  }
  if (options.compression == Compression::kZstd) {
    impl->zstd = ZSTD_createCCtx();
    if (impl->zstd == nullptr) throw std::runtime_error(path + ": cannot create zstd context");
  } else if (options.compression == Compression::kLz4) {
    if (LZ4F_isError(LZ4F_createCompressionContext(&impl->lz4, LZ4F_VERSION))) {
      throw std::runtime_error(path + ": cannot create lz4 context");
    }
  }
  impl->chunk.reserve(options.chunk_size_bytes + 64 * 1024);
  impl->out.reserve(options.chunk_size_bytes + 64 * 1024);
  impl->chunk_channels.reserve(64);
  std::vector<uint8_t> head;
  ByteBuilder b(head);
  b.bytes(detail::kMagic, detail::kMagicSize);
  const size_t at = b.begin_record(detail::kOpHeader);
  b.str(options.profile);
  b.str(options.library);
  b.end_record(at);
  if (impl->commit(head) != WriteStatus::kOk) throw std::runtime_error(impl->last_error);
  impl_ = std::move(impl);
}

bool Writer::is_open() const { return impl_ != nullptr && impl_->fd >= 0; }

uint16_t Writer::add_schema(const std::string& name, const std::string& encoding,
                            const std::vector<uint8_t>& data) {
  if (!is_open()) throw std::logic_error("add_schema: writer not open");
  SchemaInfo s{impl_->next_schema_id, name, encoding, data};
  add_schema_with_id(s);
  return s.id;
}

uint16_t Writer::add_schema(const std::string& name, const std::string& encoding,
                            const std::string& data) {
  return add_schema(name, encoding, std::vector<uint8_t>(data.begin(), data.end()));
}

uint16_t Writer::add_channel(const std::string& topic, const std::string& message_encoding,
                             uint16_t schema_id,
                             const std::map<std::string, std::string>& metadata) {
  if (!is_open()) throw std::logic_error("add_channel: writer not open");
  ChannelInfo c{impl_->next_channel_id, schema_id, topic, message_encoding, metadata};
  add_channel_with_id(c);
  return c.id;
}

void Writer::add_schema_with_id(const SchemaInfo& schema) {
  if (!is_open()) throw std::logic_error("add_schema: writer not open");
  if (schema.id == 0 || impl_->schemas.count(schema.id) != 0) {
    throw std::invalid_argument(impl_->path + ": schema id " + std::to_string(schema.id) +
                                " is zero or already used");
  }
  impl_->add_schema_record(schema);
  if (schema.id >= impl_->next_schema_id) impl_->next_schema_id = schema.id + 1u;
}

void Writer::add_channel_with_id(const ChannelInfo& channel) {
  if (!is_open()) throw std::logic_error("add_channel: writer not open");
  if (impl_->channels.count(channel.id) != 0) {
    throw std::invalid_argument(impl_->path + ": channel id " + std::to_string(channel.id) +
                                " already used");
  }
  impl_->add_channel_record(channel);
  if (channel.id >= impl_->next_channel_id) impl_->next_channel_id = channel.id + 1u;
}

WriteStatus Writer::write_message(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns,
                                  uint64_t publish_time_ns, const uint8_t* data, size_t size) {
  if (!is_open()) return WriteStatus::kClosed;
  Impl& m = *impl_;
  if (channel_id >= m.message_index.size() || m.channels.count(channel_id) == 0) {
    return WriteStatus::kUnknownChannel;
  }
  const auto now = std::chrono::steady_clock::now();
  if (m.chunk_messages == 0) {
    m.chunk_opened = now;
    m.chunk_start_time = log_time_ns;
    m.chunk_end_time = log_time_ns;
  }
  auto& index = m.message_index[channel_id];
  if (index.empty()) m.chunk_channels.push_back(channel_id);
  index.emplace_back(log_time_ns, m.chunk.size());
  ByteBuilder b(m.chunk);
  const size_t at = b.begin_record(detail::kOpMessage);
  b.u16(channel_id);
  b.u32(sequence);
  b.u64(log_time_ns);
  b.u64(publish_time_ns);
  b.bytes(data, size);
  b.end_record(at);
  m.chunk_start_time = std::min(m.chunk_start_time, log_time_ns);
  m.chunk_end_time = std::max(m.chunk_end_time, log_time_ns);
  m.chunk_last_sequence = sequence;
  ++m.chunk_messages;
  ++m.stats.messages_written;
  if (m.chunk.size() >= m.opts.chunk_size_bytes || now - m.chunk_opened >= m.opts.flush_interval) {
    return m.flush_chunk();
  }
  return WriteStatus::kOk;
}

WriteStatus Writer::write_metadata(const std::string& name,
                                   const std::map<std::string, std::string>& entries) {
  if (!is_open()) return WriteStatus::kClosed;
  Impl& m = *impl_;
  const WriteStatus fs = m.flush_chunk();
  if (fs != WriteStatus::kOk) return fs;
  std::vector<uint8_t> buf;
  ByteBuilder b(buf);
  const size_t at = b.begin_record(detail::kOpMetadata);
  b.str(name);
  b.string_map(entries);
  b.end_record(at);
  const uint64_t offset = m.file_offset;
  const WriteStatus st = m.commit(buf);
  if (st == WriteStatus::kOk) {
    OffsetEntry e;
    e.offset = offset;
    e.length = buf.size();
    e.name = name;
    m.metadata_indexes.push_back(std::move(e));
  }
  return st;
}

WriteStatus Writer::write_attachment(const std::string& name, const std::string& media_type,
                                     uint64_t log_time_ns, uint64_t create_time_ns,
                                     const std::vector<uint8_t>& data) {
  if (!is_open()) return WriteStatus::kClosed;
  Impl& m = *impl_;
  const WriteStatus fs = m.flush_chunk();
  if (fs != WriteStatus::kOk) return fs;
  std::vector<uint8_t> buf;
  ByteBuilder b(buf);
  const size_t at = b.begin_record(detail::kOpAttachment);
  b.u64(log_time_ns);
  b.u64(create_time_ns);
  b.str(name);
  b.str(media_type);
  b.u64(data.size());
  b.bytes(data.data(), data.size());
  // The attachment CRC covers every field before it, from log_time on.
  b.u32(detail::crc32_update(0, buf.data() + at + 8, buf.size() - at - 8));
  b.end_record(at);
  const uint64_t offset = m.file_offset;
  const WriteStatus st = m.commit(buf);
  if (st == WriteStatus::kOk) {
    OffsetEntry e;
    e.offset = offset;
    e.length = buf.size();
    e.name = name;
    e.media_type = media_type;
    e.log_time = log_time_ns;
    e.create_time = create_time_ns;
    e.data_size = data.size();
    m.attachment_indexes.push_back(std::move(e));
  }
  return st;
}

WriteStatus Writer::flush() {
  if (!is_open()) return WriteStatus::kClosed;
  return impl_->flush_chunk();
}

WriteStatus Writer::poll(std::chrono::steady_clock::time_point now) {
  if (!is_open()) return WriteStatus::kClosed;
  if (impl_->chunk_messages > 0 && now - impl_->chunk_opened >= impl_->opts.flush_interval) {
    return impl_->flush_chunk();
  }
  if (!impl_->pending_defs.empty()) return impl_->write_pending_defs();
  return WriteStatus::kOk;
}

std::chrono::steady_clock::time_point Writer::flush_deadline() const {
  if (!is_open() || impl_->chunk_messages == 0) return std::chrono::steady_clock::time_point::max();
  return impl_->chunk_opened + impl_->opts.flush_interval;
}

WriteStatus Writer::close() {
  if (!is_open()) return WriteStatus::kClosed;
  Impl& m = *impl_;
  WriteStatus st = m.flush_chunk();
  if (st == WriteStatus::kOk) st = m.write_summary();
  if (m.opts.sync_on_flush) ::fdatasync(m.fd);
  ::close(m.fd);
  m.fd = -1;
  return st;
}

const WriterStats& Writer::stats() const {
  static const WriterStats kEmpty;
  return impl_ ? impl_->stats : kEmpty;
}

const std::string& Writer::path() const {
  static const std::string kEmpty;
  return impl_ ? impl_->path : kEmpty;
}

const std::string& Writer::last_error() const {
  static const std::string kEmpty;
  return impl_ ? impl_->last_error : kEmpty;
}

}  // namespace rehab::mcap
