// `rehab validate aan|clinical|oscs`: the protocol validation harnesses in virtual time.
#include "rehab/common/cli.hpp"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>

#include "rehab/validation/aan_validation.hpp"
#include "rehab/validation/clinical.hpp"
#include "rehab/validation/oscs.hpp"

namespace rehab::session {
namespace {

constexpr int kExitUsage = 2;

const char kMainHelp[] =
    "usage: rehab validate <aan|clinical|oscs> [options]\n"
    "\n"
    "Protocol validation in virtual time: the plant simulator, the EMG chain (filter, rest\n"
    "threshold, trigger), the robot bridge logic and the session run in one loop (1 ms plant and\n"
    "EMG, 50 Hz velocity and session), repeatable from a seed.\n"
    "  aan       the lower-limb paper's technical validation (Tables 2-3) with simulated\n"
    "            able-bodied participants, blanking on and off\n"
    "  clinical  two stroke-patient profiles (Table 4, Fig. 8): per-repetition state progression\n"
    "  oscs      30 iterations of optimised stimulation control in automatic mode\n"
    "\n"
    "'rehab validate <verb> --help' describes one verb.\n";

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void write_json(const std::string& file, const nlohmann::json& j) {
  std::ofstream out(file);
  if (!out) throw std::runtime_error("cannot write --json file '" + file + "'");
  out << j.dump(2) << "\n";
  if (!out) throw std::runtime_error("error writing --json file '" + file + "'");
}

std::uint64_t parse_seed(const cli::ArgParser& args) {
  const std::string v = args.get("--seed");
  std::size_t used = 0;
  unsigned long long s = 0;
  try {
    s = std::stoull(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size() || v[0] == '-') {
    throw cli::UsageError("option --seed: '" + v + "' is not a non-negative integer");
  }
  return s;
}

int run_aan(int argc, char** argv) {
  cli::ArgParser args("rehab validate aan",
                      "The technical validation of the assist-as-needed state machine ([A] 2.4.3,\n"
                      "Fig. 6): per participant four trials of four randomised blocks of five\n"
                      "repetitions (20 per target state), simulated participants behaving as\n"
                      "instructed. Prints the confusion matrix and Tables 2/3 with the paper's\n"
                      "figures beside ours.");
  args.required("--exercise", "NAME", "knee-extension or ankle-dorsiflexion")
      .option("--participants", "P", "number of simulated participants (1..100)", "10")
      .option("--seed", "S", "seed of the participants, randomisation and plant", "1")
      .option("--blanking", "on|off|both", "trigger blanking at repetition start", "both")
      .option("--json", "FILE", "also write the figures (and every repetition) as JSON");
  if (!args.parse(argc, argv)) return 0;
  validation::AanValidationOptions options;
  try {
    options.exercise = validation::exercise_from_string(args.get("--exercise"));
  } catch (const std::invalid_argument& e) {
    throw cli::UsageError(std::string("option --exercise: ") + e.what());
  }
  options.participants = args.get_int("--participants", 1, 100);
  options.seed = parse_seed(args);
  const std::string blanking = args.get("--blanking");
  if (blanking != "on" && blanking != "off" && blanking != "both") {
    throw cli::UsageError("option --blanking: '" + blanking + "' is not one of on, off, both");
  }
  std::vector<bool> settings;
  if (blanking != "off") settings.push_back(true);
  if (blanking != "on") settings.push_back(false);
  nlohmann::json runs = nlohmann::json::array();
  std::string comparison;
  for (const bool on : settings) {
    options.blanking = on;
    const auto t0 = Clock::now();
    const auto result = validation::run_aan_validation(options);
    const auto summary = validation::summarise(result);
    const double wall = seconds_since(t0);
    std::fputs(validation::format_aan_report(result, summary).c_str(), stdout);
    std::printf("Run time %.1f s for %d participants (%.0fx faster than real time)\n\n", wall,
                options.participants, result.simulated_s / std::max(wall, 1e-9));
    char line[256];
    std::snprintf(line, sizeof line,
                  "  blanking %-3s  accuracy %5.1f %%  Trig instead of Auto %3d of %d (%.1f %%)\n",
                  on ? "on" : "off", summary.accuracy_pct.mean, summary.trig_instead_of_auto,
                  summary.confusion[2][0] + summary.confusion[2][1] + summary.confusion[2][2] +
                      summary.confusion[2][3],
                  summary.trig_instead_of_auto_pct);
    comparison += line;
    auto j = validation::aan_report_json(result, summary);
    j["run_time_s"] = wall;
    runs.push_back(j);
  }
  if (settings.size() > 1) {
    std::printf("Blanking on vs off (same participants, same seed):\n%s", comparison.c_str());
    std::printf("  paper (no blanking): accuracy %s, Trig instead of Auto %s\n",
                options.exercise == validation::Exercise::kKneeExtension ? "97.2 %" : "96.6 %",
                options.exercise == validation::Exercise::kKneeExtension ? "9.0 %" : "7.8 %");
  }
  if (args.has("--json")) {
    write_json(args.get("--json"), settings.size() > 1 ? nlohmann::json{{"runs", runs}} : runs[0]);
  }
  return 0;
}

int run_clinical(int argc, char** argv) {
  cli::ArgParser args("rehab validate clinical",
                      "Two stroke-patient profiles like the lower-limb paper's (Table 4, Fig. 8):\n"
                      "two trials of 30 repetitions of knee extension and of ankle dorsiflexion\n"
                      "with the clinical parameters (V_T 5 / 1 mm/s, t_T 5 s, SDx2). Patient 1 is\n"
                      "mostly voluntary in knee extension but needs triggered FES in ankle\n"
                      "dorsiflexion; patient 2's need for support falls during the ankle session\n"
                      "(EMG threshold lowered by 20 % from repetition 10). Prints the state of\n"
                      "every repetition and plots it (PNG via gnuplot).");
  args.option("--seed", "S", "seed of the patients' repetition-to-repetition variability", "1")
      .option("--plot", "FILE", "PNG of the state progression (needs gnuplot)",
              "clinical_states.png")
      .flag("--no-plot", "do not run gnuplot")
      .option("--json", "FILE", "also write every repetition as JSON");
  if (!args.parse(argc, argv)) return 0;
  validation::ClinicalOptions options;
  options.seed = parse_seed(args);
  const auto t0 = Clock::now();
  const auto result = validation::run_clinical(options);
  std::fputs(validation::format_clinical_report(result).c_str(), stdout);
  std::printf("Run time %.1f s\n", seconds_since(t0));
  if (!args.get_flag("--no-plot")) {
    const std::string why = validation::plot_clinical(result, args.get("--plot"));
    if (why.empty()) {
      std::printf("Plot written to %s\n", args.get("--plot").c_str());
    } else {
      std::fprintf(stderr, "rehab validate clinical: no plot: %s\n", why.c_str());
      return 1;
    }
  }
  if (args.has("--json")) write_json(args.get("--json"), validation::clinical_json(result));
  return 0;
}

int run_oscs(int argc, char** argv) {
  cli::ArgParser args(
      "rehab validate oscs",
      "Optimised stimulation control ([O] 3) in automatic mode on the simulated\n"
      "upper-limb exoskeleton: 30 elbow iterations, pain relief switched on when\n"
      "the pain passes the threshold, relax at the end; prints range of motion and\n"
      "pain per iteration. The pain fed to the session is the plant's true pain\n"
      "(sampled at 50 Hz), not a fuzzy estimate.");
  args.option("--seed", "S", "seed of the plant and of the patient's day-to-day tolerance", "1")
      .option("--iterations", "N", "iterations (1..200)", "30")
      .option("--threshold", "LEVEL", "pain threshold 0..10", "6")
      .option("--json", "FILE", "also write every iteration as JSON");
  if (!args.parse(argc, argv)) return 0;
  validation::OscsOptions options;
  options.seed = parse_seed(args);
  options.iterations = args.get_int("--iterations", 1, 200);
  options.pain_threshold = args.get_double("--threshold", 0.0, 10.0);
  const auto t0 = Clock::now();
  const auto result = validation::run_oscs_scenario(options);
  std::fputs(validation::format_oscs_report(result).c_str(), stdout);
  std::printf("Run time %.1f s\n", seconds_since(t0));
  if (args.has("--json")) write_json(args.get("--json"), validation::oscs_json(result));
  return 0;
}

}  // namespace

int cli_main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kMainHelp, stderr);
    return kExitUsage;
  }
  const std::string verb = argv[1];
  if (verb == "--help" || verb == "-h" || verb == "help") {
    std::fputs(kMainHelp, stdout);
    return 0;
  }
  return cli::guarded_main("rehab validate", [&] {
    if (verb == "aan") return run_aan(argc - 1, argv + 1);
    if (verb == "clinical") return run_clinical(argc - 1, argv + 1);
    if (verb == "oscs") return run_oscs(argc - 1, argv + 1);
    throw cli::UsageError("unknown verb '" + verb +
                          "'; allowed: aan, clinical, oscs (see 'rehab validate --help')");
  });
}

}  // namespace rehab::session
