// The OMG IDL schema parser and the CDR decoder: the first two bytes (little-endian) give the
// length of the IDL text, the rest is a CDR payload decoded as every struct of the schema. A
// schema parses or gives a ParseError; a decode succeeds or returns false with an error; nothing
// else escapes, nothing recurses without bound, no allocation exceeds what the payload can hold.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "rehab/mcap/cdr.hpp"
#include "rehab/mcap/idl.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const std::size_t n = std::min<std::size_t>(data[0] | (data[1] << 8), size - 2);
  const std::string idl(reinterpret_cast<const char*>(data + 2), n);
  std::shared_ptr<const rehab::mcap::idl::Schema> schema;
  try {
    schema = rehab::mcap::idl::Schema::parse(idl, "fuzz.idl");
  } catch (const rehab::mcap::idl::ParseError&) {
    return 0;
  }
  const std::uint8_t* payload = data + 2 + n;
  const std::size_t payload_size = size - 2 - n;
  int structs = 0;
  for (const auto& name : schema->struct_names()) {
    if (++structs > 8) break;
    rehab::mcap::CdrDecoder decoder(schema, name);
    nlohmann::json out;
    std::string error;
    if (!decoder.decode(payload, payload_size, out, error) && error.empty()) std::abort();
  }
  return 0;
}
