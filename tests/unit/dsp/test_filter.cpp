// Filters against SciPy (reference generated at test time by scipy_reference.py with Debian's
// /usr/bin/python3), streaming equality, priming, validation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "dsp_test_util.hpp"
#include "rehab/dsp/butterworth.hpp"
#include "rehab/dsp/sos_filter.hpp"

namespace {

using rehab::dsp::BandType;
using rehab::dsp::Biquad;
using rehab::dsp::design_chain;
using rehab::dsp::FilterChain;
using rehab::dsp::FilterChainConfig;
using rehab::dsp::FrameError;
using rehab::dsp::l1_gain;
using rehab::dsp::MainsFilter;
using rehab::dsp::SosFilter;

struct Case {
  std::string name;
  FilterChainConfig config;
  std::size_t frames = 0;
};

BandType band_type(const std::string& s) {
  if (s == "lowpass") return BandType::kLowpass;
  if (s == "highpass") return BandType::kHighpass;
  if (s == "bandpass") return BandType::kBandpass;
  if (s == "bandstop") return BandType::kBandstop;
  throw std::runtime_error("manifest: unknown band " + s);
}

class DspFilterScipy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // Per process: ctest runs the tests of this suite as parallel processes.
    dir_ = dsp_test::work_dir() + "/scipy_ref_" + std::to_string(::getpid());
    const std::string cmd =
        dsp_test::python() + " " + dsp_test::script_dir() + "/scipy_reference.py " + dir_;
    ASSERT_EQ(std::system(cmd.c_str()), 0) << "reference generation failed: " << cmd;
    std::ifstream manifest(dir_ + "/manifest.txt");
    ASSERT_TRUE(manifest) << "no manifest in " << dir_;
    std::string line;
    while (std::getline(manifest, line)) {
      if (line.empty()) continue;
      std::istringstream ss(line);
      Case c;
      std::string band, mains;
      ss >> c.name >> c.config.fs_hz >> c.config.channels >> c.frames >> band >>
          c.config.band_order >> c.config.band_low_hz >> c.config.band_high_hz >> mains >>
          c.config.notch_hz >> c.config.notch_quality >> c.config.bandstop_order >>
          c.config.bandstop_low_hz >> c.config.bandstop_high_hz;
      ASSERT_TRUE(ss) << "bad manifest line: " << line;
      c.config.band_enabled = band != "none";
      if (c.config.band_enabled) c.config.band = band_type(band);
      c.config.mains = mains == "notch"      ? MainsFilter::kNotch
                       : mains == "bandstop" ? MainsFilter::kBandstop
                                             : MainsFilter::kNone;
      cases_.push_back(c);
    }
  }
  static void TearDownTestSuite() {
    std::error_code ignored;
    std::filesystem::remove_all(dir_, ignored);
  }
  static std::string dir_;
  static std::vector<Case> cases_;
};
std::string DspFilterScipy::dir_;
std::vector<Case> DspFilterScipy::cases_;

double rms(const std::vector<double>& x) {
  double s = 0.0;
  for (double v : x) s += v * v;
  return std::sqrt(s / static_cast<double>(x.size()));
}

TEST_F(DspFilterScipy, CoversTheRequiredDesigns) {
  int bandpass_1k = 0, bandpass_10k = 0, low = 0, high = 0, notch = 0, stop = 0;
  for (const Case& c : cases_) {
    if (c.config.band_enabled && c.config.band == BandType::kBandpass && c.config.band_order >= 2 &&
        c.config.band_order <= 8 && c.config.mains == MainsFilter::kNone) {
      (c.config.fs_hz == 1000.0 ? bandpass_1k : bandpass_10k)++;
    }
    if (c.config.band_enabled && c.config.band == BandType::kLowpass) ++low;
    if (c.config.band_enabled && c.config.band == BandType::kHighpass) ++high;
    if (c.config.mains == MainsFilter::kNotch) ++notch;
    if ((c.config.band_enabled && c.config.band == BandType::kBandstop) ||
        c.config.mains == MainsFilter::kBandstop)
      ++stop;
  }
  EXPECT_GE(bandpass_1k, 7);
  EXPECT_GE(bandpass_10k, 14);
  EXPECT_GE(low, 2);
  EXPECT_GE(high, 2);
  EXPECT_GE(notch, 3);
  EXPECT_GE(stop, 2);
}

