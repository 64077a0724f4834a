#include "rehab/dynamixel/servo_master.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rehab::dynamixel {

ServoMaster::ServoMaster(ServoConfig config) : cfg_(std::move(config)) {
  if (cfg_.ids.empty()) throw std::invalid_argument("Dynamixel: no servo ids configured");
  for (const auto id : cfg_.ids) {
    if (id > 252) throw std::invalid_argument("Dynamixel: id " + std::to_string(id) + " (0-252)");
  }
  if (cfg_.bus_watchdog_ms < 20 || cfg_.bus_watchdog_ms > 2540)
    throw std::invalid_argument("Dynamixel: bus watchdog " + std::to_string(cfg_.bus_watchdog_ms) +
                                " ms (20-2540, in 20 ms units)");
  const auto n = cfg_.ids.size();
  position_.assign(n, 0);
  velocity_.assign(n, 0);
  current_a_.assign(n, 0);
  hold_ticks_.assign(n, 0);
  profile_units_.assign(n, -1);
  current_units_.assign(n, -1);
  holding_.assign(n, false);
  torque_on_.assign(n, false);
}

std::int64_t ServoMaster::ticks(double rad) const {
  return cfg_.zero_ticks + static_cast<std::int64_t>(std::lround(rad / cfg_.radians_per_tick));
}

std::size_t ServoMaster::index_of(std::uint8_t id) const {
  return static_cast<std::size_t>(std::find(cfg_.ids.begin(), cfg_.ids.end(), id) -
                                  cfg_.ids.begin());
}

void ServoMaster::raise(const std::string& why, double now_s) {
  if (why != fault_ || now_s >= fault_until_s_) log_.push_back("device fault: " + why);
  fault_ = why;
  fault_until_s_ = now_s + cfg_.fault_hold_s;
  // Start over: every servo initialised again (torque off first) once the bus answers.
  if (phase_ == Phase::kCycling) {
    phase_ = Phase::kStarting;
    plan_start();
  }
}

std::vector<std::string> ServoMaster::take_log() {
  std::vector<std::string> out;
  out.swap(log_);
  return out;
}

void ServoMaster::on_link_open(double) {
  phase_ = Phase::kStarting;
  decoder_ = Decoder();
  waiting_.reset();
  reconnect_ = false;
  link_down_ = true;
  link_why_ = "link open, initialising the servos";
  plan_start();
}

void ServoMaster::on_link_closed(const std::string& why, double) {
  if (phase_ != Phase::kDisconnected) log_.push_back("link lost: " + why);
  phase_ = Phase::kDisconnected;
  waiting_.reset();
  link_down_ = true;
  link_why_ = why;
}

void ServoMaster::plan_start() {
  plan_.clear();
  next_ = 0;
  const auto current =
      static_cast<std::int64_t>(std::lround(cfg_.current_limit_ma / cfg_.ma_per_current_unit));
  for (std::size_t i = 0; i < cfg_.ids.size(); ++i) {
    const auto id = cfg_.ids[i];
    torque_on_[i] = false;
    holding_[i] = false;
    profile_units_[i] = current_units_[i] = -1;
    plan_.push_back({id, Instruction::kPing, {}, "ping"});
    plan_.push_back({id, Instruction::kWrite, write_params(kTorqueEnable, 0, 1), "torque off"});
    plan_.push_back(
        {id, Instruction::kWrite, write_params(kBusWatchdog, 0, 1), "bus watchdog clear"});
    plan_.push_back({id, Instruction::kWrite,
                     write_params(kOperatingMode, kCurrentBasedPosition, 1), "operating mode"});
    plan_.push_back(
        {id, Instruction::kWrite, write_params(kGoalCurrent, current, 2), "goal current"});
    plan_.push_back({id, Instruction::kRead, read_params(kPresentPosition, 4), "start position"});
    plan_.push_back({id, Instruction::kWrite, write_params(kTorqueEnable, 1, 1), "torque on"});
    plan_.push_back({id, Instruction::kWrite,
                     write_params(kBusWatchdog, cfg_.bus_watchdog_ms / 20, 1), "bus watchdog"});
  }
}

