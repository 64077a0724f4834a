#include "rehab/mcap/reader.hpp"

#include <fcntl.h>
#include <lz4frame.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "records.hpp"

namespace rehab::mcap {

using detail::ByteCursor;

namespace {

constexpr size_t kMaxProblems = 100;
// A chunk may not claim to expand beyond this: protects against a corrupt size asking for memory
// the machine does not have.
constexpr uint64_t kMaxChunkUncompressed = 1ull << 32;
// Chunks up to this size are decompressed on the record's word alone.
constexpr uint64_t kTrustedChunkSize = 64ull << 20;
constexpr size_t kFooterRecordSize = detail::kRecordHeaderSize + 8 + 8 + 4;

struct DataItem {
  bool is_chunk = false;
  uint64_t offset = 0;  // of the record's opcode
  uint64_t length = 0;  // whole record
};

}  // namespace

struct Reader::Impl {
  std::string name;
  // bytes: either mapped or owned
  const uint8_t* data = nullptr;
  size_t size = 0;
  void* mapping = nullptr;
  std::vector<uint8_t> owned;

  std::string profile;
  std::string library;
  std::map<uint16_t, SchemaInfo> schemas;
  std::map<uint16_t, ChannelInfo> channels;
  std::vector<MetadataInfo> metadata;
  std::vector<AttachmentInfo> attachments;
  ScanReport report;
  std::vector<DataItem> items;
  // Chunks the summary's chunk index lists (offset, whole record length).
  std::vector<std::pair<uint64_t, uint64_t>> indexed_chunks;
  // Byte ranges of the data section the scan could not read (before a chunk it resumed at).
  std::vector<ScanReport::Skipped> scan_gaps;
  std::map<uint16_t, uint64_t>* counting = nullptr;  // messages seen per channel (read_messages)
  uint32_t data_end_crc = 0;
  uint64_t data_end_record_offset = 0;
  bool have_summary_stats = false;
  Statistics summary_stats;
  bool have_counted_stats = false;
  Statistics counted_stats;
  std::vector<uint8_t> chunk_buf;
  ZSTD_DCtx* zstd = nullptr;
  LZ4F_dctx* lz4 = nullptr;

  ~Impl() {
    if (mapping != nullptr) ::munmap(mapping, size);
    if (zstd != nullptr) ZSTD_freeDCtx(zstd);
    if (lz4 != nullptr) LZ4F_freeDecompressionContext(lz4);
  }

  std::string last_problem;

  void problem(uint64_t offset, const std::string& what) {
    last_problem = what;
    if (report.problems.size() < kMaxProblems) {
      report.problems.push_back("offset " + std::to_string(offset) + ": " + what);
    } else if (report.problems.size() == kMaxProblems) {
      report.problems.push_back("further problems not listed");
    }
  }

  // Parses one definition-like record (Schema, Channel, Metadata, Attachment); returns false when
  // its content is malformed.
  bool parse_definition(uint8_t op, const uint8_t* p, uint64_t n, uint64_t offset) {
    ByteCursor c(p, static_cast<size_t>(n));
    switch (op) {
      case detail::kOpSchema: {
        SchemaInfo s;
        uint32_t len = 0;
        const uint8_t* d = nullptr;
        if (!c.u16(s.id) || !c.str(s.name) || !c.str(s.encoding) || !c.u32(len) || !c.span(len, d))
          return false;
        s.data.assign(d, d + len);
        if (s.id != 0) schemas[s.id] = std::move(s);
        return true;
      }
      case detail::kOpChannel: {
        ChannelInfo ch;
        if (!c.u16(ch.id) || !c.u16(ch.schema_id) || !c.str(ch.topic) ||
            !c.str(ch.message_encoding) || !c.string_map(ch.metadata))
          return false;
        channels[ch.id] = std::move(ch);
        return true;
      }
      case detail::kOpMetadata: {
        MetadataInfo m;
        if (!c.str(m.name) || !c.string_map(m.entries)) return false;
        metadata.push_back(std::move(m));
        return true;
      }
      case detail::kOpAttachment: {
        AttachmentInfo a;
        uint64_t len = 0;
        const uint8_t* d = nullptr;
        uint32_t crc = 0;
        if (!c.u64(a.log_time_ns) || !c.u64(a.create_time_ns) || !c.str(a.name) ||
            !c.str(a.media_type) || !c.u64(len) || !c.span(len, d))
          return false;
        const size_t crc_span = c.offset();
        if (!c.u32(crc)) return false;
        if (crc != 0 && detail::crc32_update(0, p, crc_span) != crc) {
          problem(offset, "attachment '" + a.name + "' CRC mismatch, skipped");
          return true;
        }
        a.data.assign(d, d + len);
        attachments.push_back(std::move(a));
        return true;
      }
      default:
        return true;
    }
  }

