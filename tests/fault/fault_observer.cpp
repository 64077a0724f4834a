// fault_observer: a read-only participant of one bed that logs every actuator command and status
// sample as one JSON line, stamped with its receive time (CLOCK_REALTIME ns, the clock of every
// source timestamp). The fault tests measure the time to the safe state from this log.
//
// One line per sample or DDS event; `rx_ns` is the receive time, `src_ns` the sample's own
// source timestamp:
//   {"topic":"stim_status","rx_ns":…,"src_ns":…,"seq":…,"mode":"STIM_FES","armed":true,
//    "outputs":[30,0,0,0],"last_cmd":…,"reason":"…"}
//   {"topic":"robot_status","rx_ns":…,"src_ns":…,"seq":…,"mode":"ROBOT_HOLD","armed":false,
//    "last_cmd":…,"reason":"…"}
//   {"topic":"stim_cmd","rx_ns":…,"src_ns":…,"seq":…,"mode":"STIM_FES","arm":false,"amplitudes":[0,30],"repetition":1}
//   {"topic":"robot_cmd","rx_ns":…,"src_ns":…,"seq":…,"mode":"ROBOT_RESIST","arm":false,"repetition":1}
//   {"topic":"estop","rx_ns":…,"src_ns":…,"seq":…,"engaged":true,"issuer":"…"}
//   {"topic":"safety","rx_ns":…,"src_ns":…,"seq":…,"kind":5,"source":"robot_bridge","subject":"…","reason":"…"}
//   {"topic":"session","rx_ns":…,"src_ns":…,"seq":…,"phase":4,"repetition":2,"reason":"…"}
//   {"topic":"heartbeat","rx_ns":…,"src_ns":…,"seq":…,"service":"…","state":1,"pid":…,"deadline_misses":…,"samples_lost":…}
// Non-finite numbers are written NaN / Infinity / -Infinity (as Python's json reads them).
//   {"topic":"event","rx_ns":…,"stream":"robot_cmd","kind":"matched"|"liveliness"|"deadline","count":…}
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <mutex>
#include <thread>

#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/node.hpp"

namespace rehab {
namespace {

std::int64_t realtime_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

const char* stim_mode_name(msg::StimMode m) {
  switch (m) {
    case msg::STIM_OFF:
      return "STIM_OFF";
    case msg::STIM_PAIN_RELIEF:
      return "STIM_PAIN_RELIEF";
    case msg::STIM_MASSAGE:
      return "STIM_MASSAGE";
    case msg::STIM_RELAX:
      return "STIM_RELAX";
    case msg::STIM_FES:
      return "STIM_FES";
  }
  return "STIM_UNKNOWN";
}

const char* robot_mode_name(msg::RobotMode m) {
  switch (m) {
    case msg::ROBOT_HOLD:
      return "ROBOT_HOLD";
    case msg::ROBOT_RESIST:
      return "ROBOT_RESIST";
    case msg::ROBOT_ASSIST:
      return "ROBOT_ASSIST";
    case msg::ROBOT_RETURN_TO_START:
      return "ROBOT_RETURN_TO_START";
    case msg::ROBOT_SAFE:
      return "ROBOT_SAFE";
  }
  return "ROBOT_UNKNOWN";
}

// Builds one JSON line in a fixed buffer (no allocation per sample) and writes it whole, so
// lines from the listener threads of different readers never interleave.
class LineLog {
 public:
  explicit LineLog(std::FILE* out) : out_(out) {}

  class Line {
   public:
    explicit Line(LineLog& log) : log_(log), lock_(log.mutex_) {}
    ~Line() {
      // The content stops short of kCapacity, so the closing brace always fits.
      std::memcpy(log_.buffer_ + used_, "}\n", 2);
      std::fwrite(log_.buffer_, 1, used_ + 2, log_.out_);
      // Flushed per line: the test driver reads the log while the deployment runs.
      std::fflush(log_.out_);
    }
    // A number; non-finite values as Python's json module writes and reads them.
    Line& number(double v) {
      if (std::isnan(v)) return append("NaN");
      if (std::isinf(v)) return append(v > 0 ? "Infinity" : "-Infinity");
      return format("%.17g", v);
    }
    Line& append(const char* text) {
      const std::size_t n = std::strlen(text);
      if (used_ + n <= kContent) {
        std::memcpy(log_.buffer_ + used_, text, n);
        used_ += n;
      }
      return *this;
    }
    template <class... A>
    Line& format(const char* fmt, A... a) {
      const int n = std::snprintf(log_.buffer_ + used_, kContent + 1 - used_, fmt, a...);
      if (n > 0) used_ = std::min(kContent, used_ + static_cast<std::size_t>(n));
      return *this;
    }
    // A JSON string with quotes, backslashes and control characters escaped; long values are cut
    // so the line stays valid JSON.
    Line& string(const char* key, const std::string& value) {
      format(",\"%s\":\"", key);
      const std::size_t n = std::min(value.size(), kMaxString);
      for (std::size_t i = 0; i < n; ++i) {
        const char c = value[i];
        if (c == '"' || c == '\\') {
          const char esc[3] = {'\\', c, 0};
          append(esc);
        } else if (static_cast<unsigned char>(c) < 0x20) {
          format("\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
        } else {
          const char one[2] = {c, 0};
          append(one);
        }
      }
      return append("\"");
    }

   private:
    LineLog& log_;
    std::lock_guard<std::mutex> lock_;
    std::size_t used_ = 0;
  };

