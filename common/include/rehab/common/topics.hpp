// Every topic's name and QoS contract, defined once. Writers and readers of a topic use the same
// contract, so they always match; deployments change transports and discovery in deploy/dds/*.xml,
// never these contracts.
#pragma once

#include <chrono>
#include <string>
#include <vector>

namespace rehab::topics {

enum class Reliability { kBestEffort, kReliable };
enum class Durability { kVolatile, kTransientLocal };
enum class Liveliness { kAutomatic, kManualByTopic };

struct QosContract {
  Reliability reliability;
  Durability durability;
  int history_depth;                   // KEEP_LAST depth
  std::chrono::milliseconds deadline;  // 0: no deadline
  Liveliness liveliness;
  std::chrono::milliseconds liveliness_lease;  // 0: infinite
  std::chrono::milliseconds lifespan;          // 0: infinite (a stale sample is never dropped)
};

struct TopicSpec {
  const char* name;
  const char* type_name;  // fully qualified IDL type name
  const char* idl_file;   // stem of the IDL file defining the type
  QosContract qos;
  const char* summary;
};

// Session data.
extern const TopicSpec kEmgFrames;
extern const TopicSpec kEmgFeatures;
extern const TopicSpec kEmgTriggers;
extern const TopicSpec kJointState;
extern const TopicSpec kRobotCommand;
extern const TopicSpec kRobotStatus;
extern const TopicSpec kStimCommand;
extern const TopicSpec kStimStatus;
extern const TopicSpec kPainEstimate;
extern const TopicSpec kSessionState;
extern const TopicSpec kSessionEvents;
extern const TopicSpec kRepetitionOutcome;
extern const TopicSpec kSessionControl;
extern const TopicSpec kHeartbeat;
extern const TopicSpec kEndpointReport;
extern const TopicSpec kSafetyEvents;
extern const TopicSpec kEmergencyStop;
extern const TopicSpec kRestSegmentRequest;
extern const TopicSpec kEmgRestCalibration;
extern const TopicSpec kSessionCalibration;
// Device level (simulated device buses).
extern const TopicSpec kSimEmg;
extern const TopicSpec kSimRobotDrive;
extern const TopicSpec kSimRobotSensors;
extern const TopicSpec kSimStimOutput;
extern const TopicSpec kSimTruth;

// All topics, session data first.
const std::vector<const TopicSpec*>& all_topics();
const TopicSpec* find_topic(const std::string& name);

// Refresh periods of the streams whose rate the protocol defines.
constexpr std::chrono::milliseconds kCommandRefreshPeriod{20};  // robot and stimulation commands
constexpr std::chrono::milliseconds kHeartbeatPeriod{100};
constexpr std::chrono::milliseconds kSessionStatePeriod{100};

}  // namespace rehab::topics
