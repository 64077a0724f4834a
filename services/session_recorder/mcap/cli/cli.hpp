// Shared pieces of the `rehab record|export|report` commands.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "rehab/mcap/cdr.hpp"
#include "rehab/mcap/idl.hpp"
#include "rehab/mcap/reader.hpp"

namespace rehab::recording {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

// Options of one command: flags with values ("--out F"), switches ("--csv") and positionals.
struct ParsedArgs {
  std::map<std::string, std::string> values;
  std::vector<std::string> switches;
  std::vector<std::string> positional;
  bool has(const std::string& s) const;
};

// Parses argv[first..]; unknown options produce a message naming them and false.
bool parse_args(int argc, char** argv, int first, const std::vector<std::string>& value_flags,
                const std::vector<std::string>& switch_flags, ParsedArgs& out, std::string& error);

// Prints "what: 42% (n/total)" on stderr at most every 10 % and once at the end.
class Progress {
 public:
  Progress(std::string what, bool enabled) : what_(std::move(what)), enabled_(enabled) {}
  void update(uint64_t done, uint64_t total);
  void finish(const std::string& summary);

 private:
  std::string what_;
  bool enabled_;
  int last_decile_ = -1;
};

// CSV column names for a struct type: nested structs and fixed arrays are flattened
// ("pose.x", "gains[0]"); sequences stay one column holding JSON text.
void csv_columns(const mcap::idl::Type& type, const std::string& prefix,
                 std::vector<std::string>& columns);
// The matching cells of one decoded value.
void csv_cells(const mcap::idl::Type& type, const nlohmann::json& value,
               std::vector<std::string>& cells);
std::string csv_escape(const std::string& cell);

std::string format_time_ns(uint64_t ns);

// What the reader skipped in its last read, one line each ("bytes 1200-5300 (4100 bytes): Chunk
// CRC mismatch, skipped; messages logged 12:00:01.000 to 12:00:02.000 lost"); empty when nothing.
std::vector<std::string> describe_skipped(const mcap::ScanReport& report);
// describe_skipped(reader.report()), and what the recorder itself wrote it lost (its
// "recording_losses" metadata: messages dropped under load or refused by a full disk).
std::vector<std::string> describe_losses(const mcap::Reader& reader);

// Exact match, or `wanted` after a '/' prefix ("bed2/rehab/emg/frames" matches "rehab/emg/frames").
bool topic_matches(const std::string& topic, const std::string& wanted);

// Per-hop latency figures from the causally linked messages of a recording (report_latency.cpp).
nlohmann::json latency_from_recording(mcap::Reader& reader, std::vector<std::string>& notes);
void write_latency_section(const nlohmann::json& hops, std::ostream& md);

int run_info(int argc, char** argv);
int run_recover(int argc, char** argv);
int run_export(int argc, char** argv);
int run_report(int argc, char** argv);

}  // namespace rehab::recording
