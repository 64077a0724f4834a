#include "rehab/validation/aan_validation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <random>
#include <stdexcept>

#include "exercise_models.hpp"
#include "rehab/validation/rig.hpp"

namespace rehab::validation {
namespace {

using detail::mean_sd;
using session::AanState;

constexpr int kTrials = 4;
constexpr int kBlocksPerTrial = 4;
constexpr int kRepetitionsPerBlock = 5;
constexpr int kRepetitionsPerTrial = kBlocksPerTrial * kRepetitionsPerBlock;
constexpr double kVelocityThresholdMmS = 20.0;  // technical validation values [A] §2.3
constexpr double kWaitLimitS = 10.0;
constexpr double kKsd = 3.0;  // SDx3 with able-bodied participants
constexpr double kBlankingS = 0.5;
constexpr double kArtefactGuardS = 0.1;         // two 50 ms trigger windows
constexpr double kTrialTimeLimitS = 20 * 60.0;  // a stuck trial is a harness failure

const AanState kStates[4] = {AanState::kVol, AanState::kFesTrig, AanState::kFesAuto,
                             AanState::kFesMech};
const char* const kShort[4] = {"Vol", "Trig", "Auto", "Mech"};

int index_of(AanState s) { return static_cast<int>(s); }

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
  char buffer[512];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buffer, sizeof buffer, fmt, args);
  va_end(args);
  return buffer;
}

plant::Behaviour behaviour_for(AanState target) {
  switch (target) {
    case AanState::kVol:
      return plant::Behaviour::kVoluntary;
    case AanState::kFesTrig:
      return plant::Behaviour::kTriggerThenRelax;
    case AanState::kFesAuto:
      return plant::Behaviour::kRelaxed;
    case AanState::kFesMech:
      return plant::Behaviour::kWeak;
  }
  return plant::Behaviour::kRelaxed;
}

// Ranges the simulated participants are drawn from (uniform unless noted). Velocities are the
// steady speeds the effort produces against the resistance, so that every behaviour lands where
// the instruction intends whatever the participant's strength.
struct PopulationRanges {
  double strength_lo, strength_hi;        // N
  double voluntary_v_lo, voluntary_v_hi;  // m/s
  double fes_v_lo, fes_v_hi;              // m/s with full FES response
  double emg_lo, emg_hi;                  // µV RMS at full activation
  double reflex_lo, reflex_hi;            // drop-reflex gain, log-uniform, per m/s
};

PopulationRanges population(Exercise e) {
  if (e == Exercise::kKneeExtension)
    return {45, 70, 0.09, 0.13, 0.07, 0.11, 900, 1600, 0.018, 0.05};
  return {15, 25, 0.06, 0.09, 0.06, 0.09, 800, 1400, 0.045, 0.125};
}

// [A] Tables 2 and 3 and §3.1 (mean ± SD across participants).
struct PaperRow {
  double reps, reps_sd, sens, sens_sd, prec, prec_sd, trig, trig_sd, onset, onset_sd, time, time_sd;
};
struct PaperTable {
  PaperRow rows[4];
  double pt, pt_sd, pa, pa_sd;
  int pt_cases, pa_cases;
  double accuracy, accuracy_sd;
  int trig_instead_of_auto;
  double trig_instead_of_auto_pct;
};
constexpr double kNa = std::numeric_limits<double>::quiet_NaN();
const PaperTable kPaperKe = {
    {{20.0, 0.0, 99.5, 1.6, 99.5, 1.6, 62.0, 39.9, kNa, kNa, 7.09, 0.39},
     {19.9, 0.3, 99.0, 3.2, 91.3, 4.9, 100.0, 0.0, 2.05, 0.02, 11.25, 0.94},
     {19.9, 0.3, 91.0, 5.2, 99.0, 3.3, 0.5, 1.7, 10.02, 0.00, 15.59, 0.52},
     {19.7, 0.5, 99.5, 1.7, 100.0, 0.0, 3.0, 4.2, 2.10, 0.01, kNa, kNa}},
    15.25,
    2.05,
    19.48,
    0.74,
    190,
    6,
    97.2,
    2.2,
    18,
    9.0};
