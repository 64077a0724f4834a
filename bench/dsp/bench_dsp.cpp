// Throughput of the EMG chain of the feature service: 8 channels at 10 kHz ([O] 2.3.2: band-pass
// 10–2000 Hz, 4th order, 50 Hz notch), then all nine features over 250 ms windows every 50 ms.
// Prints the real-time multiple (signal seconds per processing second, one core) and the ratio to
// scipy.signal.sosfilt timed on the same data in the same run.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "rehab/dsp/features.hpp"
#include "rehab/dsp/sos_filter.hpp"

namespace {

constexpr int kChannels = 8;
constexpr double kFs = 10000.0;
constexpr double kSeconds = 10.0;
constexpr std::size_t kFrames = static_cast<std::size_t>(kFs * kSeconds);
constexpr std::size_t kFrameLen = 100;  // 10 ms frames, as a gateway would publish them

const std::vector<double>& signal_data() {
  static const std::vector<double> data = [] {
    std::vector<double> x(kFrames * kChannels);
    unsigned state = 12345u;
    for (std::size_t i = 0; i < kFrames; ++i) {
      for (int c = 0; c < kChannels; ++c) {
        state = state * 1664525u + 1013904223u;
        const double noise = static_cast<double>(state >> 8) / 16777216.0 - 0.5;
        x[i * kChannels + c] = 200.0 * noise + 30.0 * std::sin(2.0 * M_PI * 50.0 * i / kFs) + 5.0;
      }
    }
    return x;
  }();
  return data;
}

rehab::dsp::FilterChainConfig chain_config() {
  rehab::dsp::FilterChainConfig c;
  c.fs_hz = kFs;
  c.channels = kChannels;
  c.band = rehab::dsp::BandType::kBandpass;
  c.band_order = 4;
  c.band_low_hz = 10.0;
  c.band_high_hz = 2000.0;
  c.mains = rehab::dsp::MainsFilter::kNotch;
  c.notch_hz = 50.0;
  return c;
}

rehab::dsp::FeatureExtractorConfig feature_config() {
  rehab::dsp::FeatureExtractorConfig c;
  c.channels = kChannels;
  c.window = 2500;  // 250 ms
  c.hop = 500;      // 50 ms
  c.features = rehab::dsp::all_features();
  return c;
}

void BM_Filter_8ch_10kHz(benchmark::State& state) {
  const std::vector<double>& x = signal_data();
  std::vector<double> y(x.size());
  rehab::dsp::FilterChain chain(chain_config());
  for (auto _ : state) {
    chain.reset();
    for (std::size_t i = 0; i < kFrames; i += kFrameLen) {
      chain.process(&x[i * kChannels], &y[i * kChannels], kFrameLen);
    }
    benchmark::DoNotOptimize(y.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * x.size()));
}

void BM_Features_8ch_10kHz(benchmark::State& state) {
  const std::vector<double>& x = signal_data();
  rehab::dsp::FeatureExtractor fx(feature_config());
  double sink = 0.0;
  for (auto _ : state) {
    fx.reset();
    for (std::size_t i = 0; i < kFrames; i += kFrameLen) {
      fx.push(&x[i * kChannels], kFrameLen,
              [&](const rehab::dsp::FeatureWindow& w) { sink += w.values[0]; });
    }
    benchmark::DoNotOptimize(sink);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * x.size()));
}

void BM_FilterAndFeatures_8ch_10kHz(benchmark::State& state) {
  const std::vector<double>& x = signal_data();
  rehab::dsp::FilterChain chain(chain_config());
  rehab::dsp::FeatureExtractor fx(feature_config());
  double frame[kFrameLen * kChannels];
  double sink = 0.0;
  for (auto _ : state) {
    chain.reset();
    fx.reset();
    for (std::size_t i = 0; i < kFrames; i += kFrameLen) {
      chain.process(&x[i * kChannels], frame, kFrameLen);
      fx.push(frame, kFrameLen, [&](const rehab::dsp::FeatureWindow& w) { sink += w.values[0]; });
    }
    benchmark::DoNotOptimize(sink);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * x.size()));
}

BENCHMARK(BM_Filter_8ch_10kHz)->Unit(benchmark::kMillisecond)->MinTime(0.5);
BENCHMARK(BM_Features_8ch_10kHz)->Unit(benchmark::kMillisecond)->MinTime(0.5);
BENCHMARK(BM_FilterAndFeatures_8ch_10kHz)->Unit(benchmark::kMillisecond)->MinTime(0.5);

struct Timing {
  double wall_s = NAN;
  double cpu_s = NAN;
};