TEST_F(DspFilterScipy, OutputMatchesSosfiltWithinOneNanoRms) {
  ASSERT_FALSE(cases_.empty());
  double worst_ratio = 0.0;
  std::string worst_case;
  for (const Case& c : cases_) {
    SCOPED_TRACE(c.name);
    const std::vector<double> x = dsp_test::read_f64(dir_ + "/" + c.name + ".in.f64");
    const std::vector<double> ref = dsp_test::read_f64(dir_ + "/" + c.name + ".out.f64");
    ASSERT_EQ(x.size(), c.frames * static_cast<std::size_t>(c.config.channels));
    ASSERT_EQ(ref.size(), x.size());
    FilterChain chain(c.config);
    std::vector<double> y(x.size());
    ASSERT_TRUE(chain.process(x.data(), y.data(), c.frames).ok());
    const double tol = 1e-9 * rms(x);
    double worst = 0.0;
    for (std::size_t i = 0; i < y.size(); ++i) worst = std::max(worst, std::fabs(y[i] - ref[i]));
    EXPECT_LE(worst, tol) << "max |error| " << worst << " vs 1e-9 x RMS(signal) = " << tol;
    if (worst / rms(x) > worst_ratio) {
      worst_ratio = worst / rms(x);
      worst_case = c.name;
    }
  }
  std::printf("[ sosfilt  ] largest max|error|/RMS(signal) over %zu cases: %.3g (%s)\n",
              cases_.size(), worst_ratio, worst_case.c_str());
}

TEST_F(DspFilterScipy, SectionsMatchButterSos) {
  for (const Case& c : cases_) {
    SCOPED_TRACE(c.name);
    const std::vector<double> sos = dsp_test::read_f64(dir_ + "/" + c.name + ".sos.f64");
    const std::vector<Biquad> ours = rehab::dsp::design_chain(c.config);
    ASSERT_EQ(sos.size(), ours.size() * 6) << "section count differs from SciPy";
    for (std::size_t s = 0; s < ours.size(); ++s) {
      SCOPED_TRACE("section " + std::to_string(s));
      const double* r = &sos[s * 6];
      // b carries the overall gain (tiny for narrow bands at 10 kHz): compare relative to it.
      const double b_scale = std::max({std::fabs(r[0]), std::fabs(r[1]), std::fabs(r[2])});
      EXPECT_NEAR(ours[s].b0, r[0], 1e-10 * b_scale);
      EXPECT_NEAR(ours[s].b1, r[1], 1e-10 * b_scale);
      EXPECT_NEAR(ours[s].b2, r[2], 1e-10 * b_scale);
      EXPECT_EQ(r[3], 1.0);
      EXPECT_NEAR(ours[s].a1, r[4], 1e-12);
      EXPECT_NEAR(ours[s].a2, r[5], 1e-12);
    }
  }
}

FilterChainConfig emg_chain(int channels, double fs) {
  FilterChainConfig c;
  c.fs_hz = fs;
  c.channels = channels;
  c.band = BandType::kBandpass;
  c.band_order = 4;
  c.band_low_hz = 20.0;
  c.band_high_hz = 450.0;
  c.mains = MainsFilter::kNotch;
  c.notch_hz = 50.0;
  return c;
}

std::vector<double> noise(std::size_t n, unsigned seed) {
  std::vector<double> x(n);
  unsigned state = seed;
  for (double& v : x) {
    state = state * 1664525u + 1013904223u;
    v = static_cast<double>(state >> 8) / 16777216.0 - 0.5 + 0.3;  // offset on purpose
  }
  return x;
}

TEST(DspFilterStreaming, FrameSizesGiveIdenticalOutput) {
  const int channels = 3;
  const std::size_t frames = 5000;
  const std::vector<double> x = noise(frames * channels, 7);
  FilterChain whole(emg_chain(channels, 1000.0));
  std::vector<double> ref(x.size());
  ASSERT_TRUE(whole.process(x.data(), ref.data(), frames).ok());
  for (std::size_t frame_size : {std::size_t{1}, std::size_t{7}, std::size_t{64}, frames}) {
    SCOPED_TRACE("frame size " + std::to_string(frame_size));
    FilterChain chain(emg_chain(channels, 1000.0));
    std::vector<double> y(x.size());
    for (std::size_t i = 0; i < frames; i += frame_size) {
      const std::size_t n = std::min(frame_size, frames - i);
      ASSERT_TRUE(chain.process(&x[i * channels], &y[i * channels], n).ok());
    }
    for (std::size_t i = 0; i < y.size(); ++i) ASSERT_EQ(y[i], ref[i]) << "sample " << i;
  }
}

