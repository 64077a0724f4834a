#include "rehab/fuzzy/cli.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "rehab/fuzzy/engine.hpp"
#include "rehab/fuzzy/fis_io.hpp"
#include "rehab/fuzzy/reference.hpp"

namespace rehab::fuzzy {
namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

const char kFisHelp[] =
    "usage: rehab fis <verb> [options]\n\n"
    "Fuzzy inference systems in MATLAB .fis (or JSON) form. Verbs:\n"
    "  eval FILE [--resolution N]      evaluate CSV input rows from stdin\n"
    "  check FILE                      validate and summarise a system\n"
    "  surface FILE --x IN --y IN --out IMG.png|svg [...]   plot an output surface\n"
    "  bench FILE [--n N] [--resolution N]   evaluations per second\n"
    "  convert IN OUT                  convert between .fis and .json\n\n"
    "'rehab fis <verb> --help' describes one verb.\n";

const char kEvalHelp[] =
    "usage: rehab fis eval FILE [--resolution N] [--quiet]\n\n"
    "Reads input rows from stdin as CSV, one column per input in the file's input order, and\n"
    "writes one row of outputs per input row to stdout (%.17g, comma-separated).\n"
    "Blank lines and lines starting with '#' are skipped; a first row that is not numeric is\n"
    "taken as a header. Inputs outside their range are clipped and reported on stderr (unless\n"
    "--quiet). A NaN/inf or malformed value stops with an error naming the line and column.\n\n"
    "  --resolution N   output sampling points for Mamdani defuzzification (default 101)\n"
    "  --quiet          do not report clipped inputs\n";

const char kCheckHelp[] =
    "usage: rehab fis check FILE\n\n"
    "Validates a .fis (or .json) file and prints its inputs, outputs, MFs and rules.\n"
    "Exit code 0 when the system can be evaluated, 1 with the reason otherwise.\n";

const char kSurfaceHelp[] =
    "usage: rehab fis surface FILE --x IN --y IN --out IMG.png|IMG.svg [options]\n\n"
    "Plots one output over two inputs with gnuplot (pngcairo or svg terminal by extension).\n"
    "Inputs not on an axis are held at --fix values, else at the middle of their range.\n\n"
    "  --x IN, --y IN     inputs on the axes (name or 1-based number)\n"
    "  --fix IN=V         hold input IN at V (repeatable)\n"
    "  --output OUT       output to plot (name or number, default the first)\n"
    "  --points N         grid points per axis (default 41)\n"
    "  --resolution N     output sampling points (default 101)\n"
    "  --data FILE        also keep the grid as CSV (x,y,z)\n"
    "  --out FILE         image to write (.png or .svg)\n";

const char kBenchHelp[] =
    "usage: rehab fis bench FILE [--n N] [--resolution N]\n\n"
    "Evaluates N random in-range input vectors (default 200000) and prints evaluations per\n"
    "second of the engine and of the direct point-by-point evaluation measured in the same run.\n\n"
    "  --n N            number of evaluations (default 200000)\n"
    "  --resolution N   output sampling points (default 101)\n";

const char kConvertHelp[] =
    "usage: rehab fis convert IN OUT\n\n"
    "Reads IN (.fis or .json) and writes OUT in the form its extension names (.fis or .json).\n";

struct Args {
  std::vector<std::string> positional;
  std::map<std::string, std::vector<std::string>> options;
  bool help = false;
};

// Parses "--name value" options; `valued` lists those taking a value, `flags` the switches.
bool parse_args(int argc, char** argv, const std::string& verb,
                const std::vector<std::string>& valued, const std::vector<std::string>& flags,
                Args& out) {
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      out.help = true;
      return true;
    }
    if (a.size() > 1 && a[0] == '-') {
      bool known = false;
      for (const auto& v : valued) {
        if (a == v) {
          if (i + 1 >= argc) {
            std::fprintf(stderr, "rehab fis %s: option '%s' needs a value\n", verb.c_str(),
                         a.c_str());
            return false;
          }
          out.options[a].push_back(argv[++i]);
          known = true;
        }
      }
      for (const auto& f : flags) {
        if (a == f) {
          out.options[a].push_back("1");
          known = true;
        }
      }
      if (!known) {
        std::fprintf(stderr, "rehab fis %s: unknown option '%s' (see 'rehab fis %s --help')\n",
                     verb.c_str(), a.c_str(), verb.c_str());
        return false;
      }
      continue;
    }
    out.positional.push_back(a);
  }
  return true;
}

