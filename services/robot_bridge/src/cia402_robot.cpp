#include "rehab/robot/cia402_robot.hpp"

namespace rehab::robot {

Cia402Robot::Cia402Robot(std::unique_ptr<canopen::CanLink> bus,
                         std::vector<canopen::DriveConfig> drives,
                         std::function<void(const std::string&)> log)
    : bus_(std::move(bus)), log_(std::move(log)) {
  if (drives.empty()) throw std::invalid_argument("CiA 402: no drive configured");
  for (const auto& d : drives) masters_.emplace_back(d);
  thread_ = std::thread([this] { run(); });
}

Cia402Robot::~Cia402Robot() {
  stop_ = true;
  thread_.join();
  // The last words: a quick stop for every drive, applied with its SYNC.
  try {
    for (auto& m : masters_) {
      for (const auto& f : m.quick_stop_frames()) bus_->send(f);
    }
  } catch (const canopen::CanError& e) {
    if (log_) log_(std::string("quick stop not sent: ") + e.what());
  }
}

double Cia402Robot::now_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
}

void Cia402Robot::apply(const DriveSetpoint& setpoint) {
  std::lock_guard<std::mutex> lock(mutex_);
  wanted_ = setpoint;
}

bool Cia402Robot::read(DeviceReading& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  out.position.clear();
  out.velocity.clear();
  out.motor_current_a.clear();
  out.fault = false;
  out.fault_reason.clear();
  bool any = false;
  for (const auto& m : masters_) {
    double p = 0, v = 0, c = 0;
    std::string why;
    any = m.reading(now_s(), p, v, c, why) || any;
    out.position.push_back(p);
    out.velocity.push_back(v);
    out.motor_current_a.push_back(c);
    if (!why.empty() && !out.fault) {
      out.fault = true;
      out.fault_reason = why;
    }
  }
  if (!bus_error_.empty()) {
    out.fault = true;
    out.fault_reason = bus_error_;
    any = true;
  }
  return any;
}

void Cia402Robot::run() {
  while (!stop_) {
    try {
      canopen::CanFrame f;
      // At most 1 ms asleep: the cycle is 10 ms and SYNC must not wander.
      while (bus_->receive(f, std::chrono::milliseconds(1))) {
        std::lock_guard<std::mutex> lock(mutex_);
        for (auto& m : masters_) m.on_frame(f, now_s());
      }
      std::vector<canopen::CanFrame> out;
      std::vector<std::string> lines;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        for (std::size_t j = 0; j < masters_.size(); ++j) {
          masters_[j].set_setpoint(wanted_, j);
          for (auto& fr : masters_[j].poll(now_s())) out.push_back(fr);
          for (auto& l : masters_[j].take_log()) lines.push_back(std::move(l));
        }
        bus_error_.clear();
      }
      for (const auto& fr : out) bus_->send(fr);
      if (log_) {
        for (const auto& l : lines) log_(l);
      }
    } catch (const canopen::CanError& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (bus_error_ != e.what() && log_) log_(std::string("link lost: ") + e.what());
      bus_error_ = e.what();
    }
  }
}

}  // namespace rehab::robot