TEST(DspFilterStreaming, InPlaceEqualsOutOfPlaceAndResetRestarts) {
  const std::vector<double> x = noise(2000 * 2, 3);
  FilterChain a(emg_chain(2, 1000.0));
  std::vector<double> y(x.size());
  a.process(x.data(), y.data(), 2000);
  std::vector<double> z = x;
  a.reset();
  a.process(z.data(), z.data(), 2000);
  EXPECT_EQ(y, z);
}

TEST(DspFilterStreaming, ChannelsAreIndependent) {
  // Channel 1 carries a signal, channel 0 zeros: channel 0's output must stay exactly zero.
  std::vector<double> x = noise(1000 * 2, 5);
  for (std::size_t i = 0; i < 1000; ++i) x[i * 2] = 0.0;
  FilterChain chain(emg_chain(2, 1000.0));
  chain.process(x.data(), x.data(), 1000);
  for (std::size_t i = 0; i < 1000; ++i) ASSERT_EQ(x[i * 2], 0.0);
}

// Amplitude of the settled response to a unit sine, from the RMS over the last 2 s (a whole number
// of periods for the frequencies used), so sampling phase does not matter.
double settled_gain(const std::vector<Biquad>& sos, double f, double fs) {
  SosFilter filter(sos, 1);
  const std::size_t n = static_cast<std::size_t>(fs * 4);
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    double v = std::sin(2.0 * M_PI * f * static_cast<double>(i) / fs);
    filter.process(&v, &v, 1);
    if (i >= n / 2) sum_sq += v * v;
  }
  return std::sqrt(2.0 * sum_sq / static_cast<double>(n / 2));
}

TEST(DspFilterResponse, NotchAndBandsHaveTheirGains) {
  const double fs = 1000.0;
  const std::vector<Biquad> notch{rehab::dsp::design_notch(50.0, 30.0, fs)};
  EXPECT_LT(settled_gain(notch, 50.0, fs), 1e-3);
  EXPECT_NEAR(settled_gain(notch, 150.0, fs), 1.0, 1e-2);
  const auto bp = rehab::dsp::design_butterworth(4, BandType::kBandpass, 20.0, 450.0, fs);
  EXPECT_NEAR(settled_gain(bp, 100.0, fs), 1.0, 1e-2);
  EXPECT_LT(settled_gain(bp, 2.0, fs), 1e-4);
  // At the edges a Butterworth band-pass is 3 dB down.
  EXPECT_NEAR(settled_gain(bp, 20.0, fs), 1.0 / std::sqrt(2.0), 1e-2);
  const auto bs = rehab::dsp::design_butterworth(2, BandType::kBandstop, 48.0, 52.0, fs);
  EXPECT_LT(settled_gain(bs, 50.0, fs), 1e-2);
  EXPECT_NEAR(settled_gain(bs, 100.0, fs), 1.0, 1e-2);
  const auto lp = rehab::dsp::design_butterworth(9, BandType::kLowpass, 100.0, 0.0, fs);
  EXPECT_EQ(lp.size(), 5u);  // odd order: four pairs and one real pole
  EXPECT_NEAR(settled_gain(lp, 10.0, fs), 1.0, 1e-2);
  EXPECT_LT(settled_gain(lp, 300.0, fs), 1e-4);
}

TEST(DspFilterPrime, SteadyStateRemovesDcTransient) {
  FilterChain chain(emg_chain(2, 1000.0));
  const double dc[2] = {2040.0, -17.0};
  ASSERT_TRUE(chain.prime(dc).ok());
  double worst = 0.0;
  for (int i = 0; i < 1000; ++i) {
    double frame[2] = {dc[0], dc[1]};
    chain.process(frame, frame, 1);
    worst = std::max({worst, std::fabs(frame[0]), std::fabs(frame[1])});
  }
  EXPECT_LT(worst, 1e-9 * 2040.0);
  // Without priming the same step rings by hundreds of counts.
  FilterChain cold(emg_chain(1, 1000.0));
  double first = dc[0];
  cold.process(&first, &first, 1);
  EXPECT_GT(std::fabs(first), 100.0);
}

