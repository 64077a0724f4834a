// The clinical scenario of the lower-limb paper ([A] §2.4.4, §3.2, Table 4, Fig. 8) in virtual
// time: two stroke-patient profiles, each doing two trials of 30 repetitions of knee extension and
// of ankle dorsiflexion with the clinical parameters (V_T 5 mm/s KE, 1 mm/s ADF, t_T 5 s, SDx2,
// blanking 0.5 s). Nobody tells the simulated patients what to do: every repetition they attempt
// the movement with that repetition's capability — how soon they start, how hard they push, how
// long they can keep pushing, how well the muscle answers FES — and the state follows from the
// real EMG chain and session. Capabilities vary from repetition to repetition around a per-patient
// trend (documented in ../../README.md):
//   patient 1: strong knee extension, weak and short-lived ankle dorsiflexion that slows to start
//              in the second trial (mostly Vol in KE, mostly FES Trig in ADF, some FES Auto);
//   patient 2: strong knee extension; ankle dorsiflexion that starts late and weak and improves
//              over the first ~20 repetitions (need for support falls); the therapist lowers the
//              EMG threshold by 20 % from repetition 10.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rehab/session/types.hpp"
#include "rehab/validation/aan_validation.hpp"

namespace rehab::validation {

struct ClinicalOptions {
  std::uint64_t seed = 1;
};

struct ClinicalRepetition {
  int patient = 0;
  Exercise exercise = Exercise::kKneeExtension;
  int trial = 0;       // 1..2
  int repetition = 0;  // 1..30 within the trial
  int index = 0;       // 1..60 over the exercise
  session::AanState final_state = session::AanState::kVol;
  double reaction_s = 0.0;  // this repetition's capability
  double effort = 0.0;      // activation of the attempt
  double endurance_s = 0.0;
  double fes_response = 0.0;
  bool triggered = false;  // an EMG trigger before FES
  double completion_s = session::kNoTime;
  double threshold_scale = 1.0;
};

struct ClinicalRun {
  int patient = 0;
  Exercise exercise = Exercise::kKneeExtension;
  double threshold_uv = 0.0;
  std::array<int, 4> counts{};        // Vol, Trig, Auto, Mech
  std::array<int, 4> paper_counts{};  // [A] Table 4
};

struct ClinicalResult {
  ClinicalOptions options;
  std::vector<ClinicalRun> runs;  // patient 1 KE, ADF; patient 2 KE, ADF
  std::vector<ClinicalRepetition> repetitions;
};

ClinicalResult run_clinical(const ClinicalOptions& options);
std::string format_clinical_report(const ClinicalResult& result);
// Writes the state progression (1 Vol .. 4 Mech per repetition, like [A] Fig. 8) as a PNG with
// gnuplot. Returns an empty string on success, otherwise why it failed.
std::string plot_clinical(const ClinicalResult& result, const std::string& png_file);
nlohmann::json clinical_json(const ClinicalResult& result);

}  // namespace rehab::validation
