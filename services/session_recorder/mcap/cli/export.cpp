// `rehab export FILE --topic T --csv|--json [--out F]`.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "cli.hpp"

namespace rehab::recording {

using mcap::idl::Kind;
using mcap::idl::Type;

namespace {

const char* kExportHelp =
    "usage: rehab export FILE --topic T (--csv | --json) [--out F] [--quiet] [--allow-damaged]\n\n"
    "Decodes every message of topic T (CDR, with the IDL schema stored in the recording) and\n"
    "writes it as CSV or JSON to F (default: standard output).\n"
    "  CSV: columns log_time_ns, publish_time_ns, sequence, then the fields; nested structs and\n"
    "       fixed arrays become columns ('pose.x', 'gain[0]'), a sequence is one cell of JSON.\n"
    "  JSON: an array of {log_time_ns, publish_time_ns, sequence, message}. Enums are names.\n"
    "Progress goes to standard error for recordings over 4 MiB unless --quiet.\n"
    "A damaged part of the recording (a chunk whose CRC or compression fails, a malformed record)\n"
    "is skipped and named on standard error with its byte range and time span; the exit status is\n"
    "then 1, unless --allow-damaged (what could be read is written either way).\n";

constexpr uint64_t kProgressThresholdBytes = 4 * 1024 * 1024;

}  // namespace

std::string csv_escape(const std::string& cell) {
  if (cell.find_first_of(",\"\n\r") == std::string::npos) return cell;
  std::string out = "\"";
  for (char c : cell) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
  return out;
}

void csv_columns(const Type& type, const std::string& prefix, std::vector<std::string>& columns) {
  const Type& t = mcap::idl::resolved(type);
  if (t.kind == Kind::kStruct) {
    if (t.base != nullptr) csv_columns(*t.base, prefix, columns);
    for (const auto& f : t.fields) {
      csv_columns(*f.type, prefix.empty() ? f.name : prefix + "." + f.name, columns);
    }
  } else if (t.kind == Kind::kArray) {
    for (uint32_t i = 0; i < t.bound; ++i) {
      csv_columns(*t.element, prefix + "[" + std::to_string(i) + "]", columns);
    }
  } else {
    columns.push_back(prefix);
  }
}

void csv_cells(const Type& type, const nlohmann::json& value, std::vector<std::string>& cells) {
  const Type& t = mcap::idl::resolved(type);
  if (t.kind == Kind::kStruct) {
    if (t.base != nullptr) csv_cells(*t.base, value, cells);
    for (const auto& f : t.fields) csv_cells(*f.type, value.at(f.name), cells);
  } else if (t.kind == Kind::kArray) {
    for (uint32_t i = 0; i < t.bound; ++i) csv_cells(*t.element, value.at(i), cells);
  } else if (value.is_string()) {
    cells.push_back(value.get<std::string>());
  } else {
    cells.push_back(value.dump());
  }
}

int run_export(int argc, char** argv) {
  ParsedArgs args;
  std::string err;
  if (!parse_args(argc, argv, 1, {"--topic", "--out"},
                  {"--csv", "--json", "--quiet", "--allow-damaged", "--help", "-h"}, args, err)) {
    std::fprintf(stderr, "rehab export: %s\n%s", err.c_str(), kExportHelp);
    return kExitUsage;
  }
  if (args.has("--help") || args.has("-h")) {
    std::fputs(kExportHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1 || args.values.count("--topic") == 0 ||
      args.has("--csv") == args.has("--json")) {
    std::fprintf(stderr, "rehab export: need FILE, --topic T and exactly one of --csv/--json\n%s",
                 kExportHelp);
    return kExitUsage;
  }
  const bool csv = args.has("--csv");
  const std::string topic = args.values["--topic"];
  mcap::Reader reader;
  reader.open(args.positional[0]);
  const mcap::ChannelInfo* ch = reader.find_channel(topic);
  // Recorded, but no writer ever wrote it: an empty export, not an error.
  bool recorded_empty = false;
  for (const auto& m : reader.metadata()) {
    if (m.name == "recorded_topics" && m.entries.count(topic) != 0) recorded_empty = ch == nullptr;
  }
  if (recorded_empty) {
    std::ofstream file;
    if (args.values.count("--out") != 0)
      file.open(args.values["--out"], std::ios::binary | std::ios::trunc);
    std::ostream& o =
        args.values.count("--out") != 0 ? static_cast<std::ostream&>(file) : std::cout;
    o << (csv ? "log_time_ns,publish_time_ns,sequence\n" : "[]\n");
    if (!o) {
      std::fprintf(stderr, "rehab export: writing the output failed\n");
      return kExitFailure;
    }
    if (!args.has("--quiet"))
      std::fprintf(stderr, "rehab export: %s: topic '%s' was recorded and has no message\n",
                   reader.name().c_str(), topic.c_str());
    return 0;
  }
  if (ch == nullptr) {
    std::string topics;
    for (const auto& [id, c] : reader.channels()) topics += "\n  " + c.topic;
    std::fprintf(stderr, "rehab export: %s: no topic '%s'; topics in the recording:%s\n",
                 reader.name().c_str(), topic.c_str(), topics.c_str());
    return kExitFailure;
  }
  const mcap::SchemaInfo* schema = reader.schema_of(*ch);
  if (schema == nullptr || ch->message_encoding != "cdr") {
    std::fprintf(stderr,
                 "rehab export: %s: topic '%s' has message encoding '%s' and %s; only cdr with an "
                 "omgidl schema can be decoded\n",
                 reader.name().c_str(), topic.c_str(), ch->message_encoding.c_str(),
                 schema == nullptr ? "no schema" : ("schema encoding " + schema->encoding).c_str());
    return kExitFailure;
  }
  const mcap::CdrDecoder decoder = mcap::CdrDecoder::from_schema(*schema);

  std::ofstream file;
  std::ostream* out = &std::cout;
  if (args.values.count("--out") != 0) {
    file.open(args.values["--out"], std::ios::binary | std::ios::trunc);
    if (!file) {
      std::fprintf(stderr, "rehab export: --out: cannot write '%s'\n",
                   args.values["--out"].c_str());
      return kExitFailure;
    }
    out = &file;
  }
  std::vector<std::string> columns;
  if (csv) {
    csv_columns(decoder.root(), "", columns);
    *out << "log_time_ns,publish_time_ns,sequence";
    for (const auto& c : columns) *out << ',' << csv_escape(c);
    *out << '\n';
  } else {
    *out << "[";
  }
  Progress progress("export " + topic, !args.has("--quiet") && reader.report().data_end_offset >
                                                                   kProgressThresholdBytes);
  uint64_t count = 0;
  uint64_t bad = 0;
  std::string first_error;
  nlohmann::json value;
  std::vector<std::string> cells;
  // The recorder writes one channel per writer of a topic; each message says which writer.
  std::vector<uint16_t> channel_ids;
  for (const auto& [id, c] : reader.channels()) {
    if (c.topic == topic) channel_ids.push_back(id);
  }
  reader.read_messages(
      [&](const mcap::MessageView& m) {
        std::string derr;
        if (!decoder.decode(m.data, m.size, value, derr)) {
          if (bad++ == 0) first_error = "message " + std::to_string(m.sequence) + ": " + derr;
          return true;
        }
        if (csv) {
          cells.clear();
          csv_cells(decoder.root(), value, cells);
          *out << m.log_time_ns << ',' << m.publish_time_ns << ',' << m.sequence;
          for (const auto& c : cells) *out << ',' << csv_escape(c);
          *out << '\n';
        } else {
          nlohmann::json rec = {{"log_time_ns", m.log_time_ns},
                                {"publish_time_ns", m.publish_time_ns},
                                {"sequence", m.sequence},
                                {"message", std::move(value)}};
          if (const auto w = m.channel->metadata.find("writer"); w != m.channel->metadata.end()) {
            rec["writer"] = w->second;
            const auto i = m.channel->metadata.find("writer_identity");
            rec["writer_identity"] = i == m.channel->metadata.end() ? "" : i->second;
          }
          *out << (count == 0 ? "\n" : ",\n") << rec.dump();
        }
        ++count;
        return true;
      },
      channel_ids, [&](uint64_t done, uint64_t total) { progress.update(done, total); });
  if (!csv) *out << (count == 0 ? "]\n" : "\n]\n");
  out->flush();
  progress.finish(std::to_string(count) + " messages");
  if (!*out) {
    std::fprintf(stderr, "rehab export: writing the output failed\n");
    return kExitFailure;
  }
  const auto skipped = describe_losses(reader);
  for (const auto& line : skipped) {
    std::fprintf(stderr, "rehab export: %s: %s\n", args.positional[0].c_str(), line.c_str());
  }
  if (bad > 0) {
    std::fprintf(stderr, "rehab export: %llu messages of '%s' could not be decoded; first: %s\n",
                 static_cast<unsigned long long>(bad), topic.c_str(), first_error.c_str());
    return kExitFailure;
  }
  if (!skipped.empty() && !args.has("--allow-damaged")) {
    std::fprintf(
        stderr,
        "rehab export: the recording is damaged: its messages in the ranges above are not in the "
        "output (--allow-damaged: exit 0 anyway)\n");
    return kExitFailure;
  }
  return kExitOk;
}

}  // namespace rehab::recording
