#include "rehab/fuzzy/pain_model.hpp"

#include <cmath>
#include <limits>

#include "rehab/fuzzy/fis_io.hpp"

namespace rehab::fuzzy {
namespace {

void check_shape(const FisSystem& s, const std::string& name, std::size_t inputs) {
  if (s.type != FisType::kMamdani) throw FisError(name, "a pain-model block must be Mamdani");
  if (s.inputs.size() != inputs || s.outputs.size() != 1) {
    throw FisError(name, "expected " + std::to_string(inputs) + " inputs and 1 output, found " +
                             std::to_string(s.inputs.size()) + " inputs and " +
                             std::to_string(s.outputs.size()) + " outputs");
  }
}

template <std::size_t N>
void top_rules(const std::vector<double>& strengths, std::array<RuleFiring, N>& top) {
  top.fill(RuleFiring{});
  for (std::size_t r = 0; r < strengths.size(); ++r) {
    const double s = strengths[r];
    if (!(s > 0.0)) continue;
    for (std::size_t k = 0; k < N; ++k) {
      if (top[k].rule == 0 || s > top[k].strength) {
        for (std::size_t j = N - 1; j > k; --j) top[j] = top[j - 1];
        top[k] = {static_cast<int>(r + 1), s};
        break;
      }
    }
  }
}

}  // namespace

PainClass classify_pain(double pain) {
  if (pain >= kSeverePainFrom) return PainClass::kSevere;
  if (pain >= kModeratePainFrom) return PainClass::kModerate;
  if (pain >= kMildPainFrom) return PainClass::kMild;
  return PainClass::kNone;
}

const char* to_string(PainClass c) {
  switch (c) {
    case PainClass::kNone:
      return "none";
    case PainClass::kMild:
      return "mild";
    case PainClass::kModerate:
      return "moderate";
    case PainClass::kSevere:
      return "severe";
  }
  return "?";
}

std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t hash) {
  for (unsigned char c : bytes) {
    hash ^= c;
    hash *= 0x100000001b3ULL;
  }
  return hash;
}

std::string to_hex(std::uint64_t v) {
  static const char kDigits[] = "0123456789abcdef";
  std::string s(16, '0');
  for (int i = 15; i >= 0; --i, v >>= 4) s[static_cast<std::size_t>(i)] = kDigits[v & 0xf];
  return s;
}

PainModel::PainModel(Engine block1, Engine block2, std::string hash)
    : block1_(std::move(block1)),
      block2_(std::move(block2)),
      ev1_(block1_.make_evaluation()),
      ev2_(block2_.make_evaluation()),
      hash_(std::move(hash)) {}

PainModel::PainModel(const std::string& block1_path, const std::string& block2_path,
                     EngineOptions options)
    : PainModel(from_text(read_text_file(block1_path), read_text_file(block2_path), block1_path,
                          block2_path, options)) {}

PainModel PainModel::from_text(std::string_view t1, std::string_view t2, const std::string& n1,
                               const std::string& n2, EngineOptions options) {
  FisSystem s1 = parse_fis(t1, n1);
  FisSystem s2 = parse_fis(t2, n2);
  check_shape(s1, n1, 4);
  check_shape(s2, n2, 3);
  const Variable& c_out = s1.outputs[0];
  const Variable& c_in = s2.inputs[0];
  if (c_out.min != c_in.min || c_out.max != c_in.max) {
    throw FisError(n2, "[Input1] '" + c_in.name + "' range must equal block 1's output range [" +
                           std::to_string(c_out.min) + " " + std::to_string(c_out.max) + "]");
  }
  const std::string hash = to_hex(fnv1a64(t2, fnv1a64(t1)));
  return PainModel(Engine(std::move(s1), options), Engine(std::move(s2), options), hash);
}

EvalStatus PainModel::estimate(const PainInputs& in, PainEstimate& out) {
  const double features[4] = {in.rms, in.ssi, in.v_order, in.log_detector};
  EvalStatus st = block1_.evaluate(features, 4, ev1_);
  if (st == EvalStatus::kOk) {
    const double block2_in[3] = {ev1_.outputs[0], in.torque_nm, in.rom_percent};
    st = block2_.evaluate(block2_in, 3, ev2_);
  }
  if (st != EvalStatus::kOk) {
    out.contraction = out.pain = std::numeric_limits<double>::quiet_NaN();
    return st;
  }
  out.contraction = ev1_.outputs[0];
  out.pain = ev2_.outputs[0];
  out.pain_class = classify_pain(out.pain);
  top_rules(ev1_.rule_strengths, out.top_rules_block1);
  top_rules(ev2_.rule_strengths, out.top_rules_block2);
  for (std::size_t i = 0; i < 4; ++i) out.inputs_used[i] = ev1_.inputs_used[i];
  out.inputs_used[4] = ev2_.inputs_used[1];
  out.inputs_used[5] = ev2_.inputs_used[2];
  out.inputs_clipped = ev1_.any_input_clipped || ev2_.input_clipped[1] || ev2_.input_clipped[2];
  return EvalStatus::kOk;
}

}  // namespace rehab::fuzzy
