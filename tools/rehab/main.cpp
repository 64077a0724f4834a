// rehab — the project's command-line tool. Each subcommand belongs to one area's library; this file
// only dispatches. Every area's entry point receives argv with argv[0] set to the subcommand name.
#include <cstdio>
#include <cstring>
#include <string>

namespace rehab {
namespace dsp {
int cli_main(int argc, char** argv);
}
namespace fuzzy {
int cli_main(int argc, char** argv);
}
namespace recording {
int cli_main(int argc, char** argv);
}
namespace session {
int cli_main(int argc, char** argv);
}
namespace system_cli {
int cli_main(int argc, char** argv);
}
namespace bench {
int cli_main(int argc, char** argv);
}
namespace security_cli {
int cli_main(int argc, char** argv);
}
}  // namespace rehab

namespace {

struct Subcommand {
  const char* name;
  const char* summary;
  int (*run)(int, char**);
};

const Subcommand kSubcommands[] = {
#ifdef REHAB_HAVE_SYSTEM_CLI
    {"launch", "start the services of a deployment on this host and supervise them",
     rehab::system_cli::cli_main},
    {"session", "send a therapist command (start, pause, resume, stop, set) to a bed",
     rehab::system_cli::cli_main},
    {"estop", "engage (or --reset) the emergency stop of a bed", rehab::system_cli::cli_main},
    {"monitor", "watch the session state, pain and health of one bed or all beds",
     rehab::system_cli::cli_main},
#ifdef REHAB_HAVE_REPLAY
    {"replay", "republish a recorded session to DDS (into a replay partition by default)",
     rehab::system_cli::cli_main},
#endif
    {"security", "the clinic's DDS Security: CA, identities per bed, bundles, revocation",
     rehab::security_cli::cli_main},
#endif
#ifdef REHAB_HAVE_DSP_CLI
    {"dsp", "filter EMG, compute features, detect triggers on offline data", rehab::dsp::cli_main},
#endif
#ifdef REHAB_HAVE_FUZZY_CLI
    {"fis", "evaluate, check, plot and benchmark fuzzy inference systems", rehab::fuzzy::cli_main},
#endif
#ifdef REHAB_HAVE_MCAP_CLI
    {"record", "inspect or recover (make whole) a session recording", rehab::recording::cli_main},
    {"export", "export one topic of a recording as CSV or JSON", rehab::recording::cli_main},
    {"report", "write a session report with tables and plots", rehab::recording::cli_main},
#endif
#ifdef REHAB_HAVE_BENCH_CLI
    {"bench", "measure the latency budget against raw Fast DDS", rehab::bench::cli_main},
#endif
#ifdef REHAB_HAVE_SESSION_CLI
    {"validate", "run the protocol validation harnesses in virtual time", rehab::session::cli_main},
#endif
};

void print_help(std::FILE* out) {
  std::fprintf(out,
               "usage: rehab <command> [options]\n\n"
               "Hybrid Rehab command-line tool. Commands:\n");
  for (const auto& sc : kSubcommands) std::fprintf(out, "  %-10s %s\n", sc.name, sc.summary);
  std::fprintf(out, "\n'rehab <command> --help' describes one command.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    print_help(stderr);
    return 2;
  }
  const std::string cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    print_help(stdout);
    return 0;
  }
  if (cmd == "--version") {
    std::printf("rehab 0.1.0\n");
    return 0;
  }
  for (const auto& sc : kSubcommands) {
    if (cmd == sc.name) return sc.run(argc - 1, argv + 1);
  }
  std::fprintf(stderr, "rehab: unknown command '%s' (see 'rehab --help')\n", cmd.c_str());
  return 2;
}
