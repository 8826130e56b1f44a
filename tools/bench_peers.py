#!/usr/bin/python3
"""Peers of the speed-against-error benchmark (issue 11), run by tools/bench_all.sh after
build/bench_speed_error on the very files it fitted:

    /usr/bin/python3 tools/bench_peers.py OUT_DIR [REPEATS]

OUT_DIR/runs.txt (written by bench_speed_error) names the synthetic CSV files ("data" lines), the
tau window of each Prony problem ("window" lines) and our runs ("run" lines: time, cost). For
every file set up to 1e5 rows this fits the same model with
  - scipy.optimize.least_squares, method 'lm' (MINPACK) and 'trf' (the default);
  - lmfit.minimize, method 'leastsq' (MINPACK through lmfit's Parameters, its default
    forward-difference Jacobian);
and prints Markdown: each peer's wall time (min / median / max of REPEATS runs, default 3, one
run when a run takes over 2 s), CPU seconds (the least) and final cost, against ours (the default backend with the analytic
Jacobian, and the same backend with forward differences, lmfit's kind), the ratio
time_peer / time_ours and the relative difference of the final costs (equal costs: the same
optimum; the costs are 1/2 sum of squared weighted residuals in the units of deap_fit's cost).

Models: yeoh - the uniaxial Yeoh stress, analytic Jacobian for scipy (what a user who derives it
writes), the neo-Hookean start deap_fit uses (C10 from the one-parameter fit, C20 = C30 = 0),
tolerances 1e-12. prony - the QLV recursion of model.md section 2 on the Yeoh elastic stress,
vectorised with scipy.signal.lfilter over each run of rows with one time step (the synthetic
records have two: ramp and hold), weights 1 / stress range per file, deap_fit's parametrisation
(scaled C, sin^2 stick-breaking g, sin-mapped ln tau over the window bench_speed_error printed),
2-point Jacobians (no analytic Jacobian of a recursion is at hand in Python), tolerances 1e-10,
the start of tools/bench_joint_scipy.py (deap_fit's own start is a variable-projection solve:
the starts differ, the costs show whether both reach the same optimum).
"""
import sys
import time

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

try:
    import lmfit
except ImportError:  # stated in the output
    lmfit = None

K = 3


def parse(path):
    data, windows, runs = {}, {}, []
    for line in open(path):
        w = line.split()
        if not w:
            continue
        kv = dict(x.split("=", 1) for x in w[1:])
        key = (kv.get("problem"), int(kv.get("size", 0)))
        if w[0] == "data":
            data.setdefault(key, []).append(kv["file"])
        elif w[0] == "window":
            windows[key] = (float(kv["lo"]), float(kv["hi"]))
        elif w[0] == "run":
            runs.append(kv)
    return data, windows, runs


def yeoh_basis(l):
    g = 2.0 * (l - 1.0 / (l * l))
    q = l * l + 2.0 / l - 3.0
    return np.column_stack((g, 2.0 * g * q, 3.0 * g * q * q))


def segments(t):
    """Runs of rows with one time step: list of (start, end) over the increments 1..n-1."""
    dt = np.diff(t)
    cut = np.nonzero(np.abs(np.diff(dt)) > 1e-9 * dt[1:])[0] + 1
    edges = np.concatenate(([0], cut, [len(dt)]))
    return [(int(a), int(b), float(dt[a:b].mean())) for a, b in zip(edges[:-1], edges[1:])]


def qlv_stress(t, segs, Pe, g, tau):
    """h_k(n+1) = e^{-dt/tau_k} h_k(n) + g_k tau_k/dt (1 - e^{-dt/tau_k}) dPe, P = g_inf Pe + sum h."""
    dP = np.diff(Pe)
    H = np.empty((len(t), len(g)))
    H[0] = g * Pe[0]
    for a0, b0, dt in segs:
        for k in range(len(g)):
            a = np.exp(-dt / tau[k])
            c = -g[k] * (tau[k] / dt) * np.expm1(-dt / tau[k])
            H[a0 + 1:b0 + 1, k] = lfilter([c], [1.0, -a], dP[a0:b0], zi=[a * H[a0, k]])[0]
    return (1.0 - g.sum()) * Pe + H.sum(axis=1)


def yeoh_problem(files):
    d = np.loadtxt(files[0], delimiter=",", skiprows=1)
    B, y = yeoh_basis(d[:, 1]), d[:, 2]
    x0 = np.array([B[:, 0] @ y / (B[:, 0] @ B[:, 0]), 0.0, 0.0])
    return (lambda C: B @ C - y), (lambda C: B), x0, 1e-12, len(y)


