#include "rehab/dynamixel/protocol2.hpp"

#include <stdexcept>

namespace rehab::dynamixel {
namespace {

constexpr std::uint8_t kHeader[4] = {0xFF, 0xFF, 0xFD, 0x00};
constexpr std::size_t kMaxLength = 1024;  // LEN of any packet this project sends or reads

// FF FF FD → FF FF FD FD, over INST..params.
std::vector<std::uint8_t> stuff(const std::vector<std::uint8_t>& in) {
  std::vector<std::uint8_t> out;
  out.reserve(in.size() + 4);
  for (std::size_t i = 0; i < in.size(); ++i) {
    out.push_back(in[i]);
    if (i >= 2 && in[i] == 0xFD && in[i - 1] == 0xFF && in[i - 2] == 0xFF) out.push_back(0xFD);
  }
  return out;
}

std::vector<std::uint8_t> unstuff(const std::uint8_t* p, std::size_t n) {
  std::vector<std::uint8_t> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    out.push_back(p[i]);
    if (i >= 3 && p[i] == 0xFD && p[i - 1] == 0xFD && p[i - 2] == 0xFF && p[i - 3] == 0xFF)
      out.pop_back();  // the stuffed FD
  }
  return out;
}

}  // namespace

const char* status_error_name(std::uint8_t e) {
  switch (e & 0x7F) {
    case 0:
      return "none";
    case 1:
      return "result fail";
    case 2:
      return "instruction error";
    case 3:
      return "CRC error";
    case 4:
      return "data range error";
    case 5:
      return "data length error";
    case 6:
      return "data limit error";
    case 7:
      return "access error";
    default:
      return "unknown error";
  }
}

std::string hardware_error_names(std::uint8_t bits) {
  std::string s;
  const auto add = [&](const char* n) { s += (s.empty() ? "" : ", ") + std::string(n); };
  if (bits & 0x01) add("input voltage");
  if (bits & 0x04) add("overheating");
  if (bits & 0x08) add("motor encoder");
  if (bits & 0x10) add("electrical shock");
  if (bits & 0x20) add("overload");
  if (s.empty()) add("unnamed");
  return s;
}

std::uint16_t crc16(const std::uint8_t* bytes, std::size_t n) {
  std::uint16_t crc = 0;
  for (std::size_t i = 0; i < n; ++i) {
    crc = static_cast<std::uint16_t>(crc ^ (bytes[i] << 8));
    for (int b = 0; b < 8; ++b)
      crc = static_cast<std::uint16_t>((crc & 0x8000) ? (crc << 1) ^ 0x8005 : crc << 1);
  }
  return crc;
}

std::vector<std::uint8_t> encode(const Packet& p) {
  std::vector<std::uint8_t> body{p.instruction};
  if (p.instruction == kStatus) body.push_back(p.error);
  body.insert(body.end(), p.params.begin(), p.params.end());
  body = stuff(body);
  const std::size_t len = body.size() + 2;
  if (len > kMaxLength) throw std::invalid_argument("Dynamixel packet longer than 1024 bytes");
  std::vector<std::uint8_t> f(kHeader, kHeader + 4);
  f.push_back(p.id);
  f.push_back(static_cast<std::uint8_t>(len & 0xFF));
  f.push_back(static_cast<std::uint8_t>(len >> 8));
  f.insert(f.end(), body.begin(), body.end());
  const auto crc = crc16(f.data(), f.size());
  f.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  f.push_back(static_cast<std::uint8_t>(crc >> 8));
  return f;
}

std::vector<std::uint8_t> read_params(std::uint16_t address, std::uint16_t length) {
  return {static_cast<std::uint8_t>(address & 0xFF), static_cast<std::uint8_t>(address >> 8),
          static_cast<std::uint8_t>(length & 0xFF), static_cast<std::uint8_t>(length >> 8)};
}

std::vector<std::uint8_t> write_params(std::uint16_t address, std::int64_t value, int bytes) {
  std::vector<std::uint8_t> p{static_cast<std::uint8_t>(address & 0xFF),
                              static_cast<std::uint8_t>(address >> 8)};
  const auto u = static_cast<std::uint64_t>(value);
  for (int i = 0; i < bytes; ++i) p.push_back(static_cast<std::uint8_t>(u >> (8 * i)));
  return p;
}

std::int64_t little_endian(const std::uint8_t* p, int bytes, bool is_signed) {
  std::uint64_t u = 0;
  for (int i = 0; i < bytes; ++i) u |= std::uint64_t{p[i]} << (8 * i);
  if (is_signed && bytes < 8 && (u >> (8 * bytes - 1)) & 1) u |= ~std::uint64_t{0} << (8 * bytes);
  return static_cast<std::int64_t>(u);
}

const char* Decoder::drop_name(Drop d) {
  switch (d) {
    case Drop::kNoise:
      return "bytes before a packet header";
    case Drop::kChecksum:
      return "CRC mismatch";
    case Drop::kLength:
      return "length out of range";
  }
  return "?";
}

void Decoder::feed(const std::uint8_t* bytes, std::size_t n, std::vector<Packet>& out,
                   std::vector<Drop>* dropped) {
  buf_.insert(buf_.end(), bytes, bytes + n);
  const auto drop = [&](Drop d) {
    ++dropped_;
    if (dropped != nullptr) dropped->push_back(d);
  };
  for (;;) {
    // The next header; bytes before it are noise (the last 3 may begin one).
    std::size_t h = 0;
    bool found = false;
    for (; h + 4 <= buf_.size(); ++h) {
      if (buf_[h] == 0xFF && buf_[h + 1] == 0xFF && buf_[h + 2] == 0xFD && buf_[h + 3] == 0x00) {
        found = true;
        break;
      }
    }
    if (!found) {
      if (buf_.size() > 3) {
        drop(Drop::kNoise);
        buf_.erase(buf_.begin(), buf_.end() - 3);
      }
      return;
    }
    if (h > 0) {
      drop(Drop::kNoise);
      buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(h));
    }
    if (buf_.size() < 7) return;
    const std::size_t len = buf_[5] | (buf_[6] << 8);
    if (len < 3 || len > kMaxLength) {
      drop(Drop::kLength);
      buf_.erase(buf_.begin());  // search for the next header from the byte after this one
      continue;
    }
    if (buf_.size() < 7 + len) return;
    const auto crc = static_cast<std::uint16_t>(buf_[5 + len] | (buf_[6 + len] << 8));
    if (crc16(buf_.data(), 5 + len) != crc) {
      drop(Drop::kChecksum);
      buf_.erase(buf_.begin());
      continue;
    }
    const auto body = unstuff(buf_.data() + 7, len - 2);
    Packet p;
    p.id = buf_[4];
    p.instruction = body.empty() ? 0 : body[0];
    std::size_t first = 1;
    if (p.instruction == kStatus && body.size() >= 2) {
      p.error = body[1];
      first = 2;
    }
    if (body.size() > first)
      p.params.assign(body.begin() + static_cast<std::ptrdiff_t>(first), body.end());
    out.push_back(std::move(p));
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(7 + len));
  }
}

}  // namespace rehab::dynamixel
