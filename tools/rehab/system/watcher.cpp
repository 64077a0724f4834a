#include "watcher.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <optional>
#include <thread>

#include "supervisor.hpp"

namespace rehab::launch {

const char* aan_name(msg::AanState s) {
  switch (s) {
    case msg::AAN_NONE:
      return "-";
    case msg::AAN_VOL:
      return "Vol";
    case msg::AAN_FES_TRIG:
      return "FES Trig";
    case msg::AAN_FES_AUTO:
      return "FES Auto";
    case msg::AAN_FES_MECH:
      return "FES & Mech";
  }
  return "?";
}

const char* phase_name(msg::SessionPhase p) {
  switch (p) {
    case msg::PHASE_IDLE:
      return "idle";
    case msg::PHASE_RUNNING:
      return "running";
    case msg::PHASE_RETURNING:
      return "returning";
    case msg::PHASE_PAUSED:
      return "paused";
    case msg::PHASE_FAULTED:
      return "faulted";
    case msg::PHASE_ESTOPPED:
      return "emergency stop";
    case msg::PHASE_FINISHED:
      return "finished";
    case msg::PHASE_STOPPED:
      return "stopped";
    case msg::PHASE_CALIBRATING:
      return "calibrating";
    case msg::PHASE_CALIBRATION_FAILED:
      return "calibration failed";
  }
  return "?";
}

SessionWatcher::SessionWatcher(const dds::ParticipantOptions& options, bool all_beds,
                               bool print_events)
    : options_(options), bed_id_(options.bed_id), print_events_(print_events), all_beds_(all_beds) {
  open();
}

void SessionWatcher::open() {
  const bool all_beds = all_beds_;
  participant_ = std::make_unique<dds::Participant>(options_);
  heartbeat_reader_ = participant_->make_reader<msg::Heartbeat>(
      topics::kHeartbeat, {[this](const msg::Heartbeat& h, const auto&) {
        std::lock_guard<std::mutex> lock(mutex_);
        auto& e = health_[h.bed_id() + "/" + h.service()];
        if (print_events_ && e.state != h.state() && h.state() != msg::HEALTH_OK &&
            h.state() != msg::HEALTH_STARTING) {
          print_line("health", h.service() + ": " +
                                   (h.state() == msg::HEALTH_FAULT ? "FAULT " : "degraded ") +
                                   h.detail());
        }
        if (print_events_ && h.security() == msg::SECURITY_OFF_DEVELOPMENT &&
            !e.insecure_reported) {
          print_line(
              "health",
              h.service() + ": WARNING: DDS Security OFF (development mode, this host only)");
          e.insecure_reported = true;
        }
        e.state = h.state();
        e.detail = h.detail();
        e.host = h.host();
        e.deadline_misses = h.deadline_misses();
        e.last_seen = SteadyClock::now();
        if (h.service() == "session_recorder" && !h.recording().empty())
          recording_path_ = h.recording();
      }},
      all_beds);
  state_reader_ = participant_->make_reader<msg::SessionState>(
      topics::kSessionState, {[this](const msg::SessionState& s, const auto&) { on_state(s); }},
      all_beds);
  event_reader_ = participant_->make_reader<msg::SessionEvent>(
      topics::kSessionEvents, {[this](const msg::SessionEvent& e, const auto&) {
        if (e.verdict() != msg::VERDICT_NONE) {
          std::lock_guard<std::mutex> lock(mutex_);
          if (answers_.size() >= 256) answers_.erase(answers_.begin());
          answers_.push_back(
              {e.verdict(), e.command(), e.command_sequence(), e.command_participant(), e.text()});
        }
        if (!print_events_) return;
        char line[64];
        std::snprintf(line, sizeof(line), "t=%7.2f s rep %u  ", e.session_time_s(), e.repetition());
        print_line(all_beds_ ? "event " + e.bed_id() : "event", line + e.text());
      }},
      all_beds);
  outcome_reader_ = participant_->make_reader<msg::RepetitionOutcome>(
      topics::kRepetitionOutcome, {[this](const msg::RepetitionOutcome& o, const auto&) {
        std::lock_guard<std::mutex> lock(mutex_);
        for (const auto& existing : outcomes_) {
          if (existing.repetition() == o.repetition() &&
              existing.sequence_number() == o.sequence_number() &&
              existing.bed_id() == o.bed_id()) {
            return;  // a transient-local replay of one we have
          }
        }
        outcomes_.push_back(o);
      }},
      all_beds);
  safety_reader_ = participant_->make_reader<msg::SafetyEvent>(
      topics::kSafetyEvents, {[this](const msg::SafetyEvent& e, const auto&) {
        if (print_events_) print_line("safety", e.source() + ": " + e.reason());
      }},
      all_beds);
  endpoint_reader_ = participant_->make_reader<msg::EndpointReport>(
      topics::kEndpointReport, {[this](const msg::EndpointReport& r, const auto&) {
        std::lock_guard<std::mutex> lock(mutex_);
        endpoints_[r.bed_id() + "/" + r.service()] = r;
      }},
      all_beds);
  // The simulator's ground truth says what the patient was scripted to do in each repetition.
  truth_reader_ = participant_->make_reader<sim::SimTruth>(
      topics::kSimTruth, {[this](const sim::SimTruth& t, const auto&) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (t.repetition() > 0) script_[t.repetition()] = t.behaviour();
      }},
      all_beds);
  // The writers are created on the first command: a watching station stays read-only, which DDS
  // Security's permissions for the monitoring role require (it may not even create a writer).
}