const PaperTable kPaperAdf = {
    {{19.8, 0.7, 96.5, 6.0, 100.0, 0.0, 100.0, 0.0, kNa, kNa, 3.60, 0.62},
     {20.0, 0.0, 98.3, 2.5, 91.1, 12.2, 100.0, 0.0, 2.01, 0.01, 6.43, 0.93},
     {19.9, 0.3, 92.2, 12.5, 99.5, 1.6, 0.0, 0.0, 10.02, 0.00, 12.44, 0.40},
     {19.3, 1.1, 99.4, 1.9, 98.9, 2.3, 12.4, 23.2, 2.10, 0.02, kNa, kNa}},
    9.35,
    1.87,
    16.18,
    1.27,
    153,
    20,
    96.6,
    5.3,
    14,
    7.8};

const PaperTable& paper_table(Exercise e) {
  return e == Exercise::kKneeExtension ? kPaperKe : kPaperAdf;
}

std::string pm(const MeanSd& m, const char* fmt = "%.2f") {
  if (!std::isfinite(m.mean)) return "-";
  const std::string f = std::string(fmt) + " ± " + fmt;
  return format(f.c_str(), m.mean, std::isfinite(m.sd) ? m.sd : 0.0);
}

std::string pm(double mean, double sd, const char* fmt = "%.2f") {
  MeanSd m;
  m.mean = mean;
  m.sd = sd;
  return pm(m, fmt);
}

nlohmann::json js(const MeanSd& m) {
  nlohmann::json j;
  j["mean"] = std::isfinite(m.mean) ? nlohmann::json(m.mean) : nlohmann::json();
  j["sd"] = std::isfinite(m.sd) ? nlohmann::json(m.sd) : nlohmann::json();
  j["n"] = m.n;
  return j;
}

nlohmann::json js(double mean, double sd) {
  MeanSd m;
  m.mean = mean;
  m.sd = sd;
  m.n = 10;
  nlohmann::json j = js(m);
  j.erase("n");
  return j;
}

double finite_or_nan(double v) { return std::isfinite(v) ? v : kNa; }

}  // namespace

const char* to_string(Exercise e) {
  return e == Exercise::kKneeExtension ? "knee-extension" : "ankle-dorsiflexion";
}

Exercise exercise_from_string(const std::string& s) {
  if (s == "knee-extension") return Exercise::kKneeExtension;
  if (s == "ankle-dorsiflexion") return Exercise::kAnkleDorsiflexion;
  throw std::invalid_argument("unknown exercise '" + s +
                              "'; allowed: knee-extension, ankle-dorsiflexion");
}

std::vector<ParticipantModel> make_participants(Exercise exercise, int count, std::uint64_t seed) {
  if (count < 1) throw std::invalid_argument("participants must be >= 1");
  const auto m = detail::exercise_model(exercise);
  const auto r = population(exercise);
  const double c = m.resist_damping();
  const double vt = kVelocityThresholdMmS / 1000.0;
  std::vector<ParticipantModel> out;
  for (int i = 1; i <= count; ++i) {
    std::mt19937_64 rng(seed * 1000003ULL + static_cast<std::uint64_t>(i) * 7919ULL +
                        (exercise == Exercise::kKneeExtension ? 11ULL : 29ULL));
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const auto between = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
    ParticipantModel p;
    p.index = i;
    auto& pp = p.profile;
    pp.strength = between(r.strength_lo, r.strength_hi);
    pp.emg_amplitude_uv = between(r.emg_lo, r.emg_hi);
    pp.rest_noise_uv = between(2.5, 5.0);
    pp.mains_uv = between(1.0, 5.0);
    // Longer than the blanking interval: instructed participants wait for the robot to let go.
    pp.reaction_time_s = between(0.7, 1.3);
    pp.voluntary_effort =
        std::min(1.0, between(r.voluntary_v_lo, r.voluntary_v_hi) * c / pp.strength);
    // A contraction strong enough to show in the EMG but too weak to reach V_T.
    pp.small_contraction = between(0.25, 0.5) * vt * c / pp.strength;
    pp.small_contraction_s = between(0.3, 0.6);
    // An attempt that moves the limb a little faster than V_T, then fades.
    pp.weak_effort = between(1.3, 2.0) * vt * c / pp.strength;
    pp.weak_effort_s = between(0.8, 1.4);
    pp.fes_force_per_ma = between(r.fes_v_lo, r.fes_v_hi) * c / m.fes_amplitude_ma;
    pp.weak_fes_response = between(0.03, 0.10);
    pp.goal_position = m.length_m + 0.02;
    pp.comfortable_limit = m.joint.max_position + 0.1;  // no pain inside the device's range
    pp.pain_span = 0.05;
    pp.drop_reflex_gain = std::exp(between(std::log(r.reflex_lo), std::log(r.reflex_hi)));
    pp.drop_reflex_variability = 0.5;
    pp.fes_artefact_uv_per_ma = 40.0;
    out.push_back(p);
  }
  return out;
}

