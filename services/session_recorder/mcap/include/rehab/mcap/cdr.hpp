// Decodes CDR payloads (as Fast DDS serialises them, 4-byte encapsulation header included) into
// JSON values, driven by a parsed IDL schema. XCDR1 rules: primitives aligned to their size (at
// most 8) relative to the byte after the encapsulation header; strings are uint32 length including
// the NUL, then bytes; sequences are uint32 count then elements; enums are int32.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "rehab/mcap/idl.hpp"
#include "rehab/mcap/types.hpp"

namespace rehab::mcap {

class CdrDecoder {
 public:
  // Throws std::invalid_argument when type_name is not a struct of schema.
  CdrDecoder(std::shared_ptr<const idl::Schema> schema, const std::string& type_name);
  // From a recorded channel's schema (encoding must be "omgidl"). Throws idl::ParseError or
  // std::invalid_argument naming the schema.
  static CdrDecoder from_schema(const SchemaInfo& schema);

  // Enums decode to their enumerator name (the number when it has none); float values to the
  // shortest decimal that reads back as the same float. Returns false with error set (naming the
  // byte offset and field) on malformed input.
  bool decode(const uint8_t* data, size_t size, nlohmann::json& out, std::string& error) const;

  const idl::Type& root() const { return *root_; }
  const idl::Schema& schema() const { return *schema_; }

 private:
  std::shared_ptr<const idl::Schema> schema_;
  const idl::Type* root_;
};

}  // namespace rehab::mcap
