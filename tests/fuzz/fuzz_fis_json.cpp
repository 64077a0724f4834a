// The .fis JSON input of the fuzzy engine: any bytes must load or give a FisError; a system that
// loads evaluates to finite outputs and survives writing to JSON and reading back unchanged.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

#include "rehab/fuzzy/engine.hpp"
#include "rehab/fuzzy/fis_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  rehab::fuzzy::FisSystem s;
  try {
    s = rehab::fuzzy::parse_fis_json(text, "fuzz.json");
  } catch (const rehab::fuzzy::FisError&) {
    return 0;
  }
  rehab::fuzzy::Engine engine(s, rehab::fuzzy::EngineOptions{101});
  auto ev = engine.make_evaluation();
  std::vector<double> in(s.inputs.size());
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = 0.5 * (s.inputs[i].min + s.inputs[i].max);
  if (engine.evaluate(in, ev) != rehab::fuzzy::EvalStatus::kOk) std::abort();
  for (double y : ev.outputs) {
    if (!std::isfinite(y)) std::abort();
  }
  if (!(rehab::fuzzy::fis_from_json(rehab::fuzzy::to_json(s), "again.json") == s)) std::abort();
  return 0;
}