AanValidationResult run_aan_validation(const AanValidationOptions& options) {
  AanValidationResult result;
  result.options = options;
  result.participants = make_participants(options.exercise, options.participants, options.seed);
  const auto model = detail::exercise_model(options.exercise);
  detail::AanSessionSettings settings;
  settings.repetitions = kRepetitionsPerTrial;
  settings.velocity_threshold_mm_s = kVelocityThresholdMmS;
  settings.wait_limit_s = kWaitLimitS;
  settings.k_sd = kKsd;
  settings.blanking_s = options.blanking ? kBlankingS : 0.0;
  const auto session_config = detail::aan_session_config(
      model, settings, std::string("validate aan ") + to_string(options.exercise));

  for (const auto& participant : result.participants) {
    // Fig. 6: every trial is four blocks of five repetitions, one block per state, in random order.
    std::mt19937_64 order_rng(options.seed * 31ULL + static_cast<std::uint64_t>(participant.index));
    std::array<std::array<AanState, kRepetitionsPerTrial>, kTrials> targets{};
    std::vector<plant::Behaviour> script;
    for (int trial = 0; trial < kTrials; ++trial) {
      std::array<AanState, 4> blocks{kStates[0], kStates[1], kStates[2], kStates[3]};
      std::shuffle(blocks.begin(), blocks.end(), order_rng);
      for (int b = 0; b < kBlocksPerTrial; ++b) {
        for (int k = 0; k < kRepetitionsPerBlock; ++k) {
          targets[static_cast<std::size_t>(trial)]
                 [static_cast<std::size_t>(b * kRepetitionsPerBlock + k)] =
                     blocks[static_cast<std::size_t>(b)];
          script.push_back(behaviour_for(blocks[static_cast<std::size_t>(b)]));
        }
      }
    }
    auto rig_config = detail::aan_rig_config(
        model, participant.profile,
        options.seed * 1000ULL + static_cast<std::uint64_t>(participant.index), options.blanking);
    rig_config.plant.script = script;
    VirtualRig rig(rig_config);
    result.threshold_uv.push_back(rig.calibrate_trigger(kKsd));

    for (int trial = 0; trial < kTrials; ++trial) {
      const auto& trial_targets = targets[static_cast<std::size_t>(trial)];
      rig.start_session(session_config);
      const auto label = [&](VirtualRig& r, session::Session& s) {
        for (const auto& e : s.events()) {
          if (e.kind != session::EventKind::kRepetitionStarted) continue;
          const AanState target = trial_targets[static_cast<std::size_t>(e.repetition - 1)];
          s.label_repetition(target);
          // The plant must be playing the behaviour of the labelled target.
          if (r.plant().behaviour() != behaviour_for(target) &&
              r.plant().drive_mode() == plant::DriveMode::kResist) {
            throw std::logic_error("validation: plant behaviour out of step with the target");
          }
        }
      };
      if (!rig.run_session(kTrialTimeLimitS, label)) {
        throw std::runtime_error(
            format("validation: participant %d trial %d did not finish in %.0f s",
                   participant.index, trial + 1, kTrialTimeLimitS));
      }
      const auto& outcomes = rig.session().outcomes();
      for (std::size_t i = 0; i < outcomes.size(); ++i) {
        const auto& o = outcomes[i];
        if (!o.completed) continue;
        RepetitionRecord rec;
        rec.participant = participant.index;
        rec.trial = trial + 1;
        rec.repetition = o.repetition;
        rec.target = o.target_state.value_or(AanState::kVol);
        rec.final_state = o.final_state;
        rec.completed = o.completed;
        rec.through_trig = o.change_count > 0 && o.changes[0].to == AanState::kFesTrig;
        rec.through_auto = o.change_count > 0 && o.changes[0].to == AanState::kFesAuto;
        rec.triggers = o.trigger_count;
        const int listed = std::min(o.trigger_count, static_cast<int>(o.trigger_t_s.size()));
        for (int k = 0; k < listed; ++k) {
          const double tt = o.trigger_t_s[static_cast<std::size_t>(k)];
          // A trigger needs two active windows: one starting less than that before FES onset
          // was completed by the stimulation artefact, not by the participant.
          if (!std::isfinite(o.fes_onset_t_s) || tt < o.fes_onset_t_s - kArtefactGuardS) {
            rec.trigger_before_fes = true;
          }
        }
        rec.fes_onset_delay_s = o.fes_onset_delay_s;
        if (rec.through_trig) rec.fes_after_trigger_s = o.fes_onset_t_s - o.decisive_trigger_t_s;
        rec.mech_after_fes_s = o.mech_after_fes_s;
        rec.eot_s = o.completion_s;
        if (i + 1 < outcomes.size()) rec.cycle_s = outcomes[i + 1].start_t_s - o.start_t_s;
        result.repetitions.push_back(rec);
      }
    }
    result.simulated_s += rig.time_s();
    result.robot_rejected_commands += static_cast<int>(rig.robot_rejected());
  }
  return result;
}

