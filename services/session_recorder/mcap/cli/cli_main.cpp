// `rehab record|export|report`: inspect, recover, export and report on session recordings.
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <exception>
#include <string>

#include "cli.hpp"

namespace rehab::recording {

namespace {

const char* kRecordHelp =
    "usage: rehab record info FILE\n"
    "       rehab record recover FILE [--out FILE2] [--compression zstd|lz4|none]\n\n"
    "info     prints the header, channels with message counts, schemas, metadata, statistics\n"
    "         and, for a file cut short, how far it reads and what was wrong.\n"
    "recover  writes a whole copy of a (truncated) recording: every complete record is kept,\n"
    "         summary and footer are rebuilt. Default output: FILE with '.recovered.mcap'.\n";

}  // namespace

bool ParsedArgs::has(const std::string& s) const {
  for (const auto& x : switches) {
    if (x == s) return true;
  }
  return false;
}

bool parse_args(int argc, char** argv, int first, const std::vector<std::string>& value_flags,
                const std::vector<std::string>& switch_flags, ParsedArgs& out, std::string& error) {
  auto in = [](const std::vector<std::string>& v, const std::string& s) {
    for (const auto& x : v) {
      if (x == s) return true;
    }
    return false;
  };
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    if (a.size() > 1 && a[0] == '-') {
      std::string value;
      bool inline_value = false;
      const size_t eq = a.find('=');
      if (a.rfind("--", 0) == 0 && eq != std::string::npos) {
        value = a.substr(eq + 1);
        a = a.substr(0, eq);
        inline_value = true;
      }
      if (in(value_flags, a)) {
        if (!inline_value) {
          if (i + 1 >= argc) {
            error = "option " + a + " needs a value";
            return false;
          }
          value = argv[++i];
        }
        out.values[a] = value;
      } else if (in(switch_flags, a) && !inline_value) {
        out.switches.push_back(a);
      } else {
        error = "unknown option '" + std::string(argv[i]) + "'";
        return false;
      }
    } else {
      out.positional.push_back(a);
    }
  }
  return true;
}

void Progress::update(uint64_t done, uint64_t total) {
  if (!enabled_ || total == 0) return;
  const int decile = static_cast<int>(done * 10 / total);
  if (decile <= last_decile_ || decile >= 10) return;
  last_decile_ = decile;
  std::fprintf(stderr, "%s: %d%%\n", what_.c_str(), decile * 10);
}

void Progress::finish(const std::string& summary) {
  if (enabled_) std::fprintf(stderr, "%s: 100%% %s\n", what_.c_str(), summary.c_str());
}

bool topic_matches(const std::string& topic, const std::string& wanted) {
  if (topic == wanted) return true;
  return topic.size() > wanted.size() &&
         topic.compare(topic.size() - wanted.size(), wanted.size(), wanted) == 0 &&
         topic[topic.size() - wanted.size() - 1] == '/';
}

std::vector<std::string> describe_skipped(const mcap::ScanReport& report) {
  std::vector<std::string> out;
  for (const auto& s : report.skipped) {
    if (s.length == 0) {  // a shortfall no byte range explains
      out.push_back(s.reason);
      continue;
    }
    std::string line = "skipped bytes " + std::to_string(s.offset) + "-" +
                       std::to_string(s.offset + s.length) + " (" + std::to_string(s.length) +
                       " bytes): " + s.reason;
    line += s.times_known ? "; messages logged " + format_time_ns(s.start_ns) + " to " +
                                format_time_ns(s.end_ns) + " lost"
                          : "; the messages it held are lost (their times unknown)";
    out.push_back(std::move(line));
  }
  if (report.skipped_ranges > report.skipped.size()) {
    out.push_back(std::to_string(report.skipped_ranges - report.skipped.size()) +
                  " further ranges skipped");
  }
  return out;
}

std::vector<std::string> describe_losses(const mcap::Reader& reader) {
  auto out = describe_skipped(reader.report());
  for (const auto& m : reader.metadata()) {
    const auto get = [&](const char* key) {
      const auto it = m.entries.find(key);
      return it == m.entries.end() ? std::string("?") : it->second;
    };
    if (m.name == "recording_gap") {
      std::uint64_t before = 0;
      const auto t = get("before_log_time_ns");
      const bool known = !t.empty() && t.find_first_not_of("0123456789") == std::string::npos &&
                         (before = std::strtoull(t.c_str(), nullptr, 10)) > 0;
      out.push_back("a gap the recorder wrote: " + get("messages_lost") + " messages lost (" +
                    get("reasons") + ")" + (known ? " up to " + format_time_ns(before) : ""));
      continue;
    }
    if (m.name != "recording_losses") continue;
    out.push_back("the recorder lost " + get("messages_lost") +
                  " messages while recording (full disk " + get("disk_full") + ", write errors " +
                  get("write_error") + ", queue full " + get("queue_full") + ", too large " +
                  get("too_large") + ")");
  }
  return out;
}

std::string format_time_ns(uint64_t ns) {
  const auto secs = static_cast<std::time_t>(ns / 1000000000ull);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  char out[96];
  std::snprintf(out, sizeof out, "%s.%09lluZ", buf,
                static_cast<unsigned long long>(ns % 1000000000ull));
  return out;
}

int cli_main(int argc, char** argv) {
  const std::string cmd = argc > 0 ? argv[0] : "";
  try {
    if (cmd == "record") {
      const std::string verb = argc > 1 ? argv[1] : "";
      if (verb == "--help" || verb == "-h" || verb == "help") {
        std::fputs(kRecordHelp, stdout);
        return kExitOk;
      }
      if (verb == "info") return run_info(argc, argv);
      if (verb == "recover") return run_recover(argc, argv);
      std::fprintf(stderr, "rehab record: %s\n%s",
                   verb.empty() ? "missing verb" : ("unknown verb '" + verb + "'").c_str(),
                   kRecordHelp);
      return kExitUsage;
    }
    if (cmd == "export") return run_export(argc, argv);
    if (cmd == "report") return run_report(argc, argv);
    std::fprintf(stderr, "rehab: '%s' is not a recording command\n", cmd.c_str());
    return kExitUsage;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rehab %s: %s\n", cmd.c_str(), e.what());
    return kExitFailure;
  }
}

}  // namespace rehab::recording
