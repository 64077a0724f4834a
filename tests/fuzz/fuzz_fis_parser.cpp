// libFuzzer entry for the .fis reader: any bytes must either load or give a FisError, never
// crash, hang or throw anything else. A system that loads must evaluate to finite outputs
// within its output ranges and survive writing and reading back (.fis and JSON) unchanged.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

#include "rehab/fuzzy/engine.hpp"
#include "rehab/fuzzy/fis_io.hpp"

namespace {

using rehab::fuzzy::Engine;
using rehab::fuzzy::EngineOptions;
using rehab::fuzzy::FisError;
using rehab::fuzzy::FisSystem;
using rehab::fuzzy::FisType;

void check_evaluation(const FisSystem& s) {
  Engine engine(s, EngineOptions{101});
  auto ev = engine.make_evaluation();
  std::vector<double> in(s.inputs.size());
  for (double where : {0.0, 0.5, 1.0, 1.7, -0.3}) {
    for (std::size_t i = 0; i < in.size(); ++i) {
      in[i] = s.inputs[i].min + where * (s.inputs[i].max - s.inputs[i].min);
    }
    if (engine.evaluate(in, ev) != rehab::fuzzy::EvalStatus::kOk) std::abort();
    for (std::size_t o = 0; o < ev.outputs.size(); ++o) {
      const double y = ev.outputs[o];
      if (!std::isfinite(y)) std::abort();
      if (s.type == FisType::kMamdani) {
        const auto& v = s.outputs[o];
        const double slack = 1e-9 * (v.max - v.min);
        if (y < v.min - slack || y > v.max + slack) std::abort();
      }
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  FisSystem s;
  try {
    s = rehab::fuzzy::parse_fis(text, "fuzz.fis");
  } catch (const FisError&) {
    return 0;
  }
  check_evaluation(s);
  if (!(rehab::fuzzy::parse_fis(rehab::fuzzy::write_fis(s), "rewritten.fis") == s)) std::abort();
  if (!(rehab::fuzzy::fis_from_json(rehab::fuzzy::to_json(s), "fuzz.json") == s)) std::abort();
  return 0;
}