AanSummary summarise(const AanValidationResult& result) {
  AanSummary s;
  const int np = static_cast<int>(result.participants.size());
  std::vector<double> accuracy;
  std::array<std::array<std::vector<double>, 8>, 4> per_state;  // [state][figure] over participants
  enum Figure { kReps, kSens, kPrec, kTrigPct, kOnset, kTime, kTimePt, kTimePa };
  std::vector<double> onset_trig, onset_trig_after, onset_auto, onset_mech;
  for (int p = 1; p <= np; ++p) {
    std::array<std::array<int, 4>, 4> conf{};
    std::array<int, 4> trig_reps{};
    std::array<std::vector<double>, 4> onset, time;
    std::vector<double> time_pt, time_pa;
    int n = 0, ok = 0;
    for (const auto& r : result.repetitions) {
      if (r.participant != p) continue;
      const int t = index_of(r.target), f = index_of(r.final_state);
      ++conf[static_cast<std::size_t>(t)][static_cast<std::size_t>(f)];
      ++s.confusion[static_cast<std::size_t>(t)][static_cast<std::size_t>(f)];
      ++n;
      ok += t == f ? 1 : 0;
      if (r.trigger_before_fes) ++trig_reps[static_cast<std::size_t>(t)];
      if (r.through_trig) {
        onset[1].push_back(r.fes_onset_delay_s);
        onset_trig.push_back(r.fes_onset_delay_s);
        // Only the instructed small contraction keeps the limb below V_T after the trigger; a
        // weak attempt (Mech target) moves it first, which restarts the window.
        if (r.target == AanState::kFesTrig) onset_trig_after.push_back(r.fes_after_trigger_s);
      }
      if (r.through_auto) {
        onset[2].push_back(r.fes_onset_delay_s);
        onset_auto.push_back(r.fes_onset_delay_s);
      }
      if (r.final_state == AanState::kFesMech) {
        onset[3].push_back(r.mech_after_fes_s);
        onset_mech.push_back(r.mech_after_fes_s);
        if (std::isfinite(r.cycle_s)) (r.through_trig ? time_pt : time_pa).push_back(r.cycle_s);
        (r.through_trig ? s.states[3].cases_pt : s.states[3].cases_pa) += 1;
      }
      if (std::isfinite(r.cycle_s)) time[static_cast<std::size_t>(f)].push_back(r.cycle_s);
    }
    s.total += n;
    s.correct += ok;
    if (n > 0) accuracy.push_back(100.0 * ok / n);
    for (int st = 0; st < 4; ++st) {
      const auto sti = static_cast<std::size_t>(st);
      int row = 0, col = 0;
      for (int k = 0; k < 4; ++k) {
        row += conf[sti][static_cast<std::size_t>(k)];
        col += conf[static_cast<std::size_t>(k)][sti];
      }
      const int tp = conf[sti][sti];
      per_state[sti][kReps].push_back(row);
      per_state[sti][kSens].push_back(row > 0 ? 100.0 * tp / row : kNa);
      per_state[sti][kPrec].push_back(col > 0 ? 100.0 * tp / col : kNa);
      per_state[sti][kTrigPct].push_back(row > 0 ? 100.0 * trig_reps[sti] / row : kNa);
      per_state[sti][kOnset].push_back(mean_sd(onset[sti]).mean);
      per_state[sti][kTime].push_back(mean_sd(time[sti]).mean);
    }
    per_state[3][kTimePt].push_back(mean_sd(time_pt).mean);
    per_state[3][kTimePa].push_back(mean_sd(time_pa).mean);
  }
  s.accuracy_pct = mean_sd(accuracy);
  for (std::size_t st = 0; st < 4; ++st) {
    auto& f = s.states[st];
    f.repetitions = mean_sd(per_state[st][kReps]);
    f.sensitivity_pct = mean_sd(per_state[st][kSens]);
    f.precision_pct = mean_sd(per_state[st][kPrec]);
    f.trigger_pct = mean_sd(per_state[st][kTrigPct]);
    f.onset_s = mean_sd(per_state[st][kOnset]);
    f.time_s = mean_sd(per_state[st][kTime]);
    f.time_pt_s = mean_sd(per_state[st][kTimePt]);
    f.time_pa_s = mean_sd(per_state[st][kTimePa]);
  }
  s.trig_instead_of_auto = s.confusion[2][1];
  int auto_total = 0;
  for (int k = 0; k < 4; ++k) auto_total += s.confusion[2][static_cast<std::size_t>(k)];
  s.trig_instead_of_auto_pct = auto_total > 0 ? 100.0 * s.trig_instead_of_auto / auto_total : 0.0;
  s.fes_onset_trig_s = mean_sd(onset_trig);
  s.fes_onset_trig_after_trigger_s = mean_sd(onset_trig_after);
  s.fes_onset_auto_s = mean_sd(onset_auto);
  s.mech_onset_s = mean_sd(onset_mech);
  return s;
}

