#include "rehab/mcap/idl.hpp"

#include <cctype>
#include <functional>
#include <set>

namespace rehab::mcap::idl {

const Type& resolved(const Type& t) {
  const Type* p = &t;
  // Bounded so a (rejected) alias cycle could never loop.
  for (int i = 0; i < 64 && p->kind == Kind::kAlias && p->element != nullptr; ++i) p = p->element;
  return *p;
}

bool is_primitive(Kind k) {
  switch (k) {
    case Kind::kBool:
    case Kind::kChar:
    case Kind::kOctet:
    case Kind::kInt8:
    case Kind::kUint8:
    case Kind::kInt16:
    case Kind::kUint16:
    case Kind::kInt32:
    case Kind::kUint32:
    case Kind::kInt64:
    case Kind::kUint64:
    case Kind::kFloat32:
    case Kind::kFloat64:
      return true;
    default:
      return false;
  }
}

const char* kind_name(Kind k) {
  switch (k) {
    case Kind::kBool:
      return "boolean";
    case Kind::kChar:
      return "char";
    case Kind::kOctet:
      return "octet";
    case Kind::kInt8:
      return "int8";
    case Kind::kUint8:
      return "uint8";
    case Kind::kInt16:
      return "int16";
    case Kind::kUint16:
      return "uint16";
    case Kind::kInt32:
      return "int32";
    case Kind::kUint32:
      return "uint32";
    case Kind::kInt64:
      return "int64";
    case Kind::kUint64:
      return "uint64";
    case Kind::kFloat32:
      return "float";
    case Kind::kFloat64:
      return "double";
    case Kind::kString:
      return "string";
    case Kind::kEnum:
      return "enum";
    case Kind::kStruct:
      return "struct";
    case Kind::kSequence:
      return "sequence";
    case Kind::kArray:
      return "array";
    case Kind::kAlias:
      return "typedef";
    case Kind::kUnresolved:
      return "unresolved";
  }
  return "?";
}

namespace {

enum class Tok { kIdent, kInt, kString, kPunct, kEnd };

struct Token {
  Tok kind = Tok::kEnd;
  std::string text;
  int64_t value = 0;
  int line = 1;
  int column = 1;
};

std::vector<Token> tokenize(const std::string& s, const std::string& source) {
  std::vector<Token> out;
  size_t i = 0;
  int line = 1, col = 1;
  auto fail = [&](const std::string& what) {
    throw ParseError(source + ":" + std::to_string(line) + ":" + std::to_string(col) + ": " + what);
  };
  auto advance = [&](size_t n) {
    for (size_t k = 0; k < n && i < s.size(); ++k, ++i) {
      if (s[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
  };
  bool line_start = true;
  while (i < s.size()) {
    const char c = s[i];
    if (c == '\n') {
      line_start = true;
      advance(1);
      continue;
    }
    if (std::isspace(static_cast<unsigned char>(c))) {
      advance(1);
      continue;
    }
    if (c == '#' && line_start) {  // preprocessor line: #include, #pragma, include guards
      while (i < s.size() && s[i] != '\n') advance(1);
      continue;
    }
    line_start = false;
    if (c == '/' && i + 1 < s.size() && s[i + 1] == '/') {
      while (i < s.size() && s[i] != '\n') advance(1);
      continue;
    }
    if (c == '/' && i + 1 < s.size() && s[i + 1] == '*') {
      const size_t end = s.find("*/", i + 2);
      if (end == std::string::npos) fail("unterminated comment");
      advance(end + 2 - i);
      continue;
    }
    Token t;
    t.line = line;
    t.column = col;
    if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      size_t j = i;
      while (j < s.size() && (std::isalnum(static_cast<unsigned char>(s[j])) || s[j] == '_')) ++j;
      t.kind = Tok::kIdent;
      t.text = s.substr(i, j - i);
      advance(j - i);
    } else if (std::isdigit(static_cast<unsigned char>(c))) {
      size_t j = i;
      int base = 10;
      if (c == '0' && i + 1 < s.size() && (s[i + 1] == 'x' || s[i + 1] == 'X')) {
        base = 16;
        j += 2;
      }
      const size_t digits = j;
      while (j < s.size() && std::isxdigit(static_cast<unsigned char>(s[j]))) ++j;
      if (j < s.size() && (s[j] == '.' || s[j] == 'e' || s[j] == 'E') && base == 10) {
        // Floating constants only appear in annotations/defaults we ignore; keep as text.
        while (j < s.size() && (std::isalnum(static_cast<unsigned char>(s[j])) || s[j] == '.' ||
                                s[j] == '-' || s[j] == '+'))
          ++j;
        t.kind = Tok::kString;
      } else {
        t.kind = Tok::kInt;
        try {
          t.value = std::stoll(s.substr(digits, j - digits), nullptr, base);
        } catch (const std::exception&) {
          fail("bad integer '" + s.substr(i, j - i) + "'");
        }
      }
      t.text = s.substr(i, j - i);
      advance(j - i);
    } else if (c == '"') {
      size_t j = i + 1;
      while (j < s.size() && s[j] != '"') j += (s[j] == '\\') ? 2 : 1;
      if (j >= s.size()) fail("unterminated string literal");
      t.kind = Tok::kString;
      t.text = s.substr(i + 1, j - i - 1);
      advance(j + 1 - i);
    } else if (c == ':' && i + 1 < s.size() && s[i + 1] == ':') {
      t.kind = Tok::kPunct;
      t.text = "::";
      advance(2);
    } else if (std::string("{}[]()<>;,=:@+-*/").find(c) != std::string::npos) {
      t.kind = Tok::kPunct;
      t.text = std::string(1, c);
      advance(1);
    } else {
      fail(std::string("unexpected character '") + c + "'");
    }
    out.push_back(std::move(t));
  }
  Token end;
  end.line = line;
  end.column = col;
  out.push_back(end);
  return out;
}

}  // namespace

class Parser {
 public:
  Parser(const std::string& text, const std::string& source)
      : source_(source), toks_(tokenize(text, source)), schema_(std::make_shared<Schema>()) {}

  std::shared_ptr<const Schema> run() {
    while (peek().kind != Tok::kEnd) definition();
    resolve_all();
    return schema_;
  }

 private:
  struct Annotations {
    bool key = false;
    bool has_value = false;
    int64_t value = 0;
  };

  [[noreturn]] void fail_at(const Token& t, const std::string& what) const {
    throw ParseError(source_ + ":" + std::to_string(t.line) + ":" + std::to_string(t.column) +
                     ": " + what);
  }
  const Token& peek(size_t ahead = 0) const {
    return toks_[std::min(pos_ + ahead, toks_.size() - 1)];
  }
  const Token& next() {
    const Token& t = peek();
    if (pos_ < toks_.size() - 1) ++pos_;
    return t;
  }
  bool accept(const char* punct) {
    if (peek().kind == Tok::kPunct && peek().text == punct) {
      next();
      return true;
    }
    return false;
  }
  void expect(const char* punct) {
    if (!accept(punct)) {
      fail_at(peek(), std::string("expected '") + punct + "', found " + describe(peek()));
    }
  }
  static std::string describe(const Token& t) {
    return t.kind == Tok::kEnd ? "end of text" : "'" + t.text + "'";
  }
  std::string ident() {
    const Token& t = next();
    if (t.kind != Tok::kIdent) fail_at(t, "expected a name, found " + describe(t));
    return t.text;
  }
  std::string qualify(const std::string& n) const { return scope_.empty() ? n : scope_ + "::" + n; }

  // Modules and sequences nest by recursion in this parser: at most kMaxNesting deep.
  static constexpr std::size_t kMaxNesting = 64;
  struct Nesting {
    Nesting(Parser& p, const Token& at, const char* what) : parser(p) {
      if (++parser.nesting_ > kMaxNesting) {
        parser.fail_at(
            at, std::string(what) + " nested more than " + std::to_string(kMaxNesting) + " deep");
      }
    }
    ~Nesting() { --parser.nesting_; }
    Nesting(const Nesting&) = delete;
    Nesting& operator=(const Nesting&) = delete;
    Parser& parser;
  };
  std::size_t nesting_ = 0;

  Type* make(Kind k) {
    schema_->types_.push_back(std::make_unique<Type>());
    Type* t = schema_->types_.back().get();
    t->kind = k;
    return t;
  }

  void declare(Type* t, const Token& at) {
    auto& slot = schema_->named_[t->name];
    if (slot != nullptr && !(slot->kind == Kind::kStruct && slot->fields.empty())) {
      fail_at(at, "'" + t->name + "' is defined twice");
    }
    slot = t;
  }

  Annotations annotations() {
    Annotations a;
    while (peek().kind == Tok::kPunct && peek().text == "@") {
      next();
      const Token& at = peek();
      std::string name = ident();
      while (accept("::")) name = ident();
      if (name == "optional") fail_at(at, "@optional members are not supported");
      if (name == "key") a.key = true;
      if (accept("(")) {
        if (name == "key" && peek().kind == Tok::kIdent)
          a.key = peek().text != "FALSE" && peek().text != "false";
        if (name == "value") {
          a.has_value = true;
          a.value = const_expr();
          expect(")");
          continue;
        }
        int depth = 1;
        while (depth > 0) {
          const Token& t = next();
          if (t.kind == Tok::kEnd) fail_at(t, "unterminated annotation @" + name);
          if (t.kind == Tok::kPunct && t.text == "(") ++depth;
          if (t.kind == Tok::kPunct && t.text == ")") --depth;
        }
      }
    }
    return a;
  }

  void definition() {
    annotations();
    if (accept(";")) return;
    const Token& t = peek();
    if (t.kind != Tok::kIdent) fail_at(t, "expected a definition, found " + describe(t));
    if (t.text == "module") {
      next();
      const std::string name = ident();
      expect("{");
      // Bounded, as every nesting here: a hostile schema must not overflow the stack.
      const Nesting guard(*this, t, "modules");
      const std::string saved = scope_;
      scope_ = qualify(name);
      while (!accept("}")) {
        if (peek().kind == Tok::kEnd) fail_at(peek(), "module '" + name + "' is not closed");
        definition();
      }
      scope_ = saved;
      expect(";");
    } else if (t.text == "struct") {
      struct_def();
    } else if (t.text == "enum") {
      enum_def();
    } else if (t.text == "typedef") {
      typedef_def();
    } else if (t.text == "const") {
      const_def();
    } else if (t.text == "union" || t.text == "bitmask" || t.text == "bitset" ||
               t.text == "interface" || t.text == "valuetype" || t.text == "exception") {
      fail_at(t, "'" + t.text + "' definitions are not supported");
    } else {
      fail_at(t, "expected module, struct, enum, typedef or const, found " + describe(t));
    }
  }

  void struct_def() {
    next();
    const Token& at = peek();
    const std::string name = qualify(ident());
    if (accept(";")) {  // forward declaration
      if (schema_->named_.count(name) == 0) {
        Type* fwd = make(Kind::kStruct);
        fwd->name = name;
        schema_->named_[name] = fwd;
      }
      return;
    }
    Type* t = nullptr;
    const auto it = schema_->named_.find(name);
    if (it != schema_->named_.end() && it->second->kind == Kind::kStruct &&
        it->second->fields.empty()) {
      t = it->second;  // completes a forward declaration
    } else {
      t = make(Kind::kStruct);
      t->name = name;
      declare(t, at);
    }
    if (accept(":")) t->base = type_ref_name();
    expect("{");
    std::set<std::string> names;
    while (!accept("}")) {
      if (peek().kind == Tok::kEnd) fail_at(peek(), "struct '" + name + "' is not closed");
      const Annotations a = annotations();
      Type* ft = type_spec();
      do {
        const Token& nt = peek();
        const std::string fname = ident();
        if (!names.insert(fname).second) fail_at(nt, "member '" + fname + "' appears twice");
        t->fields.push_back({fname, array_dims(ft), a.key});
      } while (accept(","));
      expect(";");
    }
    expect(";");
  }

  void enum_def() {
    next();
    const Token& at = peek();
    Type* t = make(Kind::kEnum);
    t->name = qualify(ident());
    declare(t, at);
    expect("{");
    int64_t value = 0;
    do {
      if (peek().kind == Tok::kPunct && peek().text == "}") break;
      const Annotations a = annotations();
      const std::string e = ident();
      if (a.has_value) value = a.value;
      t->enumerators.emplace_back(e, static_cast<int32_t>(value));
      // Enumerators are visible in the enclosing scope, as constants.
      schema_->constants_[qualify(e)] = value;
      ++value;
    } while (accept(","));
    expect("}");
    expect(";");
    if (t->enumerators.empty()) fail_at(at, "enum '" + t->name + "' has no enumerators");
  }

  void typedef_def() {
    next();
    Type* target = type_spec();
    do {
      const Token& at = peek();
      Type* alias = make(Kind::kAlias);
      alias->name = qualify(ident());
      alias->element = array_dims(target);
      declare(alias, at);
    } while (accept(","));
    expect(";");
  }

  void const_def() {
    next();
    type_spec();
    const std::string name = qualify(ident());
    expect("=");
    if (peek().kind == Tok::kString) {  // string or floating constant: not usable as a bound
      next();
    } else {
      schema_->constants_[name] = const_expr();
    }
    expect(";");
  }

  // Integer constant expressions, as used in bounds and @value.
  int64_t const_expr() {
    int64_t v = const_term();
    while (true) {
      if (accept("+")) {
        v += const_term();
      } else if (accept("-")) {
        v -= const_term();
      } else {
        return v;
      }
    }
  }
  int64_t const_term() {
    int64_t v = const_unary();
    while (true) {
      if (accept("*")) {
        v *= const_unary();
      } else if (peek().kind == Tok::kPunct && peek().text == "/") {
        const Token& at = next();
        const int64_t d = const_unary();
        if (d == 0) fail_at(at, "division by zero in constant expression");
        v /= d;
      } else {
        return v;
      }
    }
  }
  int64_t const_unary() {
    if (accept("-")) return -const_unary();
    if (accept("(")) {
      const int64_t v = const_expr();
      expect(")");
      return v;
    }
    const Token& t = peek();
    if (t.kind == Tok::kInt) {
      next();
      return t.value;
    }
    if (t.kind == Tok::kIdent || (t.kind == Tok::kPunct && t.text == "::")) {
      const std::string n = scoped_name();
      for (const std::string& cand : candidates(n, scope_)) {
        const auto it = schema_->constants_.find(cand);
        if (it != schema_->constants_.end()) return it->second;
      }
      fail_at(t, "unknown constant '" + n + "'");
    }
    fail_at(t, "expected an integer constant, found " + describe(t));
  }

  uint32_t bound_expr() {
    const Token& at = peek();
    const int64_t v = const_expr();
    if (v <= 0 || v > 0x7fffffff)
      fail_at(at, "bound must be a positive integer, got " + std::to_string(v));
    return static_cast<uint32_t>(v);
  }

  Type* array_dims(Type* element) {
    std::vector<uint32_t> dims;
    while (accept("[")) {
      if (dims.size() == kMaxNesting)
        fail_at(peek(), "more than " + std::to_string(kMaxNesting) + " array dimensions");
      dims.push_back(bound_expr());
      expect("]");
    }
    // a[2][3] is an array of 2 arrays of 3: wrap from the innermost dimension out.
    for (auto it = dims.rbegin(); it != dims.rend(); ++it) {
      Type* arr = make(Kind::kArray);
      arr->bound = *it;
      arr->element = element;
      element = arr;
    }
    return element;
  }

  std::string scoped_name() {
    std::string n;
    if (accept("::")) n = "::";
    n += ident();
    while (accept("::")) n += "::" + ident();
    return n;
  }

  static std::vector<std::string> candidates(const std::string& n, const std::string& scope) {
    if (n.rfind("::", 0) == 0) return {n.substr(2)};
    std::vector<std::string> out;
    std::string s = scope;
    while (true) {
      out.push_back(s.empty() ? n : s + "::" + n);
      if (s.empty()) break;
      const size_t cut = s.rfind("::");
      s = cut == std::string::npos ? "" : s.substr(0, cut);
    }
    return out;
  }

  Type* type_ref_name() {
    const Token& at = peek();
    Type* t = make(Kind::kUnresolved);
    t->name = scoped_name();
    t->scope = scope_;
    t->line = at.line;
    t->column = at.column;
    return t;
  }

  Type* primitive(Kind k) { return make(k); }

  Type* type_spec() {
    const Token& t = peek();
    if (t.kind == Tok::kPunct && t.text == "::") return type_ref_name();
    if (t.kind != Tok::kIdent) fail_at(t, "expected a type, found " + describe(t));
    const std::string w = t.text;
    static const std::map<std::string, Kind> kSimple = {
        {"boolean", Kind::kBool},  {"char", Kind::kChar},      {"octet", Kind::kOctet},
        {"byte", Kind::kOctet},    {"int8", Kind::kInt8},      {"uint8", Kind::kUint8},
        {"int16", Kind::kInt16},   {"uint16", Kind::kUint16},  {"int32", Kind::kInt32},
        {"uint32", Kind::kUint32}, {"int64", Kind::kInt64},    {"uint64", Kind::kUint64},
        {"float", Kind::kFloat32}, {"double", Kind::kFloat64}, {"short", Kind::kInt16}};
    if (w == "wchar" || w == "wstring" || w == "fixed" || w == "any" || w == "map") {
      fail_at(t, "type '" + w + "' is not supported");
    }
    const auto it = kSimple.find(w);
    if (it != kSimple.end()) {
      next();
      return primitive(it->second);
    }
    if (w == "long") {
      next();
      if (peek().kind == Tok::kIdent && peek().text == "double") {
        fail_at(t, "type 'long double' is not supported");
      }
      if (peek().kind == Tok::kIdent && peek().text == "long") {
        next();
        return primitive(Kind::kInt64);
      }
      return primitive(Kind::kInt32);
    }
    if (w == "unsigned") {
      next();
      const Token& u = next();
      if (u.kind == Tok::kIdent && u.text == "short") return primitive(Kind::kUint16);
      if (u.kind == Tok::kIdent && u.text == "long") {
        if (peek().kind == Tok::kIdent && peek().text == "long") {
          next();
          return primitive(Kind::kUint64);
        }
        return primitive(Kind::kUint32);
      }
      fail_at(u, "expected 'short' or 'long' after 'unsigned'");
    }
    if (w == "string") {
      next();
      Type* s = make(Kind::kString);
      if (accept("<")) {
        s->bound = bound_expr();
        expect(">");
      }
      return s;
    }
    if (w == "sequence") {
      next();
      expect("<");
      const Nesting guard(*this, t, "sequences");
      Type* seq = make(Kind::kSequence);
      seq->element = type_spec();
      if (accept(",")) seq->bound = bound_expr();
      expect(">");
      return seq;
    }
    return type_ref_name();
  }

  // Replaces every unresolved reference by the named type it denotes.
  void resolve_all() {
    std::function<Type*(Type*)> resolve = [&](Type* t) -> Type* {
      if (t == nullptr || t->kind != Kind::kUnresolved) return t;
      for (const std::string& cand : candidates(t->name, t->scope)) {
        const auto it = schema_->named_.find(cand);
        if (it != schema_->named_.end()) return it->second;
      }
      throw ParseError(source_ + ":" + std::to_string(t->line) + ":" + std::to_string(t->column) +
                       ": unknown type '" + t->name + "'");
    };
    for (auto& up : schema_->types_) {
      Type* t = up.get();
      if (t->kind == Kind::kUnresolved) continue;
      t->element = resolve(t->element);
      for (Field& f : t->fields) f.type = resolve(f.type);
      if (t->base != nullptr) {
        const Type* b = resolve(const_cast<Type*>(t->base));
        if (resolved(*b).kind != Kind::kStruct) {
          throw ParseError(source_ + ": base of '" + t->name + "' is not a struct");
        }
        t->base = &resolved(*b);
      }
    }
    // Reject alias cycles and structs that contain themselves by value (infinite size).
    for (auto& up : schema_->types_) {
      const Type* t = up.get();
      int hops = 0;
      while (t->kind == Kind::kAlias) {
        t = t->element;
        if (++hops > 32) throw ParseError(source_ + ": typedef cycle at '" + up->name + "'");
      }
    }
    for (auto& [name, t] : schema_->named_) {
      if (t->kind == Kind::kStruct && t->fields.empty() && t->base == nullptr) {
        // A forward-declared struct that is never defined is only an error when used by value;
        // keep it as an empty struct, which decodes to {} (as IDL compilers do for empty structs).
        (void)name;
      }
      std::set<const Type*> path;
      check_by_value(t, path);
    }
  }

  void check_by_value(const Type* t, std::set<const Type*>& path) {
    const Type& r = resolved(*t);
    if (r.kind == Kind::kArray) {
      check_by_value(r.element, path);
      return;
    }
    if (r.kind != Kind::kStruct) return;
    if (!path.insert(&r).second) {
      throw ParseError(source_ + ": struct '" + r.name + "' contains itself (use a sequence)");
    }
    if (r.base != nullptr) check_by_value(r.base, path);
    for (const Field& f : r.fields) check_by_value(f.type, path);
    path.erase(&r);
  }

  std::string source_;
  std::vector<Token> toks_;
  size_t pos_ = 0;
  std::string scope_;
  std::shared_ptr<Schema> schema_;
};

std::shared_ptr<const Schema> Schema::parse(const std::string& text, const std::string& source) {
  Parser p(text, source);
  return p.run();
}

const Type* Schema::find(const std::string& qualified_name) const {
  const std::string n =
      qualified_name.rfind("::", 0) == 0 ? qualified_name.substr(2) : qualified_name;
  const auto it = named_.find(n);
  return it == named_.end() ? nullptr : it->second;
}

std::vector<std::string> Schema::struct_names() const {
  std::vector<std::string> out;
  for (const auto& [name, t] : named_) {
    if (t->kind == Kind::kStruct) out.push_back(name);
  }
  return out;
}

}  // namespace rehab::mcap::idl