  void scan() {
    ByteCursor c(data, size);
    const uint8_t* magic = nullptr;
    if (size < detail::kMagicSize || !c.span(detail::kMagicSize, magic) ||
        std::memcmp(magic, detail::kMagic, detail::kMagicSize) != 0) {
      throw std::runtime_error(name + ": not an MCAP file (bad magic at offset 0)");
    }
    report.file_size = size;
    report.data_end_offset = detail::kMagicSize;
    bool first = true;
    while (c.remaining() > 0) {
      const uint64_t rec_offset = c.offset();
      uint8_t op = 0;
      uint64_t len = 0;
      if (!c.u8(op) || !c.u64(len)) {
        problem(rec_offset,
                "truncated record header (" + std::to_string(size - rec_offset) + " bytes left)");
        break;
      }
      const uint8_t* body = nullptr;
      if (!c.span(len, body)) {
        problem(rec_offset, std::string("truncated ") + detail::opcode_name(op) +
                                " record (needs " + std::to_string(len) + " bytes, " +
                                std::to_string(size - rec_offset - detail::kRecordHeaderSize) +
                                " present)");
        // A crash's torn tail, or a damaged length with whole chunks behind it: look for them.
        if (!first && resync(c, rec_offset)) continue;
        break;
      }
      const uint64_t rec_len = detail::kRecordHeaderSize + len;
      if (first) {
        first = false;
        ByteCursor h(body, static_cast<size_t>(len));
        if (op != detail::kOpHeader || !h.str(profile) || !h.str(library)) {
          throw std::runtime_error(name + ": not an MCAP file (no Header record at offset 8)");
        }
        report.data_end_offset = rec_offset + rec_len;
        continue;
      }
      if (op == detail::kOpDataEnd) {
        ByteCursor d(body, static_cast<size_t>(len));
        d.u32(data_end_crc);
        data_end_record_offset = rec_offset;
        report.data_end_found = true;
        break;
      }
      if (op == detail::kOpFooter) break;  // footer without summary or data end
      bool ok = true;
      if (op == detail::kOpChunk) {
        items.push_back({true, rec_offset, rec_len});
        ++report.chunk_count;
      } else if (op == detail::kOpMessage) {
        items.push_back({false, rec_offset, rec_len});
      } else {
        ok = parse_definition(op, body, len, rec_offset);
      }
      if (!ok) {
        problem(rec_offset, std::string("malformed ") + detail::opcode_name(op) + " record");
        if (resync(c, rec_offset)) continue;
        break;
      }
      report.data_end_offset = rec_offset + rec_len;
    }
    read_summary();
    resume_from_chunk_index();
    report.skipped = scan_gaps;
    report.skipped_ranges = scan_gaps.size();
  }

