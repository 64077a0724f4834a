#include "rehab/stim/rehastim2_stimulator.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace rehab::stim {

Rehastim2Stimulator::Rehastim2Stimulator(Rehastim2Options options)
    : opt_(std::move(options)), master_(opt_.protocol) {
  if (opt_.port.empty()) throw std::invalid_argument("RehaStim 2: no serial port configured");
  wanted_.resize(static_cast<std::size_t>(opt_.protocol.channels));
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
  thread_ = std::thread([this] { run(); });
}

Rehastim2Stimulator::~Rehastim2Stimulator() {
  stop_ = true;
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
  thread_.join();
  ::close(wake_fd_);
}

double Rehastim2Stimulator::now_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
}

void Rehastim2Stimulator::apply(const std::vector<ChannelOutput>& outputs) {
  bool changed = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (std::size_t i = 0; i < wanted_.size(); ++i) {
      sciencemode::StimOutput o;
      if (i < outputs.size())
        o = {outputs[i].amplitude, outputs[i].frequency_hz, outputs[i].pulse_width_us};
      if (o.amplitude_ma != wanted_[i].amplitude_ma || o.frequency_hz != wanted_[i].frequency_hz ||
          o.pulse_width_us != wanted_[i].pulse_width_us) {
        wanted_[i] = o;
        changed = true;
      }
    }
    wanted_changed_ = wanted_changed_ || changed;
  }
  if (changed) {
    const std::uint64_t one = 1;
    (void)!::write(wake_fd_, &one, sizeof one);
  }
}

bool Rehastim2Stimulator::fault(std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  return master_.fault(now_s(), reason);
}

std::vector<sciencemode::StimOutput> Rehastim2Stimulator::applied() {
  std::lock_guard<std::mutex> lock(mutex_);
  return master_.applied();
}

sciencemode::Rehastim2Master::State Rehastim2Stimulator::state() {
  std::lock_guard<std::mutex> lock(mutex_);
  return master_.state();
}

sciencemode::Rehastim2Master::Counters Rehastim2Stimulator::counters() {
  std::lock_guard<std::mutex> lock(mutex_);
  return master_.counters();
}

// With the mutex held.
void Rehastim2Stimulator::close_port(const std::string& why) {
  port_.reset();
  master_.on_link_closed(why, now_s());
}

void Rehastim2Stimulator::run() {
  const auto log = [&](const std::string& line) {
    if (opt_.log) opt_.log(line);
  };
  auto next_open = std::chrono::steady_clock::now();
  std::string last_open_error;
  std::uint8_t buffer[512];
  while (!stop_) {
    if (!port_) {
      if (std::chrono::steady_clock::now() >= next_open) {
        next_open = std::chrono::steady_clock::now() + opt_.reopen_period;
        try {
          auto port = std::make_unique<serial::Port>(opt_.port, kLine);
          std::lock_guard<std::mutex> lock(mutex_);
          port_ = std::move(port);
          master_.on_link_open(now_s());
          log("opened " + opt_.port + " (" + serial::describe(kLine) + ")");
          last_open_error.clear();
        } catch (const serial::LinkError& e) {
          std::lock_guard<std::mutex> lock(mutex_);
          master_.on_link_closed(e.what(), now_s());
          if (e.what() != last_open_error) log(e.what());
          last_open_error = e.what();
        }
      }
      if (!port_) {
        std::uint64_t v;
        ::usleep(5000);
        (void)!::read(wake_fd_, &v, sizeof v);
        for (const auto& line : [&] {
               std::lock_guard<std::mutex> lock(mutex_);
               return master_.take_log();
             }())
          log(line);
        continue;
      }
    }
    try {
      // At most 5 ms asleep: the ack timeout and the keep-alive are judged on this loop.
      if (port_->wait_readable(std::chrono::milliseconds(5), wake_fd_)) {
        const auto n = port_->read_some(buffer, sizeof buffer);
        std::lock_guard<std::mutex> lock(mutex_);
        master_.on_bytes(buffer, n, now_s());
      }
      std::uint64_t v;
      (void)!::read(wake_fd_, &v, sizeof v);
      std::vector<std::uint8_t> out;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (wanted_changed_) {
          master_.set_outputs(wanted_);
          wanted_changed_ = false;
        }
        out = master_.poll(now_s());
      }
      if (!out.empty()) port_->write_all(out.data(), out.size(), std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> lock(mutex_);
      if (master_.wants_reconnect()) close_port("closed to recover the link (see the fault)");
    } catch (const serial::LinkError& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      close_port(e.what());
    }
    std::vector<std::string> lines;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      lines = master_.take_log();
    }
    for (const auto& line : lines) log(line);
  }
  // Shutdown: an explicit stop, and up to 100 ms for the device to confirm it.
  if (port_) {
    try {
      std::vector<std::uint8_t> stop;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        stop = master_.stop_frame(now_s());
      }
      port_->write_all(stop.data(), stop.size(), std::chrono::milliseconds(20));
      const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
      while (std::chrono::steady_clock::now() < until) {
        if (!port_->wait_readable(std::chrono::milliseconds(5))) continue;
        const auto n = port_->read_some(buffer, sizeof buffer);
        std::lock_guard<std::mutex> lock(mutex_);
        master_.on_bytes(buffer, n, now_s());
        if (!master_.awaiting_answer()) break;
      }
      std::lock_guard<std::mutex> lock(mutex_);
      log(!master_.awaiting_answer()
              ? "stopped: the device confirmed StopChannelListMode"
              : "stop sent; no confirmation within 100 ms (the device's watchdog stops it)");
    } catch (const serial::LinkError& e) {
      log(std::string("stop not sent: ") + e.what());
    }
    port_.reset();
  }
}

}  // namespace rehab::stim
