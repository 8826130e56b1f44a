#!/usr/bin/python3
"""Independent oracle for the axisymmetric frame of the paper's experiment (src/annulus.c).

    /usr/bin/python3 tools/annulus_oracle.py PARAMS.json SCENE.json [--cells N] [--steps N]

Written from ../shared/docs/model.md section 3 ("Active area inside a passive frame"), not from
src/annulus.c, with a different method: the strong form d(R s_r)/dR = s_t by finite volumes on a
mesh uniform in R (src/annulus.c: the weak form, linear elements uniform in log R), s_r and its
QLV history at the cell midpoints, s_t and its own history at the nodes, a half cell at the
electrode edge carrying the traction s_r(A) = P_biax(l) - e0 er V^2 l^3 / H0^2, and Newton with
a finite-difference banded Jacobian (scipy.linalg.solve_banded). Mesh: Richardson extrapolation
from N and 2N cells (second order), printed with both raw values.

The cycle is the scene's, as the simulator defines it (docs/simulator.md): film relaxed at lp
(h = 0), outer edge held at lp B; phase 0 the voltage ramps 0 -> actuation voltage by the quintic
smoothstep, phase 1 at the harvesting voltage (Cmax = C at its start, Cmin at its end), phase 2
off; QLV recursion of model.md section 2 at every point; --steps time steps per phase.

Prints JSON: Cmax_F, Cmin_F, energy_converted_J = 1/2 (Cmax - Cmin) V^2 and
energy_paper_convention_J = 1/2 (Cmax - C(lp)) V^2. Needs python3-numpy and python3-scipy
(tools/setup.sh --bench installs them).
"""
import json
import math
import sys

import numpy as np
from scipy.linalg import solve_banded

E0 = 8.8541878128e-12


def read_params(path):
    d = json.load(open(path))
    C = [d["yeoh"][k]["value"] for k in ("C10", "C20", "C30")]
    terms = d.get("prony", {}).get("terms", [])
    g = np.array([t["g"]["value"] for t in terms])
    tau = np.array([t["tau"]["value"] for t in terms])
    return C, g, tau


def membrane_stress(C, lr, lt):
    """Nominal stresses (s_r, s_t) of an incompressible Yeoh membrane, model.md section 3."""
    l3 = 1.0 / (lr * lt)
    I1 = lr ** 2 + lt ** 2 + l3 ** 2
    x = I1 - 3
    wp = C[0] + 2 * C[1] * x + 3 * C[2] * x ** 2
    return 2 * wp * (lr - l3 ** 2 / lr), 2 * wp * (lt - l3 ** 2 / lt)


def smooth(u):
    return u ** 3 * (10 - 15 * u + 6 * u ** 2)


