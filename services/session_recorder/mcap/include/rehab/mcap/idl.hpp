// OMG IDL subset parser: the self-contained schema text stored with each recorded channel.
//
// Supported: modules, structs (with single inheritance), enums (with @value), typedefs, integer
// constants, primitive types, string/string<N>, sequence<T>/sequence<T,N>, fixed arrays, forward
// and out-of-order references, comments and preprocessor lines. Annotations are accepted and
// ignored (they do not change XCDR1 layout) except @value on enumerators and @key, which is kept.
// Unions, wide strings, long double, @optional and fixed-point types are rejected by name.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace rehab::mcap::idl {

enum class Kind {
  kBool,
  kChar,
  kOctet,
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kInt64,
  kUint64,
  kFloat32,
  kFloat64,
  kString,
  kEnum,
  kStruct,
  kSequence,
  kArray,
  kAlias,       // typedef: element is the aliased type
  kUnresolved,  // internal, never visible after parse()
};

struct Type;

struct Field {
  std::string name;
  Type* type = nullptr;
  bool key = false;
};

struct Type {
  Kind kind = Kind::kUnresolved;
  std::string name;            // qualified ("a::b::C") for structs, enums and typedefs
  std::vector<Field> fields;   // struct: own fields (base first in all_fields())
  const Type* base = nullptr;  // struct inheritance
  std::vector<std::pair<std::string, int32_t>> enumerators;
  uint32_t bound = 0;       // string/sequence bound (0 = unbounded), array length
  Type* element = nullptr;  // sequence/array element, typedef target
  std::string scope;        // where an unresolved name was written
  int line = 0;
  int column = 0;
};

// Follows typedefs to the real type.
const Type& resolved(const Type& t);
bool is_primitive(Kind k);
const char* kind_name(Kind k);

class ParseError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Schema {
 public:
  // Throws ParseError "<source>:<line>:<column>: what".
  static std::shared_ptr<const Schema> parse(const std::string& text, const std::string& source);

  // Accepts "a::b::C" or "::a::b::C"; nullptr when absent.
  const Type* find(const std::string& qualified_name) const;
  std::vector<std::string> struct_names() const;

  Schema() = default;
  Schema(const Schema&) = delete;
  Schema& operator=(const Schema&) = delete;

 private:
  friend class Parser;
  std::vector<std::unique_ptr<Type>> types_;
  std::map<std::string, Type*> named_;
  std::map<std::string, int64_t> constants_;
};

}  // namespace rehab::mcap::idl
