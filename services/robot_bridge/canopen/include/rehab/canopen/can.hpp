// CAN frames and the links that carry them: SocketCAN (a kernel CAN interface) and an in-process
// fake bus for tests. This machine kind has no virtual CAN (`vcan`, AF_CAN): SocketCan then throws
// a CanError saying so, and every other test runs on the FakeBus.
#pragma once

#include <array>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

namespace rehab::canopen {

struct CanFrame {
  std::uint32_t id = 0;  // 11-bit
  std::uint8_t len = 0;  // 0..8
  std::array<std::uint8_t, 8> data{};
};
CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes);
std::string describe(const CanFrame& f);

class CanError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class CanLink {
 public:
  virtual ~CanLink() = default;
  // Throws CanError when the bus is gone.
  virtual void send(const CanFrame& f) = 0;
  // The next frame from the bus, waiting up to `timeout`; false on timeout.
  virtual bool receive(CanFrame& f, std::chrono::milliseconds timeout) = 0;
};

// A raw CAN socket on `interface` (e.g. can0). Throws CanError naming the interface and the
// system's reason (no AF_CAN in this kernel, no such interface).
class SocketCan : public CanLink {
 public:
  explicit SocketCan(const std::string& interface);
  ~SocketCan() override;
  void send(const CanFrame& f) override;
  bool receive(CanFrame& f, std::chrono::milliseconds timeout) override;

 private:
  int fd_ = -1;
  std::string name_;
};

// An in-process bus: every frame one endpoint sends, every other endpoint receives. Thread-safe.
class FakeBus {
 public:
  class Endpoint : public CanLink {
   public:
    void send(const CanFrame& f) override;
    bool receive(CanFrame& f, std::chrono::milliseconds timeout) override;
    // Frames waiting, without blocking (for single-threaded tests).
    bool poll(CanFrame& f);

   private:
    friend class FakeBus;
    FakeBus* bus_ = nullptr;
    std::deque<CanFrame> inbox_;
  };
  std::shared_ptr<Endpoint> connect();
  // An endpoint as a CanLink that a backend owns (the bus keeps only a weak reference).
  static std::unique_ptr<CanLink> own(std::shared_ptr<Endpoint> endpoint);
  // While cut, nothing sent reaches anyone (an unplugged cable).
  void cut(bool on);

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::weak_ptr<Endpoint>> endpoints_;
  bool cut_ = false;
};

}  // namespace rehab::canopen
