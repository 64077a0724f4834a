#include "rehab/devices/fake_cia402.hpp"

#include <cstdlib>

namespace rehab::devices {

using canopen::CanFrame;
using canopen::frame;

namespace {
constexpr std::uint32_t key(std::uint16_t index, std::uint8_t sub) {
  return (std::uint32_t{index} << 8) | sub;
}
CanFrame u32_frame(std::uint32_t id, std::uint8_t c0, std::uint16_t index, std::uint8_t sub,
                   std::uint32_t v) {
  return frame(
      id, {c0, static_cast<std::uint8_t>(index & 0xFF), static_cast<std::uint8_t>(index >> 8), sub,
           static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
           static_cast<std::uint8_t>(v >> 16), static_cast<std::uint8_t>(v >> 24)});
}
}  // namespace

FakeCia402Drive::FakeCia402Drive(std::uint8_t node) : node_(node) {
  for (const auto k :
       {key(0x6060, 0), key(0x60C2, 1), key(0x60C2, 2), key(0x1017, 0), key(0x1016, 1),
        key(0x6007, 0), key(0x605A, 0), key(0x1600, 0), key(0x1600, 1), key(0x1600, 2),
        key(0x1A00, 0), key(0x1A00, 1), key(0x1A00, 2), key(0x1A01, 0), key(0x1A01, 1),
        key(0x1800, 2), key(0x1801, 2)})
    od_[k] = 0;
}

std::vector<std::string> FakeCia402Drive::take_events() {
  std::vector<std::string> out;
  out.swap(events_);
  return out;
}

std::uint32_t FakeCia402Drive::get(std::uint16_t index, std::uint8_t sub) const {
  const auto it = od_.find(key(index, sub));
  return it == od_.end() ? 0 : it->second;
}

std::uint16_t FakeCia402Drive::statusword() const {
  switch (state_) {
    case State::kSwitchOnDisabled:
      return 0x0040;
    case State::kReady:
      return 0x0031;
    case State::kSwitchedOn:
      return 0x0033;
    case State::kOperationEnabled:
      return 0x1037;  // bit 12: drive follows the command (CSP)
    case State::kQuickStop:
      return 0x0017;
    case State::kFault:
      return 0x0008;
  }
  return 0;
}

void FakeCia402Drive::controlword(std::uint16_t cw) {
  const bool reset_edge = (cw & 0x80) && !(last_cw_ & 0x80);
  last_cw_ = cw;
  if (state_ == State::kFault) {
    if (reset_edge) state_ = State::kSwitchOnDisabled;
    return;
  }
  const bool voltage = cw & 0x02, quick = !(cw & 0x04);
  if (!voltage) {
    state_ = State::kSwitchOnDisabled;  // disable voltage
    return;
  }
  if (quick) {  // quick stop
    state_ = state_ == State::kOperationEnabled || state_ == State::kQuickStop
                 ? State::kQuickStop
                 : State::kSwitchOnDisabled;
    return;
  }
  const int low = cw & 0x0F;
  if (low == 0x06) {
    if (state_ != State::kQuickStop) state_ = State::kReady;  // shutdown
  } else if (low == 0x07) {
    if (state_ == State::kReady || state_ == State::kOperationEnabled) state_ = State::kSwitchedOn;
  } else if (low == 0x0F) {
    if (state_ == State::kSwitchedOn || state_ == State::kQuickStop)
      state_ = State::kOperationEnabled;
  }
}

std::vector<CanFrame> FakeCia402Drive::sdo(const CanFrame& f) {
  const std::uint32_t tx = 0x580 + node_;
  const auto index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
  const auto sub = f.data[3];
  const auto value = static_cast<std::uint32_t>(f.data[4] | (f.data[5] << 8) | (f.data[6] << 16) |
                                                (static_cast<std::uint32_t>(f.data[7]) << 24));
  const auto abort = [&](std::uint32_t code) {
    events_.push_back("SDO abort " + std::to_string(code) + " for " + std::to_string(index));
    return std::vector<CanFrame>{u32_frame(tx, 0x80, index, sub, code)};
  };
  if (f.data[0] == 0x40) {  // upload
    std::uint32_t v = 0;
    if (index == 0x6064 && sub == 0) {
      v = static_cast<std::uint32_t>(position_);
    } else if (index == 0x6041 && sub == 0) {
      v = statusword();
    } else if (od_.count(key(index, sub))) {
      v = od_[key(index, sub)];
    } else {
      return abort(0x06020000);
    }
    return {u32_frame(tx, 0x43, index, sub, v)};
  }
  if ((f.data[0] & 0xE3) != 0x23) return abort(0x05040001);  // only expedited downloads
  if (!od_.count(key(index, sub))) return abort(0x06020000);
  const int bytes = 4 - ((f.data[0] >> 2) & 0x03);
  const std::uint32_t v = bytes == 4 ? value : value & ((1u << (8 * bytes)) - 1);
  // The PDO layouts this drive can map, checked when a mapping is switched on.
  if (index == 0x1600 && sub == 0 && v != 0 &&
      (v != 2 || get(0x1600, 1) != 0x60400010 || get(0x1600, 2) != 0x607A0020))
    return abort(0x06040041);
  if (index == 0x1A00 && sub == 0 && v != 0 &&
      (v != 2 || get(0x1A00, 1) != 0x60410010 || get(0x1A00, 2) != 0x60640020))
    return abort(0x06040041);
  if (index == 0x1A01 && sub == 0 && v != 0 && (v != 1 || get(0x1A01, 1) != 0x60780010))
    return abort(0x06040041);
  if (index == 0x6060 && (v != 8 || refuse_csp)) return abort(0x06090030);  // CSP only
  od_[key(index, sub)] = v;
  return {u32_frame(tx, 0x60, index, sub, 0)};
}

std::vector<CanFrame> FakeCia402Drive::sync() {
  controlword(cw_);
  const auto before = position_;
  if (state_ == State::kOperationEnabled) position_ = target_;
  current_ = static_cast<std::int16_t>(std::min(1000, std::abs(position_ - before) / 10));
  const auto sw = statusword();
  const auto up = static_cast<std::uint32_t>(position_);
  return {
      frame(0x180 + node_,
            {static_cast<std::uint8_t>(sw), static_cast<std::uint8_t>(sw >> 8),
             static_cast<std::uint8_t>(up), static_cast<std::uint8_t>(up >> 8),
             static_cast<std::uint8_t>(up >> 16), static_cast<std::uint8_t>(up >> 24)}),
      frame(0x280 + node_, {static_cast<std::uint8_t>(current_),
                            static_cast<std::uint8_t>(static_cast<std::uint16_t>(current_) >> 8)})};
}

std::vector<CanFrame> FakeCia402Drive::on_frame(const CanFrame& f, double now_s) {
  if (f.id == 0x000 && f.len >= 2 && (f.data[1] == node_ || f.data[1] == 0)) {
    if (f.data[0] == 0x01) nmt_ = 0x05;
    if (f.data[0] == 0x02) nmt_ = 0x04;
    if (f.data[0] == 0x80) nmt_ = 0x7F;
    if (f.data[0] == 0x01) {
      master_seen_s_ = now_s;
      master_lost_ = false;
    }
    return {};
  }
  if (f.id == 0x600u + node_ && f.len == 8 && nmt_ != 0x04) return sdo(f);
  const auto consumer = get(0x1016, 1);
  if (consumer != 0 && f.id == 0x700 + ((consumer >> 16) & 0x7F)) {
    master_seen_s_ = now_s;
    return {};
  }
  if (nmt_ != 0x05) return {};
  if (f.id == 0x200u + node_ && f.len >= 6) {
    cw_ = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    target_ = static_cast<std::int32_t>(f.data[2] | (f.data[3] << 8) | (f.data[4] << 16) |
                                        (static_cast<std::uint32_t>(f.data[5]) << 24));
    if (master_lost_) cw_ = 0x02;  // after the lost-master reaction, it stays stopped until reset
    return {};
  }
  if (f.id == 0x080 && f.len == 0) return sync();
  return {};
}

std::vector<CanFrame> FakeCia402Drive::tick(double now_s) {
  std::vector<CanFrame> out;
  const auto period = get(0x1017, 0);
  if (period > 0 && now_s - last_heartbeat_s_ >= period / 1000.0) {
    last_heartbeat_s_ = now_s;
    out.push_back(frame(0x700 + node_, {nmt_}));
  }
  const auto consumer = get(0x1016, 1);
  const double timeout = (consumer & 0xFFFF) / 1000.0;
  if (nmt_ == 0x05 && consumer != 0 && !master_lost_ && now_s - master_seen_s_ > timeout) {
    master_lost_ = true;
    events_.push_back("master heartbeat lost: reaction " + std::to_string(get(0x6007, 0)));
    if (get(0x6007, 0) == 3 && state_ == State::kOperationEnabled) state_ = State::kQuickStop;
    if (get(0x6007, 0) == 2) state_ = State::kSwitchOnDisabled;
    if (get(0x6007, 0) == 1) state_ = State::kFault;
    out.push_back(frame(0x080 + node_, {0x30, 0x81, 0x11, 0, 0, 0, 0, 0}));  // EMCY 0x8130
  }
  return out;
}

std::vector<CanFrame> FakeCia402Drive::inject_fault(std::uint16_t code) {
  state_ = State::kFault;
  events_.push_back("fault " + std::to_string(code));
  return {frame(0x080 + node_, {static_cast<std::uint8_t>(code),
                                static_cast<std::uint8_t>(code >> 8), 0x01, 0, 0, 0, 0, 0})};
}

}  // namespace rehab::devices
