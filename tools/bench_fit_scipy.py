#!/usr/bin/python3
"""scipy side of the issue-2 fit benchmark (run by tools/bench_fit.sh).

    /usr/bin/python3 tools/bench_fit_scipy.py C_RESULTS.txt [REPEATS]

C_RESULTS.txt is the output of build/bench_fit: its "read" lines name the CSV files, its "fit"
lines hold our times and final costs. For every file this fits the uniaxial Yeoh model with
scipy.optimize.least_squares as a user would write it (residual and analytic Jacobian computed in
the callbacks, the same neo-Hookean start as deap_fit: C10 from the one-parameter linear fit,
C20 = C30 = 0, x_scale='jac'), with method 'trf' (the default) and 'lm' (MINPACK), tolerances
tightened to 1e-12 so the final cost matches ours; takes the min and median of REPEATS runs,
and prints both costs and time_scipy / time_ours per backend, against the faster scipy method
and (in brackets) against the default 'trf'.

deap_fit uses the fact that the Yeoh stress is linear in C (it folds the rows into a 3 x 3 QR
factor in one pass and runs LM on that). For a fair picture the script also times what a user who
knows this would write in numpy: build the n x 3 basis and call numpy.linalg.lstsq (LAPACK
gelsd), printed as "numpy lstsq" with its cost.
"""
import sys
import time

import numpy as np
from scipy.optimize import least_squares


def parse(path):
    reads, fits, lsq = {}, {}, {}
    for line in open(path):
        words = line.split()
        if not words or words[0] not in ("read", "fit", "lsq"):
            continue
        kv = dict(w.split("=", 1) for w in words[1:])
        n = int(kv["n"])
        if words[0] == "read":
            reads[n] = kv
        elif words[0] == "fit":
            fits[(kv["backend"], n)] = kv
        else:
            lsq[(kv["backend"], n)] = kv
    return reads, fits, lsq


def yeoh_problem(stretch, stress):
    # Uniaxial Yeoh: P = 2 (l - l^-2) (C10 + 2 C20 q + 3 C30 q^2), q = I1 - 3, I1 = l^2 + 2/l.
    def basis(l):
        g = 2.0 * (l - 1.0 / (l * l))
        q = l * l + 2.0 / l - 3.0
        return g, q

    def fun(C):
        g, q = basis(stretch)
        return g * (C[0] + 2.0 * C[1] * q + 3.0 * C[2] * q * q) - stress

    def jac(C):
        g, q = basis(stretch)
        return np.column_stack((g, 2.0 * g * q, 3.0 * g * q * q))

    g, _ = basis(stretch)
    x0 = np.array([np.dot(g, stress) / np.dot(g, g), 0.0, 0.0])
    return fun, jac, x0


def time_fit(fun, jac, x0, method, reps):
    times, res = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        res = least_squares(fun, x0, jac=jac, method=method, x_scale="jac",
                            ftol=1e-12, xtol=1e-12, gtol=1e-12)
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times)), res


def time_lstsq(stretch, stress, reps):
    times, C = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        g = 2.0 * (stretch - 1.0 / (stretch * stretch))
        q = stretch * stretch + 2.0 / stretch - 3.0
        A = np.column_stack((g, 2.0 * g * q, 3.0 * g * q * q))
        C = np.linalg.lstsq(A, stress, rcond=None)[0]
        times.append(time.perf_counter() - t0)
    g = 2.0 * (stretch - 1.0 / (stretch * stretch))
    q = stretch * stretch + 2.0 / stretch - 3.0
    r = g * (C[0] + 2.0 * C[1] * q + 3.0 * C[2] * q * q) - stress
    return min(times), float(np.median(times)), 0.5 * float(np.dot(r, r))


def blas_info():
    try:
        from threadpoolctl import threadpool_info
        return "; ".join(f"{d.get('internal_api')} {d.get('version')} ({d.get('filepath')})"
                         for d in threadpool_info()) or "threadpoolctl: none loaded"
    except ImportError:
        pass
    try:
        cfg = np.__config__.blas_opt_info  # numpy < 1.26
        return f"numpy blas_opt_info libraries={cfg.get('libraries')} dirs={cfg.get('library_dirs')}"
    except AttributeError:
        return "unknown (see numpy.show_config())"


def main():
    results = sys.argv[1]
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    reads, fits, _ = parse(results)
    print(f"scipy {__import__('scipy').__version__}, numpy {np.__version__}, BLAS: {blas_info()}")
    print(f"times in ms, min (median) of {reps} runs; ratio = min time scipy (faster method) / "
          f"min time ours, in brackets against scipy's default method trf\n")
    header = (f"{'n':>7} {'scipy trf':>17} {'scipy lm':>17} {'scipy cost':>22} "
              f"{'backend':>7} {'ours':>17} {'our cost':>22} {'rel diff':>9} {'ratio':>7} {'(trf)':>7}")
    print(header)
    for n in sorted(reads):
        data = np.loadtxt(reads[n]["file"], delimiter=",", skiprows=1)
        fun, jac, x0 = yeoh_problem(data[:, 0], data[:, 1])
        t_trf, m_trf, r_trf = time_fit(fun, jac, x0, "trf", reps)
        t_lm, m_lm, r_lm = time_fit(fun, jac, x0, "lm", reps)
        best = min(t_trf, t_lm)
        cost_sp = min(r_trf.cost, r_lm.cost)
        for backend in ("lm", "gsl", "ceres"):
            f = fits.get((backend, n))
            if not f:
                continue
            ours, ours_med, cost = float(f["min_ms"]), float(f["median_ms"]), float(f["cost"])
            rel = abs(cost - cost_sp) / cost_sp
            print(f"{n:>7} {1e3 * t_trf:8.3f} ({1e3 * m_trf:6.3f}) {1e3 * t_lm:8.3f} "
                  f"({1e3 * m_lm:6.3f}) {cost_sp:22.15e} {backend:>7} {ours:8.3f} "
                  f"({ours_med:6.3f}) {cost:22.15e} {rel:9.1e} {1e3 * best / ours:7.1f} "
                  f"({1e3 * t_trf / ours:5.1f})")
        print(f"{'':>7} scipy trf: {r_trf.nfev} evaluations, {r_trf.njev} Jacobians, "
              f"status {r_trf.status}; lm: {r_lm.nfev} evaluations, status {r_lm.status}; "
              f"C(trf) = {r_trf.x[0]:.12g} {r_trf.x[1]:.12g} {r_trf.x[2]:.12g}")
        t_ls, m_ls, cost_ls = time_lstsq(data[:, 0], data[:, 1], reps)
        lm = fits.get(("lm", n))
        vs = f", ours (lm) {t_ls * 1e3 / float(lm['min_ms']):.1f}x faster" if lm else ""
        print(f"{'':>7} numpy lstsq (linear structure used): {1e3 * t_ls:.3f} ({1e3 * m_ls:.3f}) ms, "
              f"cost {cost_ls:.15e}{vs}")


if __name__ == "__main__":
    main()
