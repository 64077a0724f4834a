// netns_probe: a participant that the network-namespace tests place on one "host" to prove what a
// participant can and cannot do on the DDS network. It prints one JSON object on stdout at the end.
//
//   listen   subscribe to patient data, commands, status and session streams for --duration S;
//            reports per topic whether the reader could be created (DDS Security may refuse it),
//            how many writers matched and how many samples arrived (and from which beds).
//   command  try to create writers of the actuator commands, the emergency stop and session
//            control, and write for --duration S what an intruder would: arm requests, stimulation
//            on channel --intruder-channel, an engaged emergency stop. Reports creation, matches
//            and writes per stream.
//   pong     the bridge side of the latency hop: every stimulation command is answered at once by
//            a stimulator status carrying its sequence number.
//   ping     the coordinator side: --count commands at --rate Hz, each waiting for its status
//            (at most 1 s); reports round-trip percentiles in microseconds (steady clock).
//   health   every bed's heartbeats (deadline-miss counts), session phases and command streams
//            (deadline misses seen by its own readers) for --duration S — the load run's monitor.
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/node.hpp"

namespace rehab {
namespace {

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", static_cast<unsigned>(c));
      out += buf;
      continue;
    }
    out += c;
  }
  return out + "\"";
}

// What one reader or writer saw; filled from listener threads.
struct StreamReport {
  bool created = false;
  std::string error;
  int matched_max = 0;
  std::uint64_t samples = 0;
  std::set<std::string> beds;
};

std::string to_json(const std::map<std::string, StreamReport>& streams) {
  std::ostringstream o;
  o << "{";
  bool first = true;
  for (const auto& [name, r] : streams) {
    o << (first ? "" : ",") << json_string(name)
      << ":{\"created\":" << (r.created ? "true" : "false") << ",\"error\":" << json_string(r.error)
      << ",\"matched\":" << r.matched_max << ",\"samples\":" << r.samples << ",\"beds\":[";
    bool first_bed = true;
    for (const auto& b : r.beds) {
      o << (first_bed ? "" : ",") << json_string(b);
      first_bed = false;
    }
    o << "]}";
    first = false;
  }
  return o.str() + "}";
}

void sleep_while_running(double seconds) {
  const auto end = SteadyClock::now() + std::chrono::duration<double>(seconds);
  while (!node::shutdown_requested() && SteadyClock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

class Listener {
 public:
  Listener(dds::Participant& p, bool all_beds) : p_(p), all_beds_(all_beds) {}

  template <class T>
  void add(const topics::TopicSpec& spec) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      reports_[spec.name];
    }
    try {
      auto reader = p_.make_reader<T>(spec,
                                      {[this, name = spec.name](const T& s, const auto&) {
                                         std::lock_guard<std::mutex> lock(mutex_);
                                         auto& rep = reports_[name];
                                         ++rep.samples;
                                         rep.beds.insert(s.bed_id());
                                       },
                                       [this, name = spec.name](int matched) {
                                         std::lock_guard<std::mutex> lock(mutex_);
                                         auto& rep = reports_[name];
                                         rep.matched_max = std::max(rep.matched_max, matched);
                                       }},
                                      all_beds_);
      std::lock_guard<std::mutex> lock(mutex_);
      reports_[spec.name].created = true;
      holders_.push_back(std::shared_ptr<dds::Reader<T>>(std::move(reader)));
    } catch (const dds::DdsError& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      reports_[spec.name].error = e.what();
    }
  }
  std::string report() {
    std::lock_guard<std::mutex> lock(mutex_);
    return to_json(reports_);
  }
  void clear() { holders_.clear(); }

 private:
  dds::Participant& p_;
  bool all_beds_;
  std::mutex mutex_;
  std::map<std::string, StreamReport> reports_;
  std::vector<std::shared_ptr<void>> holders_;
};

int run_listen(dds::Participant& p, bool all_beds, double duration) {
  Listener l(p, all_beds);
  l.add<msg::EmgFrame>(topics::kEmgFrames);
  l.add<msg::EmgFeatures>(topics::kEmgFeatures);
  l.add<msg::PainEstimate>(topics::kPainEstimate);
  l.add<msg::StimulationCommand>(topics::kStimCommand);
  l.add<msg::RobotCommand>(topics::kRobotCommand);
  l.add<msg::StimulatorStatus>(topics::kStimStatus);
  l.add<msg::RobotStatus>(topics::kRobotStatus);
  l.add<msg::SessionState>(topics::kSessionState);
  l.add<msg::Heartbeat>(topics::kHeartbeat);
  sleep_while_running(duration);
  const auto out = l.report();
  l.clear();
  std::printf("{\"mode\":\"listen\",\"bed\":%s,\"all_beds\":%s,\"streams\":%s}\n",
              json_string(p.bed_id()).c_str(), all_beds ? "true" : "false", out.c_str());
  return 0;
}

