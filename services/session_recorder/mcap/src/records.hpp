// Byte-level MCAP building blocks shared by the writer, the reader and recovery.
// All integers in MCAP are little-endian; lengths are bounded against the bytes actually present
// so that a truncated or corrupt file can never make a parse read past its buffer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <vector>

namespace rehab::mcap::detail {

constexpr uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
constexpr size_t kMagicSize = sizeof(kMagic);
constexpr size_t kRecordHeaderSize = 1 + 8;  // opcode + content length

enum Opcode : uint8_t {
  kOpHeader = 0x01,
  kOpFooter = 0x02,
  kOpSchema = 0x03,
  kOpChannel = 0x04,
  kOpMessage = 0x05,
  kOpChunk = 0x06,
  kOpMessageIndex = 0x07,
  kOpChunkIndex = 0x08,
  kOpAttachment = 0x09,
  kOpAttachmentIndex = 0x0a,
  kOpStatistics = 0x0b,
  kOpMetadata = 0x0c,
  kOpMetadataIndex = 0x0d,
  kOpSummaryOffset = 0x0e,
  kOpDataEnd = 0x0f,
};

const char* opcode_name(uint8_t op);

// Appends little-endian fields to a byte vector. Records are built in place: begin_record()
// reserves the length field and end_record() patches it, so no temporary copies are made.
class ByteBuilder {
 public:
  explicit ByteBuilder(std::vector<uint8_t>& out) : out_(out) {}
  void u8(uint8_t v) { out_.push_back(v); }
  void u16(uint16_t v) { put(&v, 2); }
  void u32(uint32_t v) { put(&v, 4); }
  void u64(uint64_t v) { put(&v, 8); }
  void bytes(const void* data, size_t size) {
    const auto* p = static_cast<const uint8_t*>(data);
    out_.insert(out_.end(), p, p + size);
  }
  void str(const std::string& s) {
    u32(static_cast<uint32_t>(s.size()));
    bytes(s.data(), s.size());
  }
  void string_map(const std::map<std::string, std::string>& m);
  size_t begin_record(uint8_t opcode) {
    u8(opcode);
    const size_t at = out_.size();
    u64(0);
    return at;
  }
  void end_record(size_t length_at) {
    const uint64_t len = out_.size() - length_at - 8;
    std::memcpy(out_.data() + length_at, &len, 8);
  }

 private:
  void put(const void* v, size_t n) {
    // MCAP is little-endian; so is every target this project builds for (x86-64, aarch64).
    const auto* p = static_cast<const uint8_t*>(v);
    out_.insert(out_.end(), p, p + n);
  }
  std::vector<uint8_t>& out_;
};

// Bounds-checked little-endian reader over a byte range. Every accessor returns false instead of
// reading past the end; once a read fails the cursor stays failed.
class ByteCursor {
 public:
  ByteCursor(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  bool ok() const { return ok_; }
  size_t offset() const { return pos_; }
  size_t remaining() const { return ok_ ? size_ - pos_ : 0; }
  bool u8(uint8_t& v) { return get(&v, 1); }
  bool u16(uint16_t& v) { return get(&v, 2); }
  bool u32(uint32_t& v) { return get(&v, 4); }
  bool u64(uint64_t& v) { return get(&v, 8); }
  bool str(std::string& s);
  bool string_map(std::map<std::string, std::string>& m);
  bool span(uint64_t n, const uint8_t*& p) {
    if (!ok_ || n > size_ - pos_) return ok_ = false;
    p = data_ + pos_;
    pos_ += static_cast<size_t>(n);
    return true;
  }

 private:
  bool get(void* v, size_t n) {
    if (!ok_ || n > size_ - pos_) return ok_ = false;
    std::memcpy(v, data_ + pos_, n);
    pos_ += n;
    return true;
  }
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  bool ok_ = true;
};

uint32_t crc32_update(uint32_t crc, const uint8_t* data, size_t size);

}  // namespace rehab::mcap::detail