void SessionWatcher::on_state(const msg::SessionState& s) {
  std::lock_guard<std::mutex> lock(mutex_);
  // A station watching several beds compares each state with the previous one of the same bed:
  // one bed's change must not hide (or stand for) another's.
  auto previous = last_printed_.find(s.bed_id());
  const bool changed = previous == last_printed_.end() ||
                       s.repetition() != previous->second.repetition ||
                       s.aan_state() != previous->second.aan || s.phase() != previous->second.phase;
  have_state_ = true;
  state_ = s;
  last_printed_[s.bed_id()] = PrintedState{s.repetition(), s.aan_state(), s.phase()};
  if (changed && print_events_) {
    char line[200];
    std::snprintf(
        line, sizeof(line), "%-10s rep %2u/%-2u  %-10s  pos %5.1f mm  v %6.1f mm/s  pain %s",
        phase_name(s.phase()), s.repetition(), s.repetitions_total(), aan_name(s.aan_state()),
        s.end_effector_position_m() * 1e3, s.end_effector_velocity_m_s() * 1e3,
        s.pain() < 0 ? "-"
                     : std::to_string(std::lround(s.pain() * 10) / 10.0).substr(0, 4).c_str());
    print_line(all_beds_ ? "session " + s.bed_id() : "session", line);
  }
}

