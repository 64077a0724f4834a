#include "rehab/dsp/butterworth.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace rehab::dsp {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = 3.14159265358979323846;

// A root with the flag SciPy's np.isreal() gives it after _cplxreal (imaginary part exactly zero).
struct Root {
  Complex value;
  bool is_real;
};

struct Zpk {
  std::vector<Complex> zeros;
  std::vector<Complex> poles;
  double gain = 1.0;
};

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

Complex product(const std::vector<Complex>& values, double shift, double sign) {
  // prod(shift + sign * v), in input order as numpy's prod does.
  Complex acc(1.0, 0.0);
  for (const Complex& v : values) acc *= Complex(shift, 0.0) + sign * v;
  return acc;
}

// scipy.signal.buttap: poles on the unit circle in the left half plane, no zeros, gain 1.
Zpk butter_prototype(int order) {
  Zpk zpk;
  for (int m = -order + 1; m < order; m += 2) {
    const double angle = kPi * m / (2.0 * order);
    zpk.poles.push_back(-std::exp(Complex(0.0, angle)));
  }
  return zpk;
}

void lp2lp(Zpk& zpk, double wo) {
  const int degree = static_cast<int>(zpk.poles.size() - zpk.zeros.size());
  for (Complex& z : zpk.zeros) z *= wo;
  for (Complex& p : zpk.poles) p *= wo;
  zpk.gain *= std::pow(wo, degree);
}

void lp2hp(Zpk& zpk, double wo) {
  const std::size_t degree = zpk.poles.size() - zpk.zeros.size();
  const Complex ratio = product(zpk.zeros, 0.0, -1.0) / product(zpk.poles, 0.0, -1.0);
  for (Complex& z : zpk.zeros) z = wo / z;
  for (Complex& p : zpk.poles) p = wo / p;
  zpk.zeros.insert(zpk.zeros.end(), degree, Complex(0.0, 0.0));
  zpk.gain *= ratio.real();
}

// Both roots of s^2 - 2 r s + wo^2 for each scaled root r, all '+' roots first (SciPy's order).
std::vector<Complex> split_roots(const std::vector<Complex>& scaled, double wo) {
  std::vector<Complex> out;
  out.reserve(2 * scaled.size());
  for (const Complex& r : scaled) out.push_back(r + std::sqrt(r * r - wo * wo));
  for (const Complex& r : scaled) out.push_back(r - std::sqrt(r * r - wo * wo));
  return out;
}

void lp2bp(Zpk& zpk, double wo, double bw) {
  const std::size_t degree = zpk.poles.size() - zpk.zeros.size();
  std::vector<Complex> z = zpk.zeros;
  std::vector<Complex> p = zpk.poles;
  for (Complex& v : z) v *= bw / 2.0;
  for (Complex& v : p) v *= bw / 2.0;
  zpk.zeros = split_roots(z, wo);
  zpk.poles = split_roots(p, wo);
  zpk.zeros.insert(zpk.zeros.end(), degree, Complex(0.0, 0.0));
  zpk.gain *= std::pow(bw, static_cast<double>(degree));
}

void lp2bs(Zpk& zpk, double wo, double bw) {
  const std::size_t degree = zpk.poles.size() - zpk.zeros.size();
  const Complex ratio = product(zpk.zeros, 0.0, -1.0) / product(zpk.poles, 0.0, -1.0);
  std::vector<Complex> z = zpk.zeros;
  std::vector<Complex> p = zpk.poles;
  for (Complex& v : z) v = (bw / 2.0) / v;
  for (Complex& v : p) v = (bw / 2.0) / v;
  zpk.zeros = split_roots(z, wo);
  zpk.poles = split_roots(p, wo);
  zpk.zeros.insert(zpk.zeros.end(), degree, Complex(0.0, wo));
  zpk.zeros.insert(zpk.zeros.end(), degree, Complex(0.0, -wo));
  zpk.gain *= ratio.real();
}

void bilinear(Zpk& zpk, double fs) {
  const std::size_t degree = zpk.poles.size() - zpk.zeros.size();
  const double fs2 = 2.0 * fs;
  const Complex ratio = product(zpk.zeros, fs2, -1.0) / product(zpk.poles, fs2, -1.0);
  for (Complex& z : zpk.zeros) z = (fs2 + z) / (fs2 - z);
  for (Complex& p : zpk.poles) p = (fs2 + p) / (fs2 - p);
  zpk.zeros.insert(zpk.zeros.end(), degree, Complex(-1.0, 0.0));
  zpk.gain *= ratio.real();
}

