#!/usr/bin/python3
"""Reference outputs of scipy.signal for the dsp filter tests.

Usage: /usr/bin/python3 scipy_reference.py OUT_DIR

Writes OUT_DIR/manifest.txt (one case per line) and, per case, NAME.in.f64 (input samples),
NAME.out.f64 (scipy.signal.sosfilt output) and NAME.sos.f64 (the sos rows), all raw little-endian
float64, frames interleaved (sample-major). Signals are seeded, so a run is reproducible.

Manifest columns:
  name fs channels frames band order low high mains notch_hz notch_q bs_order bs_low bs_high
band: none|lowpass|highpass|bandpass|bandstop; mains: none|notch|bandstop.
"""
import os
import sys

import numpy as np
from scipy import signal


def cases():
    out = []
    # Band-pass orders 2..8 at both sample rates of SPEC section 2.
    for order in range(2, 9):
        out.append((f"bandpass_n{order}_1k", 1000.0, 1, "bandpass", order, 20.0, 450.0))
        out.append((f"bandpass_n{order}_10k", 10000.0, 1, "bandpass", order, 10.0, 2000.0))
        out.append((f"bandpass_n{order}_10k_narrow", 10000.0, 1, "bandpass", order, 20.0, 450.0))
    out += [
        ("lowpass_n1_1k", 1000.0, 1, "lowpass", 1, 100.0, 0.0),
        ("lowpass_n3_1k", 1000.0, 2, "lowpass", 3, 300.0, 0.0),
        ("lowpass_n6_10k", 10000.0, 1, "lowpass", 6, 500.0, 0.0),
        ("highpass_n4_1k", 1000.0, 1, "highpass", 4, 20.0, 0.0),
        ("highpass_n5_10k", 10000.0, 3, "highpass", 5, 10.0, 0.0),
        ("bandstop_n2_1k", 1000.0, 1, "bandstop", 2, 48.0, 52.0),
        ("bandstop_n3_10k", 10000.0, 1, "bandstop", 3, 45.0, 55.0),
        ("bandpass_n3_1k_8ch", 1000.0, 8, "bandpass", 3, 20.0, 450.0),
    ]
    rows = [c + ("none", 0.0, 0.0, 0, 0.0, 0.0) for c in out]
    rows += [
        ("notch_50_1k", 1000.0, 1, "none", 0, 0.0, 0.0, "notch", 50.0, 30.0, 0, 0.0, 0.0),
        ("notch_60_10k", 10000.0, 2, "none", 0, 0.0, 0.0, "notch", 60.0, 30.0, 0, 0.0, 0.0),
        ("notch_50_q5_1k", 1000.0, 1, "none", 0, 0.0, 0.0, "notch", 50.0, 5.0, 0, 0.0, 0.0),
        ("chain_bp_notch_1k", 1000.0, 2, "bandpass", 4, 20.0, 450.0, "notch", 50.0, 30.0, 0, 0.0,
         0.0),
        ("chain_bp_notch_10k", 10000.0, 2, "bandpass", 4, 10.0, 2000.0, "notch", 50.0, 30.0, 0,
         0.0, 0.0),
        ("chain_bp_bandstop_1k", 1000.0, 1, "bandpass", 4, 20.0, 450.0, "bandstop", 0.0, 0.0, 2,
         48.0, 52.0),
    ]
    return rows


def design(fs, band, order, low, high, mains, notch_hz, notch_q, bs_order, bs_low, bs_high):
    parts = []
    if band != "none":
        wn = [low, high] if band in ("bandpass", "bandstop") else low
        parts.append(signal.butter(order, wn, btype=band, fs=fs, output="sos"))
    if mains == "notch":
        b, a = signal.iirnotch(notch_hz, notch_q, fs=fs)
        parts.append(np.concatenate([b, a])[None, :])
    elif mains == "bandstop":
        parts.append(signal.butter(bs_order, [bs_low, bs_high], btype="bandstop", fs=fs,
                                   output="sos"))
    return np.concatenate(parts, axis=0)


def test_signal(rng, fs, channels, frames):
    t = np.arange(frames) / fs
    x = np.empty((frames, channels))
    for c in range(channels):
        # EMG-like broadband noise, mains hum, a slow drift and a DC offset.
        x[:, c] = (rng.standard_normal(frames) * 50.0
                   + 30.0 * np.sin(2 * np.pi * 50.0 * t + c)
                   + 20.0 * np.sin(2 * np.pi * 0.7 * t)
                   + 100.0 * (c + 1))
    return x


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: scipy_reference.py OUT_DIR")
    out_dir = sys.argv[1]
    os.makedirs(out_dir, exist_ok=True)
    rng = np.random.default_rng(20240503)
    lines = []
    for row in cases():
        name, fs, channels = row[0], row[1], row[2]
        frames = int(2 * fs)  # 2 s
        sos = design(fs, *row[3:])
        x = test_signal(rng, fs, channels, frames)
        y = signal.sosfilt(sos, x, axis=0)
        x.astype("<f8").tofile(os.path.join(out_dir, name + ".in.f64"))
        y.astype("<f8").tofile(os.path.join(out_dir, name + ".out.f64"))
        sos.astype("<f8").tofile(os.path.join(out_dir, name + ".sos.f64"))
        lines.append(" ".join(str(v) for v in (name, fs, channels, frames) + tuple(row[3:])))
    with open(os.path.join(out_dir, "manifest.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
