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
  bool insecure_reported = false;  // its heartbeats say DDS Security is off; warned once
};

class SessionWatcher {
 public:
  // all_beds: monitor every bed of the domain (a monitoring station).
  SessionWatcher(const dds::ParticipantOptions& options, bool all_beds, bool print_events);

  bool wait_for_services(const std::set<std::string>& services, std::chrono::milliseconds timeout,
                         std::string& missing);
  // The sequence number of the command written (0: not written, or no reader matched).
  std::uint64_t send(msg::ControlCommand command, double value = 0,
                     msg::StimMode mode = msg::STIM_OFF,
                     msg::StimActivation activation = msg::STIM_ACTIVATION_AUTOMATIC);
  struct CommandAnswer {
    bool answered = false;
    bool accepted = false;
    std::string text;  // the coordinator's words, for people
  };
  // A therapist command confirmed by the coordinator's answer in the audit trail: the event whose
  // typed fields name this participant and the sequence number of one of our writes of it
  // (command_participant, command_sequence, verdict). Sent again (at most `attempts` times) when
  // no answer comes within `wait`: a fresh process's write reaches only the readers it has
  // matched so far.
  CommandAnswer send_confirmed(msg::ControlCommand command, double value, msg::StimMode mode,
                               int attempts, std::chrono::milliseconds wait,
                               msg::StimActivation activation = msg::STIM_ACTIVATION_AUTOMATIC);
  // Engaged: true once both actuators report their safe state (stimulator at 0, robot SAFE) in a
  // status stamped after the stop, within 3 s. Reset: true once a reader acknowledged it.
  // `report` says what was confirmed.
  // A reset asks the coordinator (CMD_RELEASE_ESTOP), whose reset alone the bridges accept, and is
  // true once both bridges report the stop released.
  bool send_estop(bool engaged, const std::string& reason, std::string& report);
  // The latest endpoint report of every service of the watched bed (by service name).
  std::map<std::string, msg::EndpointReport> endpoint_reports() const;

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
  // DDS Security's handshake with a discovered participant can stall for good in Fast DDS 2.9.1
  // (neither side authorises nor refuses the other; docs/security.md): this watcher then never
  // hears that peer. When a peer has been discovered and neither authorised nor refused for
  // `older_than`, the watcher leaves the domain and joins again with a fresh participant (a new
  // handshake with every peer), keeping what it has seen; at most kMaxRenewals times, so that a
  // foreign peer that never completes a handshake cannot keep it leaving. Returns the peers
  // that were stuck ("" when nothing was done).
  std::string renew_if_unauthenticated(std::chrono::milliseconds older_than);
  static constexpr int kMaxRenewals = 3;

 private:
  void open();
  void on_state(const msg::SessionState& s);
  bool release_estop(std::string& report);
  std::string script_of(const msg::RepetitionOutcome& o) const;

  dds::ParticipantOptions options_;
  std::unique_ptr<dds::Participant> participant_;  // null once closed
  int renewals_ = 0;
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
  struct Answer {
    msg::CommandVerdict verdict;
    msg::ControlCommand command;
    std::uint64_t sequence;
    std::string participant;
    std::string text;
  };
  std::vector<Answer> answers_;  // the coordinator's answers to commands (the latest 256)
  std::map<std::uint32_t, std::string> script_;  // repetition → simulated patient's behaviour
  std::unique_ptr<dds::Reader<msg::Heartbeat>> heartbeat_reader_;
  std::unique_ptr<dds::Reader<msg::SessionState>> state_reader_;
  std::unique_ptr<dds::Reader<msg::SessionEvent>> event_reader_;
  std::unique_ptr<dds::Reader<msg::RepetitionOutcome>> outcome_reader_;
  std::unique_ptr<dds::Reader<msg::SafetyEvent>> safety_reader_;
  std::unique_ptr<dds::Reader<sim::SimTruth>> truth_reader_;
  std::unique_ptr<dds::Reader<msg::EndpointReport>> endpoint_reader_;
  std::map<std::string, msg::EndpointReport> endpoints_;  // key "bed/service"
  std::unique_ptr<dds::Writer<msg::SessionControl>> control_writer_;
  std::unique_ptr<dds::Writer<msg::EmergencyStop>> estop_writer_;
  bool all_beds_;
};

const char* aan_name(msg::AanState s);
const char* phase_name(msg::SessionPhase p);

}  // namespace rehab::launch
