#include "rehab/mcap/recover.hpp"

#include <sys/stat.h>

#include <stdexcept>

#include "rehab/mcap/reader.hpp"
#include "rehab/mcap/writer.hpp"

namespace rehab::mcap {

RecoverResult recover(const std::string& in, const std::string& out,
                      const RecoverOptions& options) {
  struct stat a {
  }, b{};
  if (::stat(in.c_str(), &a) == 0 && ::stat(out.c_str(), &b) == 0 && a.st_dev == b.st_dev &&
      a.st_ino == b.st_ino) {
    throw std::runtime_error(out + ": output is the input file; choose another --out");
  }
  Reader reader;
  reader.open(in);
  RecoverResult result;
  const ScanReport& scan = reader.report();
  result.input_size = scan.file_size;
  result.input_was_complete = scan.has_footer && scan.summary_valid;

  WriterOptions wopts;
  wopts.compression = options.compression;
  wopts.chunk_size_bytes = options.chunk_size_bytes;
  wopts.flush_interval = std::chrono::milliseconds(1000);
  wopts.profile = reader.profile();
  wopts.library = reader.library();
  Writer writer;
  writer.open(out, wopts);
  auto check = [&](WriteStatus st) {
    if (st != WriteStatus::kOk) throw std::runtime_error(writer.last_error());
  };
  for (const auto& [id, s] : reader.schemas()) {
    (void)id;
    writer.add_schema_with_id(s);
  }
  for (const MetadataInfo& m : reader.metadata()) check(writer.write_metadata(m.name, m.entries));
  for (const AttachmentInfo& at : reader.attachments()) {
    check(writer.write_attachment(at.name, at.media_type, at.log_time_ns, at.create_time_ns,
                                  at.data));
  }
  // Channels may also be defined inside chunks; add each the first time it is met.
  std::vector<bool> added(65536, false);
  auto add_channel = [&](const ChannelInfo& ch) {
    if (added[ch.id]) return;
    if (ch.schema_id != 0 && reader.schemas().count(ch.schema_id) == 0) {
      // Its schema record was lost: keep the messages, undecodable but not dropped.
      ChannelInfo copy = ch;
      copy.schema_id = 0;
      result.problems.push_back("channel '" + ch.topic + "' lost its schema " +
                                std::to_string(ch.schema_id) + "; recovered without schema");
      writer.add_channel_with_id(copy);
    } else {
      writer.add_channel_with_id(ch);
    }
    added[ch.id] = true;
  };
  for (const auto& [id, ch] : reader.channels()) {
    (void)id;
    add_channel(ch);
  }
  reader.read_messages([&](const MessageView& m) {
    add_channel(*m.channel);
    check(writer.write_message(m.channel->id, m.sequence, m.log_time_ns, m.publish_time_ns, m.data,
                               m.size));
    ++result.messages;
    return true;
  });
  check(writer.close());
  result.bytes_dropped = scan.file_size - scan.data_end_offset;
  if (result.input_was_complete) result.bytes_dropped = 0;
  result.schemas = reader.schemas().size();
  result.channels = reader.channels().size();
  result.metadata = reader.metadata().size();
  result.attachments = reader.attachments().size();
  result.damaged_chunks = reader.report().damaged_chunks;
  result.problems.insert(result.problems.begin(), reader.report().problems.begin(),
                         reader.report().problems.end());
  return result;
}

}  // namespace rehab::mcap
