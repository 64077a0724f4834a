// Evaluations per second of this engine and of fuzzylite on the same .fis text and output
// resolution, measured in one run: tipper, the two pain-model blocks, the chained pain model and
// a large generated system. fuzzylite's integral defuzzifiers get the same number of samples.
#include <fl/Headers.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "rehab/fuzzy/engine.hpp"
#include "rehab/fuzzy/fis_io.hpp"
#include "rehab/fuzzy/generate.hpp"
#include "rehab/fuzzy/pain_model.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using rehab::fuzzy::Engine;
using rehab::fuzzy::EngineOptions;
using rehab::fuzzy::FisSystem;

double g_min_time_s = 0.5;
volatile double g_sink = 0.0;

// Runs `step(k)` until at least g_min_time_s has passed; returns calls per second.
template <typename F>
double rate(F&& step) {
  long n = 0, batch = 16;
  const auto t0 = Clock::now();
  double elapsed = 0.0;
  while (elapsed < g_min_time_s) {
    for (long k = 0; k < batch; ++k) step(n + k);
    n += batch;
    batch *= 2;
    elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  return static_cast<double>(n) / elapsed;
}

std::vector<std::vector<double>> random_inputs(const FisSystem& s, std::size_t count) {
  std::mt19937_64 gen(7);
  std::vector<std::vector<double>> rows(count, std::vector<double>(s.inputs.size()));
  for (auto& row : rows) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      row[i] = std::uniform_real_distribution<double>(s.inputs[i].min, s.inputs[i].max)(gen);
    }
  }
  return rows;
}

std::unique_ptr<fl::Engine> fuzzylite_engine(const std::string& text, int resolution) {
  std::unique_ptr<fl::Engine> e(fl::FisImporter().fromString(text));
  for (std::size_t o = 0; o < e->numberOfOutputVariables(); ++o) {
    if (auto* d =
            dynamic_cast<fl::IntegralDefuzzifier*>(e->getOutputVariable(o)->getDefuzzifier())) {
      d->setResolution(resolution);
    }
  }
  return e;
}

void compare(const std::string& label, const std::string& text, int resolution) {
  Engine ours(rehab::fuzzy::parse_fis(text, label), EngineOptions{resolution});
  auto theirs = fuzzylite_engine(text, resolution);
  const auto rows = random_inputs(ours.system(), 1024);
  auto ev = ours.make_evaluation();
  const double ours_rate = rate([&](long k) {
    ours.evaluate(rows[static_cast<std::size_t>(k) & 1023], ev);
    g_sink = g_sink + ev.outputs[0];
  });
  const double fl_rate = rate([&](long k) {
    const auto& row = rows[static_cast<std::size_t>(k) & 1023];
    for (std::size_t i = 0; i < row.size(); ++i) theirs->getInputVariable(i)->setValue(row[i]);
    theirs->process();
    g_sink = g_sink + theirs->getOutputVariable(0)->getValue();
  });
  std::printf("%-28s %6d %5zu %14.0f %14.0f %8.1fx\n", label.c_str(), resolution,
              ours.system().rules.size(), ours_rate, fl_rate, ours_rate / fl_rate);
}

