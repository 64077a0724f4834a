// A fake device on the master end of a pseudo-terminal, run by a thread of the test: every
// millisecond (or when bytes arrive) `step(now_s, bytes)` gets what the backend wrote and returns
// the device's answer. The test reads the device's state under `mutex`; unplug() closes the pty.
#pragma once

#include <poll.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "rehab/common/serial_port.hpp"

namespace rehab::testing {

class PtyDevice {
 public:
  using Step = std::function<std::vector<std::uint8_t>(double, const std::vector<std::uint8_t>&)>;
  explicit PtyDevice(Step step) : step_(std::move(step)) {
    thread_ = std::thread([this] {
      const auto t0 = std::chrono::steady_clock::now();
      std::uint8_t buf[512];
      while (!stop_) {
        pollfd p{pty.fd(), POLLIN, 0};
        ::poll(&p, 1, 1);
        std::lock_guard<std::mutex> lock(mutex);
        if (unplugged_) continue;
        const double now =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::vector<std::uint8_t> in;
        for (std::size_t n; (n = pty.read_some(buf, sizeof buf)) > 0;)
          in.insert(in.end(), buf, buf + n);
        const auto out = step_(now, in);
        pty.write_all(out.data(), out.size());
      }
    });
  }
  ~PtyDevice() {
    stop_ = true;
    thread_.join();
  }
  // The cable pulled: the backend's end sees the line go.
  void unplug() {
    std::lock_guard<std::mutex> lock(mutex);
    unplugged_ = true;
    pty.close();
  }

  serial::Pty pty;
  std::mutex mutex;  // held around every step

 private:
  Step step_;
  std::atomic<bool> stop_{false};
  bool unplugged_ = false;
  std::thread thread_;
};

template <typename F>
bool wait_for(F f, std::chrono::milliseconds limit) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (!f()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

}  // namespace rehab::testing
