#include "rehab/mcap/cdr.hpp"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace rehab::mcap {

using idl::Kind;
using idl::Type;

namespace {

constexpr int kMaxDepth = 64;

size_t primitive_size(Kind k) {
  switch (k) {
    case Kind::kBool:
    case Kind::kChar:
    case Kind::kOctet:
    case Kind::kInt8:
    case Kind::kUint8:
      return 1;
    case Kind::kInt16:
    case Kind::kUint16:
      return 2;
    case Kind::kInt32:
    case Kind::kUint32:
    case Kind::kFloat32:
    case Kind::kEnum:
      return 4;
    case Kind::kInt64:
    case Kind::kUint64:
    case Kind::kFloat64:
      return 8;
    default:
      return 0;
  }
}

size_t saturating_add(size_t a, size_t b) { return a > SIZE_MAX - b ? SIZE_MAX : a + b; }
size_t saturating_mul(size_t a, size_t b) { return b != 0 && a > SIZE_MAX / b ? SIZE_MAX : a * b; }

// Smallest number of bytes one element can occupy (alignment aside): bounds a sequence or array
// count against the bytes left so a corrupt count cannot make us allocate gigabytes. A struct
// occupies at least the sum of its members; an empty struct nothing (the value budget bounds it).
size_t min_size(const Type& t, int depth = 0) {
  const Type& r = idl::resolved(t);
  const size_t p = primitive_size(r.kind);
  if (p != 0) return p;
  if (r.kind == Kind::kString || r.kind == Kind::kSequence) return 4;
  if (depth > kMaxDepth) return 0;
  if (r.kind == Kind::kArray) return saturating_mul(r.bound, min_size(*r.element, depth + 1));
  if (r.kind == Kind::kStruct) {
    size_t sum = r.base != nullptr ? min_size(*r.base, depth + 1) : 0;
    for (const idl::Field& f : r.fields) sum = saturating_add(sum, min_size(*f.type, depth + 1));
    return sum;
  }
  return 0;
}

double shortest_float(float f) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof(buf) - 1, f);
  *res.ptr = '\0';
  return std::strtod(buf, nullptr);
}

// Where the decoder is, built only when an error needs to name it.
struct Path {
  const Path* parent = nullptr;
  const std::string* field = nullptr;
  int64_t index = -1;
  std::string str() const {
    std::string base = parent != nullptr ? parent->str() : std::string();
    if (field != nullptr) return base.empty() ? *field : base + "." + *field;
    if (index >= 0) return base + "[" + std::to_string(index) + "]";
    return base;
  }
};

class Decoder {
 public:
  // Every value decoded costs one unit of a budget of the payload's size plus 1024: a value takes
  // at least one byte unless it is an empty struct, so no real message reaches it, and a schema
  // of empty structs in large arrays cannot make one message of a few bytes fill the memory.
  Decoder(const uint8_t* data, size_t size, bool swap)
      : p_(data), n_(size), swap_(swap), budget_(saturating_add(size, 1024)) {}
  std::string error;

  bool value(const Type& t, nlohmann::json& out, const Path& path, int depth) {
    if (depth > kMaxDepth) return fail(path, "nesting deeper than 64");
    if (++values_ > budget_) {
      return fail(path, "more than " + std::to_string(budget_) + " values in a payload of " +
                            std::to_string(n_) + " bytes (a schema of empty structs?)");
    }
    const Type& r = idl::resolved(t);
    switch (r.kind) {
      case Kind::kBool: {
        uint8_t v = 0;
        if (!raw(&v, 1, path)) return false;
        out = v != 0;
        return true;
      }
      case Kind::kChar: {
        char v = 0;
        if (!raw(&v, 1, path)) return false;
        out = std::string(1, v);
        return true;
      }
      case Kind::kOctet:
      case Kind::kUint8:
        return num<uint8_t>(out, path);
      case Kind::kInt8:
        return num<int8_t>(out, path);
      case Kind::kInt16:
        return num<int16_t>(out, path);
      case Kind::kUint16:
        return num<uint16_t>(out, path);
      case Kind::kInt32:
        return num<int32_t>(out, path);
      case Kind::kUint32:
        return num<uint32_t>(out, path);
      case Kind::kInt64:
        return num<int64_t>(out, path);
      case Kind::kUint64:
        return num<uint64_t>(out, path);
      case Kind::kFloat64:
        return num<double>(out, path);
      case Kind::kFloat32: {
        float f = 0;
        if (!prim(f, path)) return false;
        out = shortest_float(f);
        return true;
      }
      case Kind::kEnum: {
        int32_t v = 0;
        if (!prim(v, path)) return false;
        for (const auto& [name, ev] : r.enumerators) {
          if (ev == v) {
            out = name;
            return true;
          }
        }
        out = v;
        return true;
      }
      case Kind::kString: {
        uint32_t len = 0;
        if (!prim(len, path)) return false;
        if (len > n_ - pos_)
          return fail(path, "string length " + std::to_string(len) + " exceeds payload");
        const char* s = reinterpret_cast<const char*>(p_ + pos_);
        size_t slen = len;
        if (slen > 0 && s[slen - 1] == '\0') --slen;  // the length counts the NUL
        if (r.bound != 0 && slen > r.bound) {
          return fail(path, "string of " + std::to_string(slen) + " chars exceeds bound " +
                                std::to_string(r.bound));
        }
        out = std::string(s, slen);
        pos_ += len;
        return true;
      }
      case Kind::kStruct: {
        out = nlohmann::json::object();
        return fields(r, out, path, depth);
      }
      case Kind::kSequence:
      case Kind::kArray: {
        uint32_t count = r.bound;
        if (r.kind == Kind::kSequence) {
          if (!prim(count, path)) return false;
          if (r.bound != 0 && count > r.bound) {
            return fail(path, "sequence of " + std::to_string(count) + " exceeds bound " +
                                  std::to_string(r.bound));
          }
        }
        const size_t ms = min_size(*r.element);
        if (ms != 0 && count > (n_ - pos_) / ms) {
          return fail(path, "element count " + std::to_string(count) + " exceeds payload");
        }
        out = nlohmann::json::array();
        auto& arr = out.get_ref<nlohmann::json::array_t&>();
        arr.reserve(std::min<size_t>(count, budget_ - std::min(values_, budget_)));
        for (uint32_t i = 0; i < count; ++i) {
          arr.emplace_back();
          const Path item{&path, nullptr, i};
          if (!value(*r.element, arr.back(), item, depth + 1)) return false;
        }
        return true;
      }
      default:
        return fail(path, std::string("cannot decode type kind ") + idl::kind_name(r.kind));
    }
  }