void compare_pain_model(int resolution) {
  const std::string t1 =
      rehab::fuzzy::read_text_file(REHAB_DEPLOY_FIS "/pain_block1_contraction.fis");
  const std::string t2 = rehab::fuzzy::read_text_file(REHAB_DEPLOY_FIS "/pain_block2_pain.fis");
  auto model =
      rehab::fuzzy::PainModel::from_text(t1, t2, "block1", "block2", EngineOptions{resolution});
  auto b1 = fuzzylite_engine(t1, resolution);
  auto b2 = fuzzylite_engine(t2, resolution);
  std::mt19937_64 gen(11);
  std::vector<rehab::fuzzy::PainInputs> rows(1024);
  for (auto& r : rows) {
    std::uniform_real_distribution<double> f(0, 10), t(0, 65), rom(0, 100);
    r = {f(gen), f(gen), f(gen), f(gen), t(gen), rom(gen)};
  }
  rehab::fuzzy::PainEstimate est;
  const double ours_rate = rate([&](long k) {
    model.estimate(rows[static_cast<std::size_t>(k) & 1023], est);
    g_sink = g_sink + est.pain;
  });
  const double fl_rate = rate([&](long k) {
    const auto& r = rows[static_cast<std::size_t>(k) & 1023];
    const double f[4] = {r.rms, r.ssi, r.v_order, r.log_detector};
    for (std::size_t i = 0; i < 4; ++i) b1->getInputVariable(i)->setValue(f[i]);
    b1->process();
    b2->getInputVariable(0)->setValue(b1->getOutputVariable(0)->getValue());
    b2->getInputVariable(1)->setValue(r.torque_nm);
    b2->getInputVariable(2)->setValue(r.rom_percent);
    b2->process();
    g_sink = g_sink + b2->getOutputVariable(0)->getValue();
  });
  const std::size_t rules =
      model.block1().system().rules.size() + model.block2().system().rules.size();
  std::printf("%-28s %6d %5zu %14.0f %14.0f %8.1fx\n", "pain model (both blocks)", resolution,
              rules, ours_rate, fl_rate, ours_rate / fl_rate);
}

std::string large_system_text(bool max_aggregation) {
  rehab::fuzzy::RandomFisOptions opt;
  opt.num_inputs = 6;
  opt.min_mfs = 5;
  opt.max_mfs = 7;
  opt.num_rules = 300;
  opt.random_operators = false;
  FisSystem s = rehab::fuzzy::generate_random_fis(opt, 2024);
  s.name = max_aggregation ? "large_max" : "large_sum";
  if (!max_aggregation) s.agg_method = rehab::fuzzy::AggMethod::kSum;
  return rehab::fuzzy::write_fis(s);
}

const char kHelp[] =
    "usage: bench_fuzzy [--min-time SECONDS]\n\n"
    "Evaluations per second of the rehab fuzzy engine and of fuzzylite on the same .fis files\n"
    "and output resolution (tipper, pain-model blocks, chained pain model, a generated system\n"
    "with 6 inputs and 300 rules), and their ratio. Each figure is timed for at least\n"
    "--min-time seconds (default 0.5).\n";

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::fputs(kHelp, stdout);
      return 0;
    }
    if (a == "--min-time" && i + 1 < argc) {
      char* end = nullptr;
      g_min_time_s = std::strtod(argv[++i], &end);
      if (*end != '\0' || !(g_min_time_s > 0.0) || g_min_time_s > 60.0) {
        std::fprintf(stderr, "bench_fuzzy: --min-time must be a number of seconds in (0, 60]\n");
        return 2;
      }
      continue;
    }
    std::fprintf(stderr, "bench_fuzzy: unknown option '%s' (see --help)\n", a.c_str());
    return 2;
  }
  try {
    const std::string tipper = rehab::fuzzy::read_text_file(REHAB_SHARED_DATA "/fis/tipper.fis");
    const std::string block1 =
        rehab::fuzzy::read_text_file(REHAB_DEPLOY_FIS "/pain_block1_contraction.fis");
    const std::string block2 =
        rehab::fuzzy::read_text_file(REHAB_DEPLOY_FIS "/pain_block2_pain.fis");
    std::printf("%-28s %6s %5s %14s %14s %9s\n", "system", "points", "rules", "rehab eval/s",
                "fuzzylite e/s", "ratio");
    for (int resolution : {101, 1001}) {
      compare("tipper", tipper, resolution);
      compare("pain block 1 (contraction)", block1, resolution);
      compare("pain block 2 (pain)", block2, resolution);
      compare_pain_model(resolution);
      compare("generated 6x300, max agg", large_system_text(true), resolution);
      compare("generated 6x300, sum agg", large_system_text(false), resolution);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_fuzzy: %s\n", e.what());
    return 1;
  }
  return 0;
}