// scipy.signal._filter_design._cplxreal: one representative (positive imaginary part, averaged with
// its conjugate) of each complex pair, followed by the real roots, each group sorted by real part.
std::vector<Root> complex_then_real(const std::vector<Complex>& roots) {
  const double tol = 100.0 * std::numeric_limits<double>::epsilon();
  auto by_real_then_abs_imag = [](const Complex& a, const Complex& b) {
    if (a.real() != b.real()) return a.real() < b.real();
    return std::abs(a.imag()) < std::abs(b.imag());
  };
  std::vector<Complex> sorted = roots;
  std::stable_sort(sorted.begin(), sorted.end(), by_real_then_abs_imag);
  std::vector<Complex> positive;
  std::vector<Complex> negative;
  std::vector<Root> real_roots;
  for (const Complex& r : sorted) {
    if (std::abs(r.imag()) <= tol * std::abs(r)) {
      real_roots.push_back({Complex(r.real(), 0.0), true});
    } else if (r.imag() > 0) {
      positive.push_back(r);
    } else {
      negative.push_back(r);
    }
  }
  if (positive.size() != negative.size()) {
    throw std::logic_error("butterworth design: complex root without conjugate");
  }
  std::vector<Root> out;
  out.reserve(positive.size() + real_roots.size());
  for (std::size_t i = 0; i < positive.size(); ++i) {
    out.push_back({(positive[i] + std::conj(negative[i])) / 2.0, false});
  }
  out.insert(out.end(), real_roots.begin(), real_roots.end());
  return out;
}

std::size_t idx_worst(const std::vector<Root>& roots) {
  // Digital: the pole closest to the unit circle (first one on ties, as np.argmin).
  std::size_t best = 0;
  double best_dist = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < roots.size(); ++i) {
    const double d = std::abs(1.0 - std::abs(roots[i].value));
    if (d < best_dist) {
      best_dist = d;
      best = i;
    }
  }
  return best;
}

enum class Which { kReal, kComplex, kAny };

// scipy's _nearest_real_complex_idx: the nearest root of the requested kind.
std::size_t nearest_idx(const std::vector<Root>& from, const Complex& to, Which which) {
  std::size_t best = from.size();
  double best_dist = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < from.size(); ++i) {
    if (which == Which::kReal && !from[i].is_real) continue;
    if (which == Which::kComplex && from[i].is_real) continue;
    const double d = std::abs(from[i].value - to);
    if (d < best_dist) {
      best_dist = d;
      best = i;
    }
  }
  if (best == from.size()) throw std::logic_error("butterworth design: no root to pair with");
  return best;
}

Root take(std::vector<Root>& roots, std::size_t idx) {
  Root r = roots[idx];
  roots.erase(roots.begin() + static_cast<std::ptrdiff_t>(idx));
  return r;
}

// Monic quadratic (or linear) coefficients [1, c1, c2] from up to two roots, as zpk2tf/poly.
void quadratic(const Root* r1, const Root* r2, bool conjugate_pair, double& c1, double& c2) {
  c1 = 0.0;
  c2 = 0.0;
  if (r1 == nullptr) return;
  if (conjugate_pair) {
    const double re = r1->value.real();
    const double im = r1->value.imag();
    c1 = -2.0 * re;
    c2 = re * re + im * im;
    return;
  }
  const double v1 = r1->value.real();
  const double v2 = r2 != nullptr ? r2->value.real() : 0.0;
  c1 = -(v1 + v2);
  c2 = v1 * v2;
}

Biquad section(const Root* z1, const Root* z2, bool z_conj, const Root* p1, const Root* p2,
               bool p_conj) {
  Biquad s;
  s.b0 = z1 != nullptr ? 1.0 : 0.0;
  double c1 = 0.0;
  double c2 = 0.0;
  if (z1 != nullptr) {
    quadratic(z1, z2, z_conj, c1, c2);
    s.b1 = c1;
    s.b2 = c2;
  }
  // A section with fewer zeros than poles is right-aligned in SciPy ([0, 0, 1] for no zeros).
  if (z1 == nullptr) {
    s.b0 = 0.0;
    s.b1 = 0.0;
    s.b2 = 1.0;
  }
  quadratic(p1, p2, p_conj, c1, c2);
  s.a1 = c1;
  s.a2 = c2;
  return s;
}

