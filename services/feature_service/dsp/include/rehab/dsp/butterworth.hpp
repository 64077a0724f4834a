// Run-time IIR filter design: Butterworth (any order, four band types) and the mains notch, as
// second-order sections ready for SosFilter.
//
// The design follows scipy.signal step by step (buttap → lp2{lp,hp,bp,bs}_zpk → bilinear_zpk →
// zpk2sos with 'nearest' pairing, gain in the first section), so the sections agree with
// scipy.signal.butter(N, Wn, btype, fs=fs, output='sos') to rounding and the filtered output agrees
// with sosfilt far below 1e-9 × the signal's RMS (tests/unit/dsp checks it against SciPy).
#pragma once

#include <string>
#include <vector>

namespace rehab::dsp {

// One second-order section b0 + b1 z^-1 + b2 z^-2 over 1 + a1 z^-1 + a2 z^-2 (a0 normalised to 1),
// the same as a row [b0 b1 b2 1 a1 a2] of a SciPy sos array.
struct Biquad {
  double b0 = 1.0;
  double b1 = 0.0;
  double b2 = 0.0;
  double a1 = 0.0;
  double a2 = 0.0;
};

enum class BandType { kLowpass, kHighpass, kBandpass, kBandstop };

// "lowpass" | "highpass" | "bandpass" | "bandstop" (SciPy's btype names).
const char* to_string(BandType type);

// Butterworth design from the prototype order, edges in Hz and the sample rate.
// `order` is SciPy's N: low/high-pass filters have N poles, band-pass/band-stop 2N.
// Low/high-pass use `low_hz` as the single edge and ignore `high_hz`.
// Throws std::invalid_argument naming the bad parameter (order outside 1..kMaxButterworthOrder,
// edges not 0 < low < high < fs/2, non-finite values).
std::vector<Biquad> design_butterworth(int order, BandType type, double low_hz, double high_hz,
                                       double fs_hz);

inline constexpr int kMaxButterworthOrder = 64;

// Second-order IIR notch identical to scipy.signal.iirnotch(f0, Q, fs): zeros on the unit circle at
// f0, -3 dB bandwidth f0/Q. Throws std::invalid_argument unless 0 < f0 < fs/2 and Q > 0.
Biquad design_notch(double f0_hz, double quality, double fs_hz);

inline constexpr double kDefaultNotchQuality = 30.0;

}  // namespace rehab::dsp
