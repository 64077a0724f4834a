// What ScienceMode 2 and 4 share on the line: frames between a start byte F0 and a
// stop byte 0F, a header read by position (its bytes are always stuffed, so they may be any
// value), and byte stuffing of F0, 0F and 81 as 81 followed by the byte XOR 55.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace rehab::sciencemode::framing {

constexpr std::uint8_t kStart = 0xF0;
constexpr std::uint8_t kStop = 0x0F;
constexpr std::uint8_t kStuff = 0x81;
constexpr std::uint8_t kStuffKey = 0x55;

inline bool special(std::uint8_t b) { return b == kStart || b == kStop || b == kStuff; }

inline void put_stuffed(std::vector<std::uint8_t>& out, std::uint8_t b) {
  if (special(b)) {
    out.push_back(kStuff);
    out.push_back(static_cast<std::uint8_t>(b ^ kStuffKey));
  } else {
    out.push_back(b);
  }
}

// The header's value: 81 then the byte XOR 55, always.
inline void put_always_stuffed(std::vector<std::uint8_t>& out, std::uint8_t b) {
  out.push_back(kStuff);
  out.push_back(static_cast<std::uint8_t>(b ^ kStuffKey));
}

// False when the bytes are not a valid stuffing (81 at the end, or 81 escaping a plain byte).
inline bool unstuff(const std::uint8_t* p, std::size_t n, std::vector<std::uint8_t>& out) {
  out.clear();
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (p[i] != kStuff) {
      out.push_back(p[i]);
      continue;
    }
    if (i + 1 == n) return false;
    const auto v = static_cast<std::uint8_t>(p[++i] ^ kStuffKey);
    if (!special(v)) return false;
    out.push_back(v);
  }
  return true;
}

// Collects frame bodies (the bytes between start and stop) from bytes in any pieces.
class Collector {
 public:
  enum class Event { kNone, kBody, kNoise, kTruncated, kTooLong };
  Collector(std::size_t header, std::size_t max_body) : header_(header), max_body_(max_body) {}
  // One byte; kBody when it completed a body (then body() holds it).
  Event push(std::uint8_t b) {
    if (in_frame_ && body_.size() < header_) {
      // By position: the header is pairs of 81 and a value XOR 55 (which may be F0 or 0F). A
      // start byte where an 81 belongs begins a new frame; any other byte there is noise.
      if (body_.size() % 2 == 0 && b != kStuff) {
        in_frame_ = b == kStart;
        noise_ = !in_frame_;
        body_.clear();
        return in_frame_ ? Event::kTruncated : Event::kNoise;
      }
      body_.push_back(b);
      return Event::kNone;
    }
    if (b == kStart) {
      const bool cut = in_frame_;
      in_frame_ = true;
      noise_ = false;
      body_.clear();
      return cut ? Event::kTruncated : Event::kNone;
    }
    if (!in_frame_) {
      if (noise_) return Event::kNone;
      noise_ = true;
      return Event::kNoise;
    }
    if (b == kStop) {
      in_frame_ = false;
      return Event::kBody;
    }
    if (body_.size() >= max_body_) {
      in_frame_ = false;
      noise_ = true;  // the rest of it is noise until the next start byte
      return Event::kTooLong;
    }
    body_.push_back(b);
    return Event::kNone;
  }
  const std::vector<std::uint8_t>& body() const { return body_; }

 private:
  std::size_t header_, max_body_;
  bool in_frame_ = false, noise_ = false;
  std::vector<std::uint8_t> body_;
};

// Why a decoder dropped a frame.
enum class Drop { kNoise, kTruncated, kTooLong, kChecksum, kLength, kStuffing, kShort };
inline const char* drop_name(Drop d) {
  switch (d) {
    case Drop::kNoise:
      return "bytes outside a frame";
    case Drop::kTruncated:
      return "frame cut off by a new start byte";
    case Drop::kTooLong:
      return "frame longer than any packet";
    case Drop::kChecksum:
      return "checksum mismatch";
    case Drop::kLength:
      return "length mismatch";
    case Drop::kStuffing:
      return "broken byte stuffing";
    case Drop::kShort:
      return "frame too short for a packet";
  }
  return "?";
}

template <class Packet>
struct Rejected {
  Drop why;
  // The packet number and command as received (unverified), when the frame had them: a device
  // answers a transfer error with that command's acknowledgement.
  std::optional<Packet> unverified;
};

// What a protocol makes of one frame body: a packet, or why not (with the packet as received,
// unverified, when it could be read).
template <class Packet>
struct Parsed {
  std::optional<Packet> packet;
  Drop why = Drop::kShort;
  std::optional<Packet> unverified;
};

// The receive side of a protocol: bytes in any pieces, complete packets out. A frame that `Parse`
// refuses (bad checksum, wrong length, broken stuffing), bytes outside a frame and a frame cut off
// by a new start byte are dropped and counted; it is in sync again at the next start byte.
template <class Packet, Parsed<Packet> (*Parse)(const std::vector<std::uint8_t>& body),
          std::size_t Header, std::size_t MaxBody>
class Decoder {
 public:
  using Drop = framing::Drop;
  using Rejected = framing::Rejected<Packet>;
  // Appends every packet completed by these bytes to `out` and every frame dropped to `rejected`.
  void feed(const std::uint8_t* bytes, std::size_t n, std::vector<Packet>& out,
            std::vector<Rejected>* rejected = nullptr) {
    const auto drop = [&](Drop why, std::optional<Packet> p) {
      ++dropped_;
      if (rejected != nullptr) rejected->push_back({why, std::move(p)});
    };
    for (std::size_t i = 0; i < n; ++i) {
      switch (collector_.push(bytes[i])) {
        case Collector::Event::kNone:
          break;
        case Collector::Event::kBody: {
          auto r = Parse(collector_.body());
          if (r.packet) {
            out.push_back(std::move(*r.packet));
          } else {
            drop(r.why, std::move(r.unverified));
          }
          break;
        }
        case Collector::Event::kNoise:
          drop(Drop::kNoise, std::nullopt);
          break;
        case Collector::Event::kTruncated:
          drop(Drop::kTruncated, std::nullopt);
          break;
        case Collector::Event::kTooLong:
          drop(Drop::kTooLong, std::nullopt);
          break;
      }
    }
  }
  std::uint64_t dropped() const { return dropped_; }
  static const char* drop_name(Drop d) { return framing::drop_name(d); }

 private:
  Collector collector_{Header, MaxBody};
  std::uint64_t dropped_ = 0;
};

}  // namespace rehab::sciencemode::framing
