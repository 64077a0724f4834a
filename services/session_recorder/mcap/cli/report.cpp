// `rehab report FILE [--out DIR]`: per-repetition table and plots drawn by gnuplot.
//
// The report reads fields by name through the IDL-driven decoder, so it works on whatever message
// types carry them. Topics are matched exactly or by suffix ("bed2/rehab/emg/frames" matches
// "rehab/emg/frames"); a plot whose topic or field is absent is skipped and the report says why.
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "cli.hpp"

extern char** environ;

namespace rehab::recording {

using nlohmann::json;

namespace {

const char* kReportHelp =
    "usage: rehab report FILE [--out DIR] [--format svg|png] [--quiet] [--allow-damaged]\n\n"
    "Writes into DIR (default: FILE without '.mcap' plus '-report'):\n"
    "  repetitions.csv   per repetition: final state, EMG trigger, FES onset, Mech onset and\n"
    "                    completion times (s), range of motion when recorded\n"
    "  report.md         the table, per-final-state means, the plots and what was skipped\n"
    "  emg.*             EMG envelope (RMS of each frame) with EMG trigger marks\n"
    "  velocity.*        end-effector velocity with the velocity threshold V_T\n"
    "  aan_state.*       AAN state timeline\n"
    "  pain.*            estimated pain over time\n"
    "  rom.*             range of motion across repetitions\n"
    "  latency.json      per-hop latency from causally linked messages (also in report.md)\n"
    "  calibration.json  every calibration record: EMG rest statistics, FES attempts, amplitude,\n"
    "                    ceiling (also in report.md)\n"
    "Topics read: rehab/session/outcome, rehab/emg/frames, rehab/emg/triggers,\n"
    "rehab/robot/joint_state, rehab/session/state, rehab/pain/estimate, rehab/session/calibration\n"
    "(also with a prefix).\n"
    "Plots need gnuplot; a plot whose topic or field is missing is skipped and listed.\n"
    "A damaged part of the recording is skipped and listed, with its byte range and time span, in\n"
    "report.md (\"Damaged recording\") and on standard error; the exit status is then 1, unless\n"
    "--allow-damaged (the report is written either way).\n";

constexpr const char* kOutcomeTopic = "rehab/session/outcome";
constexpr const char* kEmgTopic = "rehab/emg/frames";
constexpr const char* kTriggerTopic = "rehab/emg/triggers";
constexpr const char* kJointTopic = "rehab/robot/joint_state";
constexpr const char* kStateTopic = "rehab/session/state";
constexpr const char* kPainTopic = "rehab/pain/estimate";
constexpr const char* kCalibrationTopic = "rehab/session/calibration";
constexpr size_t kMaxPlotPoints = 4000;
constexpr size_t kMaxTriggerMarks = 2000;

struct Series {
  std::vector<double> t;
  std::vector<double> v;
};

// Depth-first search for a member called name; nullptr when absent.
const json* find_field(const json& v, const std::string& name) {
  if (!v.is_object()) return nullptr;
  const auto it = v.find(name);
  if (it != v.end()) return &*it;
  for (const auto& [k, child] : v.items()) {
    (void)k;
    if (const json* f = find_field(child, name)) return f;
  }
  return nullptr;
}

// First member whose name contains any of the fragments and holds a number.
const json* find_numeric_like(const json& v, const std::vector<std::string>& fragments,
                              std::string& found_name) {
  if (!v.is_object()) return nullptr;
  for (const auto& [k, child] : v.items()) {
    for (const auto& f : fragments) {
      if (k.find(f) != std::string::npos && child.is_number()) {
        found_name = k;
        return &child;
      }
    }
  }
  for (const auto& [k, child] : v.items()) {
    (void)k;
    if (const json* f = find_numeric_like(child, fragments, found_name)) return f;
  }
  return nullptr;
}

// The EMG samples of a frame: a member named like "samples", else the first numeric array.
const json* find_samples(const json& v) {
  if (!v.is_object()) return nullptr;
  for (const auto& [k, child] : v.items()) {
    if (k.find("sample") != std::string::npos && child.is_array() && !child.empty() &&
        child.front().is_number())
      return &child;
  }
  for (const auto& [k, child] : v.items()) {
    (void)k;
    if (child.is_array() && !child.empty() && child.front().is_number()) return &child;
  }
  for (const auto& [k, child] : v.items()) {
    (void)k;
    if (const json* f = find_samples(child)) return f;
  }
  return nullptr;
}

double as_double(const json& v) {
  if (v.is_number()) return v.get<double>();
  return std::numeric_limits<double>::quiet_NaN();
}

std::string as_text(const json* v) {
  if (v == nullptr) return "";
  if (v->is_string()) return v->get<std::string>();
  if (v->is_number_float()) {
    const double d = v->get<double>();
    if (std::isnan(d)) return "-";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3f", d);
    return buf;
  }
  return v->dump();
}

// The calibration records (rehab/session/calibration, the last of each calibration): the EMG rest
// statistics, every FES attempt, the calibrated amplitude and the ceiling.
void write_calibration_section(const std::map<std::int64_t, json>& calibrations, std::ostream& md) {
  md << "## Calibration\n\n";
  if (calibrations.empty()) {
    md << "None recorded (calibration disabled, or a recording without "
          "rehab/session/calibration).\n\n";
    return;
  }
  const auto field = [](const json& c, const char* name) { return as_text(find_field(c, name)); };
  const auto mm = [](const json* v) {
    if (v == nullptr || !v->is_number()) return std::string("-");
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f", v->get<double>() * 1000.0);
    return std::string(buf);
  };
  for (const auto& [n, c] : calibrations) {
    md << "### Calibration " << n << ": " << field(c, "status") << "\n\n";
    if (const json* r = find_field(c, "reason");
        r && r->is_string() && !r->get<std::string>().empty())
      md << "Reason: " << r->get<std::string>() << "\n\n";
    md << "- EMG rest segment: " << (field(c, "rest_valid") == "true" ? "valid" : "not valid")
       << ", " << field(c, "rest_duration_s") << " s, " << field(c, "rest_samples")
       << " samples; mean " << field(c, "emg_mean_uv") << " uV, SD " << field(c, "emg_sd_uv")
       << " uV; trigger threshold " << field(c, "emg_threshold_uv") << " uV = mean + "
       << field(c, "k_sd") << " x SD\n";
    md << "- FES: from " << field(c, "amplitude_start_ma") << " mA in steps of "
       << field(c, "amplitude_step_ma") << " mA up to the tolerance "
       << field(c, "amplitude_max_ma") << " mA, robot resisting at level "
       << field(c, "resistance_level") << "\n";
    md << "- Calibrated amplitude " << field(c, "fes_amplitude_ma") << " mA; FES channels' ceiling "
       << field(c, "amplitude_ceiling_ma") << " mA\n\n";
    const json* attempts = find_field(c, "attempts");
    if (attempts && attempts->is_array() && !attempts->empty()) {
      md << "| attempt | amplitude mA | reached mm | completed | duration s "
            "|\n|---|---|---|---|---|\n";
      for (const auto& a : *attempts) {
        md << "| " << field(a, "attempt") << " | " << field(a, "amplitude_ma") << " | "
           << mm(find_field(a, "reached_position_m")) << " | " << field(a, "completed") << " | "
           << field(a, "duration_s") << " |\n";
      }
      md << "\n";
    }
  }
}

// Keeps the envelope of a long series: the min and max of each of max_points/2 time bins.
Series decimate(const Series& s, size_t max_points) {
  if (s.t.size() <= max_points) return s;
  Series out;
  const size_t bins = max_points / 2;
  const size_t per = (s.t.size() + bins - 1) / bins;
  for (size_t i = 0; i < s.t.size(); i += per) {
    const size_t end = std::min(s.t.size(), i + per);
    size_t lo = i, hi = i;
    for (size_t j = i; j < end; ++j) {
      if (s.v[j] < s.v[lo]) lo = j;
      if (s.v[j] > s.v[hi]) hi = j;
    }
    const size_t a = std::min(lo, hi), b = std::max(lo, hi);
    out.t.push_back(s.t[a]);
    out.v.push_back(s.v[a]);
    if (b != a) {
      out.t.push_back(s.t[b]);
      out.v.push_back(s.v[b]);
    }
  }
  return out;
}

bool write_series(const std::string& path, const Series& s) {
  std::ofstream f(path);
  for (size_t i = 0; i < s.t.size(); ++i) f << s.t[i] << ' ' << s.v[i] << '\n';
  return static_cast<bool>(f);
}

std::string gp_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "''";
    else
      out += c;
  }
  return out + "'";
}

