#include "rehab/canopen/can.hpp"

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace rehab::canopen {

CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  for (const auto b : bytes) {
    if (f.len < 8) f.data[f.len++] = b;
  }
  return f;
}

std::string describe(const CanFrame& f) {
  char buf[64];
  int n = std::snprintf(buf, sizeof buf, "%03X [%u]", f.id, f.len);
  for (int i = 0; i < f.len && n < 60; ++i)
    n += std::snprintf(buf + n, sizeof buf - n, " %02X", f.data[i]);
  return buf;
}

SocketCan::SocketCan(const std::string& interface) : name_(interface) {
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0)
    throw CanError("SocketCAN: " + std::string(std::strerror(errno)) +
                   " (no AF_CAN in this kernel)");
  ifreq ifr{};
  std::snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", interface.c_str());
  if (::ioctl(fd_, SIOCGIFINDEX, &ifr) != 0) {
    const auto why = std::string(std::strerror(errno));
    ::close(fd_);
    throw CanError("SocketCAN: interface " + interface + ": " + why);
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const auto why = std::string(std::strerror(errno));
    ::close(fd_);
    throw CanError("SocketCAN: bind " + interface + ": " + why);
  }
}

SocketCan::~SocketCan() {
  if (fd_ >= 0) ::close(fd_);
}

void SocketCan::send(const CanFrame& f) {
  can_frame c{};
  c.can_id = f.id;
  c.can_dlc = f.len;
  std::memcpy(c.data, f.data.data(), f.len);
  if (::write(fd_, &c, sizeof c) != static_cast<ssize_t>(sizeof c))
    throw CanError("SocketCAN " + name_ + ": write: " + std::strerror(errno));
}

bool SocketCan::receive(CanFrame& f, std::chrono::milliseconds timeout) {
  pollfd p{fd_, POLLIN, 0};
  if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return false;
  can_frame c{};
  if (::read(fd_, &c, sizeof c) != static_cast<ssize_t>(sizeof c))
    throw CanError("SocketCAN " + name_ + ": read: " + std::strerror(errno));
  f.id = c.can_id & CAN_SFF_MASK;
  f.len = c.can_dlc > 8 ? 8 : c.can_dlc;
  std::memcpy(f.data.data(), c.data, f.len);
  return true;
}

std::shared_ptr<FakeBus::Endpoint> FakeBus::connect() {
  auto e = std::make_shared<Endpoint>();
  e->bus_ = this;
  std::lock_guard<std::mutex> lock(mutex_);
  endpoints_.push_back(e);
  return e;
}

namespace {
class OwnedEndpoint : public CanLink {
 public:
  explicit OwnedEndpoint(std::shared_ptr<FakeBus::Endpoint> e) : e_(std::move(e)) {}
  void send(const CanFrame& f) override { e_->send(f); }
  bool receive(CanFrame& f, std::chrono::milliseconds timeout) override {
    return e_->receive(f, timeout);
  }

 private:
  std::shared_ptr<FakeBus::Endpoint> e_;
};
}  // namespace

std::unique_ptr<CanLink> FakeBus::own(std::shared_ptr<Endpoint> endpoint) {
  return std::make_unique<OwnedEndpoint>(std::move(endpoint));
}

void FakeBus::cut(bool on) {
  std::lock_guard<std::mutex> lock(mutex_);
  cut_ = on;
}

void FakeBus::Endpoint::send(const CanFrame& f) {
  std::lock_guard<std::mutex> lock(bus_->mutex_);
  if (bus_->cut_) return;
  for (auto& w : bus_->endpoints_) {
    auto e = w.lock();
    if (e && e.get() != this) e->inbox_.push_back(f);
  }
  bus_->cv_.notify_all();
}

bool FakeBus::Endpoint::poll(CanFrame& f) {
  std::lock_guard<std::mutex> lock(bus_->mutex_);
  if (inbox_.empty()) return false;
  f = inbox_.front();
  inbox_.pop_front();
  return true;
}

bool FakeBus::Endpoint::receive(CanFrame& f, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(bus_->mutex_);
  if (!bus_->cv_.wait_for(lock, timeout, [&] { return !inbox_.empty(); })) return false;
  f = inbox_.front();
  inbox_.pop_front();
  return true;
}

}  // namespace rehab::canopen