  // A Chunk record at `at`: its opcode, a length within the file, and a header that agrees with
  // that length to the byte (a known compression, start <= end). Random bytes virtually never do;
  // the chunk's CRC is checked again when it is read.
  bool plausible_chunk(uint64_t at) const {
    if (at + detail::kRecordHeaderSize > size || data[at] != detail::kOpChunk) return false;
    ByteCursor r(data + at, static_cast<size_t>(size - at));
    uint8_t op = 0;
    uint64_t len = 0, start = 0, end = 0, usize = 0, csize = 0;
    uint32_t crc = 0, clen = 0;
    if (!r.u8(op) || !r.u64(len) || len > r.remaining()) return false;
    ByteCursor b(data + at + detail::kRecordHeaderSize, static_cast<size_t>(len));
    if (!b.u64(start) || !b.u64(end) || !b.u64(usize) || !b.u32(crc) || !b.u32(clen) || clen > 4)
      return false;
    const uint8_t* name_bytes = nullptr;
    if (!b.span(clen, name_bytes)) return false;
    const std::string compression(reinterpret_cast<const char*>(name_bytes), clen);
    if (compression != "zstd" && compression != "lz4" && !compression.empty()) return false;
    return b.u64(csize) && csize == b.remaining() && start <= end &&
           usize <= kMaxChunkUncompressed && (!compression.empty() || csize == usize);
  }

  // After a record the scan cannot get past: the next plausible chunk after it, the bytes between
  // a skipped range. False (the scan ends there, as a crash's torn tail does) when there is none.
  bool resync(ByteCursor& c, uint64_t bad_offset) {
    for (uint64_t at = bad_offset + 1; at + detail::kRecordHeaderSize <= size; ++at) {
      const void* hit = std::memchr(data + at, detail::kOpChunk, static_cast<size_t>(size - at));
      if (hit == nullptr) return false;
      at = static_cast<uint64_t>(static_cast<const uint8_t*>(hit) - data);
      if (!plausible_chunk(at)) continue;
      ScanReport::Skipped g;
      g.offset = bad_offset;
      g.length = at - bad_offset;
      g.reason = "unreadable records (a damaged record length?)";
      scan_gaps.push_back(g);
      problem(bad_offset, "resumed at the chunk at byte " + std::to_string(at));
      ByteCursor from(data, size);
      const uint8_t* skipped = nullptr;
      from.span(at, skipped);
      c = from;
      return true;
    }
    return false;
  }

  // A record the linear scan could not get past (a flipped length, say) hides every chunk after
  // it. The summary's chunk index names them: each one that is where the index says, with the
  // length it says, is read too, and the bytes between are reported as skipped.
  void resume_from_chunk_index() {
    if (!report.summary_valid || report.data_end_found || indexed_chunks.empty()) return;
    uint64_t gap_start = report.data_end_offset;
    uint64_t resumed = 0;
    for (const auto& [offset, length] : indexed_chunks) {
      if (offset < gap_start || length < detail::kRecordHeaderSize || offset > size ||
          length > size - offset) {
        continue;
      }
      ByteCursor h(data + offset, static_cast<size_t>(detail::kRecordHeaderSize));
      uint8_t op = 0;
      uint64_t len = 0;
      if (!h.u8(op) || !h.u64(len) || op != detail::kOpChunk ||
          detail::kRecordHeaderSize + len != length)
        continue;
      if (offset > gap_start) {
        ScanReport::Skipped g;
        g.offset = gap_start;
        g.length = offset - gap_start;
        g.reason = "unreadable records (a damaged record length?)";
        scan_gaps.push_back(g);
      }
      items.push_back({true, offset, length});
      ++report.chunk_count;
      ++resumed;
      gap_start = offset + length;
    }
    if (resumed > 0) {
      problem(report.data_end_offset, "the scan stopped here; resumed at " +
                                          std::to_string(resumed) +
                                          " chunk(s) of the summary's chunk index after it");
      report.data_end_offset = gap_start;
    }
  }

