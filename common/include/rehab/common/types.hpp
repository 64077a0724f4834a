// The generated topic types and the mapping from each type to its Fast DDS type support.
#pragma once

#include <string>

#include "emgPubSubTypes.h"
#include "painPubSubTypes.h"
#include "robotPubSubTypes.h"
#include "safetyPubSubTypes.h"
#include "sessionPubSubTypes.h"
#include "simPubSubTypes.h"
#include "stimulationPubSubTypes.h"

namespace rehab {

template <class T>
struct TypeSupportOf;

#define REHAB_TYPE_SUPPORT(T)   \
  template <>                   \
  struct TypeSupportOf<T> {     \
    using type = T##PubSubType; \
  }

REHAB_TYPE_SUPPORT(msg::EmgFrame);
REHAB_TYPE_SUPPORT(msg::EmgFeatures);
REHAB_TYPE_SUPPORT(msg::EmgTrigger);
REHAB_TYPE_SUPPORT(msg::JointState);
REHAB_TYPE_SUPPORT(msg::RobotCommand);
REHAB_TYPE_SUPPORT(msg::RobotStatus);
REHAB_TYPE_SUPPORT(msg::StimulationCommand);
REHAB_TYPE_SUPPORT(msg::StimulatorStatus);
REHAB_TYPE_SUPPORT(msg::PainEstimate);
REHAB_TYPE_SUPPORT(msg::SessionState);
REHAB_TYPE_SUPPORT(msg::SessionEvent);
REHAB_TYPE_SUPPORT(msg::RepetitionOutcome);
REHAB_TYPE_SUPPORT(msg::SessionControl);
REHAB_TYPE_SUPPORT(msg::Heartbeat);
REHAB_TYPE_SUPPORT(msg::EndpointReport);
REHAB_TYPE_SUPPORT(msg::SafetyEvent);
REHAB_TYPE_SUPPORT(msg::EmergencyStop);
REHAB_TYPE_SUPPORT(msg::RestSegmentRequest);
REHAB_TYPE_SUPPORT(msg::EmgRestCalibration);
REHAB_TYPE_SUPPORT(msg::SessionCalibration);
REHAB_TYPE_SUPPORT(sim::SimEmgChunk);
REHAB_TYPE_SUPPORT(sim::SimRobotDrive);
REHAB_TYPE_SUPPORT(sim::SimRobotSensors);
REHAB_TYPE_SUPPORT(sim::SimStimOutput);
REHAB_TYPE_SUPPORT(sim::SimTruth);

#undef REHAB_TYPE_SUPPORT

template <class T>
struct TypeTag {
  using type = T;
};

// Calls f(TypeTag<T>{}) for the topic type named `type_name` (fully qualified IDL name); false
// when no topic type has that name. One place maps names to types for generic tools (recorder,
// replay).
template <class F>
bool visit_topic_type(const std::string& type_name, F&& f) {
#define REHAB_VISIT(T)   \
  if (type_name == #T) { \
    f(TypeTag<T>{});     \
    return true;         \
  }
  REHAB_VISIT(rehab::msg::EmgFrame)
  REHAB_VISIT(rehab::msg::EmgFeatures)
  REHAB_VISIT(rehab::msg::EmgTrigger)
  REHAB_VISIT(rehab::msg::JointState)
  REHAB_VISIT(rehab::msg::RobotCommand)
  REHAB_VISIT(rehab::msg::RobotStatus)
  REHAB_VISIT(rehab::msg::StimulationCommand)
  REHAB_VISIT(rehab::msg::StimulatorStatus)
  REHAB_VISIT(rehab::msg::PainEstimate)
  REHAB_VISIT(rehab::msg::SessionState)
  REHAB_VISIT(rehab::msg::SessionEvent)
  REHAB_VISIT(rehab::msg::RepetitionOutcome)
  REHAB_VISIT(rehab::msg::SessionControl)
  REHAB_VISIT(rehab::msg::Heartbeat)
  REHAB_VISIT(rehab::msg::EndpointReport)
  REHAB_VISIT(rehab::msg::SafetyEvent)
  REHAB_VISIT(rehab::msg::EmergencyStop)
  REHAB_VISIT(rehab::msg::RestSegmentRequest)
  REHAB_VISIT(rehab::msg::EmgRestCalibration)
  REHAB_VISIT(rehab::msg::SessionCalibration)
  REHAB_VISIT(rehab::sim::SimEmgChunk)
  REHAB_VISIT(rehab::sim::SimRobotDrive)
  REHAB_VISIT(rehab::sim::SimRobotSensors)
  REHAB_VISIT(rehab::sim::SimStimOutput)
  REHAB_VISIT(rehab::sim::SimTruth)
#undef REHAB_VISIT
  return false;
}

}  // namespace rehab