bool parse_int_option(const Args& args, const std::string& verb, const std::string& name, long lo,
                      long hi, long& value) {
  auto it = args.options.find(name);
  if (it == args.options.end()) return true;
  const std::string& s = it->second.back();
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno == ERANGE || v < lo || v > hi) {
    std::fprintf(stderr, "rehab fis %s: %s must be an integer within [%ld, %ld], got '%s'\n",
                 verb.c_str(), name.c_str(), lo, hi, s.c_str());
    return false;
  }
  value = v;
  return true;
}

std::string option(const Args& args, const std::string& name, const std::string& fallback = "") {
  auto it = args.options.find(name);
  return it == args.options.end() ? fallback : it->second.back();
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string fmt(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

bool parse_double(const std::string& s, double& v) {
  const std::string t = trim(s);
  if (t.empty()) return false;
  char* end = nullptr;
  v = std::strtod(t.c_str(), &end);
  return *end == '\0';
}

// Resolves an input/output named by name or 1-based number.
bool find_variable(const std::vector<Variable>& vars, const std::string& key, std::size_t& index) {
  for (std::size_t i = 0; i < vars.size(); ++i) {
    if (vars[i].name == key) {
      index = i;
      return true;
    }
  }
  char* end = nullptr;
  const long n = std::strtol(key.c_str(), &end, 10);
  if (!key.empty() && *end == '\0' && n >= 1 && static_cast<std::size_t>(n) <= vars.size()) {
    index = static_cast<std::size_t>(n - 1);
    return true;
  }
  return false;
}

std::string variable_names(const std::vector<Variable>& vars) {
  std::string s;
  for (const auto& v : vars) s += (s.empty() ? "" : ", ") + v.name;
  return s;
}

int run_eval(int argc, char** argv) {
  Args args;
  if (!parse_args(argc, argv, "eval", {"--resolution"}, {"--quiet"}, args)) return kExitUsage;
  if (args.help) {
    std::fputs(kEvalHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rehab fis eval: expected one FILE (see 'rehab fis eval --help')\n");
    return kExitUsage;
  }
  long resolution = 101;
  if (!parse_int_option(args, "eval", "--resolution", kMinResolution, kMaxResolution, resolution)) {
    return kExitUsage;
  }
  const bool quiet = args.options.count("--quiet") > 0;
  Engine engine(load_fis_file(args.positional[0]), EngineOptions{static_cast<int>(resolution)});
  Evaluation ev = engine.make_evaluation();
  const auto& inputs = engine.system().inputs;
  std::vector<double> row(inputs.size());
  std::string line;
  int line_no = 0;
  bool seen_data = false;
  while (std::getline(std::cin, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(t);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (!t.empty() && t.back() == ',') cells.push_back("");
    double probe = 0.0;
    if (!seen_data && !cells.empty() && !parse_double(cells[0], probe)) {
      seen_data = true;  // header row
      continue;
    }
    seen_data = true;
    if (cells.size() != inputs.size()) {
      std::fprintf(stderr, "stdin:%d: expected %zu values (%s), got %zu\n", line_no, inputs.size(),
                   variable_names(inputs).c_str(), cells.size());
      return kExitFailure;
    }
    for (std::size_t i = 0; i < cells.size(); ++i) {
      if (!parse_double(cells[i], row[i])) {
        std::fprintf(stderr, "stdin:%d: column %zu (%s): '%s' is not a number\n", line_no, i + 1,
                     inputs[i].name.c_str(), trim(cells[i]).c_str());
        return kExitFailure;
      }
      if (!std::isfinite(row[i])) {
        std::fprintf(stderr, "stdin:%d: column %zu (%s): %s is not a valid input\n", line_no, i + 1,
                     inputs[i].name.c_str(), trim(cells[i]).c_str());
        return kExitFailure;
      }
    }
    const EvalStatus st = engine.evaluate(row, ev);
    if (st != EvalStatus::kOk) {
      std::fprintf(stderr, "stdin:%d: %s\n", line_no, to_string(st));
      return kExitFailure;
    }
    if (!quiet && ev.any_input_clipped) {
      for (std::size_t i = 0; i < inputs.size(); ++i) {
        if (ev.input_clipped[i]) {
          std::fprintf(stderr, "stdin:%d: %s=%s is outside [%s, %s], clipped to %s\n", line_no,
                       inputs[i].name.c_str(), fmt(row[i]).c_str(), fmt(inputs[i].min).c_str(),
                       fmt(inputs[i].max).c_str(), fmt(ev.inputs_used[i]).c_str());
        }
      }
    }
    for (std::size_t o = 0; o < ev.outputs.size(); ++o) {
      std::printf(o ? ",%.17g" : "%.17g", ev.outputs[o]);
    }
    std::printf("\n");
  }
  return kExitOk;
}

std::string describe_rule(const FisSystem& s, const Rule& r) {
  std::string out = "if ";
  bool first = true;
  for (std::size_t i = 0; i < r.antecedent.size(); ++i) {
    const int idx = r.antecedent[i];
    if (idx == 0) continue;
    if (!first) out += r.connective == Connective::kAnd ? " and " : " or ";
    first = false;
    out += s.inputs[i].name + (idx < 0 ? " is not " : " is ") +
           s.inputs[i].mfs[static_cast<std::size_t>(std::abs(idx) - 1)].name;
  }
  out += " then ";
  first = true;
  for (std::size_t o = 0; o < r.consequent.size(); ++o) {
    const int idx = r.consequent[o];
    if (idx == 0) continue;
    if (!first) out += ", ";
    first = false;
    out += s.outputs[o].name + (idx < 0 ? " is not " : " is ") +
           s.outputs[o].mfs[static_cast<std::size_t>(std::abs(idx) - 1)].name;
  }
  if (r.weight != 1.0) out += " (weight " + format_number(r.weight) + ")";
  return out;
}

void print_variable(const char* kind, std::size_t i, const Variable& v) {
  std::printf("%s %zu '%s' range [%s, %s], %zu MFs\n", kind, i + 1, v.name.c_str(),
              format_number(v.min).c_str(), format_number(v.max).c_str(), v.mfs.size());
  for (std::size_t m = 0; m < v.mfs.size(); ++m) {
    std::string params;
    for (double p : v.mfs[m].params) params += (params.empty() ? "" : " ") + format_number(p);
    std::printf("  MF%zu '%s' %s [%s]\n", m + 1, v.mfs[m].name.c_str(), mf_type_name(v.mfs[m].type),
                params.c_str());
  }
}

int run_check(int argc, char** argv) {
  Args args;
  if (!parse_args(argc, argv, "check", {}, {}, args)) return kExitUsage;
  if (args.help) {
    std::fputs(kCheckHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rehab fis check: expected one FILE (see 'rehab fis check --help')\n");
    return kExitUsage;
  }
  const FisSystem s = load_fis_file(args.positional[0]);
  std::printf("%s: valid %s system '%s'\n", args.positional[0].c_str(), to_string(s.type),
              s.name.c_str());
  std::printf("operators: and=%s or=%s imp=%s agg=%s defuzz=%s\n", to_string(s.and_method),
              to_string(s.or_method), to_string(s.imp_method), to_string(s.agg_method),
              to_string(s.defuzz_method));
  for (std::size_t i = 0; i < s.inputs.size(); ++i) print_variable("input", i, s.inputs[i]);
  for (std::size_t i = 0; i < s.outputs.size(); ++i) print_variable("output", i, s.outputs[i]);
  std::printf("rules: %zu\n", s.rules.size());
  for (std::size_t r = 0; r < s.rules.size(); ++r) {
    std::printf("  %zu: %s\n", r + 1, describe_rule(s, s.rules[r]).c_str());
  }
  return kExitOk;
}

// Runs gnuplot on a script file; returns its exit status (-1 when it could not be started).
int run_gnuplot(const std::string& script_path) {
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    execlp("gnuplot", "gnuplot", script_path.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string gnuplot_quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

int run_surface(int argc, char** argv) {
  Args args;
  if (!parse_args(
          argc, argv, "surface",
          {"--x", "--y", "--fix", "--out", "--output", "--points", "--resolution", "--data"}, {},
          args)) {
    return kExitUsage;
  }
  if (args.help) {
    std::fputs(kSurfaceHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1 || !args.options.count("--x") || !args.options.count("--y") ||
      !args.options.count("--out")) {
    std::fprintf(stderr,
                 "rehab fis surface: expected FILE --x IN --y IN --out IMG (see 'rehab fis "
                 "surface --help')\n");
    return kExitUsage;
  }
  const std::string out_path = option(args, "--out");
  const bool svg = ends_with(out_path, ".svg");
  if (!svg && !ends_with(out_path, ".png")) {
    std::fprintf(stderr, "rehab fis surface: --out must end in .png or .svg, got '%s'\n",
                 out_path.c_str());
    return kExitUsage;
  }
  long points = 41, resolution = 101;
  if (!parse_int_option(args, "surface", "--points", 2, 1000, points) ||
      !parse_int_option(args, "surface", "--resolution", kMinResolution, kMaxResolution,
                        resolution)) {
    return kExitUsage;
  }
  Engine engine(load_fis_file(args.positional[0]), EngineOptions{static_cast<int>(resolution)});
  const FisSystem& s = engine.system();
  std::size_t xi = 0, yi = 0, oi = 0;
  if (!find_variable(s.inputs, option(args, "--x"), xi) ||
      !find_variable(s.inputs, option(args, "--y"), yi)) {
    std::fprintf(stderr, "rehab fis surface: --x/--y must name an input (%s)\n",
                 variable_names(s.inputs).c_str());
    return kExitUsage;
  }
  if (xi == yi) {
    std::fprintf(stderr, "rehab fis surface: --x and --y must be different inputs\n");
    return kExitUsage;
  }
  if (args.options.count("--output") && !find_variable(s.outputs, option(args, "--output"), oi)) {
    std::fprintf(stderr, "rehab fis surface: --output must name an output (%s)\n",
                 variable_names(s.outputs).c_str());
    return kExitUsage;
  }
  std::vector<double> in(s.inputs.size());
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = (s.inputs[i].min + s.inputs[i].max) / 2.0;
  if (args.options.count("--fix")) {
    for (const std::string& f : args.options.at("--fix")) {
      const auto eq = f.find('=');
      std::size_t idx = 0;
      double v = 0.0;
      if (eq == std::string::npos || !find_variable(s.inputs, f.substr(0, eq), idx) ||
          !parse_double(f.substr(eq + 1), v) || !std::isfinite(v)) {
        std::fprintf(stderr,
                     "rehab fis surface: --fix '%s' must be INPUT=VALUE with an input of %s\n",
                     f.c_str(), variable_names(s.inputs).c_str());
        return kExitUsage;
      }
      in[idx] = v;
    }
  }
  char dir_template[] = "/tmp/rehab_fis_surface_XXXXXX";
  if (mkdtemp(dir_template) == nullptr) {
    std::fprintf(stderr, "rehab fis surface: cannot create a temporary folder\n");
    return kExitFailure;
  }
  const std::string dir = dir_template;
  const std::string data_path = dir + "/surface.dat";
  const std::string script_path = dir + "/surface.gp";
  Evaluation ev = engine.make_evaluation();
  {
    std::ofstream data(data_path);
    const Variable& vx = s.inputs[xi];
    const Variable& vy = s.inputs[yi];
    for (long a = 0; a < points; ++a) {
      in[xi] =
          vx.min + (vx.max - vx.min) * static_cast<double>(a) / static_cast<double>(points - 1);
      for (long b = 0; b < points; ++b) {
        in[yi] =
            vy.min + (vy.max - vy.min) * static_cast<double>(b) / static_cast<double>(points - 1);
        engine.evaluate(in, ev);
        data << fmt(in[xi]) << " " << fmt(in[yi]) << " " << fmt(ev.outputs[oi]) << "\n";
      }
      data << "\n";
    }
  }
  {
    std::ofstream gp(script_path);
    gp << "set terminal " << (svg ? "svg size 800,600" : "pngcairo size 800,600") << "\n";
    gp << "set output " << gnuplot_quote(out_path) << "\n";
    gp << "set title " << gnuplot_quote(s.name + ": " + s.outputs[oi].name) << " noenhanced\n";
    gp << "set xlabel " << gnuplot_quote(s.inputs[xi].name) << " noenhanced\n";
    gp << "set ylabel " << gnuplot_quote(s.inputs[yi].name) << " noenhanced\n";
    gp << "set zlabel " << gnuplot_quote(s.outputs[oi].name) << " noenhanced rotate\n";
    gp << "set zrange [" << fmt(s.outputs[oi].min) << ":" << fmt(s.outputs[oi].max) << "]\n";
    gp << "set xrange [" << fmt(s.inputs[xi].min) << ":" << fmt(s.inputs[xi].max) << "]\n";
    gp << "set yrange [" << fmt(s.inputs[yi].min) << ":" << fmt(s.inputs[yi].max) << "]\n";
    gp << "set xyplane at " << fmt(s.outputs[oi].min) << "\n";
    gp << "set view 60,300\nset pm3d depthorder border lc 'black' lw 0.3\n";
    gp << "unset key\nsplot " << gnuplot_quote(data_path) << " using 1:2:3 with pm3d\n";
  }
  const int rc = run_gnuplot(script_path);
  if (args.options.count("--data")) {
    std::ifstream src(data_path);
    std::ofstream dst(option(args, "--data"));
    dst << "x,y,z\n";
    std::string l;
    while (std::getline(src, l)) {
      if (l.empty()) continue;
      for (char& c : l) c = c == ' ' ? ',' : c;
      dst << l << "\n";
    }
  }
  std::remove(data_path.c_str());
  std::remove(script_path.c_str());
  rmdir(dir.c_str());
  if (rc != 0) {
    std::fprintf(stderr, "rehab fis surface: gnuplot failed (%s); is gnuplot installed?\n",
                 rc < 0 ? "could not run" : ("exit code " + std::to_string(rc)).c_str());
    return kExitFailure;
  }
  std::printf("%s\n", out_path.c_str());
  return kExitOk;
}

int run_bench(int argc, char** argv) {
  Args args;
  if (!parse_args(argc, argv, "bench", {"--n", "--resolution"}, {}, args)) return kExitUsage;
  if (args.help) {
    std::fputs(kBenchHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rehab fis bench: expected one FILE (see 'rehab fis bench --help')\n");
    return kExitUsage;
  }
  long n = 200000, resolution = 101;
  if (!parse_int_option(args, "bench", "--n", 1, 1000000000L, n) ||
      !parse_int_option(args, "bench", "--resolution", kMinResolution, kMaxResolution,
                        resolution)) {
    return kExitUsage;
  }
  Engine engine(load_fis_file(args.positional[0]), EngineOptions{static_cast<int>(resolution)});
  const FisSystem& s = engine.system();
  constexpr std::size_t kDistinct = 1024;
  std::mt19937_64 gen(42);
  std::vector<std::vector<double>> inputs(kDistinct, std::vector<double>(s.inputs.size()));
  for (auto& row : inputs) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      std::uniform_real_distribution<double> d(s.inputs[i].min, s.inputs[i].max);
      row[i] = d(gen);
    }
  }
  Evaluation ev = engine.make_evaluation();
  using Clock = std::chrono::steady_clock;
  double sink = 0.0;
  const auto t0 = Clock::now();
  for (long k = 0; k < n; ++k) {
    engine.evaluate(inputs[static_cast<std::size_t>(k) % kDistinct], ev);
    sink += ev.outputs[0];
  }
  const double engine_s = std::chrono::duration<double>(Clock::now() - t0).count();
  // The direct evaluation is far slower: time a fraction of the evaluations.
  const long n_ref = std::max(1L, n / 20);
  const auto t1 = Clock::now();
  for (long k = 0; k < n_ref; ++k) {
    sink += evaluate_reference(s, inputs[static_cast<std::size_t>(k) % kDistinct],
                               static_cast<int>(resolution))[0];
  }
  const double ref_s = std::chrono::duration<double>(Clock::now() - t1).count();
  const double engine_rate = static_cast<double>(n) / engine_s;
  const double ref_rate = static_cast<double>(n_ref) / ref_s;
  std::printf("system: %s (%zu inputs, %zu outputs, %zu rules), resolution %ld\n", s.name.c_str(),
              s.inputs.size(), s.outputs.size(), s.rules.size(), resolution);
  std::printf("engine:            %ld evaluations in %.3f s = %.0f evaluations/s (%.0f ns each)\n",
              n, engine_s, engine_rate, 1e9 / engine_rate);
  std::printf("direct evaluation: %ld evaluations in %.3f s = %.0f evaluations/s\n", n_ref, ref_s,
              ref_rate);
  std::printf("ratio engine/direct: %.1fx\n", engine_rate / ref_rate);
  if (sink == 12345.678) std::printf(" \n");  // keeps the loops from being optimised away
  return kExitOk;
}

int run_convert(int argc, char** argv) {
  Args args;
  if (!parse_args(argc, argv, "convert", {}, {}, args)) return kExitUsage;
  if (args.help) {
    std::fputs(kConvertHelp, stdout);
    return kExitOk;
  }
  if (args.positional.size() != 2) {
    std::fprintf(stderr, "rehab fis convert: expected IN OUT (see 'rehab fis convert --help')\n");
    return kExitUsage;
  }
  const std::string& out_path = args.positional[1];
  const bool to_json_form = ends_with(out_path, ".json");
  if (!to_json_form && !ends_with(out_path, ".fis")) {
    std::fprintf(stderr, "rehab fis convert: OUT must end in .fis or .json, got '%s'\n",
                 out_path.c_str());
    return kExitUsage;
  }
  const FisSystem s = load_fis_file(args.positional[0]);
  std::ofstream out(out_path);
  out << (to_json_form ? to_json(s).dump(2) + "\n" : write_fis(s));
  out.close();
  if (!out) {
    std::fprintf(stderr, "rehab fis convert: cannot write '%s'\n", out_path.c_str());
    return kExitFailure;
  }
  return kExitOk;
}

}  // namespace

int cli_main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kFisHelp, stderr);
    return kExitUsage;
  }
  const std::string verb = argv[1];
  if (verb == "--help" || verb == "-h" || verb == "help") {
    std::fputs(kFisHelp, stdout);
    return kExitOk;
  }
  try {
    if (verb == "eval") return run_eval(argc, argv);
    if (verb == "check") return run_check(argc, argv);
    if (verb == "surface") return run_surface(argc, argv);
    if (verb == "bench") return run_bench(argc, argv);
    if (verb == "convert") return run_convert(argc, argv);
  } catch (const FisError& e) {
    std::fprintf(stderr, "rehab fis %s: %s\n", verb.c_str(), e.what());
    return kExitFailure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rehab fis %s: %s\n", verb.c_str(), e.what());
    return kExitFailure;
  }
  std::fprintf(stderr, "rehab fis: unknown verb '%s' (see 'rehab fis --help')\n", verb.c_str());
  return kExitUsage;
}

}  // namespace rehab::fuzzy