  void read_summary() {
    if (size < detail::kMagicSize * 2 + kFooterRecordSize) return;
    const uint8_t* tail = data + size - detail::kMagicSize;
    if (std::memcmp(tail, detail::kMagic, detail::kMagicSize) != 0) return;
    const size_t footer_at = size - detail::kMagicSize - kFooterRecordSize;
    ByteCursor f(data + footer_at, kFooterRecordSize);
    uint8_t op = 0;
    uint64_t len = 0, summary_start = 0, summary_offset_start = 0;
    uint32_t crc = 0;
    f.u8(op);
    f.u64(len);
    f.u64(summary_start);
    f.u64(summary_offset_start);
    f.u32(crc);
    if (op != detail::kOpFooter || len != 20) return;
    report.has_footer = true;
    if (summary_start == 0) return;
    if (summary_start < detail::kMagicSize || summary_start > footer_at) {
      problem(footer_at,
              "footer's summary start " + std::to_string(summary_start) + " is outside the file");
      return;
    }
    if (crc != 0) {
      const uint32_t actual =
          detail::crc32_update(0, data + summary_start, footer_at + 1 + 8 + 8 + 8 - summary_start);
      if (actual != crc) {
        problem(footer_at, "summary CRC mismatch (stored " + std::to_string(crc) + ", computed " +
                               std::to_string(actual) + "); summary ignored");
        return;
      }
    }
    ByteCursor c(data + summary_start, footer_at - summary_start);
    bool got_stats = false;
    Statistics st;
    while (c.remaining() > 0) {
      uint8_t rop = 0;
      uint64_t rlen = 0;
      const uint8_t* body = nullptr;
      if (!c.u8(rop) || !c.u64(rlen) || !c.span(rlen, body)) {
        problem(summary_start + c.offset(), "malformed summary section");
        return;
      }
      ByteCursor r(body, static_cast<size_t>(rlen));
      if (rop == detail::kOpSchema || rop == detail::kOpChannel) {
        // The summary repeats definitions; it also holds ones whose data-section copy was lost.
        parse_definition(rop, body, rlen, 0);
      } else if (rop == detail::kOpChunkIndex) {
        uint64_t start = 0, end = 0, chunk_offset = 0, chunk_length = 0;
        if (r.u64(start) && r.u64(end) && r.u64(chunk_offset) && r.u64(chunk_length)) {
          indexed_chunks.emplace_back(chunk_offset, chunk_length);
        }
      } else if (rop == detail::kOpStatistics) {
        uint32_t map_len = 0;
        const uint8_t* m = nullptr;
        if (!r.u64(st.message_count) || !r.u16(st.schema_count) || !r.u32(st.channel_count) ||
            !r.u32(st.attachment_count) || !r.u32(st.metadata_count) || !r.u32(st.chunk_count) ||
            !r.u64(st.message_start_time_ns) || !r.u64(st.message_end_time_ns) || !r.u32(map_len) ||
            !r.span(map_len, m)) {
          problem(summary_start, "malformed Statistics record");
          return;
        }
        ByteCursor mc(m, map_len);
        while (mc.remaining() > 0) {
          uint16_t id = 0;
          uint64_t n = 0;
          if (!mc.u16(id) || !mc.u64(n)) break;
          st.channel_message_counts[id] = n;
        }
        got_stats = true;
      }
    }
    report.summary_valid = true;
    if (got_stats) {
      have_summary_stats = true;
      summary_stats = st;
    }
  }

