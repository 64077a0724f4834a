// EMG text rows as the file-replay gateway and `rehab dsp` read them: every line gets a kind and
// never crashes; a data line's values are finite and as many as the parser says. The first byte
// chooses the columns (none, or one or two of 1..4), the rest is the text.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string_view>
#include <vector>

#include "rehab/dsp/frame_check.hpp"
#include "rehab/dsp/text_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  std::vector<int> columns;
  const int pick = data[0] % 8;
  if (pick >= 1 && pick <= 4) columns.push_back(pick);
  if (pick >= 5) columns = {pick - 4, 1};
  rehab::dsp::TextRowParser parser(columns);
  std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  double row[rehab::dsp::kMaxChannels];
  while (!text.empty()) {
    const auto cut = text.find('\n');
    const std::string_view line = text.substr(0, cut);
    text = cut == std::string_view::npos ? std::string_view() : text.substr(cut + 1);
    const auto r = parser.parse(line, row);
    if (rehab::dsp::describe(r, parser).empty()) std::abort();
    if (r.kind != rehab::dsp::LineKind::kData) continue;
    const int n = parser.output_columns();
    if (n < 1 || n > rehab::dsp::kMaxChannels) std::abort();
    for (int c = 0; c < n; ++c) {
      if (!std::isfinite(row[c])) std::abort();
    }
  }
  return 0;
}
