#!/usr/bin/python3
"""scipy side of the issue-3 joint-fit benchmark (run by tools/bench_fit.sh).

    /usr/bin/python3 tools/bench_joint_scipy.py BENCH_JOINT_OUTPUT.txt

Reads the "selection_file" lines of build/bench_joint's output (the 8 reduced files it wrote and
their tau windows) and its "selection_fit" line (our time and cost on exactly those rows, 3
Prony terms), and fits the same QLV model with scipy.optimize.least_squares: the recursion of
model.md section 2 in Python (a loop over rows, numpy over the terms), the same parametrisation
as deap_fit (C scaled by its start, g_k = sin^2 stick-breaking, tau_k = exp(ln_lo + (ln_hi -
ln_lo) (1 + sin z_k) / 2) over the union of the files' windows), the same weights (1 / stress
range of each file), Jacobian by scipy's 2-point differences (what a user writes for a
recursion), x_scale='jac', default tolerances. Start: neo-Hookean C10 over all rows, C20 = C30 =
0, tau log-spaced in the window, g_k = 0.2 (deap_fit's own start is a variable-projection solve,
so the starts differ; both costs are printed). Prints time, evaluations, final cost, the ratio.
"""
import sys
import time

import numpy as np
from scipy.optimize import least_squares

K = 3


def parse(path):
    files, ours = [], None
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "selection_file":
            kv = dict(x.split("=", 1) for x in w[2:])
            lo, hi = (float(v) for v in kv["tau_window"].split(","))
            files.append((kv["path"], lo, hi))
        elif w[0] == "selection_fit":
            ours = dict(x.split("=", 1) for x in w[1:])
    return files, ours


def yeoh_basis(l):
    g = 2.0 * (l - 1.0 / (l * l))
    q = l * l + 2.0 / l - 3.0
    return np.column_stack((g, 2.0 * g * q, 3.0 * g * q * q))


def qlv_stress(t, Pe, g, tau):
    """model.md section 2: h_k(n+1) = e^{-dt/tau_k} h_k(n) + g_k tau_k/dt (1 - e^{-dt/tau_k}) dPe."""
    g_inf = 1.0 - g.sum()
    P = np.empty_like(Pe)
    h = g * Pe[0]
    P[0] = Pe[0]
    for i in range(1, len(t)):
        dt = t[i] - t[i - 1]
        a = np.exp(-dt / tau)
        h = a * h - g * (tau / dt) * np.expm1(-dt / tau) * (Pe[i] - Pe[i - 1])
        P[i] = g_inf * Pe[i] + h.sum()
    return P


def main():
    files, ours = parse(sys.argv[1])
    data = []
    for path, _, _ in files:
        d = np.loadtxt(path, delimiter=",", skiprows=1)
        t, l, s = d[:, 0], d[:, 1], d[:, 2]
        data.append((t, yeoh_basis(l), s, 1.0 / (s.max() - s.min())))
    ln_lo = np.log(min(f[1] for f in files))
    ln_hi = np.log(max(f[2] for f in files))
    B_all = np.vstack([d[1] for d in data])
    y_all = np.concatenate([d[2] for d in data])
    w_all = np.concatenate([np.full(len(d[2]), d[3]) for d in data])
    c10 = np.dot(w_all * B_all[:, 0], w_all * y_all) / np.dot(w_all * B_all[:, 0], w_all * B_all[:, 0])
    c_scale = np.array([c10, abs(c10) / 100.0, abs(c10) / 1000.0])

    def unpack(u):
        C = c_scale * u[:3]
        s = np.sin(u[3::2]) ** 2
        rest = np.concatenate(([1.0], np.cumprod(1.0 - s)[:-1]))
        g = rest * s
        tau = np.exp(ln_lo + (ln_hi - ln_lo) * 0.5 * (1.0 + np.sin(u[4::2])))
        return C, g, tau

    def fun(u):
        C, g, tau = unpack(u)
        out = []
        for t, B, s, w in data:
            out.append(w * (qlv_stress(t, B @ C, g, tau) - s))
        return np.concatenate(out)

    u0 = np.zeros(3 + 2 * K)
    u0[0] = 1.0
    rest = 1.0
    for k in range(K):
        sk = 0.2 / rest
        u0[3 + 2 * k] = np.arcsin(np.sqrt(sk))
        rest *= 1.0 - sk
        z = 0.05 + 0.9 * (k + 0.5) / K
        u0[4 + 2 * k] = np.arcsin(2.0 * z - 1.0)
    rows = sum(len(d[2]) for d in data)
    t0 = time.perf_counter()
    res = least_squares(fun, u0, jac="2-point", x_scale="jac")
    elapsed = time.perf_counter() - t0
    C, g, tau = unpack(res.x)
    ours_ms = float(ours["min_ms"])
    print(f"scipy joint QLV fit: {len(data)} files, {rows} rows, 3 terms: {1e3 * elapsed:.0f} ms, "
          f"{res.nfev} evaluations (+ {res.njev} 2-point Jacobians), status {res.status}, "
          f"cost {res.cost:.9g}")
    print(f"  C = {C[0]:.6g} {C[1]:.6g} {C[2]:.6g}, g = {np.array2string(g, precision=4)}, "
          f"tau = {np.array2string(tau, precision=4)} s")
    print(f"ours ({ours['backend']}, same rows): {ours_ms:.1f} ms, cost {float(ours['cost']):.9g}; "
          f"ratio time_scipy / time_ours = {1e3 * elapsed / ours_ms:.0f}")


if __name__ == "__main__":
    main()
