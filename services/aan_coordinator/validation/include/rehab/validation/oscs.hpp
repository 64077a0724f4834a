// The optimised stimulation control of the upper-limb paper ([O] §3, Figs. 8–10) in virtual time:
// the simulated elbow exoskeleton runs the iterations between the configured angles in automatic
// stimulation mode; the pain fed to the session is the plant's TRUE pain (sampled at 50 Hz), not a
// fuzzy estimate, so this scenario checks the protocol, not the estimator. The patient's
// comfortable range shrinks over the session (soreness) with some scatter, so pain passes the
// threshold in part of the iterations only: there pain relief is switched on and the range is
// reduced; relax stimulation follows the last iteration.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rehab::validation {

struct OscsOptions {
  std::uint64_t seed = 1;
  int iterations = 30;
  double pain_threshold = 6.0;
};

struct OscsIteration {
  int iteration = 0;
  double comfortable_limit_deg = 0.0;  // the patient's limit in this iteration (model input)
  double rom_deg = 0.0;                // largest excursion from the start angle
  double peak_pain = 0.0;              // true pain, 0..10
  double pain_relief_s = 0.0;          // time with pain-relief stimulation in the iteration
  bool pain_active = false;            // pain supervision fired during the iteration
  double duration_s = 0.0;
};

struct OscsResult {
  OscsOptions options;
  double start_deg = 0.0, end_deg = 0.0, reduced_end_deg = 0.0;
  std::vector<OscsIteration> iterations;
  double finished_t_s = 0.0;
  double relax_s = 0.0;  // relax stimulation measured after the last iteration
  double relax_configured_s = 0.0;
  bool off_after_relax = false;  // stimulation off once the relax period is over
  int pain_events = 0;           // pain supervision transitions (above and below)
};

OscsResult run_oscs_scenario(const OscsOptions& options);
std::string format_oscs_report(const OscsResult& result);
nlohmann::json oscs_json(const OscsResult& result);

}  // namespace rehab::validation