// scipy.signal.zpk2sos(z, p, k, pairing='nearest') for a digital filter.
std::vector<Biquad> zpk_to_sos(Zpk zpk) {
  std::vector<Complex>& z_in = zpk.zeros;
  std::vector<Complex>& p_in = zpk.poles;
  if (z_in.size() < p_in.size()) z_in.insert(z_in.end(), p_in.size() - z_in.size(), Complex());
  if (p_in.size() < z_in.size()) p_in.insert(p_in.end(), z_in.size() - p_in.size(), Complex());
  const std::size_t n_sections = (p_in.size() + 1) / 2;
  if (p_in.size() % 2 == 1) {
    p_in.emplace_back(0.0, 0.0);
    z_in.emplace_back(0.0, 0.0);
  }
  std::vector<Root> z = complex_then_real(z_in);
  std::vector<Root> p = complex_then_real(p_in);
  auto count_real = [](const std::vector<Root>& roots) {
    return static_cast<std::size_t>(
        std::count_if(roots.begin(), roots.end(), [](const Root& r) { return r.is_real; }));
  };

  std::vector<Biquad> sos(n_sections);
  for (std::size_t step = 0; step < n_sections; ++step) {
    const std::size_t si = n_sections - 1 - step;  // the worst poles go last
    const Root p1 = take(p, idx_worst(p));
    if (p1.is_real && count_real(p) == 0) {
      // Last remaining real pole: pair with the nearest real zero, as a first-order section.
      const Root z1 = take(z, nearest_idx(z, p1.value, Which::kReal));
      const Root zero{Complex(0.0, 0.0), true};
      sos[si] = section(&z1, &zero, false, &p1, &zero, false);
    } else if (p.size() + 1 == z.size() && !p1.is_real && count_real(p) == 1 &&
               count_real(z) == 1) {
      // One real pole and one real zero left: this complex pole must take a complex zero.
      const Root z1 = take(z, nearest_idx(z, p1.value, Which::kComplex));
      sos[si] = section(&z1, nullptr, true, &p1, nullptr, true);
    } else {
      Root p2{};
      bool p_conj = false;
      if (p1.is_real) {
        std::vector<std::size_t> real_idx;
        std::vector<Root> real_p;
        for (std::size_t i = 0; i < p.size(); ++i) {
          if (p[i].is_real) {
            real_idx.push_back(i);
            real_p.push_back(p[i]);
          }
        }
        p2 = take(p, real_idx[idx_worst(real_p)]);
      } else {
        p_conj = true;
      }
      if (!z.empty()) {
        const Root z1 = take(z, nearest_idx(z, p1.value, Which::kAny));
        if (!z1.is_real) {
          sos[si] = section(&z1, nullptr, true, &p1, p_conj ? nullptr : &p2, p_conj);
        } else if (!z.empty()) {
          const Root z2 = take(z, nearest_idx(z, p1.value, Which::kReal));
          sos[si] = section(&z1, &z2, false, &p1, p_conj ? nullptr : &p2, p_conj);
        } else {
          // One zero left: SciPy right-aligns it as [0, 1, -z1].
          sos[si] = section(nullptr, nullptr, false, &p1, p_conj ? nullptr : &p2, p_conj);
          sos[si].b0 = 0.0;
          sos[si].b1 = 1.0;
          sos[si].b2 = -z1.value.real();
        }
      } else {
        sos[si] = section(nullptr, nullptr, false, &p1, p_conj ? nullptr : &p2, p_conj);
      }
    }
  }
  sos[0].b0 *= zpk.gain;
  sos[0].b1 *= zpk.gain;
  sos[0].b2 *= zpk.gain;
  return sos;
}

void require_finite(double v, const char* name) {
  if (!std::isfinite(v)) {
    throw std::invalid_argument(std::string(name) + " must be a finite number, got " + fmt(v));
  }
}

}  // namespace

const char* to_string(BandType type) {
  switch (type) {
    case BandType::kLowpass:
      return "lowpass";
    case BandType::kHighpass:
      return "highpass";
    case BandType::kBandpass:
      return "bandpass";
    case BandType::kBandstop:
      return "bandstop";
  }
  return "unknown";
}