  static constexpr std::size_t kCapacity = 4096;
  static constexpr std::size_t kContent = kCapacity - 2;  // room for "}\n"
  static constexpr std::size_t kMaxString = 512;          // characters of a string field

 private:
  std::FILE* out_;
  std::mutex mutex_;
  char buffer_[kCapacity];
};

// The start of every line: topic and the two times.
LineLog::Line& head(LineLog::Line& l, const char* topic, std::int64_t rx_ns, std::int64_t src_ns,
                    unsigned long long seq) {
  return l.format("{\"topic\":\"%s\",\"rx_ns\":%lld,\"src_ns\":%lld,\"seq\":%llu", topic,
                  static_cast<long long>(rx_ns), static_cast<long long>(src_ns), seq);
}

void event(LineLog& log, const char* stream, const char* kind, long long count) {
  LineLog::Line l(log);
  l.format("{\"topic\":\"event\",\"rx_ns\":%lld,\"stream\":\"%s\",\"kind\":\"%s\",\"count\":%lld",
           static_cast<long long>(realtime_ns()), stream, kind, count);
}

template <class T>
typename dds::Reader<T>::Callbacks callbacks(
    LineLog& log, const char* stream, std::function<void(const T&, std::int64_t)> on_sample) {
  typename dds::Reader<T>::Callbacks cb;
  cb.on_data = [on_sample](const T& s, const auto&) { on_sample(s, realtime_ns()); };
  cb.on_matched = [&log, stream](int n) { event(log, stream, "matched", n); };
  cb.on_deadline_missed = [&log, stream](std::uint32_t total) {
    event(log, stream, "deadline", total);
  };
  cb.on_liveliness_changed = [&log, stream](int alive, bool lost) {
    event(log, stream, lost ? "liveliness_lost" : "liveliness_alive", alive);
  };
  return cb;
}

int run(int argc, char** argv) {
  cli::ArgParser args(
      "fault_observer",
      "Log every robot/stimulator command and status, safety event, session state and\n"
      "heartbeat sample of one bed as JSON lines\n"
      "with its receive time (CLOCK_REALTIME ns). Stops on SIGTERM/SIGINT or after\n"
      "--duration.");
  args.required("--domain", "N", "DDS domain id");
  args.required("--bed", "ID", "bed (session) id");
  args.option("--out", "FILE", "where to write the JSON lines ('-' = stdout)", std::string("-"));
  args.option("--duration", "S", "stop after S seconds (0 = until SIGTERM)", std::string("0"));
  args.option("--dds-profiles", "FILE", "Fast DDS XML profiles (default: deploy/dds/profiles.xml)");
  args.option("--dds-profile", "NAME", "participant profile", std::string("rehab_participant"));
  node::add_security_options(args);
  if (!args.parse(argc, argv)) return 0;
  dds::ParticipantOptions po;
  po.domain_id = args.get_int("--domain", 0, 232);
  po.bed_id = args.get("--bed");
  cli::check_bed_id(po.bed_id);
  // A read-only observer of the bed (DDS Security identity observer.<bed> unless --identity).
  node::apply_security_options(args, po, "observer." + po.bed_id);
  po.profiles_file = args.get("--dds-profiles");
  po.profile = args.get("--dds-profile");
  po.name = "fault_observer@" + po.bed_id;
  // Started after faults of earlier cells: never on a dead process's shared-memory port.
  po.no_shared_memory = true;
  const double duration_s = args.get_double("--duration", 0, 1e6);
  const auto out_name = args.get("--out");
  std::FILE* out = stdout;
  if (out_name != "-") {
    out = std::fopen(out_name.c_str(), "w");
    if (out == nullptr)
      throw std::runtime_error("--out: cannot open '" + out_name + "': " + std::strerror(errno));
  }
  node::install_signal_handlers();
  LineLog log(out);

  dds::Participant participant(po);
  auto stim_status = participant.make_reader<msg::StimulatorStatus>(
      topics::kStimStatus,
      callbacks<msg::StimulatorStatus>(
          log, "stim_status", [&](const msg::StimulatorStatus& s, std::int64_t rx) {
            LineLog::Line l(log);
            head(l, "stim_status", rx, s.source_timestamp_ns(), s.sequence_number());
            l.format(",\"mode\":\"%s\",\"armed\":%s,\"outputs\":[", stim_mode_name(s.mode()),
                     s.armed() ? "true" : "false");
            for (std::size_t i = 0; i < s.outputs().size(); ++i) {
              if (i > 0) l.append(",");
              l.number(s.outputs()[i].amplitude());
            }
            l.format("],\"last_cmd\":%llu,\"estop_latched\":%s,\"foreign\":%u,\"ceiling\":[",
                     static_cast<unsigned long long>(s.last_command_sequence()),
                     s.estop_latched() ? "true" : "false",
                     static_cast<unsigned>(s.foreign_samples()));
            for (std::size_t i = 0; i < s.amplitude_ceiling().size(); ++i) {
              if (i > 0) l.append(",");
              l.number(s.amplitude_ceiling()[i]);
            }
            l.append("],\"frequencies\":[");
            for (std::size_t i = 0; i < s.outputs().size(); ++i) {
              if (i > 0) l.append(",");
              l.number(s.outputs()[i].frequency_hz());
            }
            l.append("],\"pulse_widths\":[");
            for (std::size_t i = 0; i < s.outputs().size(); ++i) {
              if (i > 0) l.append(",");
              l.number(s.outputs()[i].pulse_width_us());
            }
            l.append("]");
            l.string("reason", s.safe_reason());
          }));
  auto robot_status = participant.make_reader<msg::RobotStatus>(
      topics::kRobotStatus,
      callbacks<
          msg::RobotStatus>(log, "robot_status", [&](const msg::RobotStatus& s, std::int64_t rx) {
        LineLog::Line l(log);
        head(l, "robot_status", rx, s.source_timestamp_ns(), s.sequence_number());
        l.format(
            ",\"mode\":\"%s\",\"armed\":%s,\"last_cmd\":%llu,\"estop_latched\":%s,\"foreign\":%u",
            robot_mode_name(s.mode()), s.armed() ? "true" : "false",
            static_cast<unsigned long long>(s.last_command_sequence()),
            s.estop_latched() ? "true" : "false", static_cast<unsigned>(s.foreign_samples()));
        l.string("reason", s.safe_reason());
      }));
  auto stim_cmd = participant.make_reader<msg::StimulationCommand>(
      topics::kStimCommand,
      callbacks<msg::StimulationCommand>(
          log, "stim_cmd", [&](const msg::StimulationCommand& c, std::int64_t rx) {
            LineLog::Line l(log);
            head(l, "stim_cmd", rx, c.source_timestamp_ns(), c.sequence_number());
            l.format(",\"mode\":\"%s\",\"arm\":%s,\"amplitudes\":[", stim_mode_name(c.mode()),
                     c.arm() ? "true" : "false");
            // Indexed by channel so the driver compares command and output channel by channel.
            // Channels beyond the 8 any device has are listed apart ("bad_channels").
            std::uint16_t max_channel = 0;
            bool bad_channel = false;
            for (const auto& ch : c.channels()) {
              if (ch.channel() < 8) max_channel = std::max(max_channel, ch.channel());
              bad_channel = bad_channel || ch.channel() >= 8;
            }
            for (std::uint16_t i = 0; !c.channels().empty() && i <= max_channel; ++i) {
              double a = 0;
              for (const auto& ch : c.channels()) {
                if (ch.channel() == i) a = ch.amplitude();
              }
              if (i > 0) l.append(",");
              l.number(a);
            }
            l.append("],\"finite\":");
            bool finite = true;
            for (const auto& ch : c.channels()) {
              finite = finite && std::isfinite(ch.amplitude()) &&
                       std::isfinite(ch.frequency_hz()) && std::isfinite(ch.pulse_width_us());
            }
            l.append(finite ? "true" : "false");
            l.format(",\"bad_channels\":%s,\"repetition\":%u", bad_channel ? "true" : "false",
                     static_cast<unsigned>(c.repetition()));
          }));
  auto robot_cmd = participant.make_reader<msg::RobotCommand>(
      topics::kRobotCommand,
      callbacks<msg::RobotCommand>(
          log, "robot_cmd", [&](const msg::RobotCommand& c, std::int64_t rx) {
            LineLog::Line l(log);
            head(l, "robot_cmd", rx, c.source_timestamp_ns(), c.sequence_number());
            l.format(",\"mode\":\"%s\",\"arm\":%s,\"repetition\":%u", robot_mode_name(c.mode()),
                     c.arm() ? "true" : "false", static_cast<unsigned>(c.repetition()));
            l.append(",\"targets\":[");
            for (std::size_t i = 0; i < c.target_position().size(); ++i) {
              if (i > 0) l.append(",");
              l.number(c.target_position()[i]);
            }
            l.append("],\"speed\":");
            l.number(c.speed_fraction());
          }));
  auto estop = participant.make_reader<msg::EmergencyStop>(
      topics::kEmergencyStop, callbacks<msg::EmergencyStop>(
                                  log, "estop", [&](const msg::EmergencyStop& e, std::int64_t rx) {
                                    LineLog::Line l(log);
                                    head(l, "estop", rx, e.source_timestamp_ns(),
                                         e.sequence_number());
                                    l.format(",\"engaged\":%s", e.engaged() ? "true" : "false");
                                    l.string("issuer", e.issuer());
                                  }));
  // The device links: what the bridges actually apply (never touched by the fault hook).
  auto dev_stim = participant.make_reader<sim::SimStimOutput>(
      topics::kSimStimOutput,
      callbacks<sim::SimStimOutput>(
          log, "dev_stim", [&](const sim::SimStimOutput& o, std::int64_t rx) {
            LineLog::Line l(log);
            head(l, "dev_stim", rx, o.source_timestamp_ns(), o.sequence_number());
            l.append(",\"amplitudes\":[");
            for (std::size_t i = 0; i < o.amplitude().size(); ++i) {
              if (i > 0) l.append(",");
              l.number(o.amplitude()[i]);
            }
            l.append("]");
          }));
  auto dev_drive = participant.make_reader<sim::SimRobotDrive>(
      topics::kSimRobotDrive,
      callbacks<sim::SimRobotDrive>(
          log, "dev_drive", [&](const sim::SimRobotDrive& d, std::int64_t rx) {
            LineLog::Line l(log);
            head(l, "dev_drive", rx, d.source_timestamp_ns(), d.sequence_number());
            l.format(",\"mode\":\"%s\"", robot_mode_name(d.mode()));
          }));
  auto safety = participant.make_reader<msg::SafetyEvent>(
      topics::kSafetyEvents,
      callbacks<msg::SafetyEvent>(log, "safety", [&](const msg::SafetyEvent& e, std::int64_t rx) {
        LineLog::Line l(log);
        head(l, "safety", rx, e.source_timestamp_ns(), e.sequence_number());
        l.format(",\"kind\":%d", static_cast<int>(e.kind()));
        l.string("source", e.source());
        l.string("subject", e.subject());
        l.string("reason", e.reason());
      }));
  auto session = participant.make_reader<msg::SessionState>(
      topics::kSessionState,
      callbacks<msg::SessionState>(
          log, "session", [&](const msg::SessionState& st, std::int64_t rx) {
            LineLog::Line l(log);
            head(l, "session", rx, st.source_timestamp_ns(), st.sequence_number());
            l.format(",\"phase\":%d,\"repetition\":%u,\"estop_engaged\":%s,\"pain_threshold\":",
                     static_cast<int>(st.phase()), static_cast<unsigned>(st.repetition()),
                     st.estop_engaged() ? "true" : "false");
            l.number(st.pain_threshold());
            l.append(",\"velocity_threshold_mm_s\":");
            l.number(st.velocity_threshold_mm_s());
            l.string("reason", st.reason());
          }));
  auto heartbeat = participant.make_reader<msg::Heartbeat>(
      topics::kHeartbeat,
      callbacks<msg::Heartbeat>(log, "heartbeat", [&](const msg::Heartbeat& h, std::int64_t rx) {
        LineLog::Line l(log);
        head(l, "heartbeat", rx, h.source_timestamp_ns(), h.sequence_number());
        l.string("service", h.service());
        l.format(",\"state\":%d,\"pid\":%u,\"deadline_misses\":%u,\"samples_lost\":%llu",
                 static_cast<int>(h.state()), static_cast<unsigned>(h.pid()),
                 static_cast<unsigned>(h.deadline_misses()),
                 static_cast<unsigned long long>(h.samples_lost()));
        l.string("detail", h.detail());
      }));
  event(log, "observer", "started", 0);

  const auto end = duration_s > 0 ? SteadyClock::now() + std::chrono::duration<double>(duration_s)
                                  : SteadyClock::time_point::max();
  while (!node::shutdown_requested() && SteadyClock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  event(log, "observer", "stopping", 0);
  // The readers go before the participant and the file (their callbacks write to it).
  heartbeat.reset();
  dev_drive.reset();
  dev_stim.reset();
  session.reset();
  safety.reset();
  estop.reset();
  robot_cmd.reset();
  stim_cmd.reset();
  robot_status.reset();
  stim_status.reset();
  if (out != stdout) std::fclose(out);
  return 0;
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("fault_observer", [&] { return rehab::run(argc, argv); });
}