bool SessionWatcher::wait_for_services(const std::set<std::string>& services,
                                       std::chrono::milliseconds timeout, std::string& missing) {
  const auto end = SteadyClock::now() + timeout;
  for (;;) {
    missing.clear();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& s : services) {
        auto it = health_.find(bed_id_ + "/" + s);
        // Healthy means a recent heartbeat (the coordinator's watchdog allows 500 ms) saying so.
        if (it == health_.end() ||
            (it->second.state != msg::HEALTH_OK && it->second.state != msg::HEALTH_DEGRADED) ||
            SteadyClock::now() - it->second.last_seen > std::chrono::milliseconds(500)) {
          missing += (missing.empty() ? "" : ", ") + s;
        }
      }
    }
    if (missing.empty()) return true;
    if (SteadyClock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

namespace {
// A command from a fresh process must reach every reader, not only the first one discovered:
// wait for a first match, then until no new reader has matched for 300 ms (at most 3 s).
template <class W>
void wait_for_discovery(const W& writer) {
  writer.wait_for_matched(1, std::chrono::seconds(3));
  const auto give_up = SteadyClock::now() + std::chrono::seconds(3);
  int seen = writer.counters().matched.load();
  auto stable_since = SteadyClock::now();
  while (SteadyClock::now() < give_up &&
         SteadyClock::now() - stable_since < std::chrono::milliseconds(300)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const int now = writer.counters().matched.load();
    if (now != seen) {
      seen = now;
      stable_since = SteadyClock::now();
    }
  }
}
}  // namespace

std::string SessionWatcher::renew_if_unauthenticated(std::chrono::milliseconds older_than) {
  if (!participant_ || renewals_ >= kMaxRenewals) return "";
  const auto stuck = participant_->unauthenticated_peers(older_than);
  if (stuck.empty()) return "";
  std::string names;
  for (const auto& p : stuck)
    names += (names.empty() ? "" : ", ") +
             (p.identity.empty() ? dds::to_hex(p.participant) : p.identity);
  ++renewals_;
  close();
  open();
  return names;
}

void SessionWatcher::close() {
  // Not under mutex_: a callback running meanwhile takes it, and deleting its reader waits for it.
  heartbeat_reader_.reset();
  state_reader_.reset();
  event_reader_.reset();
  outcome_reader_.reset();
  safety_reader_.reset();
  truth_reader_.reset();
  endpoint_reader_.reset();
  control_writer_.reset();
  estop_writer_.reset();
  participant_.reset();
}

std::uint64_t SessionWatcher::send(msg::ControlCommand command, double value, msg::StimMode mode,
                                   msg::StimActivation activation) {
  if (!participant_) return 0;  // closed
  if (!control_writer_)
    control_writer_ = participant_->make_writer<msg::SessionControl>(topics::kSessionControl);
  wait_for_discovery(*control_writer_);
  msg::SessionControl c;
  c.command(command);
  c.value(value);
  c.stim_mode(mode);
  c.stim_activation(activation);
  char host[128] = {0};
  gethostname(host, sizeof(host) - 1);
  c.issuer(std::string("rehab-cli@") + host);
  const bool ok = control_writer_->write(c);
  control_writer_->wait_for_acks(std::chrono::seconds(2));
  return ok && control_writer_->counters().matched.load() > 0 ? c.sequence_number() : 0;
}

SessionWatcher::CommandAnswer SessionWatcher::send_confirmed(msg::ControlCommand command,
                                                             double value, msg::StimMode mode,
                                                             int attempts,
                                                             std::chrono::milliseconds wait,
                                                             msg::StimActivation activation) {
  const std::string me = dds::to_hex(participant_->guid_prefix());
  std::set<std::uint64_t> written;  // every write of this command: the answer may be to any of them
  for (int attempt = 0; attempt < attempts; ++attempt) {
    if (const auto seq = send(command, value, mode, activation)) written.insert(seq);
    const auto end = SteadyClock::now() + wait;
    while (SteadyClock::now() < end) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        for (const auto& a : answers_) {
          if (a.participant == me && a.command == command && written.count(a.sequence)) {
            return {true, a.verdict == msg::VERDICT_ACCEPTED, a.text};
          }
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  return {};
}

std::map<std::string, msg::EndpointReport> SessionWatcher::endpoint_reports() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<std::string, msg::EndpointReport> out;
  for (const auto& [key, r] : endpoints_) {
    if (r.bed_id() == bed_id_) out[r.service()] = r;
  }
  return out;
}

bool SessionWatcher::release_estop(std::string& report) {
  // Released once both bridges report it, in statuses stamped after the coordinator's answer. The
  // readers come first: matched (and, under DDS Security, their crypto tokens exchanged) while the
  // coordinator answers, not after it on a loaded host.
  std::atomic<std::int64_t> since{0};
  std::atomic<bool> stim_free{false}, robot_free{false};
  auto stim_reader = participant_->make_reader<msg::StimulatorStatus>(
      topics::kStimStatus, {[&](const msg::StimulatorStatus& s, const auto&) {
        const auto t = since.load();
        if (t != 0 && s.source_timestamp_ns() >= t && !s.estop_latched()) stim_free = true;
      }});
  auto robot_reader = participant_->make_reader<msg::RobotStatus>(
      topics::kRobotStatus, {[&](const msg::RobotStatus& s, const auto&) {
        const auto t = since.load();
        if (t != 0 && s.source_timestamp_ns() >= t && !s.estop_latched()) robot_free = true;
      }});
  // The bridges take a reset from their coordinator only: ask it.
  const auto answer =
      send_confirmed(msg::CMD_RELEASE_ESTOP, 0, msg::STIM_OFF, 3, std::chrono::seconds(3));
  if (!answer.answered) {
    report = "no answer from the coordinator of bed " + bed_id_ + " (sent 3 times, 3 s apart)";
    return false;
  }
  if (!answer.accepted) {
    report = answer.text;
    return false;
  }
  since = now_ns();
  const auto give_up = SteadyClock::now() + std::chrono::seconds(3);
  while (SteadyClock::now() < give_up && !(stim_free && robot_free)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const std::string said =
      answer.text.rfind("command: ", 0) == 0 ? answer.text.substr(9) : answer.text;  // for people
  report = said + "; stimulator " +
           (stim_free ? "released (confirmed)" : "NOT confirmed released") + ", robot " +
           (robot_free ? "released (confirmed)" : "NOT confirmed released");
  return stim_free && robot_free;
}

bool SessionWatcher::send_estop(bool engaged, const std::string& reason, std::string& report) {
  if (!participant_) {
    report = "not sent: the watcher has left the domain";
    return false;
  }
  if (!engaged) return release_estop(report);
  if (!estop_writer_)
    estop_writer_ = participant_->make_writer<msg::EmergencyStop>(topics::kEmergencyStop);
  // Write only once the estop readers of both actuator bridges have matched (the participants
  // that publish their status): a fresh process discovers its peers one by one, and a stop
  // written before a bridge matched would reach it only with discovery's delay. At most 3 s.
  using Prefix = eprosima::fastrtps::rtps::GuidPrefix_t;
  std::mutex prefix_mutex;
  std::optional<Prefix> stim_participant, robot_participant;
  const auto prefix_of = [](const dds::fdds::SampleInfo& info) {
    return eprosima::fastrtps::rtps::iHandle2GUID(info.publication_handle).guidPrefix;
  };
  // An engaged stop counts only once both actuators report their safe state in a status stamped
  // after the stop.
  std::atomic<std::int64_t> t_write{0};
  std::atomic<bool> stim_safe{false}, robot_safe{false};
  auto stim_reader = participant_->make_reader<msg::StimulatorStatus>(
      topics::kStimStatus, {[&](const msg::StimulatorStatus& s, const dds::fdds::SampleInfo& info) {
        {
          std::lock_guard<std::mutex> lock(prefix_mutex);
          stim_participant = prefix_of(info);
        }
        if (t_write.load() == 0 || s.source_timestamp_ns() < t_write.load() || s.armed()) return;
        bool zero = true;
        for (const auto& o : s.outputs()) zero = zero && o.amplitude() == 0;
        if (zero) stim_safe = true;
      }});
  auto robot_reader = participant_->make_reader<msg::RobotStatus>(
      topics::kRobotStatus, {[&](const msg::RobotStatus& s, const dds::fdds::SampleInfo& info) {
        {
          std::lock_guard<std::mutex> lock(prefix_mutex);
          robot_participant = prefix_of(info);
        }
        if (t_write.load() == 0 || s.source_timestamp_ns() < t_write.load()) return;
        if (s.mode() == msg::ROBOT_SAFE && !s.armed()) robot_safe = true;
      }});
  const auto bridges_matched = [&] {
    std::lock_guard<std::mutex> lock(prefix_mutex);
    return stim_participant && robot_participant &&
           estop_writer_->matched_participant(*stim_participant) &&
           estop_writer_->matched_participant(*robot_participant);
  };
  const auto match_deadline = SteadyClock::now() + std::chrono::seconds(3);
  while (engaged && !bridges_matched() && SteadyClock::now() < match_deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  if (!engaged) wait_for_discovery(*estop_writer_);
  msg::EmergencyStop e;
  e.engaged(engaged);
  char host[128] = {0};
  gethostname(host, sizeof(host) - 1);
  e.issuer(std::string("rehab-cli@") + host);
  e.reason(reason);
  t_write = now_ns();
  e.source_timestamp_ns(t_write.load());
  const bool ok = estop_writer_->write(e);
  if (!engaged) {
    estop_writer_->wait_for_acks(std::chrono::seconds(2));
    report = std::to_string(estop_writer_->counters().matched.load()) +
             " readers acknowledged the reset";
    return ok && estop_writer_->counters().matched.load() > 0;
  }
  // Until both bridges confirm, the same stop is written again 25, 50, 100, ... ms later: a bridge
  // whose secure handshake with this fresh writer has not finished on its side drops the first
  // sample, and the reliable protocol would repair it only at the writer's next heartbeat (about a
  // second later). The stop is latched, so taking it twice changes nothing. (This process's own
  // status readers may confirm late for the same reason: hence the backing off.)
  const auto give_up = SteadyClock::now() + std::chrono::seconds(3);
  auto gap = std::chrono::milliseconds(25);
  auto next_write = SteadyClock::now() + gap;
  int writes = 1;
  while (SteadyClock::now() < give_up && !(stim_safe && robot_safe)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    if (SteadyClock::now() >= next_write && !(stim_safe && robot_safe)) {
      estop_writer_->write(e);
      ++writes;
      gap *= 2;
      next_write = SteadyClock::now() + gap;
    }
  }
  // The stop was written as soon as the bridges matched; before leaving, let every other reader
  // (the coordinator, the recorder, a monitoring station) discover this writer and take the
  // latched sample, or a reader still discovering it (a secured handshake takes a while) would
  // never hear of the stop: until every emergency-stop reader of the bed's services lists this
  // participant as matched in its endpoint report (at most 3 s more), then their acknowledgements.
  const std::string me = dds::to_hex(participant_->guid_prefix());
  const auto bed_readers_matched = [&] {
    for (const auto& [service, r] : endpoint_reports()) {
      for (const auto& ep : r.endpoints()) {
        if (ep.writer() || ep.topic() != topics::kEmergencyStop.name) continue;
        if (std::find(ep.matched().begin(), ep.matched().end(), me) == ep.matched().end())
          return false;
      }
    }
    return true;
  };
  const auto readers_deadline = SteadyClock::now() + std::chrono::seconds(3);
  while (!bed_readers_matched() && SteadyClock::now() < readers_deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  wait_for_discovery(*estop_writer_);
  estop_writer_->wait_for_acks(std::chrono::seconds(1));
  report =
      std::string("stimulator ") + (stim_safe ? "at 0 (confirmed)" : "NOT confirmed") + ", robot " +
      (robot_safe ? "SAFE (confirmed)" : "NOT confirmed") +
      (writes > 1 ? " (written " + std::to_string(writes) + " times before both confirmed)" : "");
  return ok && stim_safe && robot_safe;
}

msg::SessionPhase SessionWatcher::phase() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return have_state_ ? state_.phase() : msg::PHASE_IDLE;
}
bool SessionWatcher::have_state() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return have_state_;
}
msg::SessionState SessionWatcher::state() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return state_;
}
std::vector<msg::RepetitionOutcome> SessionWatcher::outcomes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return outcomes_;
}
std::map<std::string, ServiceHealth> SessionWatcher::health() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return health_;
}
std::string SessionWatcher::recording_path() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return recording_path_;
}