// Keeps the best (lowest CPU) time per benchmark over repetitions, as the SciPy side does.
class CollectingReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.run_type != Run::RT_Iteration || r.error_occurred) continue;
      const double unit = benchmark::GetTimeUnitMultiplier(r.time_unit);
      const Timing t{r.GetAdjustedRealTime() / unit, r.GetAdjustedCPUTime() / unit};
      Timing& best = best_[r.run_name.function_name];
      if (!(best.cpu_s <= t.cpu_s)) best = t;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  Timing timing(const std::string& name) const {
    const auto it = best_.find(name);
    return it == best_.end() ? Timing{} : it->second;
  }

 private:
  std::map<std::string, Timing> best_;
};

void write_f64(const std::string& path, const std::vector<double>& v) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * 8));
}

std::vector<double> read_f64(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  std::vector<double> v(static_cast<std::size_t>(in.tellg()) / 8);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * 8));
  return v;
}

// Times sosfilt on the same data and sections (best of 5, wall and CPU).
Timing time_scipy(double& max_abs_diff) {
  const std::string base = "/tmp/bench_dsp_" + std::to_string(::getpid());
  write_f64(base + ".in.f64", signal_data());
  std::vector<double> sos;
  for (const rehab::dsp::Biquad& q : rehab::dsp::design_chain(chain_config())) {
    sos.insert(sos.end(), {q.b0, q.b1, q.b2, 1.0, q.a1, q.a2});
  }
  write_f64(base + ".sos.f64", sos);
  const std::string cmd = std::string(DSP_BENCH_PYTHON) + " " + DSP_BENCH_SCRIPT + " " + base +
                          ".in.f64 " + base + ".sos.f64 " + std::to_string(kFrames) + " " +
                          std::to_string(kChannels) + " 5 " + base + ".out.f64";
  Timing best;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char layout[128] = {0};
    if (std::fscanf(p, "wall_s %lf cpu_s %lf layout %127s", &best.wall_s, &best.cpu_s, layout) ==
        3) {
      std::printf("scipy.signal.sosfilt (%s), best of 5: %.3f ms CPU, %.3f ms wall\n", layout,
                  best.cpu_s * 1e3, best.wall_s * 1e3);
    } else {
      std::printf("scipy.signal.sosfilt could not be timed (%s)\n", cmd.c_str());
    }
    pclose(p);
  }
  // Same computation? Compare with our output on the whole signal.
  std::vector<double> ours = signal_data();
  rehab::dsp::FilterChain chain(chain_config());
  chain.process(ours.data(), ours.data(), kFrames);
  const std::vector<double> theirs = read_f64(base + ".out.f64");
  max_abs_diff = theirs.size() == ours.size() ? 0.0 : INFINITY;
  for (std::size_t i = 0; i < theirs.size() && i < ours.size(); ++i) {
    max_abs_diff = std::max(max_abs_diff, std::fabs(theirs[i] - ours[i]));
  }
  for (const char* ext : {".in.f64", ".sos.f64", ".out.f64"}) std::remove((base + ext).c_str());
  return best;
}

void print_row(const char* what, const Timing& t) {
  std::printf("  %-18s %8.3f ms CPU -> %7.0fx real time   (wall %8.3f ms -> %7.0fx)\n", what,
              t.cpu_s * 1e3, kSeconds / t.cpu_s, t.wall_s * 1e3, kSeconds / t.wall_s);
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 2;
  double diff = NAN;
  const Timing scipy = time_scipy(diff);
  std::printf("max |ours - scipy| on the benchmark signal: %.3g\n\n", diff);
  CollectingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  const Timing filter = reporter.timing("BM_Filter_8ch_10kHz");
  const Timing features = reporter.timing("BM_Features_8ch_10kHz");
  const Timing both = reporter.timing("BM_FilterAndFeatures_8ch_10kHz");
  std::printf(
      "\n%d channels x %.0f Hz, %.0f s of signal, 10 ms frames; band-pass 10-2000 Hz N=4 + "
      "50 Hz notch (5 sections); 9 features, window 250 ms, hop 50 ms. One thread; CPU "
      "time is the figure that does not depend on other load on the machine.\n",
      kChannels, kFs, kSeconds);
  print_row("filter", filter);
  print_row("features", features);
  print_row("filter + features", both);
  print_row("scipy sosfilt", scipy);
  std::printf(
      "  filter vs scipy sosfilt (same data, same sections): %.2fx by CPU time, %.2fx by "
      "wall time (> 1: ours is faster)\n",
      scipy.cpu_s / filter.cpu_s, scipy.wall_s / filter.wall_s);
  std::printf("  filter + features real-time multiple: %.0fx by CPU time (target >= 500x)\n",
              kSeconds / both.cpu_s);
  return 0;
}
