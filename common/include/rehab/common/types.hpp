// The generated topic types and the mapping from each type to its Fast DDS type support.
#pragma once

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

#define REHAB_TYPE_SUPPORT(T)          \
  template <>                          \
  struct TypeSupportOf<T> {            \
    using type = T##PubSubType;        \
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
REHAB_TYPE_SUPPORT(msg::SafetyEvent);
REHAB_TYPE_SUPPORT(msg::EmergencyStop);
REHAB_TYPE_SUPPORT(sim::SimEmgChunk);
REHAB_TYPE_SUPPORT(sim::SimRobotDrive);
REHAB_TYPE_SUPPORT(sim::SimRobotSensors);
REHAB_TYPE_SUPPORT(sim::SimStimOutput);
REHAB_TYPE_SUPPORT(sim::SimTruth);

#undef REHAB_TYPE_SUPPORT

}  // namespace rehab
