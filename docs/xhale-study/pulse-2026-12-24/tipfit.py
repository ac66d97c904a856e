#!/usr/bin/env python3
"""Damping of the first wing mode from the two tips' vertical motion, in sliding windows.

The clamped X-HALE's two wings meet only through the air (and, with the slipstream, through the
propellers' wake), so its first aeroelastic mode comes as a nearly degenerate pair: symmetric
(both tips together) and antisymmetric. The case perturbs the right tip (node 32) only, which
excites both equally; the right tip sees their sum, the left tip (node 64) their difference. This
script separates them, zS = (zR + zL)/2 and zA = (zR - zL)/2, and fits each over sliding windows
with a damped sinusoid on a linear drift, A e^(s t) sin(w t + phi) + c0 + c1 t, by least squares:
f = w/2pi, zeta = -s/sqrt(s^2 + w^2).

    slipstream export RECORDING --topic structure/step/reply --csv steps.csv
    python3 tipfit.py steps.csv [sym|anti|right|left] [first window start, s] [window length, s]

Needs numpy and scipy. Defaults: both components, windows of 1.6 s every 0.4 s from 1.8 s.
"""
import csv
import sys

import numpy as np
from scipy.optimize import curve_fit

RIGHT_TIP_Z = "beam_state.position[98]"  # node 32: 3 * 32 + 2
LEFT_TIP_Z = "beam_state.position[194]"  # node 64: 3 * 64 + 2


def read(path):
    with open(path) as handle:
        rows = csv.reader(handle)
        head = next(rows)
        data = np.array([[float(x) for x in row] for row in rows])
    t = data[:, 0]
    right = data[:, head.index(RIGHT_TIP_Z)]
    left = data[:, head.index(LEFT_TIP_Z)]
    return t, {
        "sym": (right + left) / 2,
        "anti": (right - left) / 2,
        "right": right,
        "left": left,
    }


def damped_sine(t, amp, s, w, phi, c0, c1):
    return amp * np.exp(s * t) * np.sin(w * t + phi) + c0 + c1 * t


def fit(t, y, f_guess=1.2):
    """Best of eight starting phases; returns (f Hz, zeta, first amplitude, rms residual)."""
    best = None
    for phi in np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False):
        guess = [1.4 * np.std(y), 0.0, 2.0 * np.pi * f_guess, phi, y.mean(), 0.0]
        try:
            p, _ = curve_fit(damped_sine, t, y, p0=guess, maxfev=20000)
        except RuntimeError:
            continue
        residual = np.sum((damped_sine(t, *p) - y) ** 2)
        if best is None or residual < best[1]:
            best = (p, residual)
    p, residual = best
    w, s = abs(p[2]), p[1]
    return w / (2.0 * np.pi), -s / np.hypot(s, w), abs(p[0]), np.sqrt(residual / len(t))


def main():
    path = sys.argv[1]
    components = [sys.argv[2]] if len(sys.argv) > 2 else ["sym", "anti"]
    start = float(sys.argv[3]) if len(sys.argv) > 3 else 1.8
    length = float(sys.argv[4]) if len(sys.argv) > 4 else 1.6
    t, series = read(path)
    for name in components:
        print(f"{path}: {name}")
        t0 = start
        while t0 + length <= t[-1] + 1e-9:
            window = (t >= t0) & (t <= t0 + length)
            f, zeta, amp, rms = fit(t[window] - t0, series[name][window])
            print(
                f"  {t0:.1f}-{t0 + length:.1f} s: {f:.4f} Hz  zeta {zeta:+.4f}"
                f"  amplitude {amp * 1e3:7.3f} mm  rms residual {rms * 1e3:.3f} mm"
            )
            t0 += 0.4


if __name__ == "__main__":
    main()
