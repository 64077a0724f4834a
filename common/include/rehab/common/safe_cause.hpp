// The safety event an actuator bridge publishes when it enters its safe state on its own, chosen
// from the typed cause (never from the words of safe_reason).
#pragma once

#include <optional>

#include "rehab/common/types.hpp"

namespace rehab::safety {

// No event for SAFE_NONE (commanded) and SAFE_DISARMED_AT_START (nothing happened yet).
inline std::optional<msg::SafetyEventKind> event_kind(msg::SafeCause cause) {
  switch (cause) {
    case msg::SAFE_NONE:
    case msg::SAFE_DISARMED_AT_START:
      return std::nullopt;
    case msg::SAFE_COMMAND_TIMEOUT:
      return msg::SAFETY_DEADLINE_MISSED;
    case msg::SAFE_COMMAND_STREAM_LOST:
      return msg::SAFETY_LIVELINESS_LOST;
    case msg::SAFE_ENVELOPE_VIOLATION:
      return msg::SAFETY_ENVELOPE_VIOLATION;
    case msg::SAFE_EMERGENCY_STOP:
      return msg::SAFETY_EMERGENCY_STOP;
    case msg::SAFE_EMERGENCY_STOP_RESET:
      return msg::SAFETY_CLEARED;
    case msg::SAFE_DEVICE_FAULT:
      return msg::SAFETY_DEVICE_FAULT;
    case msg::SAFE_SHUTDOWN:
      return msg::SAFETY_SERVICE_LOST;
  }
  return msg::SAFETY_SERVICE_FAULT;  // a cause this build does not know: report it, as a fault
}

}  // namespace rehab::safety
