// Configuration JSON as every service reads it: any bytes must parse or give a ConfigError naming
// the file and the place, never crash or throw anything else; what parses is then read as a
// gateway configuration, which must load or give a ConfigError too.
#include <cstdint>
#include <string>

#include "rehab/common/config.hpp"
#include "rehab/gateway/gateway.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto j = rehab::config::parse_json_text(text, "fuzz.json");
    rehab::gateway::load_gateway_config(rehab::config::JsonObject(j, "fuzz.json"));
  } catch (const rehab::config::ConfigError&) {
  }
  return 0;
}