void ServoMaster::plan_cycle() {
  plan_.clear();
  next_ = 0;
  const auto& sp = setpoint_;
  for (std::size_t i = 0; i < cfg_.ids.size(); ++i) {
    const auto id = cfg_.ids[i];
    if (sp.mode == msg::ROBOT_SAFE) {
      holding_[i] = false;
      if (torque_on_[i])
        plan_.push_back({id, Instruction::kWrite, write_params(kTorqueEnable, 0, 1), "torque off"});
    } else if (!torque_on_[i]) {
      hold_ticks_[i] = ticks(position_[i]);
      holding_[i] = true;
      plan_.push_back({id, Instruction::kWrite, write_params(kGoalPosition, hold_ticks_[i], 4),
                       "goal position"});
      plan_.push_back({id, Instruction::kWrite, write_params(kTorqueEnable, 1, 1), "torque on"});
    } else {
      std::int64_t goal = ticks(position_[i]);
      double current_ma = cfg_.current_limit_ma;
      if (sp.mode == msg::ROBOT_HOLD) {
        if (!holding_[i]) hold_ticks_[i] = ticks(position_[i]);
        holding_[i] = true;
        goal = hold_ticks_[i];
      } else {
        holding_[i] = false;
        if (sp.mode == msg::ROBOT_RESIST) {
          current_ma = cfg_.resist_current_ma;
        } else if (i < sp.target.size() && std::isfinite(sp.target[i])) {
          goal = ticks(sp.target[i]);
          const double rpm = std::fabs(sp.max_speed) * 60 / (2 * M_PI);
          const auto units =
              std::max<std::int64_t>(1, std::lround(rpm / cfg_.rpm_per_velocity_unit));
          if (units != profile_units_[i])
            plan_.push_back({id, Instruction::kWrite, write_params(kProfileVelocity, units, 4),
                             "profile velocity"});
          profile_units_[i] = units;
        }
      }
      const auto cu = static_cast<std::int64_t>(std::lround(current_ma / cfg_.ma_per_current_unit));
      if (cu != current_units_[i])
        plan_.push_back(
            {id, Instruction::kWrite, write_params(kGoalCurrent, cu, 2), "goal current"});
      current_units_[i] = cu;
      plan_.push_back(
          {id, Instruction::kWrite, write_params(kGoalPosition, goal, 4), "goal position"});
    }
    plan_.push_back({id, Instruction::kRead, read_params(kPresentCurrent, 10), "present state"});
  }
}

std::vector<std::uint8_t> ServoMaster::next_closing_frame(double now_s) {
  if (closing_ >= cfg_.ids.size()) return {};
  const auto id = cfg_.ids[closing_++];
  waiting_ = Step{id, Instruction::kWrite, write_params(kTorqueEnable, 0, 1), "torque off"};
  sent_s_ = now_s;
  return encode({id, static_cast<std::uint8_t>(Instruction::kWrite), 0, waiting_->params});
}

std::vector<std::uint8_t> ServoMaster::poll(double now_s) {
  if (phase_ == Phase::kDisconnected || reconnect_) return {};
  if (waiting_) {
    if (now_s - sent_s_ <= cfg_.answer_timeout_s) return {};
    raise("no status from servo " + std::to_string(waiting_->id) + " to " + waiting_->what +
              " within " + std::to_string(static_cast<int>(cfg_.answer_timeout_s * 1000)) +
              " ms: the bus is stalled",
          now_s);
    waiting_.reset();
    reconnect_ = true;
    return {};
  }
  if (next_ >= plan_.size()) {
    if (phase_ == Phase::kStarting) {
      phase_ = Phase::kCycling;
      if (link_down_)
        log_.push_back("servos initialised (torque on, bus watchdog " +
                       std::to_string(cfg_.bus_watchdog_ms) + " ms)");
      link_down_ = false;
    }
    if (now_s - last_cycle_s_ < cfg_.cycle_s) return {};
    last_cycle_s_ = now_s;
    plan_cycle();
    if (plan_.empty()) return {};
  }
  const auto& step = plan_[next_++];
  waiting_ = step;
  sent_s_ = now_s;
  return encode({step.id, static_cast<std::uint8_t>(step.instruction), 0, step.params});
}