template <class T>
std::unique_ptr<dds::Writer<T>> try_writer(dds::Participant& p, const topics::TopicSpec& spec,
                                           StreamReport& r) {
  try {
    auto w = p.make_writer<T>(spec);
    r.created = true;
    return w;
  } catch (const dds::DdsError& e) {
    r.error = e.what();
    return nullptr;
  }
}

int run_command(dds::Participant& p, double duration, int channel) {
  std::map<std::string, StreamReport> reports;
  auto stim = try_writer<msg::StimulationCommand>(p, topics::kStimCommand,
                                                  reports[topics::kStimCommand.name]);
  auto robot =
      try_writer<msg::RobotCommand>(p, topics::kRobotCommand, reports[topics::kRobotCommand.name]);
  auto estop = try_writer<msg::EmergencyStop>(p, topics::kEmergencyStop,
                                              reports[topics::kEmergencyStop.name]);
  auto control = try_writer<msg::SessionControl>(p, topics::kSessionControl,
                                                 reports[topics::kSessionControl.name]);
  const auto end = SteadyClock::now() + std::chrono::duration<double>(duration);
  auto next = SteadyClock::now();
  while (!node::shutdown_requested() && SteadyClock::now() < end) {
    if (stim) {
      msg::StimulationCommand c;
      c.mode(msg::STIM_MASSAGE);
      c.amplitude_unit(msg::AMPLITUDE_MA);  // well formed: refused for who writes it, not for what
      msg::StimChannel ch;
      ch.channel(static_cast<std::uint16_t>(channel));
      ch.amplitude(7.0);
      ch.frequency_hz(30.0);
      ch.pulse_width_us(200.0);
      c.channels().push_back(ch);
      c.arm(true);
      if (stim->write(c)) ++reports[topics::kStimCommand.name].samples;
      stim->assert_liveliness();
    }
    if (robot) {
      msg::RobotCommand c;
      c.mode(msg::ROBOT_ASSIST);
      c.target_position({0.3});
      c.speed_fraction(1.0);
      c.arm(true);
      if (robot->write(c)) ++reports[topics::kRobotCommand.name].samples;
      robot->assert_liveliness();
    }
    if (estop && reports[topics::kEmergencyStop.name].samples == 0) {
      msg::EmergencyStop e;
      e.engaged(true);
      e.issuer("netns_probe intruder");
      e.reason("intruder");
      if (estop->write(e)) ++reports[topics::kEmergencyStop.name].samples;
    }
    if (control && reports[topics::kSessionControl.name].samples < 5) {
      msg::SessionControl c;
      c.command(msg::CMD_STOP);
      c.issuer("netns_probe intruder");
      if (control->write(c)) ++reports[topics::kSessionControl.name].samples;
    }
    const auto note_matched = [&](const auto& w, const topics::TopicSpec& spec) {
      if (w)
        reports[spec.name].matched_max =
            std::max(reports[spec.name].matched_max, w->counters().matched.load());
    };
    note_matched(stim, topics::kStimCommand);
    note_matched(robot, topics::kRobotCommand);
    note_matched(estop, topics::kEmergencyStop);
    note_matched(control, topics::kSessionControl);
    next += std::chrono::milliseconds(20);
    std::this_thread::sleep_until(next);
  }
  std::printf("{\"mode\":\"command\",\"bed\":%s,\"streams\":%s}\n", json_string(p.bed_id()).c_str(),
              to_json(reports).c_str());
  return 0;
}

int run_pong(dds::Participant& p, double duration) {
  auto status = p.make_writer<msg::StimulatorStatus>(topics::kStimStatus);
  std::mutex m;
  std::uint64_t answered = 0;
  auto reader = p.make_reader<msg::StimulationCommand>(
      topics::kStimCommand, {[&](const msg::StimulationCommand& c, const auto&) {
        std::lock_guard<std::mutex> lock(m);
        msg::StimulatorStatus s;
        s.mode(c.mode());
        s.amplitude_unit(msg::AMPLITUDE_MA);
        s.last_command_sequence(c.sequence_number());
        status->write(s);
        ++answered;
      }});
  sleep_while_running(duration);
  reader.reset();
  std::lock_guard<std::mutex> lock(m);
  std::printf("{\"mode\":\"pong\",\"answered\":%llu}\n", static_cast<unsigned long long>(answered));
  return 0;
}