std::string SessionWatcher::script_of(const msg::RepetitionOutcome& o) const {
  if (o.target_state() != msg::AAN_NONE) return aan_name(o.target_state());
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = script_.find(o.repetition());
  return it == script_.end() ? "-" : it->second;
}

void SessionWatcher::print_summary() const {
  const auto outs = outcomes();
  const auto fmt = [](double v) {
    char b[16];
    if (v < 0) return std::string("     -");
    std::snprintf(b, sizeof(b), "%6.2f", v);
    return std::string(b);
  };
  std::printf("\nPer-repetition summary (times in s from the repetition start)\n");
  std::printf(
      " rep  script              final state  trigger  FES on  Mech on  complete  RoM mm  peak "
      "pain\n");
  for (const auto& o : outs) {
    std::printf(" %3u  %-18s  %-11s  %s  %s  %s    %s  %6.1f  %s\n", o.repetition(),
                script_of(o).c_str(), aan_name(o.final_state()), fmt(o.trigger_time_s()).c_str(),
                fmt(o.fes_onset_s()).c_str(), fmt(o.mech_onset_s()).c_str(),
                fmt(o.completion_time_s()).c_str(), o.range_of_motion_m() * 1e3,
                fmt(o.peak_pain()).c_str());
  }
  std::map<std::string, int> counts;
  for (const auto& o : outs) counts[aan_name(o.final_state())]++;
  std::printf(" final states:");
  for (const auto& [k, v] : counts) std::printf("  %s %d", k.c_str(), v);
  std::printf("\n");
  // Every service whose heartbeat reached this monitor, per bed: a station must hear all of them
  // (a reader holding too few keys had silently dropped the heartbeats of some).
  std::map<std::string, std::vector<std::string>> heard;
  for (const auto& [key, h] : health()) {
    const auto slash = key.find('/');
    heard[key.substr(0, slash)].push_back(key.substr(slash + 1));
  }
  for (const auto& [bed, services] : heard) {
    std::string names;
    for (const auto& s : services) names += (names.empty() ? "" : " ") + s;
    std::printf(" heartbeats heard from bed %s: %zu services: %s\n", bed.c_str(), services.size(),
                names.c_str());
  }
  std::fflush(stdout);
}

}  // namespace rehab::launch
