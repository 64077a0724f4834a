#include "rehab/validation/clinical.hpp"

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <stdexcept>

#include "exercise_models.hpp"
#include "rehab/validation/rig.hpp"

namespace rehab::validation {
namespace {

using session::AanState;

constexpr int kTrials = 2;
constexpr int kRepetitionsPerTrial = 30;
constexpr int kRepetitions = kTrials * kRepetitionsPerTrial;
constexpr double kWaitLimitS = 5.0;  // [A] clinical feasibility test
constexpr double kKsd = 2.0;         // SDx2 with stroke patients
constexpr double kBlankingS = 0.5;
constexpr int kThresholdCutRepetition = 10;  // patient 2, ADF: threshold -20 % from here
constexpr double kThresholdCutScale = 0.8;
const char kCode[4] = {'V', 'T', 'A', 'M'};
const char* const kShort[4] = {"Vol", "Trig", "Auto", "Mech"};

// A capability that moves linearly from `start` (first repetition) to `end` (repetition
// `end_at`, then stays) with log-normal repetition-to-repetition scatter.
struct Trend {
  double start = 1.0;
  double end = 1.0;
  int end_at = kRepetitions;
  double log_sd = 0.0;
  double at(int index0, std::mt19937_64& rng) const {
    const double f = std::min(1.0, static_cast<double>(index0) / std::max(1, end_at - 1));
    std::normal_distribution<double> n(0.0, 1.0);
    return (start + (end - start) * f) * std::exp(log_sd * n(rng));
  }
};

struct PatientExercise {
  int patient = 1;
  Exercise exercise = Exercise::kKneeExtension;
  double velocity_threshold_mm_s = 5.0;
  plant::PatientProfile base;
  Trend reaction_s, effort_v_m_s, endurance_s, fes_response;
  bool threshold_cut = false;
  std::array<int, 4> paper{};
};

plant::PatientProfile base_profile(const detail::ExerciseModel& m, double strength, double emg_uv,
                                   double noise_uv, double fes_v_m_s) {
  plant::PatientProfile p;
  p.strength = strength;
  p.emg_amplitude_uv = emg_uv;
  p.rest_noise_uv = noise_uv;
  p.mains_uv = 3.0;
  p.reaction_time_s = 1.0;
  p.voluntary_effort = 0.3;
  p.small_contraction = 0.05;
  p.small_contraction_s = 0.4;
  p.weak_effort = 0.1;
  p.weak_effort_s = 1.0;
  p.fes_force_per_ma = fes_v_m_s * m.resist_damping() / m.fes_amplitude_ma;
  p.weak_fes_response = 1.0;
  p.goal_position = m.length_m + 0.02;
  p.comfortable_limit = m.joint.max_position + 0.1;
  p.pain_span = 0.05;
  p.drop_reflex_gain = 0.03;
  p.drop_reflex_variability = 0.5;
  p.fes_artefact_uv_per_ma = 40.0;
  return p;
}

std::vector<PatientExercise> scenario() {
  const auto ke = detail::exercise_model(Exercise::kKneeExtension);
  const auto adf = detail::exercise_model(Exercise::kAnkleDorsiflexion);
  std::vector<PatientExercise> out;
  // Patient 1 (FM-LE 3): knee extension mostly voluntary, rarely slow to start or short of breath.
  PatientExercise p1ke;
  p1ke.patient = 1;
  p1ke.exercise = Exercise::kKneeExtension;
  p1ke.velocity_threshold_mm_s = 5.0;
  p1ke.base = base_profile(ke, 35.0, 400.0, 4.0, 0.06);
  p1ke.reaction_s = {1.6, 1.6, kRepetitions, 0.5};
  p1ke.effort_v_m_s = {0.05, 0.05, kRepetitions, 0.3};
  p1ke.endurance_s = {20.0, 20.0, kRepetitions, 0.5};
  p1ke.fes_response = {1.0, 1.0, kRepetitions, 0.1};
  p1ke.paper = {57, 2, 1, 0};
  out.push_back(p1ke);
  // Ankle dorsiflexion: can start a movement but not keep it up; starts later when tired.
  PatientExercise p1adf = p1ke;
  p1adf.exercise = Exercise::kAnkleDorsiflexion;
  p1adf.velocity_threshold_mm_s = 1.0;
  p1adf.base = base_profile(adf, 8.0, 300.0, 4.0, 0.05);
  p1adf.reaction_s = {2.0, 3.8, kRepetitions, 0.4};
  p1adf.effort_v_m_s = {0.02, 0.02, kRepetitions, 0.3};
  p1adf.endurance_s = {2.0, 2.0, kRepetitions, 0.8};
  p1adf.paper = {4, 49, 7, 0};
  out.push_back(p1adf);
  // Patient 2 (FM-LE 16): knee extension always voluntary.
  PatientExercise p2ke = p1ke;
  p2ke.patient = 2;
  p2ke.base = base_profile(ke, 50.0, 600.0, 3.5, 0.07);
  p2ke.reaction_s = {1.0, 1.0, kRepetitions, 0.3};
  p2ke.effort_v_m_s = {0.08, 0.08, kRepetitions, 0.2};
  p2ke.endurance_s = {30.0, 30.0, kRepetitions, 0.3};
  p2ke.paper = {60, 0, 0, 0};
  out.push_back(p2ke);
  // Ankle dorsiflexion that improves over the first ~20 repetitions: late, short attempts and a
  // poor response to FES at first, then voluntary movement throughout.
  PatientExercise p2adf = p2ke;
  p2adf.exercise = Exercise::kAnkleDorsiflexion;
  p2adf.velocity_threshold_mm_s = 1.0;
  p2adf.base = base_profile(adf, 12.0, 350.0, 4.0, 0.05);
  p2adf.reaction_s = {6.0, 1.2, 24, 0.35};
  p2adf.effort_v_m_s = {0.02, 0.05, 24, 0.3};
  p2adf.endurance_s = {1.5, 12.0, 24, 0.6};
  p2adf.fes_response = {0.005, 1.0, 16, 0.8};
  p2adf.threshold_cut = true;
  p2adf.paper = {43, 5, 9, 3};
  out.push_back(p2adf);
  return out;
}

}  // namespace

ClinicalResult run_clinical(const ClinicalOptions& options) {
  ClinicalResult result;
  result.options = options;
  for (const auto& pe : scenario()) {
    const auto model = detail::exercise_model(pe.exercise);
    const double c = model.resist_damping();
    std::mt19937_64 rng(options.seed * 7777ULL + static_cast<std::uint64_t>(pe.patient) * 131ULL +
                        (pe.exercise == Exercise::kKneeExtension ? 1ULL : 2ULL));
    // The whole session's capabilities, drawn up front so they do not depend on the outcomes.
    std::vector<plant::PatientProfile> profiles;
    for (int i = 0; i < kRepetitions; ++i) {
      plant::PatientProfile p = pe.base;
      p.reaction_time_s = pe.reaction_s.at(i, rng);
      p.weak_effort = std::min(1.0, pe.effort_v_m_s.at(i, rng) * c / p.strength);
      p.weak_effort_s = pe.endurance_s.at(i, rng);
      p.weak_fes_response = std::min(1.0, pe.fes_response.at(i, rng));
      profiles.push_back(p);
    }
    auto rig_config = detail::aan_rig_config(
        model, pe.base, options.seed * 100ULL + static_cast<std::uint64_t>(pe.patient), true);
    rig_config.plant.script = {plant::Behaviour::kWeak};  // every repetition an attempt
    VirtualRig rig(rig_config);
    ClinicalRun run;
    run.patient = pe.patient;
    run.exercise = pe.exercise;
    run.paper_counts = pe.paper;
    run.threshold_uv = rig.calibrate_trigger(kKsd);
    for (int trial = 0; trial < kTrials; ++trial) {
      detail::AanSessionSettings settings;
      settings.repetitions = kRepetitionsPerTrial;
      settings.velocity_threshold_mm_s = pe.velocity_threshold_mm_s;
      settings.wait_limit_s = kWaitLimitS;
      settings.k_sd = kKsd;
      settings.blanking_s = kBlankingS;
      // The lowered threshold stays lowered in the second trial.
      settings.threshold_scale = pe.threshold_cut && trial > 0 ? kThresholdCutScale : 1.0;
      const auto config = detail::aan_session_config(model, settings, "validate clinical");
      rig.start_session(config);
      const auto hook = [&](VirtualRig& r, session::Session& s) {
        for (const auto& e : s.events()) {
          if (e.kind != session::EventKind::kRepetitionStarted) continue;
          const int index0 = trial * kRepetitionsPerTrial + e.repetition - 1;
          r.plant().set_patient(profiles[static_cast<std::size_t>(index0)]);
          if (pe.threshold_cut && trial == 0 && e.repetition == kThresholdCutRepetition) {
            s.command(e.t_s, session::Command::set_emg_threshold_scale(kThresholdCutScale));
          }
        }
      };
      if (!rig.run_session(kRepetitionsPerTrial * 120.0, hook)) {
        throw std::runtime_error("clinical: patient " + std::to_string(pe.patient) + " " +
                                 to_string(pe.exercise) + " trial " + std::to_string(trial + 1) +
                                 " did not finish");
      }
      for (const auto& o : rig.session().outcomes()) {
        if (!o.completed) continue;
        ClinicalRepetition rec;
        rec.patient = pe.patient;
        rec.exercise = pe.exercise;
        rec.trial = trial + 1;
        rec.repetition = o.repetition;
        rec.index = trial * kRepetitionsPerTrial + o.repetition;
        rec.final_state = o.final_state;
        const auto& p = profiles[static_cast<std::size_t>(rec.index - 1)];
        rec.reaction_s = p.reaction_time_s;
        rec.effort = p.weak_effort;
        rec.endurance_s = p.weak_effort_s;
        rec.fes_response = p.weak_fes_response;
        rec.triggered = std::isfinite(o.decisive_trigger_t_s) ||
                        (o.trigger_count > 0 && !std::isfinite(o.fes_onset_t_s));
        rec.completion_s = o.completion_s;
        rec.threshold_scale =
            pe.threshold_cut && rec.index >= kThresholdCutRepetition ? kThresholdCutScale : 1.0;
        ++run.counts[static_cast<std::size_t>(o.final_state)];
        result.repetitions.push_back(rec);
      }
    }
    result.runs.push_back(run);
  }
  return result;
}

std::string format_clinical_report(const ClinicalResult& result) {
  std::string out =
      "Clinical scenario: two simulated stroke patients, 2 trials x 30 repetitions per exercise\n"
      "V_T 5 mm/s (KE) / 1 mm/s (ADF), t_T 5 s, EMG threshold mean + 2 SD, blanking 0.5 s\n"
      "State per repetition: V = Vol, T = FES Trig, A = FES Auto, M = FES & Mech\n\n";
  char line[256];
  for (const auto& run : result.runs) {
    std::snprintf(line, sizeof line, "Patient %d, %s (threshold %.1f uV%s)\n", run.patient,
                  to_string(run.exercise), run.threshold_uv,
                  run.patient == 2 && run.exercise == Exercise::kAnkleDorsiflexion
                      ? ", lowered 20 % from repetition 10"
                      : "");
    out += line;
    for (int trial = 1; trial <= kTrials; ++trial) {
      std::string codes;
      for (const auto& r : result.repetitions) {
        if (r.patient != run.patient || r.exercise != run.exercise || r.trial != trial) continue;
        if (!codes.empty() && (r.repetition - 1) % 5 == 0) codes += ' ';
        codes += kCode[static_cast<int>(r.final_state)];
      }
      std::snprintf(line, sizeof line, "  trial %d  %s\n", trial, codes.c_str());
      out += line;
    }
    std::snprintf(line, sizeof line,
                  "  Vol/Trig/Auto/Mech  ours %d/%d/%d/%d   paper (Table 4) %d/%d/%d/%d\n\n",
                  run.counts[0], run.counts[1], run.counts[2], run.counts[3], run.paper_counts[0],
                  run.paper_counts[1], run.paper_counts[2], run.paper_counts[3]);
    out += line;
  }
  return out;
}

std::string plot_clinical(const ClinicalResult& result, const std::string& png_file) {
  const std::string script_file = png_file + ".gp";
  {
    std::ofstream gp(script_file);
    if (!gp) return "cannot write the gnuplot script " + script_file;
    gp << "set terminal pngcairo size 1200,800 font 'sans,10'\n"
       << "set output '" << png_file << "'\n"
       << "set multiplot layout 2,2 title 'Support per repetition (simulated stroke patients, "
          "cf. [A] Fig. 8)'\n"
       << "set yrange [0.5:4.5]\nset ytics ('Vol' 1, 'Trig' 2, 'Auto' 3, 'Mech' 4)\n"
       << "set xrange [0.5:60.5]\nset xtics 0,10,60\nset grid ytics\nset key off\n"
       << "set xlabel 'repetition'\nset arrow from 30.5,0.5 to 30.5,4.5 nohead dt 2\n";
    for (const auto& run : result.runs) {
      gp << "set title 'Patient " << run.patient << ", " << to_string(run.exercise) << "'\n"
         << "plot '-' using 1:2 with linespoints pt 7 ps 0.8 lw 1.5\n";
      for (const auto& r : result.repetitions) {
        if (r.patient != run.patient || r.exercise != run.exercise) continue;
        gp << r.index << " " << static_cast<int>(r.final_state) + 1 << "\n";
      }
      gp << "e\n";
    }
    gp << "unset multiplot\n";
    if (!gp) return "error writing the gnuplot script " + script_file;
  }
  const std::string command = "gnuplot '" + script_file + "' 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return "cannot run gnuplot";
  std::string output;
  char buffer[256];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  if (status != 0) {
    return "gnuplot failed (exit " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
           ")" + (output.empty() ? "" : ": " + output);
  }
  std::remove(script_file.c_str());
  return "";
}

nlohmann::json clinical_json(const ClinicalResult& result) {
  nlohmann::json j;
  j["seed"] = result.options.seed;
  j["states_order"] = {"Vol", "Trig", "Auto", "Mech"};
  nlohmann::json runs = nlohmann::json::array();
  for (const auto& run : result.runs) {
    nlohmann::json states = nlohmann::json::array();
    for (const auto& r : result.repetitions) {
      if (r.patient != run.patient || r.exercise != run.exercise) continue;
      states.push_back({{"index", r.index},
                        {"trial", r.trial},
                        {"repetition", r.repetition},
                        {"state", kShort[static_cast<int>(r.final_state)]},
                        {"triggered", r.triggered},
                        {"completion_s", std::isfinite(r.completion_s) ? r.completion_s : -1.0},
                        {"threshold_scale", r.threshold_scale},
                        {"capability",
                         {{"reaction_s", r.reaction_s},
                          {"effort", r.effort},
                          {"endurance_s", r.endurance_s},
                          {"fes_response", r.fes_response}}}});
    }
    runs.push_back({{"patient", run.patient},
                    {"exercise", to_string(run.exercise)},
                    {"threshold_uv", run.threshold_uv},
                    {"counts", run.counts},
                    {"paper_counts", run.paper_counts},
                    {"repetitions", states}});
  }
  j["runs"] = runs;
  return j;
}

}  // namespace rehab::validation