  // Decompresses (or borrows) a chunk's records. Returns nullptr and notes a problem on failure.
  const uint8_t* chunk_records(const DataItem& item, size_t& out_size) {
    ByteCursor c(data + item.offset + detail::kRecordHeaderSize,
                 static_cast<size_t>(item.length - detail::kRecordHeaderSize));
    uint64_t start = 0, end = 0, usize = 0, csize = 0;
    uint32_t crc = 0;
    std::string compression;
    const uint8_t* records = nullptr;
    if (!c.u64(start) || !c.u64(end) || !c.u64(usize) || !c.u32(crc) || !c.str(compression) ||
        !c.u64(csize) || !c.span(csize, records)) {
      problem(item.offset, "malformed Chunk record, skipped");
      return nullptr;
    }
    if (usize > kMaxChunkUncompressed) {
      problem(item.offset,
              "Chunk claims " + std::to_string(usize) + " uncompressed bytes, skipped");
      return nullptr;
    }
    // Check a large claimed size against the compressed frame's own header before allocating,
    // so a corrupt size field cannot make us commit gigabytes.
    if (usize > kTrustedChunkSize && compression == "zstd") {
      const unsigned long long declared =
          ZSTD_getFrameContentSize(records, static_cast<size_t>(csize));
      if (declared != usize) {
        problem(item.offset, "zstd Chunk frame size disagrees with the record, skipped");
        return nullptr;
      }
    } else if (usize > kTrustedChunkSize && compression == "lz4") {
      if (lz4 == nullptr && LZ4F_isError(LZ4F_createDecompressionContext(&lz4, LZ4F_VERSION))) {
        problem(item.offset, "cannot create lz4 context");
        return nullptr;
      }
      LZ4F_resetDecompressionContext(lz4);
      LZ4F_frameInfo_t info{};
      size_t consumed = static_cast<size_t>(csize);
      if (LZ4F_isError(LZ4F_getFrameInfo(lz4, &info, records, &consumed)) ||
          info.contentSize != usize) {
        problem(item.offset, "lz4 Chunk frame size disagrees with the record, skipped");
        return nullptr;
      }
    }
    const uint8_t* out = nullptr;
    if (compression.empty()) {
      if (csize != usize) {
        problem(item.offset, "uncompressed Chunk size mismatch, skipped");
        return nullptr;
      }
      out = records;
    } else if (compression == "zstd") {
      if (zstd == nullptr) zstd = ZSTD_createDCtx();
      chunk_buf.resize(static_cast<size_t>(usize));
      const size_t r = ZSTD_decompressDCtx(zstd, chunk_buf.data(), chunk_buf.size(), records,
                                           static_cast<size_t>(csize));
      if (ZSTD_isError(r) || r != usize) {
        problem(item.offset, std::string("zstd Chunk does not decompress (") +
                                 (ZSTD_isError(r) ? ZSTD_getErrorName(r) : "size mismatch") +
                                 "), skipped");
        return nullptr;
      }
      out = chunk_buf.data();
    } else if (compression == "lz4") {
      if (lz4 == nullptr && LZ4F_isError(LZ4F_createDecompressionContext(&lz4, LZ4F_VERSION))) {
        problem(item.offset, "cannot create lz4 context");
        return nullptr;
      }
      LZ4F_resetDecompressionContext(lz4);
      chunk_buf.resize(static_cast<size_t>(usize));
      size_t in_pos = 0, out_pos = 0;
      size_t hint = 1;
      while (hint != 0 && in_pos < csize) {
        size_t in_n = static_cast<size_t>(csize) - in_pos;
        size_t out_n = chunk_buf.size() - out_pos;
        hint = LZ4F_decompress(lz4, chunk_buf.data() + out_pos, &out_n, records + in_pos, &in_n,
                               nullptr);
        if (LZ4F_isError(hint)) break;
        in_pos += in_n;
        out_pos += out_n;
        if (in_n == 0 && out_n == 0) break;
      }
      if (LZ4F_isError(hint) || hint != 0 || out_pos != usize) {
        problem(item.offset, "lz4 Chunk does not decompress, skipped");
        return nullptr;
      }
      out = chunk_buf.data();
    } else {
      problem(item.offset, "Chunk compression '" + compression + "' not supported, skipped");
      return nullptr;
    }
    if (crc != 0 && detail::crc32_update(0, out, static_cast<size_t>(usize)) != crc) {
      problem(item.offset, "Chunk CRC mismatch, skipped");
      return nullptr;
    }
    out_size = static_cast<size_t>(usize);
    return out;
  }

