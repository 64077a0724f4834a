// Recordings as `rehab record info`, `rehab export` and `rehab report` read them: any bytes must
// open or give a clear error, and every message of what opens is decoded with its channel's IDL
// schema or refused with a message; nothing else may escape, and memory stays bounded (the
// driver limits the address space, so an allocation sized by a corrupt count fails loudly).
#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "rehab/mcap/cdr.hpp"
#include "rehab/mcap/idl.hpp"
#include "rehab/mcap/reader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rehab::mcap::Reader reader;
  try {
    reader.open_memory(std::vector<std::uint8_t>(data, data + size), "fuzz.mcap");
  } catch (const std::runtime_error&) {
    return 0;
  }
  reader.statistics();
  std::string crc;
  reader.check_data_crc(crc);
  std::map<std::uint16_t, std::unique_ptr<rehab::mcap::CdrDecoder>> decoders;
  reader.read_messages([&](const rehab::mcap::MessageView& m) {
    auto it = decoders.find(m.channel->id);
    if (it == decoders.end()) {
      std::unique_ptr<rehab::mcap::CdrDecoder> d;
      if (const auto* schema = reader.schema_of(*m.channel)) {
        try {
          d = std::make_unique<rehab::mcap::CdrDecoder>(
              rehab::mcap::CdrDecoder::from_schema(*schema));
        } catch (const rehab::mcap::idl::ParseError&) {
        } catch (const std::invalid_argument&) {
        }
      }
      it = decoders.emplace(m.channel->id, std::move(d)).first;
    }
    if (it->second != nullptr) {
      nlohmann::json out;
      std::string error;
      it->second->decode(m.data, m.size, out, error);
    }
    return true;
  });
  return 0;
}
