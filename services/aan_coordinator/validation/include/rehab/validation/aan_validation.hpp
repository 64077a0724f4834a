// The technical validation of the assist-as-needed protocol ([A] §2.4.3, Fig. 6, Tables 2–3) in
// virtual time: simulated able-bodied participants, each told per block of five repetitions which
// state to aim for, four trials of four randomised blocks (20 repetitions per target state), run
// through the real session, EMG chain and robot bridge logic (VirtualRig).
//
// What each simulated participant does when told a target (the plant's scripted behaviours):
//   Vol  → voluntary          moves alone to the end of the trajectory
//   Trig → trigger_then_relax a small contraction (EMG above threshold, velocity below V_T), then
//                             relaxes; FES completes the movement
//   Auto → relaxed            stays relaxed; FES after t_T completes the movement
//   Mech → weak               starts a weak attempt that fades; FES barely moves the limb
//                             (weak_fes_response), so the robot assists
// Participants differ in strength, EMG amplitude, rest noise, reaction time, FES response and the
// stretch reflex provoked by the limb drop at each repetition start (the robot switches from
// position control to resistance and its gravity compensation ramps in). That reflex is the only
// source of "Trig instead of Auto" errors: it is what blanking removes.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rehab/plant/plant.hpp"
#include "rehab/session/types.hpp"

namespace rehab::validation {

enum class Exercise { kKneeExtension, kAnkleDorsiflexion };
const char* to_string(Exercise e);  // "knee-extension" | "ankle-dorsiflexion"
// Throws std::invalid_argument naming the allowed values.
Exercise exercise_from_string(const std::string& s);

struct AanValidationOptions {
  Exercise exercise = Exercise::kKneeExtension;
  int participants = 10;
  std::uint64_t seed = 1;
  bool blanking = true;
};

struct ParticipantModel {
  int index = 0;  // 1-based
  plant::PatientProfile profile;
};

// The simulated participants of one exercise, drawn from `seed` (the same seed gives the same
// people for both blanking settings).
std::vector<ParticipantModel> make_participants(Exercise exercise, int count, std::uint64_t seed);

struct RepetitionRecord {
  int participant = 0;
  int trial = 0;       // 1..4
  int repetition = 0;  // 1..20 within the trial
  session::AanState target = session::AanState::kVol;
  session::AanState final_state = session::AanState::kVol;
  bool completed = false;
  bool through_trig = false;
  bool through_auto = false;
  bool trigger_before_fes = false;  // an accepted EMG trigger before FES (or in a Vol repetition)
  int triggers = 0;                 // all triggers the session received in the repetition
  double fes_onset_delay_s = session::kNoTime;    // paper's definition (window start → FES)
  double fes_after_trigger_s = session::kNoTime;  // Trig: decisive trigger's own time → FES
  double mech_after_fes_s = session::kNoTime;
  double eot_s = session::kNoTime;    // repetition start → end of trajectory
  double cycle_s = session::kNoTime;  // repetition start → next repetition start ([A]'s "time")
};

struct AanValidationResult {
  AanValidationOptions options;
  std::vector<ParticipantModel> participants;
  std::vector<double> threshold_uv;  // per participant
  std::vector<RepetitionRecord> repetitions;
  double simulated_s = 0.0;
  int robot_rejected_commands = 0;
};

AanValidationResult run_aan_validation(const AanValidationOptions& options);

struct MeanSd {
  double mean = session::kNoTime;
  double sd = session::kNoTime;
  int n = 0;  // participants (or samples) that contributed
};

struct StateFigures {
  MeanSd repetitions;  // completed repetitions per participant with this target
  MeanSd sensitivity_pct;
  MeanSd precision_pct;
  MeanSd trigger_pct;  // repetitions of this target with an EMG trigger before FES
  MeanSd onset_s;      // Trig: FES onset; Auto: FES onset; Mech: Mech onset after FES
  MeanSd time_s;       // cycle time by final state (Mech: all)
  MeanSd time_pt_s;    // Mech preceded by Trig
  MeanSd time_pa_s;    // Mech preceded by Auto
  int cases_pt = 0, cases_pa = 0;
};

struct AanSummary {
  std::array<std::array<int, 4>, 4> confusion{};  // [target][final], order Vol Trig Auto Mech
  MeanSd accuracy_pct;
  std::array<StateFigures, 4> states{};
  int trig_instead_of_auto = 0;
  double trig_instead_of_auto_pct = 0.0;                    // of all Auto-target repetitions
  MeanSd fes_onset_trig_after_trigger_s;                    // pooled over repetitions
  MeanSd fes_onset_trig_s, fes_onset_auto_s, mech_onset_s;  // pooled over repetitions
  int total = 0, correct = 0;
};

// Mean ± SD across participants (SD with n − 1, as MATLAB's std) like the paper's tables; the
// onsets are also pooled over all repetitions.
AanSummary summarise(const AanValidationResult& result);

// The report laid out like [A] Tables 2/3 with the paper's figures beside ours.
std::string format_aan_report(const AanValidationResult& result, const AanSummary& summary);
nlohmann::json aan_report_json(const AanValidationResult& result, const AanSummary& summary);

}  // namespace rehab::validation