  // Returns false when the callback stopped; sets *bad when the message record is malformed.
  bool deliver(const uint8_t* body, uint64_t len, const std::vector<bool>& wanted,
               const MessageCallback& cb, bool& bad) {
    ByteCursor m(body, static_cast<size_t>(len));
    MessageView v;
    uint16_t ch = 0;
    if (!m.u16(ch) || !m.u32(v.sequence) || !m.u64(v.log_time_ns) || !m.u64(v.publish_time_ns)) {
      bad = true;
      return true;
    }
    if (!wanted.empty() && (ch >= wanted.size() || !wanted[ch])) return true;
    if (counting != nullptr) ++(*counting)[ch];
    const auto it = channels.find(ch);
    if (it == channels.end()) return true;  // counted by the caller as unknown
    v.channel = &it->second;
    v.size = m.remaining();
    v.data = body + m.offset();
    return cb(v);
  }
};

Reader::Reader() = default;
Reader::~Reader() = default;

void Reader::open(const std::string& path) {
  auto impl = std::make_unique<Impl>();
  impl->name = path;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    throw std::runtime_error(path + ": cannot stat: " + std::strerror(err));
  }
  impl->size = static_cast<size_t>(st.st_size);
  if (impl->size > 0) {
    impl->mapping = ::mmap(nullptr, impl->size, PROT_READ, MAP_PRIVATE, fd, 0);
    if (impl->mapping == MAP_FAILED) {
      impl->mapping = nullptr;
      const int err = errno;
      ::close(fd);
      throw std::runtime_error(path + ": cannot map: " + std::strerror(err));
    }
    impl->data = static_cast<const uint8_t*>(impl->mapping);
  }
  ::close(fd);
  impl->scan();
  impl_ = std::move(impl);
}

void Reader::open_memory(std::vector<uint8_t> bytes, const std::string& name) {
  auto impl = std::make_unique<Impl>();
  impl->name = name;
  impl->owned = std::move(bytes);
  impl->data = impl->owned.data();
  impl->size = impl->owned.size();
  impl->scan();
  impl_ = std::move(impl);
}

const std::string& Reader::name() const { return impl_->name; }
const std::string& Reader::profile() const { return impl_->profile; }
const std::string& Reader::library() const { return impl_->library; }
const std::map<uint16_t, SchemaInfo>& Reader::schemas() const { return impl_->schemas; }
const std::map<uint16_t, ChannelInfo>& Reader::channels() const { return impl_->channels; }
const std::vector<MetadataInfo>& Reader::metadata() const { return impl_->metadata; }
const std::vector<AttachmentInfo>& Reader::attachments() const { return impl_->attachments; }
const ScanReport& Reader::report() const { return impl_->report; }

const ChannelInfo* Reader::find_channel(const std::string& topic) const {
  for (const auto& [id, ch] : impl_->channels) {
    if (ch.topic == topic) return &ch;
  }
  return nullptr;
}

const SchemaInfo* Reader::schema_of(const ChannelInfo& channel) const {
  const auto it = impl_->schemas.find(channel.schema_id);
  return it == impl_->schemas.end() ? nullptr : &it->second;
}

Statistics Reader::statistics() {
  if (impl_->have_summary_stats) return impl_->summary_stats;
  if (!impl_->have_counted_stats) {
    Statistics st;
    st.message_start_time_ns = UINT64_MAX;
    read_messages([&](const MessageView& m) {
      ++st.message_count;
      ++st.channel_message_counts[m.channel->id];
      st.message_start_time_ns = std::min(st.message_start_time_ns, m.log_time_ns);
      st.message_end_time_ns = std::max(st.message_end_time_ns, m.log_time_ns);
      return true;
    });
    if (st.message_count == 0) st.message_start_time_ns = 0;
    st.schema_count = static_cast<uint16_t>(impl_->schemas.size());
    st.channel_count = static_cast<uint32_t>(impl_->channels.size());
    st.attachment_count = static_cast<uint32_t>(impl_->attachments.size());
    st.metadata_count = static_cast<uint32_t>(impl_->metadata.size());
    st.chunk_count = static_cast<uint32_t>(impl_->report.chunk_count);
    impl_->counted_stats = st;
    impl_->have_counted_stats = true;
  }
  return impl_->counted_stats;
}

bool Reader::check_data_crc(std::string& message) const {
  if (!impl_->report.data_end_found || impl_->data_end_crc == 0) {
    message = "data section CRC not available";
    return true;
  }
  const uint32_t actual =
      detail::crc32_update(0, impl_->data, static_cast<size_t>(impl_->data_end_record_offset));
  if (actual != impl_->data_end_crc) {
    message = "data section CRC mismatch (stored " + std::to_string(impl_->data_end_crc) +
              ", computed " + std::to_string(actual) + ")";
    return false;
  }
  message = "data section CRC ok";
  return true;
}

