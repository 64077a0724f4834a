#include "rehab/common/serial_link.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace rehab::serial {

LinkRunner::LinkRunner(LinkProtocol& protocol, std::mutex& mutex, LinkOptions options,
                       std::function<void()> before_poll)
    : protocol_(protocol),
      mutex_(mutex),
      opt_(std::move(options)),
      before_poll_(std::move(before_poll)) {
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
  thread_ = std::thread([this] { run(); });
}

LinkRunner::~LinkRunner() {
  stop_ = true;
  wake();
  thread_.join();
  ::close(wake_fd_);
}

void LinkRunner::wake() {
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
}

double LinkRunner::now_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
}

void LinkRunner::flush_log() {
  std::vector<std::string> lines;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    lines = protocol_.take_log();
  }
  if (opt_.log) {
    for (const auto& line : lines) opt_.log(line);
  }
}

void LinkRunner::run() {
  const auto log = [&](const std::string& line) {
    if (opt_.log) opt_.log(line);
  };
  auto next_open = std::chrono::steady_clock::now();
  std::string last_open_error;
  std::uint8_t buffer[512];
  std::uint64_t wakes = 0;
  while (!stop_) {
    if (!port_ && std::chrono::steady_clock::now() >= next_open) {
      next_open = std::chrono::steady_clock::now() + opt_.reopen_period;
      try {
        auto port = std::make_unique<Port>(opt_.port, opt_.line);
        std::lock_guard<std::mutex> lock(mutex_);
        port_ = std::move(port);
        protocol_.on_link_open(now_s());
        log("opened " + opt_.port + " (" + describe(opt_.line) + ")");
        last_open_error.clear();
      } catch (const LinkError& e) {
        std::lock_guard<std::mutex> lock(mutex_);
        protocol_.on_link_closed(e.what(), now_s());
        if (e.what() != last_open_error) log(e.what());
        last_open_error = e.what();
      }
    }
    if (!port_) {
      ::usleep(5000);
      (void)!::read(wake_fd_, &wakes, sizeof wakes);
      flush_log();
      continue;
    }
    try {
      if (port_->wait_readable(opt_.poll_period, wake_fd_)) {
        const auto n = port_->read_some(buffer, sizeof buffer);
        std::lock_guard<std::mutex> lock(mutex_);
        protocol_.on_bytes(buffer, n, now_s());
      }
      (void)!::read(wake_fd_, &wakes, sizeof wakes);
      std::vector<std::uint8_t> out;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (before_poll_) before_poll_();
        out = protocol_.poll(now_s());
      }
      if (!out.empty()) port_->write_all(out.data(), out.size(), std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> lock(mutex_);
      if (protocol_.wants_reconnect()) {
        port_.reset();
        protocol_.on_link_closed("closed to recover the link (see the fault)", now_s());
      }
    } catch (const LinkError& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      port_.reset();
      protocol_.on_link_closed(e.what(), now_s());
    }
    flush_log();
  }
  if (!port_) return;
  // The last words, each with up to 100 ms for the device to confirm it.
  try {
    bool confirmed = true;
    for (int k = 0; k < 16; ++k) {
      std::vector<std::uint8_t> f;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        f = protocol_.next_closing_frame(now_s());
      }
      if (f.empty()) break;
      port_->write_all(f.data(), f.size(), std::chrono::milliseconds(20));
      const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
      bool answered = false;
      while (!answered && std::chrono::steady_clock::now() < until) {
        if (!port_->wait_readable(std::chrono::milliseconds(5))) continue;
        const auto n = port_->read_some(buffer, sizeof buffer);
        std::lock_guard<std::mutex> lock(mutex_);
        protocol_.on_bytes(buffer, n, now_s());
        answered = !protocol_.awaiting_answer();
      }
      confirmed = confirmed && answered;
    }
    flush_log();
    log(confirmed ? "stopped: the device confirmed the stop"
                  : "stop sent; no confirmation within 100 ms (the device's watchdog stops it)");
  } catch (const LinkError& e) {
    log(std::string("stop not sent: ") + e.what());
  }
  port_.reset();
}

}  // namespace rehab::serial