def prony_problem(files, window):
    data = []
    for path in files:
        d = np.loadtxt(path, delimiter=",", skiprows=1)
        t, s = d[:, 0], d[:, 2]
        data.append((t, segments(t), yeoh_basis(d[:, 1]), s, 1.0 / (s.max() - s.min())))
    ln_lo, ln_hi = np.log(window[0]), np.log(window[1])
    B_all = np.vstack([x[2] for x in data])
    y_all = np.concatenate([x[3] for x in data])
    w_all = np.concatenate([np.full(len(x[3]), x[4]) for x in data])
    c10 = np.dot(w_all * B_all[:, 0], w_all * y_all) / np.dot(w_all * B_all[:, 0], w_all * B_all[:, 0])
    c_scale = np.array([c10, abs(c10) / 100.0, abs(c10) / 1000.0])

    def unpack(u):
        s = np.sin(u[3::2]) ** 2
        g = np.concatenate(([1.0], np.cumprod(1.0 - s)[:-1])) * s
        tau = np.exp(ln_lo + (ln_hi - ln_lo) * 0.5 * (1.0 + np.sin(u[4::2])))
        return c_scale * u[:3], g, tau

    def fun(u):
        C, g, tau = unpack(u)
        return np.concatenate([w * (qlv_stress(t, sg, B @ C, g, tau) - s) for t, sg, B, s, w in data])

    u0 = np.zeros(3 + 2 * K)
    u0[0], rest = 1.0, 1.0
    for k in range(K):
        sk = 0.2 / rest
        u0[3 + 2 * k] = np.arcsin(np.sqrt(sk))
        rest *= 1.0 - sk
        u0[4 + 2 * k] = np.arcsin(2.0 * (0.05 + 0.9 * (k + 0.5) / K) - 1.0)
    return fun, "2-point", u0, 1e-10, len(y_all)


def timed(fit, reps):
    times, cpus, out = [], [], None
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fit()
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        if times[-1] > 2.0:
            break
    times.sort()
    return times, min(cpus), out


def peers(fun, jac, x0, tol):
    def scipy_fit(method):
        def go():
            r = least_squares(fun, x0, jac=jac, method=method, x_scale="jac", ftol=tol, xtol=tol, gtol=tol)
            return r.cost, r.nfev
        return go

    out = [("scipy lm", scipy_fit("lm")), ("scipy trf", scipy_fit("trf"))]
    if lmfit is not None:
        def lm_go():
            p = lmfit.Parameters()
            for i, v in enumerate(x0):
                p.add(f"u{i}", value=float(v))
            names = list(p.keys())
            r = lmfit.minimize(lambda q: fun(np.array([q[n].value for n in names])), p,
                               method="leastsq", ftol=tol, xtol=tol)
            return 0.5 * float(np.sum(r.residual ** 2)), r.nfev
        out.append((f"lmfit {lmfit.__version__} leastsq", lm_go))
    return out


def ours(runs, problem, size, backend, jac):
    for r in runs:
        if (r["problem"], int(r["size"]), r["backend"], r["jac"]) == (problem, size, backend, jac):
            return r
    return None


def main():
    out_dir = sys.argv[1]
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    data, windows, runs = parse(f"{out_dir}/runs.txt")
    import scipy
    print(f"Peers: /usr/bin/python3, scipy {scipy.__version__}, numpy {np.__version__}, "
          f"lmfit {lmfit.__version__ if lmfit else 'absent'}; wall s min / median / max of up to "
          f"{reps} runs (one when a run takes over 2 s). Ours: bench_speed_error's runs on the same "
          f"files (default backend: lm for yeoh, gsl for prony; analytic Jacobian, and forward "
          f"differences beside lmfit).\n")
    print("| problem | rows | peer | peer wall s | peer CPU s | peer evaluations | peer cost | ours | ours wall s (min) "
          "| ours CPU s | ours cost | cost rel diff | wall peer / ours | CPU peer / ours |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for (problem, size) in sorted(data, key=lambda k: (k[0] != "yeoh", k[1])):
        files = data[(problem, size)]
        if problem == "yeoh":
            fun, jac, x0, tol, rows = yeoh_problem(files)
            backend = "lm"
        else:
            fun, jac, x0, tol, rows = prony_problem(files, windows[(problem, size)])
            backend = "gsl"
        for name, go in peers(fun, jac, x0, tol):
            times, cpu, (cost, nfev) = timed(go, reps)
            kind = "forward" if name.startswith("lmfit") or jac == "2-point" else "analytic"
            for jk in dict.fromkeys(("analytic", kind)):
                o = ours(runs, problem, size, backend, jk)
                if not o:
                    continue
                oc, ot, ocpu = float(o["cost"]), float(o["min_s"]), float(o["cpu_min_s"])
                print(f"| {problem} | {rows} | {name} | {times[0]:.4g} / {times[len(times) // 2]:.4g} / "
                      f"{times[-1]:.4g} ({len(times)}) | {cpu:.4g} | {nfev} | {cost:.12g} | {backend} {jk} | "
                      f"{ot:.4g} | {ocpu:.4g} | {oc:.12g} | {(cost - oc) / oc:.1e} | {times[0] / ot:.1f} | "
                      f"{cpu / ocpu:.1f} |")
        sys.stdout.flush()
    print()


if __name__ == "__main__":
    main()
