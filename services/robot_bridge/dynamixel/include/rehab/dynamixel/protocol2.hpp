// Dynamixel Protocol 2.0 (ROBOTIS): instruction and status packets, byte stuffing and CRC-16.
// Pure: bytes in, bytes out. As the ROBOTIS e-manual states it (../shared/devices/README.md, B1):
//   packet  FF FF FD 00 · ID · LEN_L LEN_H · INST · params · CRC_L CRC_H, LEN = params + 3
//   status  INST 0x55, then an error byte (bit 7: hardware alert), then params
//   stuffing inside INST..params, FF FF FD becomes FF FF FD FD; LEN and CRC are taken after it
//   CRC-16  polynomial 0x8005, initial 0, not reflected, over everything before the CRC
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace rehab::dynamixel {

constexpr std::uint8_t kBroadcast = 0xFE;
constexpr std::uint8_t kStatus = 0x55;
enum class Instruction : std::uint8_t {
  kPing = 0x01,
  kRead = 0x02,
  kWrite = 0x03,
  kReboot = 0x08,
  kClear = 0x10,
};

// X-series control table (XM430-W350 and kin).
constexpr std::uint16_t kOperatingMode = 11;        // 1 byte: 5 = current-based position
constexpr std::uint16_t kTorqueEnable = 64;         // 1 byte
constexpr std::uint16_t kHardwareErrorStatus = 70;  // 1 byte
constexpr std::uint16_t kBusWatchdog = 98;          // 1 byte, 20 ms units; -1 after it fired
constexpr std::uint16_t kGoalCurrent = 102;         // 2 bytes, ~2.69 mA per unit
constexpr std::uint16_t kProfileVelocity = 112;     // 4 bytes, 0.229 rpm per unit
constexpr std::uint16_t kGoalPosition = 116;        // 4 bytes, 4096 per turn
constexpr std::uint16_t kPresentCurrent = 126;      // 2 bytes
constexpr std::uint16_t kPresentVelocity = 128;     // 4 bytes
constexpr std::uint16_t kPresentPosition = 132;     // 4 bytes
constexpr std::uint8_t kCurrentBasedPosition = 5;

// The status error byte (bits 0-6) and the hardware error status bits.
const char* status_error_name(std::uint8_t error);
std::string hardware_error_names(std::uint8_t bits);

struct Packet {
  std::uint8_t id = 0;
  std::uint8_t instruction = 0;  // kStatus for a status packet
  std::uint8_t error = 0;        // status packets only
  std::vector<std::uint8_t> params;
};

std::uint16_t crc16(const std::uint8_t* bytes, std::size_t n);
std::vector<std::uint8_t> encode(const Packet& p);
// Little-endian parameter helpers.
std::vector<std::uint8_t> read_params(std::uint16_t address, std::uint16_t length);
std::vector<std::uint8_t> write_params(std::uint16_t address, std::int64_t value, int bytes);
std::int64_t little_endian(const std::uint8_t* p, int bytes, bool is_signed);

// The receive side: bytes in any pieces, packets out; a packet whose CRC or length is wrong, or
// bytes before a header, are dropped and counted; it resynchronises on the next FF FF FD 00.
class Decoder {
 public:
  enum class Drop { kNoise, kChecksum, kLength };
  void feed(const std::uint8_t* bytes, std::size_t n, std::vector<Packet>& out,
            std::vector<Drop>* dropped = nullptr);
  std::uint64_t dropped() const { return dropped_; }
  static const char* drop_name(Drop d);

 private:
  std::vector<std::uint8_t> buf_;
  std::uint64_t dropped_ = 0;
};

}  // namespace rehab::dynamixel
