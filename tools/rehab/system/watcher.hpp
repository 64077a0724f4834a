// A session seen from outside: heartbeats, session state, events, outcomes and safety events of
// one bed (or all beds), and the therapist's command channel. Used by `rehab launch` to drive
// the main job and by `rehab monitor` / `rehab session` / `rehab estop`.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "rehab/common/dds.hpp"

namespace rehab::launch {

struct ServiceHealth {
  msg::HealthState state = msg::HEALTH_STARTING;
  std::string detail;
  SteadyClock::time_point last_seen{};
  std::string host;
  std::uint32_t deadline_misses = 0;
};

class SessionWatcher {
 public:
  // all_beds: monitor every bed of the domain (a monitoring station).
  SessionWatcher(const dds::ParticipantOptions& options, bool all_beds, bool print_events);

  bool wait_for_services(const std::set<std::string>& services, std::chrono::milliseconds timeout,
                         std::string& missing);
  bool send(msg::ControlCommand command, double value = 0, msg::StimMode mode = msg::STIM_OFF);
  // A therapist command confirmed by the coordinator's answer in the audit trail: an event
  // "command: therapist <event_name>: ..." or "command_rejected: therapist <event_name> ...",
  // stamped after the command was written. Sent again (at most `attempts` times) when no answer
  // comes within `wait`: a fresh process's write reaches only the readers it has matched so far.
  // Returns the answer's text (accepted: it starts with "command: "); empty when none came.
  std::string send_confirmed(msg::ControlCommand command, double value, msg::StimMode mode,
                             const std::string& event_name, int attempts, std::chrono::milliseconds wait);
  // Engaged: true once both actuators report their safe state (stimulator at 0, robot SAFE) in a
  // status stamped after the stop, within 3 s. Reset: true once a reader acknowledged it.
  // `report` says what was confirmed.
  bool send_estop(bool engaged, const std::string& reason, std::string& report);

  msg::SessionPhase phase() const;
  bool have_state() const;
  msg::SessionState state() const;
  std::vector<msg::RepetitionOutcome> outcomes() const;
  std::map<std::string, ServiceHealth> health() const;  // key "bed/service"
  std::string recording_path() const;
  void print_summary() const;
  // Leaves the domain: deletes every reader, writer and the participant; what was seen (state,
  // outcomes, health, recording path, summary) stays readable, and nothing can be sent any more.
  // The launcher closes it before stopping the services, so no DDS entity of its own is alive
  // while they leave (Fast DDS 2.9.1 can abort a participant that sees a peer leave just as the
  // peer's lease check runs: PDP.cpp:1140, which killed the launcher at the end of a session).
  void close();

 private:
  void on_state(const msg::SessionState& s);
  std::string script_of(const msg::RepetitionOutcome& o) const;

  std::unique_ptr<dds::Participant> participant_;  // null once closed
  std::string bed_id_;
  bool print_events_;
  mutable std::mutex mutex_;
  bool have_state_ = false;
  msg::SessionState state_;
  struct PrintedState {
    std::uint32_t repetition;
    msg::AanState aan;
    msg::SessionPhase phase;
  };
  std::map<std::string, PrintedState> last_printed_;  // per bed: what was last shown of it
  std::map<std::string, ServiceHealth> health_;
  std::vector<msg::RepetitionOutcome> outcomes_;
  std::string recording_path_;
  std::vector<std::pair<std::int64_t, std::string>> answers_;  // (source ns, text) of command events
  std::map<std::uint32_t, std::string> script_;  // repetition → simulated patient's behaviour
  std::unique_ptr<dds::Reader<msg::Heartbeat>> heartbeat_reader_;
  std::unique_ptr<dds::Reader<msg::SessionState>> state_reader_;
  std::unique_ptr<dds::Reader<msg::SessionEvent>> event_reader_;
  std::unique_ptr<dds::Reader<msg::RepetitionOutcome>> outcome_reader_;
  std::unique_ptr<dds::Reader<msg::SafetyEvent>> safety_reader_;
  std::unique_ptr<dds::Reader<sim::SimTruth>> truth_reader_;
  std::unique_ptr<dds::Writer<msg::SessionControl>> control_writer_;
  std::unique_ptr<dds::Writer<msg::EmergencyStop>> estop_writer_;
  bool all_beds_;
};

const char* aan_name(msg::AanState s);
const char* phase_name(msg::SessionPhase p);

}  // namespace rehab::launch