std::vector<Biquad> design_butterworth(int order, BandType type, double low_hz, double high_hz,
                                       double fs_hz) {
  const std::string what = std::string("butterworth ") + to_string(type);
  if (order < 1 || order > kMaxButterworthOrder) {
    throw std::invalid_argument(what + ": order must be 1.." +
                                std::to_string(kMaxButterworthOrder) + ", got " +
                                std::to_string(order));
  }
  require_finite(fs_hz, "sample rate");
  if (fs_hz <= 0.0) throw std::invalid_argument("sample rate must be > 0 Hz, got " + fmt(fs_hz));
  require_finite(low_hz, "filter edge");
  const double nyquist = fs_hz / 2.0;
  const bool two_edges = type == BandType::kBandpass || type == BandType::kBandstop;
  if (two_edges) {
    require_finite(high_hz, "filter edge");
    if (!(low_hz > 0.0 && low_hz < high_hz && high_hz < nyquist)) {
      throw std::invalid_argument(what +
                                  ": edges must satisfy 0 < low < high < fs/2 = " + fmt(nyquist) +
                                  " Hz, got " + fmt(low_hz) + " and " + fmt(high_hz) + " Hz");
    }
  } else if (!(low_hz > 0.0 && low_hz < nyquist)) {
    throw std::invalid_argument(what + ": cut-off must satisfy 0 < f < fs/2 = " + fmt(nyquist) +
                                " Hz, got " + fmt(low_hz) + " Hz");
  }

  // Pre-warp on SciPy's normalised scale (fs = 2) so every intermediate value matches it.
  constexpr double kNormFs = 2.0;
  auto warp = [&](double f_hz) {
    const double wn = 2.0 * f_hz / fs_hz;
    return 2.0 * kNormFs * std::tan(kPi * wn / kNormFs);
  };
  Zpk zpk = butter_prototype(order);
  switch (type) {
    case BandType::kLowpass:
      lp2lp(zpk, warp(low_hz));
      break;
    case BandType::kHighpass:
      lp2hp(zpk, warp(low_hz));
      break;
    case BandType::kBandpass:
    case BandType::kBandstop: {
      const double w_low = warp(low_hz);
      const double w_high = warp(high_hz);
      const double bw = w_high - w_low;
      const double wo = std::sqrt(w_low * w_high);
      if (type == BandType::kBandpass) {
        lp2bp(zpk, wo, bw);
      } else {
        lp2bs(zpk, wo, bw);
      }
      break;
    }
  }
  bilinear(zpk, kNormFs);
  return zpk_to_sos(std::move(zpk));
}

Biquad design_notch(double f0_hz, double quality, double fs_hz) {
  require_finite(fs_hz, "sample rate");
  require_finite(f0_hz, "notch frequency");
  require_finite(quality, "notch quality factor");
  if (fs_hz <= 0.0) throw std::invalid_argument("sample rate must be > 0 Hz, got " + fmt(fs_hz));
  if (!(f0_hz > 0.0 && f0_hz < fs_hz / 2.0)) {
    throw std::invalid_argument("notch frequency must satisfy 0 < f0 < fs/2 = " + fmt(fs_hz / 2) +
                                " Hz, got " + fmt(f0_hz) + " Hz");
  }
  if (!(quality > 0.0)) {
    throw std::invalid_argument("notch quality factor must be > 0, got " + fmt(quality));
  }
  // scipy.signal.iirnotch: -3 dB bandwidth w0/Q, gain chosen for unity gain away from f0.
  const double w0 = 2.0 * f0_hz / fs_hz;
  const double bw = w0 / quality * kPi;
  const double w0_rad = w0 * kPi;
  const double gb = 1.0 / std::sqrt(2.0);
  const double beta = (std::sqrt(1.0 - gb * gb) / gb) * std::tan(bw / 2.0);
  const double gain = 1.0 / (1.0 + beta);
  Biquad s;
  s.b0 = gain;
  s.b1 = gain * (-2.0 * std::cos(w0_rad));
  s.b2 = gain;
  s.a1 = -2.0 * gain * std::cos(w0_rad);
  s.a2 = 2.0 * gain - 1.0;
  return s;
}

}  // namespace rehab::dsp