std::string format_aan_report(const AanValidationResult& result, const AanSummary& s) {
  const auto& o = result.options;
  const auto& paper = paper_table(o.exercise);
  std::string out;
  out += format("AAN technical validation: %s, %d participants, seed %llu, blanking %s\n",
                to_string(o.exercise), o.participants, static_cast<unsigned long long>(o.seed),
                o.blanking ? format("on (%.2f s)", kBlankingS).c_str() : "off");
  out += format(
      "V_T %.0f mm/s, t_T %.0f s, EMG threshold mean + %.0f SD of 3 s rest; "
      "%d trials x %d blocks x %d repetitions per participant\n",
      kVelocityThresholdMmS, kWaitLimitS, kKsd, kTrials, kBlocksPerTrial, kRepetitionsPerBlock);
  out += "\nConfusion matrix, all participants (rows: target state, columns: final state)\n";
  out += "          Vol   Trig   Auto   Mech\n";
  for (int t = 0; t < 4; ++t) {
    out += format("  %-5s", kShort[t]);
    for (int f = 0; f < 4; ++f) {
      out += format(" %6d", s.confusion[static_cast<std::size_t>(t)][static_cast<std::size_t>(f)]);
    }
    out += "\n";
  }
  out += format("\nAccuracy (final state = target): %s %%  (%d of %d)   paper: %s %%\n",
                pm(s.accuracy_pct, "%.1f").c_str(), s.correct, s.total,
                pm(paper.accuracy, paper.accuracy_sd, "%.1f").c_str());
  out += format("Trig instead of Auto: %d (%.1f %% of Auto targets)   paper: %d (%.1f %%)\n\n",
                s.trig_instead_of_auto, s.trig_instead_of_auto_pct, paper.trig_instead_of_auto,
                paper.trig_instead_of_auto_pct);
  out += format("%-5s %-6s %-13s %-15s %-15s %-15s %-20s %s\n", "State", "", "Repetitions",
                "Sensitivity(%)", "Precision(%)", "EMG trigger(%)", "Onset (s)", "Time (s)");
  const char* onset_tag[4] = {"", " F", " F", " M"};
  for (std::size_t st = 0; st < 4; ++st) {
    const auto& f = s.states[st];
    const auto& pr = paper.rows[st];
    std::string time_ours =
        st == 3 ? pm(f.time_pt_s) + " PT, " + pm(f.time_pa_s) + " PA" : pm(f.time_s);
    std::string time_paper =
        st == 3 ? pm(paper.pt, paper.pt_sd) + " PT, " + pm(paper.pa, paper.pa_sd) + " PA"
                : pm(pr.time, pr.time_sd);
    const std::string onset_ours = st == 0 ? "-" : pm(f.onset_s) + onset_tag[st];
    const std::string onset_paper = st == 0 ? "-" : pm(pr.onset, pr.onset_sd) + onset_tag[st];
    out += format("%-5s %-6s %-13s %-15s %-15s %-15s %-20s %s\n", kShort[st], "ours",
                  pm(f.repetitions, "%.1f").c_str(), pm(f.sensitivity_pct, "%.1f").c_str(),
                  pm(f.precision_pct, "%.1f").c_str(), pm(f.trigger_pct, "%.1f").c_str(),
                  onset_ours.c_str(), time_ours.c_str());
    out += format("%-5s %-6s %-13s %-15s %-15s %-15s %-20s %s\n", "", "paper",
                  pm(pr.reps, pr.reps_sd, "%.1f").c_str(), pm(pr.sens, pr.sens_sd, "%.1f").c_str(),
                  pm(pr.prec, pr.prec_sd, "%.1f").c_str(), pm(pr.trig, pr.trig_sd, "%.1f").c_str(),
                  onset_paper.c_str(), time_paper.c_str());
  }
  out += format("Mech cases preceded by Trig / Auto: %d / %d   paper: %d / %d\n",
                s.states[3].cases_pt, s.states[3].cases_pa, paper.pt_cases, paper.pa_cases);
  out +=
      "F: onset of FES (from the later of the trigger and the last velocity >= V_T after it; "
      "Auto: from the repetition start). M: onset of mechanical assistance after FES.\n"
      "Time: repetition start to the next repetition start (the last repetition of each trial "
      "has none and is left out).\n";
  out += format(
      "\nOnsets pooled over repetitions (mean ± SD, n):\n"
      "  FES in Trig after the trigger's own time  %s s (n %d, Trig targets)\n"
      "  FES in Trig after the window start        %s s (n %d)\n"
      "  FES in Auto after the repetition start    %s s (n %d)\n"
      "  Mech after FES                            %s s (n %d)\n",
      pm(s.fes_onset_trig_after_trigger_s, "%.3f").c_str(), s.fes_onset_trig_after_trigger_s.n,
      pm(s.fes_onset_trig_s, "%.3f").c_str(), s.fes_onset_trig_s.n,
      pm(s.fes_onset_auto_s, "%.3f").c_str(), s.fes_onset_auto_s.n,
      pm(s.mech_onset_s, "%.3f").c_str(), s.mech_onset_s.n);
  double thr_lo = 1e9, thr_hi = 0;
  for (double t : result.threshold_uv) {
    thr_lo = std::min(thr_lo, t);
    thr_hi = std::max(thr_hi, t);
  }
  out += format("EMG thresholds %.1f..%.1f uV; %.0f s simulated; robot commands rejected: %d\n",
                thr_lo, thr_hi, result.simulated_s, result.robot_rejected_commands);
  return out;
}