  size_t pos() const { return pos_; }

 private:
  bool fields(const Type& s, nlohmann::json& out, const Path& path, int depth) {
    if (s.base != nullptr && !fields(*s.base, out, path, depth + 1)) return false;
    for (const idl::Field& f : s.fields) {
      nlohmann::json& slot = out[f.name];
      const Path member{&path, &f.name, -1};
      if (!value(*f.type, slot, member, depth + 1)) return false;
    }
    return true;
  }

  bool fail(const Path& path, const std::string& what) {
    const std::string where = path.str();
    error = "at byte " + std::to_string(pos_ + 4) +
            (where.empty() ? "" : " (field " + where + ")") + ": " + what;
    return false;
  }

  bool raw(void* v, size_t size, const Path& path) {
    if (size > n_ - pos_)
      return fail(path, "payload ends early (" + std::to_string(n_ - pos_) + " bytes left, " +
                            std::to_string(size) + " needed)");
    std::memcpy(v, p_ + pos_, size);
    pos_ += size;
    return true;
  }

  template <typename T>
  bool prim(T& v, const Path& path) {
    // XCDR1: align to the primitive's size, counted from the byte after the encapsulation header.
    const size_t align = sizeof(T);
    const size_t pad = (align - pos_ % align) % align;
    if (pad > n_ - pos_) return fail(path, "payload ends inside alignment padding");
    pos_ += pad;
    if (!raw(&v, sizeof(T), path)) return false;
    if (swap_ && sizeof(T) > 1) {
      auto* b = reinterpret_cast<uint8_t*>(&v);
      for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    }
    return true;
  }

  template <typename T>
  bool num(nlohmann::json& out, const Path& path) {
    T v{};
    if (!prim(v, path)) return false;
    out = v;
    return true;
  }

  const uint8_t* p_;
  size_t n_;
  size_t pos_ = 0;
  bool swap_;
  size_t budget_;
  size_t values_ = 0;
};

}  // namespace

CdrDecoder::CdrDecoder(std::shared_ptr<const idl::Schema> schema, const std::string& type_name)
    : schema_(std::move(schema)), root_(nullptr) {
  const Type* t = schema_->find(type_name);
  if (t == nullptr || idl::resolved(*t).kind != Kind::kStruct) {
    std::string known;
    for (const auto& n : schema_->struct_names()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("type '" + type_name +
                                "' is not a struct of the schema (structs: " + known + ")");
  }
  root_ = &idl::resolved(*t);
}

CdrDecoder CdrDecoder::from_schema(const SchemaInfo& schema) {
  if (schema.encoding != "omgidl") {
    throw std::invalid_argument("schema '" + schema.name + "' (id " + std::to_string(schema.id) +
                                ") has encoding '" + schema.encoding + "', expected 'omgidl'");
  }
  const std::string text(schema.data.begin(), schema.data.end());
  return CdrDecoder(idl::Schema::parse(text, "schema '" + schema.name + "'"), schema.name);
}

bool CdrDecoder::decode(const uint8_t* data, size_t size, nlohmann::json& out,
                        std::string& error) const {
  if (size < 4) {
    error = "payload of " + std::to_string(size) + " bytes has no encapsulation header";
    return false;
  }
  // Representation identifier (big-endian on the wire): 0x0000 CDR_BE, 0x0001 CDR_LE.
  const uint16_t rep = static_cast<uint16_t>(data[0] << 8 | data[1]);
  if (rep != 0x0000 && rep != 0x0001) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "%02x %02x", data[0], data[1]);
    error = std::string("encapsulation ") + hex +
            " not supported (only plain XCDR1 CDR: 00 00 big-endian, 00 01 little-endian)";
    return false;
  }
  Decoder d(data + 4, size - 4, rep == 0x0000);
  const Path root;
  if (!d.value(*root_, out, root, 0)) {
    error = d.error;
    return false;
  }
  return true;
}

}  // namespace rehab::mcap
