#include "rehab/stim/serial_stimulator.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace rehab::stim {

SerialStimulator::SerialStimulator(std::unique_ptr<sciencemode::StimProtocol> protocol,
                                   SerialStimulatorOptions options)
    : opt_(std::move(options)), protocol_(std::move(protocol)) {
  if (opt_.port.empty())
    throw std::invalid_argument(std::string(protocol_->name()) + ": no serial port configured");
  wanted_.resize(protocol_->applied().size());
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
  thread_ = std::thread([this] { run(); });
}

SerialStimulator::~SerialStimulator() {
  stop_ = true;
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
  thread_.join();
  ::close(wake_fd_);
}

double SerialStimulator::now_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
}

void SerialStimulator::apply(const std::vector<ChannelOutput>& outputs) {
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

bool SerialStimulator::fault(std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  return protocol_->fault(now_s(), reason);
}

std::vector<sciencemode::StimOutput> SerialStimulator::applied() {
  std::lock_guard<std::mutex> lock(mutex_);
  return protocol_->applied();
}

// With the mutex held.
void SerialStimulator::close_port(const std::string& why) {
  port_.reset();
  protocol_->on_link_closed(why, now_s());
}

void SerialStimulator::flush_log() {
  std::vector<std::string> lines;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    lines = protocol_->take_log();
  }
  if (opt_.log) {
    for (const auto& line : lines) opt_.log(line);
  }
}

void SerialStimulator::run() {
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
        auto port = std::make_unique<serial::Port>(opt_.port, opt_.line);
        std::lock_guard<std::mutex> lock(mutex_);
        port_ = std::move(port);
        protocol_->on_link_open(now_s());
        log("opened " + opt_.port + " (" + serial::describe(opt_.line) + ")");
        last_open_error.clear();
      } catch (const serial::LinkError& e) {
        std::lock_guard<std::mutex> lock(mutex_);
        protocol_->on_link_closed(e.what(), now_s());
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
      // At most 5 ms asleep: answer timeouts and keep-alives are judged on this loop.
      if (port_->wait_readable(std::chrono::milliseconds(5), wake_fd_)) {
        const auto n = port_->read_some(buffer, sizeof buffer);
        std::lock_guard<std::mutex> lock(mutex_);
        protocol_->on_bytes(buffer, n, now_s());
      }
      (void)!::read(wake_fd_, &wakes, sizeof wakes);
      std::vector<std::uint8_t> out;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (wanted_changed_) {
          protocol_->set_outputs(wanted_);
          wanted_changed_ = false;
        }
        out = protocol_->poll(now_s());
      }
      if (!out.empty()) port_->write_all(out.data(), out.size(), std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> lock(mutex_);
      if (protocol_->wants_reconnect()) close_port("closed to recover the link (see the fault)");
    } catch (const serial::LinkError& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      close_port(e.what());
    }
    flush_log();
  }
  // Shutdown: an explicit stop, and up to 100 ms for the device to confirm it.
  if (!port_) return;
  try {
    std::vector<std::uint8_t> stop;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop = protocol_->stop_frame(now_s());
    }
    port_->write_all(stop.data(), stop.size(), std::chrono::milliseconds(20));
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
    bool confirmed = false;
    while (!confirmed && std::chrono::steady_clock::now() < until) {
      if (!port_->wait_readable(std::chrono::milliseconds(5))) continue;
      const auto n = port_->read_some(buffer, sizeof buffer);
      std::lock_guard<std::mutex> lock(mutex_);
      protocol_->on_bytes(buffer, n, now_s());
      confirmed = !protocol_->awaiting_answer();
    }
    flush_log();
    log(confirmed ? "stopped: the device confirmed the stop"
                  : "stop sent; no confirmation within 100 ms (the device's watchdog stops it)");
  } catch (const serial::LinkError& e) {
    log(std::string("stop not sent: ") + e.what());
  }
  port_.reset();
}

}  // namespace rehab::stim
