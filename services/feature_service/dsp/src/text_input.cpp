#include "rehab/dsp/text_input.hpp"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#include "rehab/dsp/frame_check.hpp"

namespace rehab::dsp {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

enum class Parsed { kOk, kNotNumber, kNonFinite };

Parsed parse_number(std::string_view field, double& value) {
  // strtod needs a terminated string; EMG samples are short, longer fields are not numbers.
  char buf[64];
  if (field.empty() || field.size() >= sizeof buf) return Parsed::kNotNumber;
  std::memcpy(buf, field.data(), field.size());
  buf[field.size()] = '\0';
  char* end = nullptr;
  value = std::strtod(buf, &end);
  if (end != buf + field.size()) return Parsed::kNotNumber;
  return std::isfinite(value) ? Parsed::kOk : Parsed::kNonFinite;
}

// Calls fn(field_index0, field) for each field; returns the number of fields.
template <typename Fn>
int for_each_field(std::string_view line, char sep, Fn&& fn) {
  int index = 0;
  if (sep == ' ') {
    std::size_t pos = 0;
    while (pos < line.size()) {
      while (pos < line.size() && is_space(line[pos])) ++pos;
      if (pos >= line.size()) break;
      std::size_t end = pos;
      while (end < line.size() && !is_space(line[end])) ++end;
      fn(index++, line.substr(pos, end - pos));
      pos = end;
    }
    return index;
  }
  std::size_t pos = 0;
  while (true) {
    const std::size_t cut = line.find(sep, pos);
    const std::string_view field =
        line.substr(pos, cut == std::string_view::npos ? std::string_view::npos : cut - pos);
    fn(index++, trim(field));
    if (cut == std::string_view::npos) break;
    pos = cut + 1;
  }
  return index;
}

}  // namespace

TextRowParser::TextRowParser(std::vector<int> columns) : columns_(std::move(columns)) {
  if (columns_.size() > static_cast<std::size_t>(kMaxChannels)) {
    throw std::invalid_argument("at most " + std::to_string(kMaxChannels) +
                                " columns can be selected, got " + std::to_string(columns_.size()));
  }
  for (int c : columns_) {
    if (c < 1) {
      throw std::invalid_argument("column numbers are 1-based, got " + std::to_string(c));
    }
  }
}

int TextRowParser::output_columns() const {
  return columns_.empty() ? input_fields_ : static_cast<int>(columns_.size());
}

LineResult TextRowParser::parse(std::string_view line, double* out) noexcept {
  LineResult result;
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  const std::string_view content = trim(line);
  if (content.empty()) return result;
  if (content.front() == '#') {
    result.kind = LineKind::kComment;
    return result;
  }
  char sep = separator_;
  if (sep == 0) {
    sep = content.find(',') != std::string_view::npos
              ? ','
              : (content.find('\t') != std::string_view::npos ? '\t' : ' ');
  }

  // First pass: count and validate the fields without writing.
  LineKind problem = LineKind::kData;
  int problem_column = 0;
  const int fields = for_each_field(content, sep, [&](int i, std::string_view field) {
    if (problem != LineKind::kData) return;
    double v = 0.0;
    const Parsed p = parse_number(field, v);
    if (p == Parsed::kNotNumber) {
      problem = LineKind::kCorrupted;
      problem_column = i + 1;
    } else if (p == Parsed::kNonFinite) {
      problem = LineKind::kNonFinite;
      problem_column = i + 1;
    }
  });
  result.fields = fields;
  if (problem != LineKind::kData) {
    result.kind = problem;
    result.column = problem_column;
    return result;
  }
  if (input_fields_ != 0 && fields != input_fields_) {
    result.kind = LineKind::kRagged;
    return result;
  }
  if (input_fields_ == 0) {
    for (int c : columns_) {
      if (c > fields) {
        result.kind = LineKind::kMissingColumn;
        result.column = c;
        return result;
      }
    }
    if (columns_.empty() && fields > kMaxChannels) {
      result.kind = LineKind::kTooManyColumns;
      return result;
    }
    input_fields_ = fields;
    separator_ = sep;
  }

  if (columns_.empty()) {
    for_each_field(content, sep,
                   [&](int i, std::string_view field) { parse_number(field, out[i]); });
  } else {
    for_each_field(content, sep, [&](int i, std::string_view field) {
      for (std::size_t k = 0; k < columns_.size(); ++k) {
        if (columns_[k] == i + 1) parse_number(field, out[k]);
      }
    });
  }
  result.kind = LineKind::kData;
  return result;
}

std::string describe(const LineResult& result, const TextRowParser& parser) {
  switch (result.kind) {
    case LineKind::kData:
      return "data";
    case LineKind::kBlank:
      return "blank line";
    case LineKind::kComment:
      return "comment";
    case LineKind::kCorrupted:
      return "field " + std::to_string(result.column) + " is not a number";
    case LineKind::kRagged:
      return "ragged row: " + std::to_string(result.fields) + " field(s), expected " +
             std::to_string(parser.input_fields()) + " as on the first data line";
    case LineKind::kNonFinite:
      return "field " + std::to_string(result.column) + " is NaN or infinite";
    case LineKind::kMissingColumn:
      return "column " + std::to_string(result.column) + " selected but the input has only " +
             std::to_string(result.fields) + " field(s)";
    case LineKind::kTooManyColumns:
      return std::to_string(result.fields) + " fields, more than the " +
             std::to_string(kMaxChannels) + " channels supported (select some with --column)";
  }
  return "unknown";
}

}  // namespace rehab::dsp
