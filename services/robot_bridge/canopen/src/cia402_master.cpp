#include "rehab/canopen/cia402_master.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace rehab::canopen {
namespace {

constexpr std::uint32_t kNmt = 0x000, kSync = 0x080, kEmcy = 0x080, kTpdo1 = 0x180, kTpdo2 = 0x280,
                        kRpdo1 = 0x200, kSdoTx = 0x580, kSdoRx = 0x600, kHeartbeat = 0x700;
constexpr std::uint16_t kShutdown = 0x06, kSwitchOn = 0x07, kEnableOperation = 0x0F,
                        kDisableVoltage = 0x00, kQuickStop = 0x02, kFaultReset = 0x80;

std::string hex(std::uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

}  // namespace

DriveState decode_statusword(std::uint16_t sw) {
  switch (sw & 0x6F) {
    case 0x00:
    case 0x20:
      return DriveState::kNotReady;
    case 0x40:
    case 0x60:
      return DriveState::kSwitchOnDisabled;
    case 0x21:
      return DriveState::kReadyToSwitchOn;
    case 0x23:
      return DriveState::kSwitchedOn;
    case 0x27:
      return DriveState::kOperationEnabled;
    case 0x07:
      return DriveState::kQuickStopActive;
    case 0x0F:
    case 0x2F:
      return DriveState::kFaultReaction;
    case 0x08:
    case 0x28:
      return DriveState::kFault;
    default:
      return (sw & 0x08) ? DriveState::kFault : DriveState::kNotReady;
  }
}

const char* state_name(DriveState s) {
  switch (s) {
    case DriveState::kNotReady:
      return "not ready to switch on";
    case DriveState::kSwitchOnDisabled:
      return "switch on disabled";
    case DriveState::kReadyToSwitchOn:
      return "ready to switch on";
    case DriveState::kSwitchedOn:
      return "switched on";
    case DriveState::kOperationEnabled:
      return "operation enabled";
    case DriveState::kQuickStopActive:
      return "quick stop active";
    case DriveState::kFaultReaction:
      return "fault reaction active";
    case DriveState::kFault:
      return "fault";
  }
  return "?";
}

Cia402Master::Cia402Master(DriveConfig config) : cfg_(config) {
  if (cfg_.node < 1 || cfg_.node > 127)
    throw std::invalid_argument("CANopen: node id " + std::to_string(cfg_.node) + " (1-127)");
  plan_start();
}

void Cia402Master::set_setpoint(const robot::DriveSetpoint& sp, std::size_t joint) {
  setpoint_ = sp;
  joint_ = joint;
}

std::vector<std::string> Cia402Master::take_log() {
  std::vector<std::string> out;
  out.swap(log_);
  return out;
}

void Cia402Master::raise(const std::string& why, double now_s) {
  if (why != fault_ || now_s >= fault_until_s_) log_.push_back("device fault: " + why);
  fault_ = why;
  fault_until_s_ = now_s + cfg_.fault_hold_s;
}

void Cia402Master::plan_start() {
  const auto period_ms = static_cast<std::uint32_t>(std::lround(cfg_.cycle_s * 1000));
  plan_ = {
      {0x6060, 0, 8, 1, "modes of operation (CSP)"},
      {0x60C2, 1, period_ms, 1, "interpolation period"},
      {0x60C2, 2, 0xFD, 1, "interpolation period exponent (ms)"},
      {0x1017, 0, static_cast<std::uint32_t>(cfg_.drive_heartbeat_ms), 2, "heartbeat producer"},
      {0x1016, 1,
       (std::uint32_t{cfg_.master_node} << 16) |
           static_cast<std::uint32_t>(cfg_.consumer_timeout_ms),
       4, "heartbeat consumer (the master)"},
      {0x6007, 0, static_cast<std::uint16_t>(cfg_.lost_master_reaction), 2,
       "abort connection option"},
      {0x605A, 0, 2, 2, "quick stop option"},
      {0x1600, 0, 0, 1, "RPDO1 mapping off"},
      {0x1600, 1, 0x60400010, 4, "RPDO1: controlword"},
      {0x1600, 2, 0x607A0020, 4, "RPDO1: target position"},
      {0x1600, 0, 2, 1, "RPDO1 mapping on"},
      {0x1A00, 0, 0, 1, "TPDO1 mapping off"},
      {0x1A00, 1, 0x60410010, 4, "TPDO1: statusword"},
      {0x1A00, 2, 0x60640020, 4, "TPDO1: position actual"},
      {0x1A00, 0, 2, 1, "TPDO1 mapping on"},
      {0x1800, 2, 1, 1, "TPDO1 on every SYNC"},
      {0x1A01, 0, 0, 1, "TPDO2 mapping off"},
      {0x1A01, 1, 0x60780010, 4, "TPDO2: current actual"},
      {0x1A01, 0, 1, 1, "TPDO2 mapping on"},
      {0x1801, 2, 1, 1, "TPDO2 on every SYNC"},
      {0x6064, 0, 0, 0, "position actual"},
  };
  next_ = 0;
  waiting_.reset();
  phase_ = Phase::kStarting;
  nmt_sent_ = false;
  started_ = false;
  have_pdo_ = false;
  holding_ = false;
}

CanFrame Cia402Master::sdo_frame(const Sdo& s) const {
  CanFrame f;
  f.id = kSdoRx + cfg_.node;
  f.len = 8;
  f.data[0] = s.bytes == 0 ? 0x40 : static_cast<std::uint8_t>(0x23 | ((4 - s.bytes) << 2));
  f.data[1] = static_cast<std::uint8_t>(s.index & 0xFF);
  f.data[2] = static_cast<std::uint8_t>(s.index >> 8);
  f.data[3] = s.sub;
  for (int i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(s.value >> (8 * i));
  return f;
}

std::vector<CanFrame> Cia402Master::poll(double now_s) {
  std::vector<CanFrame> out;
  if (now_s - last_heartbeat_s_ >= cfg_.master_heartbeat_ms / 1000.0) {
    last_heartbeat_s_ = now_s;
    out.push_back(frame(kHeartbeat + cfg_.master_node, {0x05}));
  }
  std::string why;
  if (phase_ == Phase::kStarting) {
    if (!nmt_sent_) {
      nmt_sent_ = true;
      out.push_back(frame(kNmt, {0x80, cfg_.node}));  // pre-operational: SDO, no PDO
    }
    if (waiting_) {
      if (now_s - sent_s_ > cfg_.sdo_timeout_s) {
        raise("no SDO answer from drive " + std::to_string(cfg_.node) + " to " + waiting_->what +
                  " within " + std::to_string(static_cast<int>(cfg_.sdo_timeout_s * 1000)) + " ms",
              now_s);
        plan_start();
      }
      return out;
    }
    if (now_s < fault_until_s_) return out;  // start again once the fault has been held
    if (next_ < plan_.size()) {
      waiting_ = plan_[next_++];
      sent_s_ = now_s;
      out.push_back(sdo_frame(*waiting_));
      return out;
    }
    out.push_back(frame(kNmt, {0x01, cfg_.node}));  // start: PDOs from now on
    phase_ = Phase::kCycling;
    started_ = true;
    started_s_ = now_s;
    drive_heartbeat_s_ = now_s;
    last_pdo_s_ = now_s;
    target_ = actual_;
    log_.push_back("drive " + std::to_string(cfg_.node) + " configured (CSP, heartbeat " +
                   std::to_string(cfg_.drive_heartbeat_ms) +
                   " ms, lost master: quick stop), started");
    return out;
  }
  // Cycling.
  if (now_s - drive_heartbeat_s_ > cfg_.consumer_timeout_ms / 1000.0) {
    raise("no heartbeat from drive " + std::to_string(cfg_.node) + " for " +
              std::to_string(static_cast<int>((now_s - drive_heartbeat_s_) * 1000)) + " ms",
          now_s);
    plan_start();
    return out;
  }
  if (now_s - last_pdo_s_ > 3 * cfg_.cycle_s + 0.005 && now_s - started_s_ > 0.1) {
    raise("no PDO from drive " + std::to_string(cfg_.node) + " for 3 cycles", now_s);
    plan_start();
    return out;
  }
  if (now_s - last_cycle_s_ < cfg_.cycle_s) return out;
  last_cycle_s_ = now_s;
  const bool faulted = now_s < fault_until_s_;
  const bool safe = setpoint_.mode == msg::ROBOT_SAFE;
  std::uint16_t cw = kEnableOperation;
  switch (state_) {
    case DriveState::kFault:
      // Reset only after the fault has been held; the bridge re-arms on its own terms.
      cw = !faulted && !fault_reset_ ? kFaultReset : kDisableVoltage;
      fault_reset_ = cw == kFaultReset;
      break;
    case DriveState::kFaultReaction:
      cw = kDisableVoltage;
      break;
    case DriveState::kNotReady:
    case DriveState::kSwitchOnDisabled:
      cw = kShutdown;
      break;
    case DriveState::kReadyToSwitchOn:
      cw = kSwitchOn;
      break;
    case DriveState::kSwitchedOn:
      cw = safe ? kSwitchOn : kEnableOperation;
      break;
    case DriveState::kOperationEnabled:
      cw = safe ? kQuickStop : kEnableOperation;
      break;
    case DriveState::kQuickStopActive:
      cw = safe ? kQuickStop : kDisableVoltage;
      break;
  }
  if (state_ != DriveState::kFault) fault_reset_ = false;
  // The target, in counts.
  const double actual = actual_;
  if (state_ != DriveState::kOperationEnabled || safe || faulted) {
    target_ = actual;
    holding_ = false;
  } else if (setpoint_.mode == msg::ROBOT_HOLD) {
    if (!holding_) hold_ = actual;
    holding_ = true;
    target_ = hold_;
  } else if (setpoint_.mode == msg::ROBOT_RESIST) {
    holding_ = false;
    target_ = actual;
  } else {
    holding_ = false;
    if (joint_ < setpoint_.target.size() && std::isfinite(setpoint_.target[joint_])) {
      const double goal = setpoint_.target[joint_] * cfg_.counts_per_unit;
      const double step = std::fabs(setpoint_.max_speed) * cfg_.counts_per_unit * cfg_.cycle_s;
      target_ += std::clamp(goal - target_, -step, step);
    }
  }
  const auto t = static_cast<std::int32_t>(std::lround(target_));
  const auto ut = static_cast<std::uint32_t>(t);
  out.push_back(frame(kRpdo1 + cfg_.node,
                      {static_cast<std::uint8_t>(cw & 0xFF), static_cast<std::uint8_t>(cw >> 8),
                       static_cast<std::uint8_t>(ut), static_cast<std::uint8_t>(ut >> 8),
                       static_cast<std::uint8_t>(ut >> 16), static_cast<std::uint8_t>(ut >> 24)}));
  if (cfg_.sends_sync) out.push_back(frame(kSync, {}));
  return out;
}

std::vector<CanFrame> Cia402Master::quick_stop_frames() {
  const auto ut = static_cast<std::uint32_t>(actual_);
  return {frame(kRpdo1 + cfg_.node,
                {kQuickStop, 0, static_cast<std::uint8_t>(ut), static_cast<std::uint8_t>(ut >> 8),
                 static_cast<std::uint8_t>(ut >> 16), static_cast<std::uint8_t>(ut >> 24)}),
          frame(kSync, {})};
}

void Cia402Master::on_frame(const CanFrame& f, double now_s) {
  const std::uint32_t node = cfg_.node;
  if (f.id == kSdoTx + node && waiting_) {
    const auto index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
    if (index != waiting_->index || f.data[3] != waiting_->sub) return;  // not our question
    const auto what = waiting_->what;
    const auto s = *waiting_;
    waiting_.reset();
    if (f.data[0] == 0x80) {
      const std::uint32_t code = f.data[4] | (f.data[5] << 8) | (f.data[6] << 16) |
                                 (static_cast<std::uint32_t>(f.data[7]) << 24);
      raise("drive " + std::to_string(node) + " refused " + what + " (" + hex(s.index, 4) + ":" +
                std::to_string(s.sub) + "): SDO abort " + hex(code, 8),
            now_s);
      plan_start();
      return;
    }
    if (s.bytes == 0) {
      if ((f.data[0] & 0xE0) != 0x40)
        return raise(std::string("a malformed answer to ") + what, now_s);
      actual_ = static_cast<std::int32_t>(f.data[4] | (f.data[5] << 8) | (f.data[6] << 16) |
                                          (static_cast<std::uint32_t>(f.data[7]) << 24));
    } else if (f.data[0] != 0x60) {
      raise(std::string("a malformed answer to ") + what, now_s);
      plan_start();
    }
    return;
  }
  if (f.id == kHeartbeat + node && f.len >= 1) {
    drive_heartbeat_s_ = now_s;
    if (started_ && phase_ == Phase::kCycling && f.data[0] != 0x05 && now_s - started_s_ > 0.05) {
      raise("drive " + std::to_string(node) + " left operational (NMT state " + hex(f.data[0], 2) +
                ")",
            now_s);
      plan_start();
    }
    return;
  }
  if (f.id == kEmcy + node && f.len >= 2) {
    const auto code = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    if (code != 0)
      raise("EMCY from drive " + std::to_string(node) + ": error code " + hex(code, 4), now_s);
    return;
  }
  if (f.id == kTpdo1 + node && f.len >= 6) {
    statusword_ = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    actual_ = static_cast<std::int32_t>(f.data[2] | (f.data[3] << 8) | (f.data[4] << 16) |
                                        (static_cast<std::uint32_t>(f.data[5]) << 24));
    const auto before = state_;
    state_ = decode_statusword(statusword_);
    // Entering fault: a fault of its own, unless one (its EMCY, say) is held already: that one
    // names the cause, and is held longer.
    if (state_ == DriveState::kFault && before != DriveState::kFault) {
      if (now_s < fault_until_s_) {
        fault_until_s_ = now_s + cfg_.fault_hold_s;
      } else {
        raise(
            "drive " + std::to_string(node) + " in fault (statusword " + hex(statusword_, 4) + ")",
            now_s);
      }
    }
    const double pos = actual_ / cfg_.counts_per_unit;
    if (prev_s_ >= 0 && now_s > prev_s_) velocity_ = (pos - prev_position_) / (now_s - prev_s_);
    prev_position_ = pos;
    prev_s_ = now_s;
    last_pdo_s_ = now_s;
    have_pdo_ = true;
    return;
  }
  if (f.id == kTpdo2 + node && f.len >= 2) {
    const auto permille = static_cast<std::int16_t>(f.data[0] | (f.data[1] << 8));
    current_a_ = permille / 1000.0 * cfg_.rated_current_a;
  }
}

bool Cia402Master::reading(double now_s, double& position, double& velocity, double& current_a,
                           std::string& fault) const {
  position = actual_ / cfg_.counts_per_unit;
  velocity = velocity_;
  current_a = current_a_;
  fault.clear();
  if (now_s < fault_until_s_) {
    fault = fault_;
  } else if (phase_ != Phase::kCycling) {
    fault = "drive " + std::to_string(cfg_.node) + " starting (configuring by SDO)";
  } else if (state_ != DriveState::kOperationEnabled && setpoint_.mode != msg::ROBOT_SAFE &&
             state_ != DriveState::kSwitchOnDisabled && state_ != DriveState::kReadyToSwitchOn &&
             state_ != DriveState::kSwitchedOn && state_ != DriveState::kNotReady) {
    fault = std::string("drive ") + std::to_string(cfg_.node) + " " + state_name(state_);
  }
  return have_pdo_ || !fault.empty();
}

}  // namespace rehab::canopen