struct TopicDecoder {
  const mcap::ChannelInfo* channel = nullptr;
  std::unique_ptr<mcap::CdrDecoder> decoder;
  std::string problem;
};

struct Repetition {
  json fields = json::object();
  double time_s = 0;
};

struct StateSample {
  double t;
  std::string state;
};

int run_gnuplot(const std::string& dir, const std::string& script, std::string& error) {
  const std::string script_path = dir + "/report.gp";
  {
    std::ofstream f(script_path);
    f << script;
    if (!f) {
      error = "cannot write " + script_path;
      return -1;
    }
  }
  pid_t pid = 0;
  std::string arg = script_path;
  char* argv[] = {const_cast<char*>("gnuplot"), arg.data(), nullptr};
  const int rc = posix_spawnp(&pid, "gnuplot", nullptr, nullptr, argv, environ);
  if (rc != 0) {
    error = std::string("cannot run gnuplot: ") + std::strerror(rc) +
            " (install the Debian package gnuplot-nox)";
    return -1;
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    error = "gnuplot failed on " + script_path;
    return -1;
  }
  return 0;
}

}  // namespace

int run_report(int argc, char** argv) {
  ParsedArgs args;
  std::string err;
  if (!parse_args(argc, argv, 1, {"--out", "--format"},
                  {"--quiet", "--allow-damaged", "--help", "-h"}, args, err)) {
    std::fprintf(stderr, "rehab report: %s\n%s", err.c_str(), kReportHelp);
    return kExitUsage;
  }
  if (args.has("--help") || args.has("-h")) {
    std::fputs(kReportHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rehab report: expected one FILE\n%s", kReportHelp);
    return kExitUsage;
  }
  const std::string format = args.values.count("--format") ? args.values["--format"] : "svg";
  if (format != "svg" && format != "png") {
    std::fprintf(stderr, "rehab report: --format: '%s' is not svg or png\n", format.c_str());
    return kExitUsage;
  }
  const std::string in = args.positional[0];
  std::string dir = args.values.count("--out") ? args.values["--out"] : "";
  if (dir.empty()) {
    const bool has_ext = in.size() > 5 && in.compare(in.size() - 5, 5, ".mcap") == 0;
    dir = (has_ext ? in.substr(0, in.size() - 5) : in) + "-report";
  }
  mcap::Reader reader;
  reader.open(in);
  if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "rehab report: --out: cannot create '%s': %s\n", dir.c_str(),
                 std::strerror(errno));
    return kExitFailure;
  }

  std::vector<std::string> notes;  // what was skipped and why
  std::map<std::string, TopicDecoder> decoders;
  const std::vector<std::string> wanted = {kOutcomeTopic, kEmgTopic,  kTriggerTopic,    kJointTopic,
                                           kStateTopic,   kPainTopic, kCalibrationTopic};
  std::map<uint16_t, std::string> channel_role;
  for (const std::string& w : wanted) {
    TopicDecoder td;
    // The recorder writes one channel per writer of a topic: every one of them counts.
    std::vector<uint16_t> same_topic;
    for (const auto& [id, ch] : reader.channels()) {
      if (!topic_matches(ch.topic, w)) continue;
      if (td.channel == nullptr) td.channel = &ch;
      same_topic.push_back(id);
    }
    if (td.channel == nullptr) {
      td.problem = "topic " + w + " not in the recording";
    } else {
      const mcap::SchemaInfo* s = reader.schema_of(*td.channel);
      try {
        if (s == nullptr) throw std::invalid_argument("channel has no schema");
        td.decoder = std::make_unique<mcap::CdrDecoder>(mcap::CdrDecoder::from_schema(*s));
        for (const auto id : same_topic) channel_role[id] = w;
      } catch (const std::exception& e) {
        td.problem = "topic " + td.channel->topic + " cannot be decoded: " + e.what();
      }
    }
    decoders[w] = std::move(td);
  }

  const mcap::Statistics stats = reader.statistics();
  const double t0 = static_cast<double>(stats.message_start_time_ns);
  std::vector<Repetition> reps;
  Series emg, velocity, pain, vt_series;
  std::vector<double> triggers;
  std::vector<StateSample> states;
  std::vector<std::pair<double, double>> rep_marks;  // (time, repetition) from session state
  Series joint_angle;
  std::string angle_field, vt_field, rom_field;
  std::map<std::string, uint64_t> decode_errors;
  bool emg_has_samples = false;
  std::map<std::int64_t, json> calibrations;  // calibration number → its last record
  std::vector<uint16_t> ids;
  for (const auto& [id, role] : channel_role) ids.push_back(id);

  Progress progress("report", !args.has("--quiet"));
  json value;
  // An empty id list would mean "all channels": read nothing when no wanted topic is present.
  if (!ids.empty())
    reader.read_messages(
        [&](const mcap::MessageView& m) {
          const auto role_it = channel_role.find(m.channel->id);
          if (role_it == channel_role.end()) return true;
          const std::string& role = role_it->second;
          const TopicDecoder& td = decoders[role];
          std::string derr;
          if (!td.decoder->decode(m.data, m.size, value, derr)) {
            ++decode_errors[m.channel->topic];
            return true;
          }
          const double t = (static_cast<double>(m.log_time_ns) - t0) * 1e-9;
          if (role == kCalibrationTopic) {
            const json* n = find_field(value, "calibration");
            if (n != nullptr && n->is_number_integer())
              calibrations[n->get<std::int64_t>()] = value;
          } else if (role == kOutcomeTopic) {
            Repetition r;
            r.time_s = t;
            for (const char* f : {"repetition", "final_state", "trigger_time_s", "fes_onset_s",
                                  "mech_onset_s", "completion_time_s"}) {
              if (const json* v = find_field(value, f)) r.fields[f] = *v;
            }
            std::string name;
            if (const json* v = find_numeric_like(value, {"range_of_motion", "rom_"}, name)) {
              rom_field = name;
              r.fields["range_of_motion"] = *v;
            }
            reps.push_back(std::move(r));
          } else if (role == kEmgTopic) {
            if (const json* s = find_samples(value)) {
              emg_has_samples = true;
              double sum = 0;
              for (const auto& x : *s) sum += x.is_number() ? x.get<double>() * x.get<double>() : 0;
              emg.t.push_back(t);
              emg.v.push_back(std::sqrt(sum / static_cast<double>(s->size())));
            }
          } else if (role == kTriggerTopic) {
            triggers.push_back(t);
          } else if (role == kJointTopic) {
            if (const json* v = find_field(value, "end_effector_velocity_m_s")) {
              velocity.t.push_back(t);
              velocity.v.push_back(as_double(*v));
            }
            std::string name;
            if (const json* a = find_numeric_like(value, {"angle", "position"}, name)) {
              angle_field = name;
              joint_angle.t.push_back(t);
              joint_angle.v.push_back(as_double(*a));
            }
          } else if (role == kStateTopic) {
            if (const json* s = find_field(value, "aan_state")) {
              const std::string text = s->is_string() ? s->get<std::string>() : s->dump();
              if (states.empty() || states.back().state != text) states.push_back({t, text});
            }
            std::string name;
            if (const json* v = find_numeric_like(value, {"velocity_threshold"}, name)) {
              vt_field = name;
              vt_series.t.push_back(t);
              vt_series.v.push_back(as_double(*v));
            }
            if (const json* r = find_field(value, "repetition")) {
              if (r->is_number() &&
                  (rep_marks.empty() || rep_marks.back().second != r->get<double>())) {
                rep_marks.emplace_back(t, r->get<double>());
              }
            }
          } else if (role == kPainTopic) {
            if (const json* v = find_field(value, "pain")) {
              pain.t.push_back(t);
              pain.v.push_back(as_double(*v));
            } else {
              std::string name;
              if (const json* p = find_numeric_like(value, {"pain"}, name)) {
                pain.t.push_back(t);
                pain.v.push_back(as_double(*p));
              }
            }
          }
          return true;
        },
        ids, [&](uint64_t done, uint64_t total) { progress.update(done, total); });
  progress.finish(std::to_string(stats.message_count) + " messages read");
  // What the reader could not deliver: never silent (a damaged chunk once removed a repetition).
  const auto skipped = describe_losses(reader);
  for (const auto& line : skipped) notes.push_back("damaged recording: " + line);
  for (const auto& [topic, n] : decode_errors) {
    notes.push_back(std::to_string(n) + " messages of " + topic + " could not be decoded");
  }

  // Range of motion per repetition: recorded in the outcome, else measured from the joint angle
  // between the repetition changes announced on the session state topic.
  std::vector<std::pair<double, double>> rom;  // (repetition, range)
  std::string rom_source;
  for (const auto& r : reps) {
    if (r.fields.contains("range_of_motion") && r.fields.contains("repetition")) {
      rom.emplace_back(as_double(r.fields["repetition"]), as_double(r.fields["range_of_motion"]));
    }
  }
  if (!rom.empty()) {
    rom_source = "outcome field " + rom_field;
  } else if (!joint_angle.t.empty() && !rep_marks.empty()) {
    for (size_t k = 0; k < rep_marks.size(); ++k) {
      const double from = rep_marks[k].first;
      const double to = k + 1 < rep_marks.size() ? rep_marks[k + 1].first
                                                 : std::numeric_limits<double>::infinity();
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (size_t i = 0; i < joint_angle.t.size(); ++i) {
        if (joint_angle.t[i] >= from && joint_angle.t[i] < to) {
          lo = std::min(lo, joint_angle.v[i]);
          hi = std::max(hi, joint_angle.v[i]);
        }
      }
      if (hi >= lo) rom.emplace_back(rep_marks[k].second, hi - lo);
    }
    rom_source = "max - min of joint_state field " + angle_field + " per repetition";
    for (auto& r : reps) {
      if (!r.fields.contains("repetition")) continue;
      const double n = as_double(r.fields["repetition"]);
      for (const auto& [rep, v] : rom) {
        if (rep == n) r.fields["range_of_motion"] = v;
      }
    }
  }

  // --- table
  const std::vector<std::string> cols = {"repetition",  "final_state",  "trigger_time_s",
                                         "fes_onset_s", "mech_onset_s", "completion_time_s"};
  {
    std::ofstream csv(dir + "/repetitions.csv");
    for (size_t i = 0; i < cols.size(); ++i) csv << (i ? "," : "") << cols[i];
    csv << ",range_of_motion\n";
    for (const auto& r : reps) {
      for (size_t i = 0; i < cols.size(); ++i) {
        const json* v = r.fields.contains(cols[i]) ? &r.fields[cols[i]] : nullptr;
        csv << (i ? "," : "") << csv_escape(as_text(v));
      }
      csv << ','
          << as_text(r.fields.contains("range_of_motion") ? &r.fields["range_of_motion"] : nullptr)
          << '\n';
    }
  }
  if (reps.empty()) {
    notes.push_back("per-repetition table empty: " +
                    (decoders[kOutcomeTopic].problem.empty()
                         ? std::string("no messages on ") + kOutcomeTopic
                         : decoders[kOutcomeTopic].problem));
  } else {
    for (const auto& c : cols) {
      if (!reps.front().fields.contains(c)) {
        notes.push_back(std::string("outcome messages have no field '") + c + "'");
      }
    }
  }

  // --- plots
  const std::string ext = format;
  std::ostringstream gp;
  gp << (format == "svg"
             ? "set terminal svg size 1000,420 dynamic noenhanced background rgb 'white'\n"
             : "set terminal pngcairo size 1000,420 noenhanced\n");
  gp << "set grid\nset key top right\n";
  std::vector<std::string> plots;
  auto skip = [&](const std::string& plot, const std::string& why) {
    notes.push_back(plot + " plot skipped: " + why);
  };
  auto topic_problem = [&](const char* topic) {
    return decoders[topic].problem.empty() ? std::string("no messages on ") + topic
                                           : decoders[topic].problem;
  };

  if (!emg.t.empty()) {
    write_series(dir + "/emg.dat", decimate(emg, kMaxPlotPoints));
    gp << "set output " << gp_quote(dir + "/emg." + ext) << "\n";
    gp << "set title 'EMG envelope (RMS of each frame) with EMG triggers'\n";
    gp << "set xlabel 'time (s)'\nset ylabel 'EMG RMS'\n";
    for (size_t i = 0; i < triggers.size() && i < kMaxTriggerMarks; ++i) {
      gp << "set arrow from " << triggers[i] << ", graph 0 to " << triggers[i]
         << ", graph 1 nohead lc rgb 'red' lw 2 front\n";
    }
    gp << "plot " << gp_quote(dir + "/emg.dat")
       << " using 1:2 with lines lc rgb '#1f77b4' title 'EMG RMS', NaN with lines lc rgb 'red' lw "
          "2 "
          "title 'EMG trigger'\n";
    gp << "unset arrow\n";
    plots.push_back("emg." + ext);
    if (triggers.empty())
      notes.push_back("EMG plot has no trigger marks: " + topic_problem(kTriggerTopic));
  } else {
    skip("EMG", emg_has_samples || decoders[kEmgTopic].problem.empty()
                    ? (decoders[kEmgTopic].channel ? "no numeric sample sequence in the frames"
                                                   : topic_problem(kEmgTopic))
                    : topic_problem(kEmgTopic));
  }

  if (!velocity.t.empty()) {
    write_series(dir + "/velocity.dat", decimate(velocity, kMaxPlotPoints));
    gp << "set output " << gp_quote(dir + "/velocity." + ext) << "\n";
    gp << "set title 'End-effector velocity'\nset xlabel 'time (s)'\nset ylabel 'velocity (m/s)'\n";
    gp << "plot " << gp_quote(dir + "/velocity.dat") << " using 1:2 with lines title 'velocity'";
    if (!vt_series.t.empty()) {
      write_series(dir + "/velocity_threshold.dat", vt_series);
      gp << ", " << gp_quote(dir + "/velocity_threshold.dat")
         << " using 1:2 with steps lc rgb 'red' dt 2 title 'V_T (" << vt_field << ")'";
    } else {
      notes.push_back(
          "velocity plot has no V_T line: no field named like 'velocity_threshold' on " +
          std::string(kStateTopic));
    }
    gp << "\n";
    plots.push_back("velocity." + ext);
  } else {
    skip("velocity", decoders[kJointTopic].problem.empty() && decoders[kJointTopic].channel
                         ? "joint state has no field end_effector_velocity_m_s"
                         : topic_problem(kJointTopic));
  }

  if (!states.empty()) {
    // Order the states as their enum declares them when the field is an enum; else as met.
    std::vector<std::string> order;
    const mcap::idl::Type* enum_type = nullptr;
    if (decoders[kStateTopic].decoder) {
      std::function<void(const mcap::idl::Type&, int)> look = [&](const mcap::idl::Type& t, int d) {
        const auto& r = mcap::idl::resolved(t);
        if (d > 16 || r.kind != mcap::idl::Kind::kStruct || enum_type) return;
        for (const auto& f : r.fields) {
          const auto& ft = mcap::idl::resolved(*f.type);
          if (f.name == "aan_state" && ft.kind == mcap::idl::Kind::kEnum) enum_type = &ft;
          look(*f.type, d + 1);
        }
      };
      look(decoders[kStateTopic].decoder->root(), 0);
    }
    if (enum_type) {
      for (const auto& [n, v] : enum_type->enumerators) order.push_back(n);
    }
    for (const auto& s : states) {
      if (std::find(order.begin(), order.end(), s.state) == order.end()) order.push_back(s.state);
    }
    Series st;
    for (const auto& s : states) {
      st.t.push_back(s.t);
      st.v.push_back(
          static_cast<double>(std::find(order.begin(), order.end(), s.state) - order.begin()));
    }
    const double t_end = (static_cast<double>(stats.message_end_time_ns) - t0) * 1e-9;
    st.t.push_back(std::max(t_end, st.t.back()));
    st.v.push_back(st.v.back());
    write_series(dir + "/aan_state.dat", st);
    gp << "set output " << gp_quote(dir + "/aan_state." + ext) << "\n";
    gp << "set title 'AAN state'\nset xlabel 'time (s)'\nset ylabel ''\n";
    gp << "set yrange [-0.5:" << order.size() - 0.5 << "]\nset ytics (";
    for (size_t i = 0; i < order.size(); ++i)
      gp << (i ? ", " : "") << gp_quote(order[i]) << " " << i;
    gp << ")\n";
    gp << "plot " << gp_quote(dir + "/aan_state.dat")
       << " using 1:2 with steps lw 2 title 'state'\n";
    gp << "set autoscale y\nset ytics autofreq\n";
    plots.push_back("aan_state." + ext);
  } else {
    skip("AAN state", decoders[kStateTopic].problem.empty() && decoders[kStateTopic].channel
                          ? "session state has no field aan_state"
                          : topic_problem(kStateTopic));
  }

  if (!pain.t.empty()) {
    write_series(dir + "/pain.dat", decimate(pain, kMaxPlotPoints));
    gp << "set output " << gp_quote(dir + "/pain." + ext) << "\n";
    gp << "set title 'Estimated pain'\nset xlabel 'time (s)'\nset ylabel 'pain'\n";
    gp << "plot " << gp_quote(dir + "/pain.dat") << " using 1:2 with lines title 'pain'\n";
    plots.push_back("pain." + ext);
  } else {
    skip("pain", decoders[kPainTopic].problem.empty() && decoders[kPainTopic].channel
                     ? "pain estimate has no field pain"
                     : topic_problem(kPainTopic));
  }

  if (!rom.empty()) {
    Series r;
    for (const auto& [rep, v] : rom) {
      r.t.push_back(rep);
      r.v.push_back(v);
    }
    write_series(dir + "/rom.dat", r);
    gp << "set output " << gp_quote(dir + "/rom." + ext) << "\n";
    gp << "set title 'Range of motion per repetition'\nset xlabel 'repetition'\nset ylabel "
       << gp_quote(rom_source.find("outcome") == 0 ? rom_field : angle_field + " range") << "\n";
    gp << "plot " << gp_quote(dir + "/rom.dat") << " using 1:2 with linespoints pt 7 title 'RoM'\n";
    plots.push_back("rom." + ext);
  } else {
    skip("range of motion",
         "neither a range_of_motion/rom_ field in the outcome nor a joint angle/position field "
         "with repetition numbers on the session state");
  }

  std::vector<std::string> latency_notes;
  const json latency = latency_from_recording(reader, latency_notes);
  std::ofstream(dir + "/latency.json") << latency.dump(2) << "\n";
  {
    json all = json::array();
    for (const auto& [n, c] : calibrations) all.push_back(c);
    std::ofstream(dir + "/calibration.json") << all.dump(2) << "\n";
  }
  notes.insert(notes.end(), latency_notes.begin(), latency_notes.end());

  std::string gp_error;
  const bool plotted = plots.empty() || run_gnuplot(dir, gp.str(), gp_error) == 0;

  // --- report.md
  {
    std::ofstream md(dir + "/report.md");
    md << "# Session report\n\nRecording: `" << in << "`  \n";
    md << "Messages: " << stats.message_count << ", duration "
       << (static_cast<double>(stats.message_end_time_ns - stats.message_start_time_ns) * 1e-9)
       << " s, start " << format_time_ns(stats.message_start_time_ns) << "\n\n";
    for (const auto& m : reader.metadata()) {
      md << "## Metadata: " << m.name << "\n\n";
      for (const auto& [k, v] : m.entries) md << "- " << k << ": " << v << "\n";
      md << "\n";
    }
    md << "## Repetitions\n\n| ";
    for (const auto& c : cols) md << c << " | ";
    md << "range_of_motion |\n|";
    for (size_t i = 0; i <= cols.size(); ++i) md << "---|";
    md << "\n";
    for (const auto& r : reps) {
      md << "| ";
      for (const auto& c : cols)
        md << as_text(r.fields.contains(c) ? &r.fields[c] : nullptr) << " | ";
      md << as_text(r.fields.contains("range_of_motion") ? &r.fields["range_of_motion"] : nullptr)
         << " |\n";
    }
    // Per final state: count and mean ± SD of the times, as the lower-limb paper tabulates them.
    std::map<std::string, std::map<std::string, std::vector<double>>> by_state;
    for (const auto& r : reps) {
      const std::string s =
          as_text(r.fields.contains("final_state") ? &r.fields["final_state"] : nullptr);
      auto& slot = by_state[s];
      slot["n"].push_back(1);
      for (const char* c : {"trigger_time_s", "fes_onset_s", "mech_onset_s", "completion_time_s"}) {
        if (r.fields.contains(c) && r.fields[c].is_number()) {
          const double d = r.fields[c].get<double>();
          if (std::isfinite(d)) slot[c].push_back(d);
        }
      }
    }
    if (!by_state.empty()) {
      md << "\n### By final state (mean ± SD, s)\n\n| final_state | n | trigger | FES onset | Mech "
            "onset | completion |\n|---|---|---|---|---|---|\n";
      for (auto& [s, m] : by_state) {
        md << "| " << s << " | " << m["n"].size() << " | ";
        for (const char* c :
             {"trigger_time_s", "fes_onset_s", "mech_onset_s", "completion_time_s"}) {
          const auto& v = m[c];
          if (v.empty()) {
            md << "- | ";
            continue;
          }
          double mean = 0, var = 0;
          for (double x : v) mean += x;
          mean /= static_cast<double>(v.size());
          for (double x : v) var += (x - mean) * (x - mean);
          const double sd = v.size() > 1 ? std::sqrt(var / static_cast<double>(v.size() - 1)) : 0;
          char buf[64];
          std::snprintf(buf, sizeof buf, "%.2f ± %.2f", mean, sd);
          md << buf << " | ";
        }
        md << "\n";
      }
    }
    md << "\n";
    write_calibration_section(calibrations, md);
    write_latency_section(latency, md);
    md << "## Plots\n\n";
    if (!plotted) md << "Plots not drawn: " << gp_error << "\n\n";
    for (const auto& p : plots) md << "![" << p << "](" << p << ")\n\n";
    if (!rom.empty()) md << "Range of motion: " << rom_source << ".\n\n";
    if (!notes.empty()) {
      md << "## Skipped or incomplete\n\n";
      for (const auto& n : notes) md << "- " << n << "\n";
    }
  }
  std::printf("report written to %s: %zu repetitions, %zu plots (%s)\n", dir.c_str(), reps.size(),
              plotted ? plots.size() : 0, format.c_str());
  for (const auto& n : notes) std::fprintf(stderr, "rehab report: %s\n", n.c_str());
  if (!plotted) {
    std::fprintf(stderr, "rehab report: %s\n", gp_error.c_str());
    return kExitFailure;
  }
  if (!skipped.empty() && !args.has("--allow-damaged")) {
    std::fprintf(
        stderr,
        "rehab report: the recording is damaged: the report lacks the messages of the ranges above "
        "(--allow-damaged: exit 0 anyway)\n");
    return kExitFailure;
  }
  return kExitOk;
}

}  // namespace rehab::recording