bool Reader::read_messages(const MessageCallback& callback,
                           const std::vector<uint16_t>& channel_ids,
                           const ProgressCallback& progress) {
  Impl& m = *impl_;
  std::vector<bool> wanted;
  for (uint16_t id : channel_ids) {
    if (wanted.size() <= id) wanted.resize(id + 1u, false);
    wanted[id] = true;
  }
  const uint64_t total = m.report.data_end_offset;
  uint64_t damaged = 0;
  m.report.skipped.clear();
  m.report.skipped_ranges = m.scan_gaps.size();
  m.report.skipped = m.scan_gaps;
  std::map<uint16_t, uint64_t> delivered;  // per wanted channel
  m.counting = &delivered;
  struct Reset {
    Impl& m;
    ~Reset() { m.counting = nullptr; }
  } reset{m};
  // A range whose messages were not delivered; a chunk's header holds its time span.
  const auto skip = [&](const DataItem& item, uint64_t offset, uint64_t length) {
    ++m.report.skipped_ranges;
    if (m.report.skipped.size() >= kMaxProblems) return;
    ScanReport::Skipped s;
    s.offset = offset;
    s.length = length;
    s.reason = m.last_problem;
    if (item.is_chunk) {
      ByteCursor h(m.data + item.offset + detail::kRecordHeaderSize,
                   static_cast<size_t>(item.length - detail::kRecordHeaderSize));
      s.times_known = h.u64(s.start_ns) && h.u64(s.end_ns) && s.start_ns <= s.end_ns;
    }
    m.report.skipped.push_back(std::move(s));
  };
  for (const DataItem& item : m.items) {
    if (progress) progress(item.offset, total);
    const uint8_t* body = m.data + item.offset + detail::kRecordHeaderSize;
    const uint64_t body_len = item.length - detail::kRecordHeaderSize;
    bool bad = false;
    if (!item.is_chunk) {
      if (!m.deliver(body, body_len, wanted, callback, bad)) return false;
      if (bad) {
        m.problem(item.offset, "malformed Message record, skipped");
        skip(item, item.offset, item.length);
      }
      continue;
    }
    size_t n = 0;
    const uint8_t* recs = m.chunk_records(item, n);
    if (recs == nullptr) {
      ++damaged;
      skip(item, item.offset, item.length);
      continue;
    }
    ByteCursor c(recs, n);
    while (c.remaining() > 0) {
      uint8_t op = 0;
      uint64_t len = 0;
      const uint8_t* rb = nullptr;
      if (!c.u8(op) || !c.u64(len) || !c.span(len, rb)) {
        m.problem(item.offset, "malformed record inside Chunk, rest of chunk skipped");
        skip(item, item.offset, item.length);
        break;
      }
      if (op == detail::kOpMessage) {
        if (!m.deliver(rb, len, wanted, callback, bad)) return false;
        if (bad) {
          m.problem(item.offset, "malformed Message inside Chunk, skipped");
          skip(item, item.offset, item.length);
          bad = false;
        }
      } else if (op == detail::kOpSchema || op == detail::kOpChannel) {
        m.parse_definition(op, rb, len, item.offset);
      }
    }
  }
  m.report.damaged_chunks = damaged;
  // The summary's count per channel says whether anything went missing that no range explains.
  if (m.have_summary_stats) {
    for (const auto& [ch, expected] : m.summary_stats.channel_message_counts) {
      if (!wanted.empty() && (ch >= wanted.size() || !wanted[ch])) continue;
      const uint64_t got = delivered.count(ch) != 0 ? delivered.at(ch) : 0;
      if (got >= expected) continue;
      ++m.report.skipped_ranges;
      if (m.report.skipped.size() < kMaxProblems) {
        ScanReport::Skipped s;
        const auto it = m.channels.find(ch);
        s.reason = "the summary counts " + std::to_string(expected) + " messages of " +
                   (it != m.channels.end() ? it->second.topic : "channel " + std::to_string(ch)) +
                   ", " + std::to_string(got) + " were found";
        m.report.skipped.push_back(std::move(s));
      }
    }
  }
  if (progress) progress(total, total);
  return true;
}

}  // namespace rehab::mcap
