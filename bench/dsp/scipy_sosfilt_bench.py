#!/usr/bin/python3
"""Times scipy.signal.sosfilt on the data bench_dsp generated, for the ratio it prints.

Usage: /usr/bin/python3 scipy_sosfilt_bench.py DATA.f64 SOS.f64 FRAMES CHANNELS REPEATS OUT.f64

DATA is float64 interleaved frames (frames x channels), SOS the sections (rows of 6). Prints
"wall_s <s> cpu_s <s> layout <name>" for the faster (by CPU time) of the two natural calls (frames-major with axis=0,
and a contiguous channels x frames array with axis=-1), best of REPEATS each, and writes the
filtered output (frames x channels) to OUT so the caller can check both computed the same thing.
"""
import sys
import time

import numpy as np
from scipy import signal


def best_time(fn, repeats):
    """Best wall and best CPU time over the repeats (the machine may be shared)."""
    best_wall = best_cpu = float("inf")
    out = None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best_cpu = min(best_cpu, time.process_time() - c0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    return (best_wall, best_cpu), out


def main():
    data, sos_path, frames, channels, repeats, out_path = sys.argv[1:7]
    frames, channels, repeats = int(frames), int(channels), int(repeats)
    x = np.fromfile(data, dtype="<f8").reshape(frames, channels)
    sos = np.fromfile(sos_path, dtype="<f8").reshape(-1, 6)
    xt = np.ascontiguousarray(x.T)
    t_axis0, y = best_time(lambda: signal.sosfilt(sos, x, axis=0), repeats)
    t_last, _ = best_time(lambda: signal.sosfilt(sos, xt, axis=-1), repeats)
    y.astype("<f8").tofile(out_path)
    best = min((t_axis0, "frames_x_channels_axis0"), (t_last, "channels_x_frames_axis_last"),
               key=lambda t: t[0][1])
    print(f"wall_s {best[0][0]:.9f} cpu_s {best[0][1]:.9f} layout {best[1]}")

if __name__ == "__main__":
    main()