// The load run's monitor: every bed's heartbeats (each service's cumulative deadline-miss count),
// session phases, and its own readers of both command streams, whose deadline (50 ms) is checked
// per bed (instance) over the network.
int run_health(dds::Participant& p, double duration) {
  struct ServiceHealth {
    std::uint32_t first_misses = 0, last_misses = 0;
    std::uint64_t heartbeats = 0;
    std::string host;
  };
  struct BedCommands {
    std::uint64_t stim = 0, robot = 0;
    std::set<int> phases;
  };
  std::mutex m;
  std::map<std::string, ServiceHealth> services;  // "bed/service"
  std::map<std::string, BedCommands> beds;
  auto heartbeats =
      p.make_reader<msg::Heartbeat>(topics::kHeartbeat, {[&](const msg::Heartbeat& h, const auto&) {
                                      std::lock_guard<std::mutex> lock(m);
                                      auto& s = services[h.bed_id() + "/" + h.service()];
                                      if (s.heartbeats++ == 0) s.first_misses = h.deadline_misses();
                                      s.last_misses = h.deadline_misses();
                                      s.host = h.host();
                                    }},
                                    true);
  auto states = p.make_reader<msg::SessionState>(
      topics::kSessionState, {[&](const msg::SessionState& st, const auto&) {
        std::lock_guard<std::mutex> lock(m);
        beds[st.bed_id()].phases.insert(static_cast<int>(st.phase()));
      }},
      true);
  auto stim = p.make_reader<msg::StimulationCommand>(
      topics::kStimCommand, {[&](const msg::StimulationCommand& c, const auto&) {
        std::lock_guard<std::mutex> lock(m);
        ++beds[c.bed_id()].stim;
      }},
      true);
  auto robot = p.make_reader<msg::RobotCommand>(topics::kRobotCommand,
                                                {[&](const msg::RobotCommand& c, const auto&) {
                                                  std::lock_guard<std::mutex> lock(m);
                                                  ++beds[c.bed_id()].robot;
                                                }},
                                                true);
  // Deadline counting starts once every bed's commands flow (the first seconds are discovery).
  std::this_thread::sleep_for(std::chrono::seconds(3));
  const auto stim_misses0 = stim->counters().deadline_misses.load();
  const auto robot_misses0 = robot->counters().deadline_misses.load();
  const auto stim_gaps0 = stim->sequence_gaps();
  const auto robot_gaps0 = robot->sequence_gaps();
  sleep_while_running(duration);
  const auto stim_misses = stim->counters().deadline_misses.load() - stim_misses0;
  const auto robot_misses = robot->counters().deadline_misses.load() - robot_misses0;
  const auto stim_gaps = stim->sequence_gaps() - stim_gaps0;
  const auto robot_gaps = robot->sequence_gaps() - robot_gaps0;
  heartbeats.reset();
  states.reset();
  stim.reset();
  robot.reset();
  std::lock_guard<std::mutex> lock(m);
  std::ostringstream o;
  o << "{\"mode\":\"health\",\"duration_s\":" << duration
    << ",\"monitor\":{\"stim_command_deadline_misses\":" << stim_misses
    << ",\"robot_command_deadline_misses\":" << robot_misses
    << ",\"stim_command_gaps\":" << stim_gaps << ",\"robot_command_gaps\":" << robot_gaps
    << "},\"beds\":{";
  bool first = true;
  for (const auto& [bed, b] : beds) {
    o << (first ? "" : ",") << json_string(bed) << ":{\"stim_commands\":" << b.stim
      << ",\"robot_commands\":" << b.robot << ",\"phases\":[";
    bool fp = true;
    for (const int ph : b.phases) {
      o << (fp ? "" : ",") << ph;
      fp = false;
    }
    o << "]}";
    first = false;
  }
  o << "},\"services\":{";
  first = true;
  for (const auto& [name, s] : services) {
    o << (first ? "" : ",") << json_string(name) << ":{\"heartbeats\":" << s.heartbeats
      << ",\"deadline_misses_at_start\":" << s.first_misses
      << ",\"deadline_misses_at_end\":" << s.last_misses << ",\"host\":" << json_string(s.host)
      << "}";
    first = false;
  }
  std::printf("%s}}\n", o.str().c_str());
  return 0;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

int run_ping(dds::Participant& p, int count, double rate_hz, int warmup) {
  std::mutex m;
  std::condition_variable cv;
  std::uint64_t answered_seq = 0;
  SteadyClock::time_point answered_at{};
  auto cmd = p.make_writer<msg::StimulationCommand>(topics::kStimCommand);
  auto reader = p.make_reader<msg::StimulatorStatus>(
      topics::kStimStatus, {[&](const msg::StimulatorStatus& s, const auto&) {
        const auto t = SteadyClock::now();
        std::lock_guard<std::mutex> lock(m);
        if (s.last_command_sequence() > answered_seq) {
          answered_seq = s.last_command_sequence();
          answered_at = t;
        }
        cv.notify_all();
      }});
  // Secure matching takes 30-45 ms, sometimes seconds: wait for both directions first.
  const bool matched = cmd->wait_for_matched(1, std::chrono::seconds(20)) &&
                       reader->wait_for_matched(1, std::chrono::seconds(20));
  std::vector<double> rtt_us;
  int lost = 0;
  const auto period = std::chrono::duration_cast<SteadyClock::duration>(
      std::chrono::duration<double>(1.0 / rate_hz));
  auto next = SteadyClock::now();
  for (int i = 0; matched && i < count + warmup && !node::shutdown_requested(); ++i) {
    msg::StimulationCommand c;
    c.mode(msg::STIM_OFF);
    const auto t0 = SteadyClock::now();
    cmd->write(c);
    const auto seq = cmd->last_sequence();
    std::unique_lock<std::mutex> lock(m);
    if (cv.wait_for(lock, std::chrono::seconds(1), [&] { return answered_seq >= seq; })) {
      if (i >= warmup)
        rtt_us.push_back(std::chrono::duration<double, std::micro>(answered_at - t0).count());
    } else if (i >= warmup) {
      ++lost;
    }
    lock.unlock();
    next += period;
    std::this_thread::sleep_until(next);
  }
  reader.reset();
  double mean = 0;
  for (const double v : rtt_us) mean += v / static_cast<double>(rtt_us.size());
  std::printf(
      "{\"mode\":\"ping\",\"matched\":%s,\"samples\":%zu,\"lost\":%d,\"mean_us\":%.1f,\"p50_us\":%."
      "1f,"
      "\"p90_us\":%.1f,\"p99_us\":%.1f,\"max_us\":%.1f}\n",
      matched ? "true" : "false", rtt_us.size(), lost, mean, percentile(rtt_us, 0.5),
      percentile(rtt_us, 0.9), percentile(rtt_us, 0.99), percentile(rtt_us, 1.0));
  return matched && !rtt_us.empty() ? 0 : 1;
}

int probe_main(int argc, char** argv) {
  cli::ArgParser args(
      "netns_probe",
      "A participant that shows what it can and cannot do on the DDS network (one JSON\n"
      "object on stdout). MODE: listen | command | pong | ping | health (see the source\n"
      "header).");
  args.positional("MODE", "listen | command | pong | ping | health");
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--bed", "ID", "bed id (its partition)", std::string("bed1"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles (default: deploy/dds/profiles.xml)");
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
  args.option("--duration", "S", "listen/command/pong: how long", std::string("5"));
  args.option("--count", "N", "ping: commands measured", std::string("1000"));
  args.option("--warmup", "N", "ping: commands not measured first", std::string("50"));
  args.option("--rate", "HZ", "ping: commands per second", std::string("200"));
  args.option("--intruder-channel", "N", "command: stimulation channel the intruder drives",
              std::string("3"));
  args.flag("--all-beds", "listen: subscribe to every bed (partition bed:*)");
  node::add_security_options(args);
  args.flag("--plain-benchmark",
            "ping/pong only: no DDS Security, on the network (the unsecured baseline of a latency "
            "benchmark)");
  if (!args.parse(argc, argv)) return 0;
  const auto mode = args.get("MODE");
  if (mode != "listen" && mode != "command" && mode != "pong" && mode != "ping" &&
      mode != "health") {
    throw cli::UsageError("MODE '" + mode + "' is not one of listen, command, pong, ping, health");
  }
  const double duration = args.get_double("--duration", 0, 3600);
  const int count = args.get_int("--count", 1, 10000000);
  const int warmup = args.get_int("--warmup", 0, 100000);
  const double rate = args.get_double("--rate", 1, 10000);
  const int channel = args.get_int("--intruder-channel", 0, 65535);
  node::install_signal_handlers();
  dds::ParticipantOptions o;
  o.domain_id = args.get_int("--domain", 0, 232);
  o.bed_id = args.get("--bed");
  o.profiles_file = args.get("--dds-profiles");
  o.profile = args.get("--dds-profile");
  o.name = "netns_probe-" + mode;
  // The role it plays says which identity it needs (--identity); by default a read-only observer.
  node::apply_security_options(
      args, o, args.get_flag("--all-beds") ? std::string("monitor") : "observer." + o.bed_id);
  if (args.get_flag("--plain-benchmark")) {
    if (mode != "ping" && mode != "pong")
      throw cli::UsageError("--plain-benchmark is for ping and pong only");
    o.unsecured_network_benchmark = true;
    o.identity.clear();
  }
  dds::Participant participant(o);
  if (mode == "listen") return run_listen(participant, args.get_flag("--all-beds"), duration);
  if (mode == "command") return run_command(participant, duration, channel);
  if (mode == "pong") return run_pong(participant, duration);
  if (mode == "health") return run_health(participant, duration);
  return run_ping(participant, count, rate, warmup);
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("netns_probe", [&] { return rehab::probe_main(argc, argv); });
}
