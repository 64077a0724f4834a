// `rehab record info` and `rehab record recover`.
#include <cstdio>
#include <string>

#include "cli.hpp"
#include "rehab/mcap/recover.hpp"
#include "rehab/mcap/writer.hpp"

namespace rehab::recording {

namespace {

const char* kInfoHelp =
    "usage: rehab record info FILE\n\n"
    "Prints the recording's header, schemas, channels (topic, encoding, message count), metadata,\n"
    "attachments and statistics. For a file without a valid summary (recorder killed) it reads\n"
    "every complete record and says where the file stops being readable and why.\n"
    "Exit status: 0 readable (complete or not), 1 not a recording or damaged, 2 bad usage.\n";

const char* kRecoverHelp =
    "usage: rehab record recover FILE [--out FILE2] [--compression zstd|lz4|none]\n\n"
    "Writes a whole recording from FILE, which may be cut short: every complete record (schemas,\n"
    "channels, metadata, attachments, messages of complete chunks) is kept; the summary, indexes\n"
    "and footer are rebuilt. FILE is never modified.\n"
    "  --out FILE2         output (default: FILE with '.recovered.mcap' replacing '.mcap')\n"
    "  --compression C     chunk compression of the output (default zstd)\n";

}  // namespace

int run_info(int argc, char** argv) {
  ParsedArgs args;
  std::string err;
  if (!parse_args(argc, argv, 2, {}, {"--help", "-h"}, args, err)) {
    std::fprintf(stderr, "rehab record info: %s\n%s", err.c_str(), kInfoHelp);
    return kExitUsage;
  }
  if (args.has("--help") || args.has("-h")) {
    std::fputs(kInfoHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rehab record info: expected one FILE\n%s", kInfoHelp);
    return kExitUsage;
  }
  mcap::Reader reader;
  reader.open(args.positional[0]);
  const mcap::Statistics st = reader.statistics();
  const mcap::ScanReport& rep = reader.report();
  std::printf("file:        %s (%llu bytes)\n", reader.name().c_str(),
              static_cast<unsigned long long>(rep.file_size));
  std::printf("header:      profile '%s', library '%s'\n", reader.profile().c_str(),
              reader.library().c_str());
  const bool whole = rep.has_footer && rep.summary_valid;
  const auto gaps = describe_losses(reader);
  std::printf("state:       %s\n",
              !whole ? "INCOMPLETE (no valid summary/footer): run 'rehab record recover'"
              : gaps.empty()
                  ? "complete (summary and footer valid)"
                  : "DAMAGED (summary and footer valid, but messages are missing: listed below)");
  for (const auto& g : gaps) std::printf("missing:     %s\n", g.c_str());
  if (!whole) {
    std::printf("readable to: byte %llu of %llu\n",
                static_cast<unsigned long long>(rep.data_end_offset),
                static_cast<unsigned long long>(rep.file_size));
  }
  std::string crc_msg;
  const bool crc_ok = reader.check_data_crc(crc_msg);
  std::printf("integrity:   %s\n", crc_msg.c_str());
  std::printf("messages:    %llu in %u chunks", static_cast<unsigned long long>(st.message_count),
              st.chunk_count);
  if (st.message_count > 0) {
    std::printf(", %s .. %s (%.3f s)", format_time_ns(st.message_start_time_ns).c_str(),
                format_time_ns(st.message_end_time_ns).c_str(),
                static_cast<double>(st.message_end_time_ns - st.message_start_time_ns) * 1e-9);
  }
  std::printf("\n");
  std::printf("schemas:     %zu\n", reader.schemas().size());
  for (const auto& [id, s] : reader.schemas()) {
    std::printf("  [%u] %s (%s, %zu bytes)\n", id, s.name.c_str(), s.encoding.c_str(),
                s.data.size());
  }
  std::printf("channels:    %zu\n", reader.channels().size());
  for (const auto& [id, ch] : reader.channels()) {
    const auto it = st.channel_message_counts.find(id);
    const uint64_t n = it == st.channel_message_counts.end() ? 0 : it->second;
    const mcap::SchemaInfo* s = reader.schema_of(ch);
    // A channel per writer of a topic: who wrote it (recorder metadata "writer",
    // "writer_identity").
    const auto w = ch.metadata.find("writer");
    const auto id_it = ch.metadata.find("writer_identity");
    std::string writer;
    if (w != ch.metadata.end()) {
      writer = "  writer " + w->second;
      if (id_it != ch.metadata.end() && !id_it->second.empty())
        writer += " (" + id_it->second + ")";
    }
    std::printf("  [%u] %-32s %8llu msgs  %s / %s%s\n", id, ch.topic.c_str(),
                static_cast<unsigned long long>(n), ch.message_encoding.c_str(),
                s != nullptr ? s->name.c_str() : "(no schema)", writer.c_str());
  }
  std::printf("metadata:    %zu\n", reader.metadata().size());
  for (const auto& m : reader.metadata()) {
    std::printf("  %s\n", m.name.c_str());
    for (const auto& [k, v] : m.entries) std::printf("    %s = %s\n", k.c_str(), v.c_str());
  }
  if (!reader.attachments().empty()) {
    std::printf("attachments: %zu\n", reader.attachments().size());
    for (const auto& a : reader.attachments()) {
      std::printf("  %s (%s, %zu bytes)\n", a.name.c_str(), a.media_type.c_str(), a.data.size());
    }
  }
  if (!rep.problems.empty()) {
    std::printf("problems:\n");
    for (const auto& p : rep.problems) std::printf("  %s\n", p.c_str());
  }
  return crc_ok && rep.damaged_chunks == 0 && gaps.empty() ? kExitOk : kExitFailure;
}

int run_recover(int argc, char** argv) {
  ParsedArgs args;
  std::string err;
  if (!parse_args(argc, argv, 2, {"--out", "--compression"}, {"--help", "-h"}, args, err)) {
    std::fprintf(stderr, "rehab record recover: %s\n%s", err.c_str(), kRecoverHelp);
    return kExitUsage;
  }
  if (args.has("--help") || args.has("-h")) {
    std::fputs(kRecoverHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rehab record recover: expected one FILE\n%s", kRecoverHelp);
    return kExitUsage;
  }
  mcap::RecoverOptions opts;
  if (args.values.count("--compression") != 0 &&
      !mcap::parse_compression(args.values["--compression"], opts.compression)) {
    std::fprintf(stderr,
                 "rehab record recover: --compression: '%s' is not one of zstd, lz4, none\n",
                 args.values["--compression"].c_str());
    return kExitUsage;
  }
  const std::string in = args.positional[0];
  std::string out = args.values.count("--out") != 0 ? args.values["--out"] : "";
  if (out.empty()) {
    const std::string ext = ".mcap";
    const bool has_ext =
        in.size() > ext.size() && in.compare(in.size() - ext.size(), ext.size(), ext) == 0;
    out = (has_ext ? in.substr(0, in.size() - ext.size()) : in) + ".recovered.mcap";
  }
  const mcap::RecoverResult r = mcap::recover(in, out, opts);
  std::printf("%s -> %s\n", in.c_str(), out.c_str());
  std::printf(
      "input %s; kept %llu messages, %llu channels, %llu schemas, %llu metadata, %llu "
      "attachments; dropped %llu trailing bytes; %llu damaged chunks\n",
      r.input_was_complete ? "was complete" : "was incomplete",
      static_cast<unsigned long long>(r.messages), static_cast<unsigned long long>(r.channels),
      static_cast<unsigned long long>(r.schemas), static_cast<unsigned long long>(r.metadata),
      static_cast<unsigned long long>(r.attachments),
      static_cast<unsigned long long>(r.bytes_dropped),
      static_cast<unsigned long long>(r.damaged_chunks));
  for (const auto& p : r.problems) std::printf("  %s\n", p.c_str());
  return kExitOk;
}

}  // namespace rehab::recording
