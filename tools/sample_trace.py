#!/usr/bin/env python3
"""Writes datasets/bench-trace/trace.csv, the bundled sample bench trace for `deapfit measure`:
the circuit model of tests/test_measure.c with the paper's capacitances (Jean-Mistral et al.,
section 4.2: Cmax 80.2 pF, Cmin 66.2 pF at 2 kV, 28 uJ by 1/2 (Cmax - Cmin) V^2). The film
charges through a resistor (RC = 0.4 ms), its capacitance falls linearly at constant voltage for
10 ms (I = V dC/dt), it discharges; the current channel carries an offset of 50 nA, a drift of
1 uA/s and seeded white noise of 20 nA. Timing and noise are illustrative, not the paper's.
Usage: python3 tools/sample_trace.py [OUT.csv]"""
import math
import random
import sys

C_MAX, C_MIN, VOLT, TAU = 80.2e-12, 66.2e-12, 2000.0, 0.4e-3
QUIET, ACTIVE, DT = 5e-3, 10e-3, 20e-6
NOISE, OFFSET, DRIFT = 20e-9, 50e-9, 1e-6


def circuit(t):
    tc = QUIET
    ta = tc + 12 * TAU
    td = ta + ACTIVE
    te = td + 12 * TAU
    if tc <= t < ta:
        x = math.exp(-(t - tc) / TAU)
        return VOLT * (1 - x), C_MAX * VOLT / TAU * x
    if ta <= t < td:
        return VOLT, VOLT * (C_MIN - C_MAX) / ACTIVE
    if td <= t < te:
        x = math.exp(-(t - td) / TAU)
        return VOLT * x, -C_MIN * VOLT / TAU * x
    return 0.0, 0.0


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "datasets/bench-trace/trace.csv"
    rng = random.Random(7)
    end = 2 * QUIET + 24 * TAU + ACTIVE + QUIET
    with open(out, "w") as f:
        f.write("time [ms],voltage [kV],current [uA]\n")
        for k in range(int(end / DT)):
            t = (k + 0.5) * DT
            v, i = circuit(t)
            i += OFFSET + DRIFT * t + rng.gauss(0, NOISE)
            f.write("%.6f,%.8f,%.6f\n" % (t * 1e3, v * 1e-3, i * 1e6))


if __name__ == "__main__":
    main()
