#include "records.hpp"

#include <zlib.h>

#include <limits>

namespace rehab::mcap::detail {

const char* opcode_name(uint8_t op) {
  switch (op) {
    case kOpHeader:
      return "Header";
    case kOpFooter:
      return "Footer";
    case kOpSchema:
      return "Schema";
    case kOpChannel:
      return "Channel";
    case kOpMessage:
      return "Message";
    case kOpChunk:
      return "Chunk";
    case kOpMessageIndex:
      return "MessageIndex";
    case kOpChunkIndex:
      return "ChunkIndex";
    case kOpAttachment:
      return "Attachment";
    case kOpAttachmentIndex:
      return "AttachmentIndex";
    case kOpStatistics:
      return "Statistics";
    case kOpMetadata:
      return "Metadata";
    case kOpMetadataIndex:
      return "MetadataIndex";
    case kOpSummaryOffset:
      return "SummaryOffset";
    case kOpDataEnd:
      return "DataEnd";
    default:
      return "unknown";
  }
}

void ByteBuilder::string_map(const std::map<std::string, std::string>& m) {
  const size_t at = out_.size();
  u32(0);
  for (const auto& [k, v] : m) {
    str(k);
    str(v);
  }
  const auto len = static_cast<uint32_t>(out_.size() - at - 4);
  std::memcpy(out_.data() + at, &len, 4);
}

bool ByteCursor::str(std::string& s) {
  uint32_t n = 0;
  const uint8_t* p = nullptr;
  if (!u32(n) || !span(n, p)) return false;
  s.assign(reinterpret_cast<const char*>(p), n);
  return true;
}

bool ByteCursor::string_map(std::map<std::string, std::string>& m) {
  uint32_t n = 0;
  const uint8_t* p = nullptr;
  if (!u32(n) || !span(n, p)) return false;
  ByteCursor inner(p, n);
  m.clear();
  while (inner.remaining() > 0) {
    std::string k, v;
    if (!inner.str(k) || !inner.str(v)) return ok_ = false;
    m.emplace(std::move(k), std::move(v));
  }
  return true;
}

uint32_t crc32_update(uint32_t crc, const uint8_t* data, size_t size) {
  // zlib's crc32 takes uInt lengths; feed large buffers in pieces.
  while (size > 0) {
    const auto n = static_cast<uInt>(std::min<size_t>(size, std::numeric_limits<uInt>::max()));
    crc = static_cast<uint32_t>(::crc32(crc, data, n));
    data += n;
    size -= n;
  }
  return crc;
}

}  // namespace rehab::mcap::detail
