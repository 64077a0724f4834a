// The two-block pain model (SPEC §3): block 1 turns four normalised EMG features into muscle
// contraction; block 2 turns contraction, resistive torque and achieved range of motion into a
// pain level. Both blocks are Mamdani .fis files kept with the deployment (deploy/fis/).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "rehab/fuzzy/engine.hpp"

namespace rehab::fuzzy {

// Block 1 inputs in this order; block 2 inputs: contraction, torque, range of motion.
struct PainInputs {
  double rms = 0.0;           // normalised 0-10
  double ssi = 0.0;           // normalised 0-10
  double v_order = 0.0;       // normalised 0-10
  double log_detector = 0.0;  // normalised 0-10
  double torque_nm = 0.0;     // resistive torque T = Kt * I, N·m
  double rom_percent = 0.0;   // range of motion achieved so far, % of the session's goal
};

// Pain classes by fixed bands of the crisp pain (0-10) so consumers need not know the MFs:
// none [0, 2.5), mild [2.5, 5), moderate [5, 7.5), severe [7.5, 10]. The bands split the range
// evenly between the four output MFs' centroid extremes.
enum class PainClass : std::uint8_t { kNone = 0, kMild = 1, kModerate = 2, kSevere = 3 };
constexpr double kMildPainFrom = 2.5;
constexpr double kModeratePainFrom = 5.0;
constexpr double kSeverePainFrom = 7.5;
PainClass classify_pain(double pain);
const char* to_string(PainClass c);

struct RuleFiring {
  int rule = 0;  // 1-based rule number in its file; 0 = empty slot
  double strength = 0.0;
};
constexpr std::size_t kTopRules = 3;

struct PainEstimate {
  double contraction = 0.0;
  double pain = 0.0;
  PainClass pain_class = PainClass::kNone;
  // The strongest rules of each block, strongest first.
  std::array<RuleFiring, kTopRules> top_rules_block1{};
  std::array<RuleFiring, kTopRules> top_rules_block2{};
  // Inputs after clipping to the blocks' ranges (same order as PainInputs).
  std::array<double, 6> inputs_used{};
  bool inputs_clipped = false;
};

// FNV-1a 64-bit hash of bytes, as 16 lower-case hex digits.
std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t hash = 0xcbf29ce484222325ULL);
std::string to_hex(std::uint64_t v);

class PainModel {
 public:
  // Loads and checks both blocks: block 1 has four inputs and one output; block 2 has three
  // inputs and one output, and its first input's range equals block 1's output range.
  // Throws FisError naming the file.
  PainModel(const std::string& block1_path, const std::string& block2_path,
            EngineOptions options = {});
  // From .fis text already in memory (e.g. a file being reloaded); names are for messages.
  static PainModel from_text(std::string_view block1_text, std::string_view block2_text,
                             const std::string& block1_name = "block1",
                             const std::string& block2_name = "block2", EngineOptions options = {});

  // Allocation-free. kNonFiniteInput when any input is NaN/inf (estimate left with NaN pain).
  EvalStatus estimate(const PainInputs& in, PainEstimate& out);

  // FNV-1a 64 over block 1's file bytes followed by block 2's file bytes (hex).
  const std::string& content_hash() const { return hash_; }
  const Engine& block1() const { return block1_; }
  const Engine& block2() const { return block2_; }
  const Evaluation& last_block1() const { return ev1_; }
  const Evaluation& last_block2() const { return ev2_; }

 private:
  PainModel(Engine block1, Engine block2, std::string hash);

  Engine block1_;
  Engine block2_;
  Evaluation ev1_;
  Evaluation ev2_;
  std::string hash_;
};

}  // namespace rehab::fuzzy
