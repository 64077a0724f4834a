// A device protocol on a serial port, run by one I/O thread: the port opened (and reopened after
// a loss, every reopen_period), the protocol's bytes written and read, its time kept. The
// protocol itself is a pure state machine (LinkProtocol); every call into it is made with the
// owner's mutex held, so the owner may read the protocol's state under the same mutex.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/serial_port.hpp"

namespace rehab::serial {

class LinkProtocol {
 public:
  virtual ~LinkProtocol() = default;
  virtual void on_link_open(double now_s) = 0;
  virtual void on_link_closed(const std::string& why, double now_s) = 0;
  virtual void on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) = 0;
  // The bytes to write now (empty: nothing to send).
  virtual std::vector<std::uint8_t> poll(double now_s) = 0;
  // The link stalled or broke: close the port and open it again.
  virtual bool wants_reconnect() const = 0;
  virtual bool awaiting_answer() const = 0;
  // The last words before the port is closed for good (a stop, torque off), one frame per call
  // until it returns none (at most 16), each written with up to 100 ms for its answer.
  virtual std::vector<std::uint8_t> next_closing_frame(double now_s) = 0;
  virtual std::vector<std::string> take_log() = 0;
};

struct LinkOptions {
  std::string port;
  Settings line;
  std::chrono::milliseconds reopen_period{200};
  std::chrono::milliseconds poll_period{5};     // the longest the thread sleeps between polls
  std::function<void(const std::string&)> log;  // the protocol's log lines; default: nowhere
};

class LinkRunner {
 public:
  // `before_poll` runs (with `mutex` held) before every poll: the owner hands its latest wishes
  // to the protocol there.
  LinkRunner(LinkProtocol& protocol, std::mutex& mutex, LinkOptions options,
             std::function<void()> before_poll = {});
  // Stops the thread; writes the protocol's closing frames first if the port is open.
  ~LinkRunner();
  LinkRunner(const LinkRunner&) = delete;
  LinkRunner& operator=(const LinkRunner&) = delete;
  // Wakes the thread now (new wishes); safe from any thread.
  void wake();
  // The protocol's clock: seconds since the runner started (steady).
  double now_s() const;

 private:
  void run();
  void flush_log();

  LinkProtocol& protocol_;
  std::mutex& mutex_;
  LinkOptions opt_;
  std::function<void()> before_poll_;
  const std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
  std::unique_ptr<Port> port_;  // the thread's alone
  int wake_fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace rehab::serial