class Frame:
    def __init__(self, C, g, tau, A, B, H0, eps, lp, cells):
        self.C, self.g, self.tau = C, g, tau
        self.ginf = 1 - g.sum()
        self.A, self.B, self.H0, self.eps, self.lp = A, B, H0, eps, lp
        self.N = cells
        self.R = np.linspace(A, B, cells + 1)
        self.h = (B - A) / cells
        self.Rm = 0.5 * (self.R[:-1] + self.R[1:])
        self.r = lp * self.R.copy()
        nk = len(g)
        pe0 = membrane_stress(C, lp, lp)[0]
        # internal variables: s_r at midpoints, s_t at nodes 0..N-1, the electrode
        self.hr = np.zeros((cells, nk))
        self.ht = np.zeros((cells, nk))
        self.he = np.zeros(nk)
        self.per = np.full(cells, pe0)
        self.pet = np.full(cells, pe0)
        self.pee = pe0

    def kinematics(self, r):
        """lr, lt at midpoints; lr, lt at nodes 0..N-1; electrode stretch."""
        h = self.h
        lr_m = np.diff(r) / h
        lt_m = 0.5 * (r[:-1] + r[1:]) / self.Rm
        lr_n = np.empty(self.N)
        lr_n[1:] = (r[2:] - r[:-2]) / (2 * h)
        lr_n[0] = (-3 * r[0] + 4 * r[1] - r[2]) / (2 * h)  # second-order one-sided
        lt_n = r[:-1] / self.R[:-1]
        return lr_m, lt_m, lr_n, lt_n, r[0] / self.A

    def stresses(self, r, a, b):
        lr_m, lt_m, lr_n, lt_n, l = self.kinematics(r)
        per = membrane_stress(self.C, lr_m, lt_m)[0]
        pet = membrane_stress(self.C, lr_n, lt_n)[1]
        pee = membrane_stress(self.C, l, l)[0]
        hr = a * self.hr + b * (per - self.per)[:, None]
        ht = a * self.ht + b * (pet - self.pet)[:, None]
        he = a * self.he + b * (pee - self.pee)
        sr = self.ginf * per + hr.sum(axis=1)
        st = self.ginf * pet + ht.sum(axis=1)
        P = self.ginf * pee + he.sum()
        return sr, st, P, (per, pet, pee, hr, ht, he)

    def residual(self, x, V, a, b):
        r = np.append(x, self.lp * self.B)
        if np.any(np.diff(r) <= 0) or r[0] <= 0:
            return None
        sr, st, P, _ = self.stresses(r, a, b)
        l = r[0] / self.A
        traction = P - self.eps * V ** 2 * l ** 3 / self.H0 ** 2
        F = np.empty(self.N)
        flux = self.Rm * sr
        F[1:] = (flux[1:] - flux[:-1]) / self.h - st[1:]
        F[0] = (flux[0] - self.A * traction) / (0.5 * self.h) - st[0]
        return F

    def step(self, dt, V):
        nk = len(self.g)
        if nk:
            x_ = dt / self.tau
            a = np.exp(-x_)
            b = self.g * (-np.expm1(-x_) / x_ if dt > 0 else np.ones(nk))
        else:
            a = b = np.zeros(0)
        x = self.r[:-1].copy()
        F = self.residual(x, V, a, b)
        scale = abs(self.C[0])
        for it in range(100):
            # banded Jacobian (bandwidth 2) by finite differences, 5 colours
            ab = np.zeros((5, self.N))
            eps_fd = 1e-7 * self.lp * self.A
            for c in range(5):
                xp = x.copy()
                cols = np.arange(c, self.N, 5)
                xp[cols] += eps_fd
                Fp = self.residual(xp, V, a, b)
                dF = (Fp - F) / eps_fd
                for j in cols:
                    for i in range(max(0, j - 2), min(self.N, j + 3)):
                        ab[2 + i - j, j] = dF[i]
            dx = solve_banded((2, 2), ab, -F)
            alpha = 1.0
            while True:
                xn = x + alpha * dx
                Fn = self.residual(xn, V, a, b)
                if Fn is not None and np.max(np.abs(Fn)) < max(np.max(np.abs(F)), 1e-9 * scale):
                    break
                alpha *= 0.5
                if alpha < 1e-8:
                    raise RuntimeError("line search failed")
            x, F = xn, Fn
            if np.max(np.abs(dx)) < 1e-12 * self.lp * self.A:
                break
        else:
            raise RuntimeError("Newton did not converge")
        r = np.append(x, self.lp * self.B)
        _, _, _, (per, pet, pee, hr, ht, he) = self.stresses(r, a, b)
        self.r, self.per, self.pet, self.pee = r, per, pet, pee
        self.hr, self.ht, self.he = hr, ht, he
        return r[0] / self.A


def run(C, g, tau, sc, cells, steps):
    lp = sc["prestretch"]
    L0 = sc["side_m"] if "side_m" in sc else sc["side_at_prestretch_m"] / lp
    H0 = sc["thickness_m"] if "thickness_m" in sc else sc["thickness_at_prestretch_m"] * lp * lp
    er = sc.get("permittivity", 4.7)
    if "window_area_at_prestretch_m2" in sc:
        ratio = (L0 * lp) ** 2 / sc["window_area_at_prestretch_m2"]
    else:
        ratio = sc.get("area_ratio", 0.25)
    A = L0 / math.sqrt(math.pi)  # the electrode disk has the square's area
    B = A / math.sqrt(ratio)
    eps = E0 * er
    T = sc.get("phase_durations_s", [1.0, 1.0, 1.0])
    Vact, Vh = sc["actuation_voltage_V"], sc["voltage_V"]
    f = Frame(C, g, tau, A, B, H0, eps, lp, cells)
    cap = lambda l: eps * math.pi * A * A * l ** 4 / H0
    for i in range(1, steps + 1):
        l = f.step(T[0] / steps, Vact * smooth(i / steps))
    Cmax = cap(l)
    for i in range(1, steps + 1):
        l = f.step(T[1] / steps, Vh)
    Cmin = cap(l)
    return Cmax, Cmin, cap(lp), Vh


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    C, g, tau = read_params(argv[1])
    sc = json.load(open(argv[2]))
    cells, steps = 100, 64
    if "--cells" in argv:
        cells = int(argv[argv.index("--cells") + 1])
    if "--steps" in argv:
        steps = int(argv[argv.index("--steps") + 1])
    c1 = run(C, g, tau, sc, cells, steps)
    c2 = run(C, g, tau, sc, 2 * cells, steps)
    ext = [c2[i] + (c2[i] - c1[i]) / 3 for i in (0, 1)]
    Vh, Clp = c2[3], c2[2]
    out = {
        "method": "finite volumes on the strong form, uniform mesh in R, Richardson from "
                  f"{cells} and {2 * cells} cells, {steps} time steps per phase",
        "Cmax_F": ext[0], "Cmin_F": ext[1],
        "Cmax_F_raw": [c1[0], c2[0]], "Cmin_F_raw": [c1[1], c2[1]],
        "C_lp_F": Clp,
        "energy_converted_J": 0.5 * (ext[0] - ext[1]) * Vh ** 2,
        "energy_paper_convention_J": 0.5 * (ext[0] - Clp) * Vh ** 2,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main(sys.argv)
