// Fault injection for the fault tests: a process started with `--fault-hook SPEC` can delay or
// corrupt what its writers publish, or have its simulated device backend report a device fault.
// Off by default; with no --fault-hook nothing is installed and every write takes the normal path.
//
// SPEC is a comma-separated list (exactly one of delay_ms, corrupt, device_fault):
//   delay_ms=N          every selected sample is published N ms after the write (1..10000), in
//                       order, with the DDS source timestamp of the original write (so a reader's
//                       lifespan sees its true age)
//   corrupt=nan|range   every selected sample is published with a NaN in its numeric fields (nan)
//                       or with values outside their documented range (range); see corrupt() below
//   device_fault        the process's simulated device backend reports a device fault
//   topics=T1+T2        the topics affected (default: every topic the process writes, except the
//                       protected ones below)
//   armed               armed from the start (default: disarmed until SIGUSR1)
// SIGUSR1 arms the hook, SIGUSR2 disarms it; a test injects mid-session with `kill -USR1 PID`.
//
// Protected topics are never delayed or corrupted, so the hook cannot by itself make an actuator
// unsafe or hide a process from the watchdog: the heartbeat, safety events, the emergency stop,
// therapist commands, and the bridges' device links (rehab/sim/robot_drive, rehab/sim/stim_output:
// they stand for the wire from the bridge to the device, behind the bridge's envelope checks).
// Corrupted robot and stimulation commands must be rejected by the bridges; that is what the
// fault tests check.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rehab/common/types.hpp"

namespace rehab::fault {

enum class Kind { kDelay, kCorrupt, kDeviceFault };
enum class Corruption { kNan, kRange };

struct Spec {
  Kind kind = Kind::kDelay;
  std::chrono::milliseconds delay{0};
  Corruption corruption = Corruption::kNan;
  std::vector<std::string> topics;  // empty: every unprotected topic
  bool armed = false;
};

// Throws cli::UsageError naming the offending part of the spec.
Spec parse_spec(const std::string& text);
bool is_protected(const std::string& topic);

// Installs the hook for this process (once, before any writer is created) and the SIGUSR1/SIGUSR2
// handlers. Without a call, no writer is ever affected.
void install(const Spec& spec);
bool installed();
// Whether a writer of `topic` is subject to the delay or corruption of the installed hook.
bool selects(const std::string& topic);
bool armed();
const Spec& spec();
// True while an installed device_fault hook is armed.
bool device_fault_armed();

// The corruption of one sample. NaN where the type has a floating-point field, otherwise (and for
// `range`) values outside the documented range: an unknown mode, a channel the device does not
// have, a position far beyond any joint limit.
void corrupt(msg::EmgFrame& s, Corruption c);
void corrupt(msg::EmgFeatures& s, Corruption c);
void corrupt(msg::EmgTrigger& s, Corruption c);
void corrupt(msg::JointState& s, Corruption c);
void corrupt(msg::RobotCommand& s, Corruption c);
void corrupt(msg::RobotStatus& s, Corruption c);
void corrupt(msg::StimulationCommand& s, Corruption c);
void corrupt(msg::StimulatorStatus& s, Corruption c);
void corrupt(msg::PainEstimate& s, Corruption c);
void corrupt(msg::SessionState& s, Corruption c);
void corrupt(msg::SessionEvent& s, Corruption c);
void corrupt(msg::RepetitionOutcome& s, Corruption c);
void corrupt(msg::EmgRestCalibration& s, Corruption c);
void corrupt(msg::RestSegmentRequest& s, Corruption c);
void corrupt(msg::SessionCalibration& s, Corruption c);
void corrupt(sim::SimEmgChunk& s, Corruption c);
void corrupt(sim::SimRobotSensors& s, Corruption c);
void corrupt(sim::SimTruth& s, Corruption c);
// Protected types: never selected (the hook refuses their topics), left as they are.
inline void corrupt(msg::SessionControl&, Corruption) {}
inline void corrupt(msg::Heartbeat&, Corruption) {}
inline void corrupt(msg::EndpointReport&, Corruption) {}
inline void corrupt(msg::SafetyEvent&, Corruption) {}
inline void corrupt(msg::EmergencyStop&, Corruption) {}
inline void corrupt(sim::SimRobotDrive&, Corruption) {}
inline void corrupt(sim::SimStimOutput&, Corruption) {}

// The delay line: runs each posted action at its due time, in order, on one thread of its own.
// `owner` identifies the writer; cancel(owner) drops its pending actions and waits until none of
// them is running, so a writer can be destroyed safely.
void post_delayed(const void* owner, std::chrono::steady_clock::time_point due,
                  std::function<void()> action);
void cancel_delayed(const void* owner);

}  // namespace rehab::fault