TEST(DspFilterValidation, NonFiniteFrameIsRejectedWithoutTouchingState) {
  FilterChain a(emg_chain(2, 1000.0));
  FilterChain b(emg_chain(2, 1000.0));
  std::vector<double> x = noise(200, 11);
  std::vector<double> ya(200), yb(200);
  a.process(x.data(), ya.data(), 50);
  b.process(x.data(), yb.data(), 50);
  std::vector<double> bad(x.begin() + 100, x.begin() + 120);
  bad[7] = std::nan("");
  std::vector<double> out(bad.size(), -1.0);
  const auto status = a.process(bad.data(), out.data(), 10);
  EXPECT_EQ(status.error, FrameError::kNonFinite);
  EXPECT_EQ(status.frame, 3u);
  EXPECT_EQ(status.channel, 1);
  EXPECT_NE(status.message().find("frame 3, channel 2"), std::string::npos) << status.message();
  for (double v : out) EXPECT_EQ(v, -1.0);  // output untouched
  bad[7] = INFINITY;
  EXPECT_EQ(a.process(bad.data(), out.data(), 10).error, FrameError::kNonFinite);
  // The rejected frames left no trace: both filters continue identically.
  a.process(x.data() + 100, ya.data() + 100, 50);
  b.process(x.data() + 100, yb.data() + 100, 50);
  EXPECT_EQ(ya, yb);
}

TEST(DspFilterRange, L1GainIsTheSumOfTheImpulseResponse) {
  // y[n] = x[n] + 0.5 y[n-1]: h[n] = 0.5^n, sum 2; with b1 = -1 the response 1, -0.5, -0.25, …
  // sums to 1 + 1 = 2 as well, and a gain of 3 scales it.
  Biquad pole;
  pole.a1 = -0.5;
  EXPECT_NEAR(l1_gain({pole}), 2.0, 1e-12);
  Biquad zero_pole = pole;
  zero_pole.b1 = -1.0;
  EXPECT_NEAR(l1_gain({zero_pole}), 2.0, 1e-12);
  Biquad gain;
  gain.b0 = 3.0;
  EXPECT_NEAR(l1_gain({pole, gain}), 6.0, 1e-12);
  // A pole on the unit circle never decays: no bound.
  Biquad marginal;
  marginal.a1 = -1.0;
  EXPECT_TRUE(std::isinf(l1_gain({marginal})));
  // The EMG chain rings (notch, band edges) but is bounded: a few times the input at most.
  const double g = l1_gain(design_chain(emg_chain(1, 1000.0)));
  EXPECT_GT(g, 1.0);
  EXPECT_LT(g, 10.0);
}

TEST(DspFilterRange, SamplesBeyondTheRangeAreRefusedBeforeTheState) {
  FilterChainConfig cfg = emg_chain(2, 1000.0);
  cfg.input_range = 5000.0;
  FilterChain a(cfg);
  FilterChain b(cfg);
  std::vector<double> x = noise(200, 5);
  for (double& v : x) v *= 1000.0;  // within ±5000
  std::vector<double> ya(200), yb(200);
  ASSERT_TRUE(a.process(x.data(), ya.data(), 50).ok());
  ASSERT_TRUE(b.process(x.data(), yb.data(), 50).ok());
  // A finite sample of 3e38 (a foreign frame): passes the NaN/Inf check, refused by the range.
  std::vector<double> bad(10, 1.0);
  bad[9] = 3e38;
  const auto status = a.process(bad.data(), bad.data(), 5);
  EXPECT_EQ(status.error, FrameError::kOutOfRange);
  EXPECT_EQ(status.frame, 4u);
  EXPECT_EQ(status.channel, 1);
  EXPECT_EQ(status.value, 3e38);
  EXPECT_EQ(status.message(),
            "sample beyond the input range: 3e+38 (bound ±5000) at frame 4, channel 2");
  bad[9] = -5000.5;
  EXPECT_EQ(a.process(bad.data(), bad.data(), 5).error, FrameError::kOutOfRange);
  bad[9] = std::nan("");
  EXPECT_EQ(a.process(bad.data(), bad.data(), 5).error, FrameError::kNonFinite);
  // Nothing of it reached the state; ±range itself is accepted.
  a.process(x.data() + 100, ya.data() + 100, 50);
  b.process(x.data() + 100, yb.data() + 100, 50);
  EXPECT_EQ(ya, yb);
  std::vector<double> edge = {5000.0, -5000.0};
  EXPECT_TRUE(a.process(edge.data(), edge.data(), 1).ok());
  EXPECT_EQ(a.resets(), 0u);
}

