#include "rehab/common/topics.hpp"

namespace rehab::topics {
namespace {
using std::chrono::milliseconds;
using D = Durability;
using L = Liveliness;
using R = Reliability;

// Command streams: refreshed every 20 ms; a reader that sees no command for 50 ms treats the
// stream as lost (deadline) and a command older than 100 ms is never applied (lifespan). The
// writer's liveliness is asserted by every write (MANUAL_BY_TOPIC) so a frozen writer is noticed
// even if its participant stays alive.
constexpr QosContract kCommandQos{R::kReliable,     D::kVolatile,      1,
                                  milliseconds(50), L::kManualByTopic, milliseconds(100),
                                  milliseconds(100)};
constexpr QosContract kStatusQos{R::kReliable,      D::kVolatile,  1,
                                 milliseconds(100), L::kAutomatic, milliseconds(0),
                                 milliseconds(0)};
constexpr QosContract kStreamQos{R::kReliable,      D::kVolatile,  32,
                                 milliseconds(100), L::kAutomatic, milliseconds(0),
                                 milliseconds(0)};
constexpr QosContract kEventQos{R::kReliable,    D::kTransientLocal, 200,
                                milliseconds(0), L::kAutomatic,      milliseconds(0),
                                milliseconds(0)};
constexpr QosContract kLatchedQos{R::kReliable,    D::kTransientLocal, 1,
                                  milliseconds(0), L::kAutomatic,      milliseconds(0),
                                  milliseconds(0)};
}  // namespace

const TopicSpec kEmgFrames{"rehab/emg/frames", "rehab::msg::EmgFrame", "emg", kStreamQos,
                           "EMG sample frames of all channels"};
const TopicSpec kEmgFeatures{"rehab/emg/features",
                             "rehab::msg::EmgFeatures",
                             "emg",
                             {R::kReliable, D::kVolatile, 16, milliseconds(500), L::kAutomatic,
                              milliseconds(0), milliseconds(0)},
                             "time-domain features per analysis window"};
const TopicSpec kEmgTriggers{"rehab/emg/triggers",
                             "rehab::msg::EmgTrigger",
                             "emg",
                             {R::kReliable, D::kVolatile, 16, milliseconds(0), L::kAutomatic,
                              milliseconds(0), milliseconds(0)},
                             "EMG onsets (trigger events)"};
const TopicSpec kJointState{
    "rehab/robot/joint_state",
    "rehab::msg::JointState",
    "robot",
    {R::kReliable, D::kVolatile, 4, milliseconds(100), L::kAutomatic, milliseconds(0),
     milliseconds(0)},
    "joint angles, velocities, currents, torques; end-effector position and smoothed velocity"};
const TopicSpec kRobotCommand{"rehab/robot/command", "rehab::msg::RobotCommand", "robot",
                              kCommandQos, "robot mode and targets"};
const TopicSpec kRobotStatus{"rehab/robot/status", "rehab::msg::RobotStatus", "robot", kStatusQos,
                             "what the robot is actually doing"};
const TopicSpec kStimCommand{"rehab/stim/command", "rehab::msg::StimulationCommand", "stimulation",
                             kCommandQos, "stimulation mode and channel parameters"};
const TopicSpec kStimStatus{"rehab/stim/status", "rehab::msg::StimulatorStatus", "stimulation",
                            kStatusQos, "actual output of every stimulator channel"};
const TopicSpec kPainEstimate{"rehab/pain/estimate",
                              "rehab::msg::PainEstimate",
                              "pain",
                              {R::kReliable, D::kVolatile, 8, milliseconds(1000), L::kAutomatic,
                               milliseconds(0), milliseconds(0)},
                              "fuzzy pain estimate with its inputs and the rules that fired"};
const TopicSpec kSessionState{"rehab/session/state",
                              "rehab::msg::SessionState",
                              "session",
                              {R::kReliable, D::kTransientLocal, 1, milliseconds(500),
                               L::kAutomatic, milliseconds(0), milliseconds(0)},
                              "session phase, repetition, AAN state, pain"};
const TopicSpec kSessionEvents{"rehab/session/events", "rehab::msg::SessionEvent", "session",
                               kEventQos, "audit trail of transitions and commands"};
const TopicSpec kRepetitionOutcome{"rehab/session/outcome", "rehab::msg::RepetitionOutcome",
                                   "session", kEventQos, "per-repetition outcome"};
const TopicSpec kSessionControl{"rehab/session/control",
                                "rehab::msg::SessionControl",
                                "session",
                                {R::kReliable, D::kVolatile, 16, milliseconds(0), L::kAutomatic,
                                 milliseconds(0), milliseconds(0)},
                                "therapist commands"};
const TopicSpec kHeartbeat{"rehab/health/heartbeat",
                           "rehab::msg::Heartbeat",
                           "safety",
                           {R::kReliable, D::kVolatile, 1, milliseconds(300), L::kManualByTopic,
                            milliseconds(300), milliseconds(0)},
                           "per-process heartbeat and health counters"};
// Written when a participant's matches change; latched, so the launcher that joins late has it.
const TopicSpec kEndpointReport{
    "rehab/health/endpoints", "rehab::msg::EndpointReport", "safety", kLatchedQos,
    "each process's readers and writers and the participants they matched"};
const TopicSpec kSafetyEvents{"rehab/safety/events", "rehab::msg::SafetyEvent", "safety", kEventQos,
                              "safety stops and faults"};
const TopicSpec kEmergencyStop{"rehab/safety/estop", "rehab::msg::EmergencyStop", "safety",
                               kLatchedQos, "emergency stop (latched)"};
const TopicSpec kRestSegmentRequest{
    "rehab/calibration/rest_request",
    "rehab::msg::RestSegmentRequest",
    "session",
    {R::kReliable, D::kVolatile, 4, milliseconds(0), L::kAutomatic, milliseconds(0),
     milliseconds(0)},
    "EMG rest segment announced by the coordinator for the trigger threshold"};
const TopicSpec kEmgRestCalibration{
    "rehab/emg/rest_calibration", "rehab::msg::EmgRestCalibration", "emg", kEventQos,
    "rest statistics and trigger threshold of an announced segment"};
const TopicSpec kSessionCalibration{
    "rehab/session/calibration", "rehab::msg::SessionCalibration", "session", kLatchedQos,
    "calibration record: EMG rest, FES attempts, calibrated amplitude"};
const TopicSpec kSimEmg{"rehab/sim/emg", "rehab::sim::SimEmgChunk", "sim", kStreamQos,
                        "simulated EMG amplifier output"};
const TopicSpec kSimRobotDrive{"rehab/sim/robot_drive", "rehab::sim::SimRobotDrive", "sim",
                               kStatusQos, "simulated robot drive setpoint"};
const TopicSpec kSimRobotSensors{"rehab/sim/robot_sensors",
                                 "rehab::sim::SimRobotSensors",
                                 "sim",
                                 {R::kReliable, D::kVolatile, 4, milliseconds(100), L::kAutomatic,
                                  milliseconds(0), milliseconds(0)},
                                 "simulated robot encoders and motor currents"};
const TopicSpec kSimStimOutput{"rehab/sim/stim_output", "rehab::sim::SimStimOutput", "sim",
                               kStatusQos, "simulated stimulator output stage"};
const TopicSpec kSimTruth{"rehab/sim/truth",
                          "rehab::sim::SimTruth",
                          "sim",
                          {R::kReliable, D::kVolatile, 8, milliseconds(0), L::kAutomatic,
                           milliseconds(0), milliseconds(0)},
                          "ground truth of the simulated patient"};

const std::vector<const TopicSpec*>& all_topics() {
  static const std::vector<const TopicSpec*> all{
      &kEmgFrames,      &kEmgFeatures,        &kEmgTriggers,        &kJointState,
      &kRobotCommand,   &kRobotStatus,        &kStimCommand,        &kStimStatus,
      &kPainEstimate,   &kSessionState,       &kSessionEvents,      &kRepetitionOutcome,
      &kSessionControl, &kHeartbeat,          &kEndpointReport,     &kSafetyEvents,
      &kEmergencyStop,  &kRestSegmentRequest, &kEmgRestCalibration, &kSessionCalibration,
      &kSimEmg,         &kSimRobotDrive,      &kSimRobotSensors,    &kSimStimOutput,
      &kSimTruth};
  return all;
}

const TopicSpec* find_topic(const std::string& name) {
  for (const auto* t : all_topics()) {
    if (name == t->name) return t;
  }
  return nullptr;
}

}  // namespace rehab::topics