nlohmann::json aan_report_json(const AanValidationResult& result, const AanSummary& s) {
  const auto& o = result.options;
  const auto& paper = paper_table(o.exercise);
  nlohmann::json j;
  j["exercise"] = to_string(o.exercise);
  j["participants"] = o.participants;
  j["seed"] = o.seed;
  j["blanking"] = o.blanking;
  j["blanking_s"] = o.blanking ? kBlankingS : 0.0;
  j["velocity_threshold_mm_s"] = kVelocityThresholdMmS;
  j["wait_limit_s"] = kWaitLimitS;
  j["k_sd"] = kKsd;
  j["states_order"] = {"Vol", "Trig", "Auto", "Mech"};
  j["confusion"] = s.confusion;
  j["accuracy_pct"] = {{"ours", js(s.accuracy_pct)},
                       {"paper", js(paper.accuracy, paper.accuracy_sd)}};
  j["correct"] = s.correct;
  j["total"] = s.total;
  j["trig_instead_of_auto"] = {{"ours", s.trig_instead_of_auto},
                               {"ours_pct", s.trig_instead_of_auto_pct},
                               {"paper", paper.trig_instead_of_auto},
                               {"paper_pct", paper.trig_instead_of_auto_pct}};
  nlohmann::json states;
  for (std::size_t st = 0; st < 4; ++st) {
    const auto& f = s.states[st];
    const auto& pr = paper.rows[st];
    nlohmann::json ours = {{"repetitions", js(f.repetitions)},
                           {"sensitivity_pct", js(f.sensitivity_pct)},
                           {"precision_pct", js(f.precision_pct)},
                           {"emg_trigger_pct", js(f.trigger_pct)},
                           {"onset_s", js(f.onset_s)},
                           {"time_s", js(f.time_s)}};
    nlohmann::json theirs = {
        {"repetitions", js(pr.reps, pr.reps_sd)},   {"sensitivity_pct", js(pr.sens, pr.sens_sd)},
        {"precision_pct", js(pr.prec, pr.prec_sd)}, {"emg_trigger_pct", js(pr.trig, pr.trig_sd)},
        {"onset_s", js(pr.onset, pr.onset_sd)},     {"time_s", js(pr.time, pr.time_sd)}};
    if (st == 3) {
      ours["time_pt_s"] = js(f.time_pt_s);
      ours["time_pa_s"] = js(f.time_pa_s);
      ours["cases_pt"] = f.cases_pt;
      ours["cases_pa"] = f.cases_pa;
      theirs["time_pt_s"] = js(paper.pt, paper.pt_sd);
      theirs["time_pa_s"] = js(paper.pa, paper.pa_sd);
      theirs["cases_pt"] = paper.pt_cases;
      theirs["cases_pa"] = paper.pa_cases;
    }
    states[kShort[st]] = {{"ours", ours}, {"paper", theirs}};
  }
  j["states"] = states;
  j["onsets_pooled_s"] = {{"fes_trig_after_trigger", js(s.fes_onset_trig_after_trigger_s)},
                          {"fes_trig_after_window_start", js(s.fes_onset_trig_s)},
                          {"fes_auto", js(s.fes_onset_auto_s)},
                          {"mech_after_fes", js(s.mech_onset_s)}};
  j["threshold_uv"] = result.threshold_uv;
  j["simulated_s"] = result.simulated_s;
  j["robot_rejected_commands"] = result.robot_rejected_commands;
  nlohmann::json reps = nlohmann::json::array();
  for (const auto& r : result.repetitions) {
    reps.push_back({{"participant", r.participant},
                    {"trial", r.trial},
                    {"repetition", r.repetition},
                    {"target", kShort[index_of(r.target)]},
                    {"final", kShort[index_of(r.final_state)]},
                    {"trigger_before_fes", r.trigger_before_fes},
                    {"triggers", r.triggers},
                    {"fes_onset_delay_s", finite_or_nan(r.fes_onset_delay_s)},
                    {"fes_after_trigger_s", finite_or_nan(r.fes_after_trigger_s)},
                    {"mech_after_fes_s", finite_or_nan(r.mech_after_fes_s)},
                    {"eot_s", finite_or_nan(r.eot_s)},
                    {"cycle_s", finite_or_nan(r.cycle_s)}});
  }
  j["repetitions"] = reps;
  return j;
}

}  // namespace rehab::validation