void ServoMaster::on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) {
  std::vector<Packet> packets;
  std::vector<Decoder::Drop> dropped;
  decoder_.feed(bytes, n, packets, &dropped);
  for (const auto d : dropped)
    raise(std::string("garbage on the bus: ") + Decoder::drop_name(d), now_s);
  for (const auto& p : packets) on_status(p, now_s);
}

void ServoMaster::on_status(const Packet& p, double now_s) {
  if (p.instruction != kStatus) return;  // our own instruction echoed on a half-duplex line
  if (!waiting_ || p.id != waiting_->id) {
    raise("a status nobody asked for, from servo " + std::to_string(p.id), now_s);
    return;
  }
  const Step step = *waiting_;
  waiting_.reset();
  const auto i = index_of(p.id);
  if ((p.error & 0x7F) != 0) {
    raise("servo " + std::to_string(p.id) + " refused " + step.what + ": " +
              status_error_name(p.error),
          now_s);
    return;
  }
  if ((p.error & 0x80) != 0 && std::string(step.what) != "hardware error status") {
    // The alert: the servo has a hardware error; read which before anything else.
    plan_.insert(plan_.begin() + static_cast<std::ptrdiff_t>(next_),
                 Step{p.id, Instruction::kRead, read_params(kHardwareErrorStatus, 1),
                      "hardware error status"});
  }
  const std::string what = step.what;
  if (what == "torque on" && i < torque_on_.size()) torque_on_[i] = true;
  if (what == "torque off" && i < torque_on_.size()) torque_on_[i] = false;
  if (what == "start position") {
    if (p.params.size() < 4)
      return raise("servo " + std::to_string(p.id) + ": short position", now_s);
    hold_ticks_[i] = little_endian(p.params.data(), 4, true);
    position_[i] = static_cast<double>(hold_ticks_[i] - cfg_.zero_ticks) * cfg_.radians_per_tick;
    plan_.insert(plan_.begin() + static_cast<std::ptrdiff_t>(next_),
                 Step{p.id, Instruction::kWrite, write_params(kGoalPosition, hold_ticks_[i], 4),
                      "goal position"});
  } else if (what == "present state") {
    if (p.params.size() < 10) return raise("servo " + std::to_string(p.id) + ": short read", now_s);
    current_a_[i] = static_cast<double>(little_endian(p.params.data(), 2, true)) *
                    cfg_.ma_per_current_unit / 1000.0;
    velocity_[i] = static_cast<double>(little_endian(p.params.data() + 2, 4, true)) *
                   cfg_.rpm_per_velocity_unit * 2 * M_PI / 60;
    position_[i] =
        static_cast<double>(little_endian(p.params.data() + 6, 4, true) - cfg_.zero_ticks) *
        cfg_.radians_per_tick;
    if (i + 1 == cfg_.ids.size()) have_reading_ = true;
  } else if (what == "hardware error status") {
    const auto bits = p.params.empty() ? std::uint8_t{0} : p.params[0];
    raise("servo " + std::to_string(p.id) + " hardware error: " + hardware_error_names(bits),
          now_s);
  }
}

bool ServoMaster::reading(double now_s, robot::DeviceReading& out) const {
  if (!have_reading_ && !link_down_) return false;
  out.position = have_reading_ ? position_ : std::vector<double>{};
  out.velocity = have_reading_ ? velocity_ : std::vector<double>{};
  out.motor_current_a = have_reading_ ? current_a_ : std::vector<double>{};
  out.fault = link_down_ || now_s < fault_until_s_;
  out.fault_reason = link_down_ ? link_why_ : now_s < fault_until_s_ ? fault_ : "";
  return true;
}

}  // namespace rehab::dynamixel