TEST(DspFilterRange, AStateNoInputInRangeCouldReachIsResetByTheGuard) {
  FilterChainConfig cfg = emg_chain(1, 1000.0);
  cfg.input_range = 100.0;
  FilterChain chain(cfg);
  EXPECT_NEAR(chain.output_limit(), 100.0 * l1_gain(chain.sections()) * 1.01, 1e-9);
  // The worst input within range (the sign of the time-reversed impulse response) comes close to
  // the bound and never trips it.
  {
    FilterChain worst(cfg);
    SosFilter probe(chain.sections(), 1);
    std::vector<double> h(4000), x(4000);
    h[0] = 1.0;
    probe.process(h.data(), h.data(), h.size());
    for (std::size_t i = 0; i < x.size(); ++i) x[i] = h[x.size() - 1 - i] >= 0 ? 100.0 : -100.0;
    std::vector<double> y(x.size());
    ASSERT_TRUE(worst.process(x.data(), y.data(), x.size()).ok());
    EXPECT_GT(std::abs(y.back()), 0.95 * chain.output_limit() / 1.01);
  }
  // A state out of reach of in-range input (here primed with a DC offset of 1e6 — what a sample
  // beyond the range, or a corrupted state, leaves behind): the first output beyond the bound
  // resets the state, and the next frame is filtered as the start of a new stream.
  const double dc = 1e6;
  ASSERT_TRUE(chain.prime(&dc).ok());
  std::vector<double> zeros(20, 0.0), out(20);
  const auto status = chain.process(zeros.data(), out.data(), zeros.size());
  EXPECT_EQ(status.error, FrameError::kFilterDiverged);
  EXPECT_EQ(status.limit, chain.output_limit());
  EXPECT_GT(std::abs(status.value), chain.output_limit());
  EXPECT_NE(status.message().find("filter output beyond what the input range allows"),
            std::string::npos);
  EXPECT_EQ(chain.resets(), 1u);
  ASSERT_TRUE(chain.process(zeros.data(), out.data(), zeros.size()).ok());
  for (double v : out) EXPECT_EQ(v, 0.0);
}

TEST(DspFilterRange, ANegativeOrNonFiniteRangeIsRefused) {
  FilterChainConfig cfg = emg_chain(1, 1000.0);
  cfg.input_range = -1.0;
  EXPECT_THROW(FilterChain{cfg}, std::invalid_argument);
  cfg.input_range = INFINITY;
  EXPECT_THROW(FilterChain{cfg}, std::invalid_argument);
}

template <typename Fn>
std::string error_of(Fn&& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(DspFilterValidation, BadDesignsNameTheProblem) {
  using rehab::dsp::design_butterworth;
  using rehab::dsp::design_notch;
  EXPECT_NE(error_of([] {
              design_butterworth(0, BandType::kLowpass, 10, 0, 1000);
            }).find("order must be 1..64, got 0"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              design_butterworth(4, BandType::kBandpass, 20, 600, 1000);
            }).find("0 < low < high < fs/2 = 500"),
            std::string::npos);
  EXPECT_NE(
      error_of([] { design_butterworth(4, BandType::kBandpass, 300, 200, 1000); }).find("bandpass"),
      std::string::npos);
  EXPECT_NE(
      error_of([] { design_butterworth(4, BandType::kHighpass, 500, 0, 1000); }).find("cut-off"),
      std::string::npos);
  EXPECT_NE(
      error_of([] { design_butterworth(4, BandType::kLowpass, 10, 0, -1); }).find("sample rate"),
      std::string::npos);
  EXPECT_NE(error_of([] { design_notch(50, 0, 1000); }).find("quality factor"), std::string::npos);
  EXPECT_NE(error_of([] { design_notch(600, 30, 1000); }).find("notch frequency"),
            std::string::npos);
  EXPECT_NE(error_of([] { design_notch(std::nan(""), 30, 1000); }).find("finite"),
            std::string::npos);
  FilterChainConfig nine = emg_chain(9, 1000.0);
  EXPECT_NE(error_of([&] { FilterChain c(nine); }).find("channels must be 1..8, got 9"),
            std::string::npos);
  FilterChainConfig none = emg_chain(1, 1000.0);
  none.band_enabled = false;
  none.mains = MainsFilter::kNone;
  EXPECT_NE(error_of([&] { FilterChain c(none); }).find("no filter enabled"), std::string::npos);
}

}  // namespace
