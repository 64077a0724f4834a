// Parsing of EMG recorded as text, one row per sample and one column per channel — used by
// `rehab dsp` and reusable by a file-replay source.
//
// Format: fields separated by commas, tabs or spaces (the separator is detected on the first data
// line: ',' if present, else tab, else runs of spaces); spaces around comma/tab fields are ignored;
// a line whose first non-blank character is '#' is a comment; blank lines are ignored; a trailing
// CR (Windows line ends) is dropped. Columns are chosen 1-based (like cut and awk).
// The parser never throws while parsing: each line gets a LineKind, and the caller decides what is
// fatal (the CLI: ragged rows, non-finite values, missing columns) and what is skipped and counted
// (corrupted lines: a field that is not a number).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace rehab::dsp {

enum class LineKind {
  kData,
  kBlank,
  kComment,
  kCorrupted,      // a field is not a number (or is empty)
  kRagged,         // a different number of fields than the first data line
  kNonFinite,      // a field parses as NaN or ±Inf
  kMissingColumn,  // a selected column is beyond the fields of the input
  kTooManyColumns  // no selection and more fields than kMaxChannels
};

struct LineResult {
  LineKind kind = LineKind::kBlank;
  int column = 0;  // 1-based field the problem is in (kCorrupted, kNonFinite, kMissingColumn)
  int fields = 0;  // fields found on the line
};

class TextRowParser {
 public:
  // `columns`: 1-based field numbers to output, in that order; empty selects every field.
  // Throws std::invalid_argument for a column < 1 or more than kMaxChannels columns.
  explicit TextRowParser(std::vector<int> columns = {});

  // Parses one line (without or with its '\n'; a trailing '\r' is ignored). For kData writes
  // output_columns() values to `out`, which must have room for kMaxChannels. Never allocates.
  LineResult parse(std::string_view line, double* out) noexcept;

  // Fields per data line (set by the first data line; 0 before it).
  int input_fields() const { return input_fields_; }
  // Values written per data line (0 before the first data line when no columns were selected).
  int output_columns() const;
  char separator() const { return separator_; }  // ',', '\t', ' ', or 0 before the first data line

 private:
  std::vector<int> columns_;
  int input_fields_ = 0;
  char separator_ = 0;
};

std::string describe(const LineResult& result, const TextRowParser& parser);

}  // namespace rehab::dsp
