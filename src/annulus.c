/* The axisymmetric frame: an equibiaxial electrode disk inside a passive annulus (annulus.h has
 * the model). Virtual work, per 2 pi H0 and with r(R) linear on each element:
 *   f_i = sum_q w_q [R_q s_r(q) N_i'(R_q) + s_t(q) N_i(R_q)] + [i == 0] A (P(l) - e0 er V^2 l^3/H0^2)
 * and f_i = 0 for every free node; f_N is the (nominal, per 2 pi H0) reaction of the frame.
 * Integrating by parts gives back d(R s_r)/dR = s_t and s_r(A) = P - e0 er V^2 l^3/H0^2. The
 * tangent is tridiagonal and symmetric: its material part is d(s_r, s_t)/d(lr, lt) = sb K
 * (K = d2W/dl2, symmetric) for the nominal formulation, and for the Cauchy one (s_i = S_i / l_i,
 * S_i = sb l_i Pe_i + const over a step) sb K + diag((sb Pe_i - s_i) / l_i): the 1/l_i only adds
 * to the diagonal, so the symmetric solve stays exact. A positive-definite tangent (every pivot
 * > 0) is the stability of the equilibrium under voltage control. */
#include "annulus.h"
#include "internal.h"
#include "qlv_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

struct deap__annulus {
  deap__annulus_law law;
  deap__annulus_geom g;
  double Cp[DEAP_YEOH_N], P_off_p; /* the annulus's constants (passive_scale applied) */
  int ne, nq;                      /* elements, quadrature points (2 per element) */
  double *R, *r, *rt, *f;          /* reference, committed, trial radii; residual (ne + 1) */
  double *dg, *of, *piv, *rhs;     /* tridiagonal tangent (diagonal, upper), pivots, rhs */
  double *rw, *wb;                 /* last trial solution (warm start); blend shape of r(A) */
  double *qR, *qw, *qN;            /* per point: R_q, weight, N of its element's first node */
  int *qe;                         /* element of each point */
  double *hr, *ht;                 /* per point and term: radial and hoop internal variables */
  double *per, *pet;               /* per point: drivers D_r, D_t of the committed state */
  double *per_t, *pet_t;           /* per point: drivers of the trial */
  double he[DEAP_MAX_PRONY], pe_e; /* electrode internal variables and driver */
  double V, lo;                    /* committed voltage and outer stretch */
  int charge;                      /* drive of the current solve: 0 voltage, 1 charge */
  double drive;                    /* its value: V (V) or Q (C) */
  double T_ann;                    /* committed pull of the annulus on the electrode, Pa */
  double T_ext;                    /* outward load on the electrode edge (nominal, Pa) */
  double E_pas, W_pas;             /* the annulus's part of E_el and W_branch, J */
  double E_el, W_branch, W_bnd, W_es, fN; /* energies (J), committed reaction (Pa m) */
  double sup_dpe, sup_step;        /* |Pe - Pe(stretch0)| max, |Pe step| max of the last step */
};

/* Coefficients of one step of the QLV recursion. */
typedef struct coef {
  double a[DEAP_MAX_PRONY], b[DEAP_MAX_PRONY];
  double s_el, sb; /* elastic multiplier; multiplier of the tangent (s_el + sum b_k) */
  double sumb;     /* sum b_k: the weight of this step's elastic increment in the branches */
  int hist;        /* 1: the internal variables act; 0: elastic branch only */
} coef;

static void make_coef(const deap__annulus_law *L, double dt, int hist, double k_el, coef *c) {
  c->s_el = L->s_el;
  c->sb = k_el > 0 ? k_el : L->s_el;
  c->hist = hist;
  c->sumb = 0;
  for (int k = 0; k < L->nk; k++) {
    const double x = dt / L->tau[k];
    c->a[k] = exp(-x);
    c->b[k] = x > 0 ? -L->g[k] * expm1(-x) / x : L->g[k];
    if (hist) c->sumb += c->b[k];
    if (hist && !(k_el > 0)) c->sb += c->b[k];
  }
}

/* Yeoh stresses of the membrane at (lr, lt): s = dW/dl (nominal), tangent K = d2W/dl2. */
static void membrane(const double C[DEAP_YEOH_N], double lr, double lt, double s[2], double K[3],
                     double *W) {
  const double q = 1 / (lr * lr * lt * lt);
  const double I1 = lr * lr + lt * lt + q, x = I1 - 3;
  const double wp = C[0] + x * (2 * C[1] + 3 * C[2] * x), wpp = 2 * C[1] + 6 * C[2] * x;
  const double ar = 2 * (lr - q / lr), at = 2 * (lt - q / lt);
  s[0] = wp * ar;
  s[1] = wp * at;
  if (K) {
    K[0] = wpp * ar * ar + wp * (2 + 6 * q / (lr * lr));
    K[1] = wpp * ar * at + wp * 4 * q / (lr * lt);
    K[2] = wpp * at * at + wp * (2 + 6 * q / (lt * lt));
  }
  if (W) *W = x * (C[0] + x * (C[1] + x * C[2]));
}

static double sum_k(const double *h, const double *a, int n) {
  double s = 0;
  for (int k = 0; k < n; k++) s += a ? a[k] * h[k] : h[k];
  return s;
}

/* Radial and hoop stretch of point q for the nodal radii r. */
static void point_stretch(const deap__annulus *a, const double *r, int q, double *lr, double *lt) {
  const int e = a->qe[q];
  const double Ni = a->qN[q];
  *lr = (r[e + 1] - r[e]) / (a->R[e + 1] - a->R[e]);
  *lt = (Ni * r[e] + (1 - Ni) * r[e + 1]) / a->qR[q];
}

/* Energy per reference volume of the constant relaxed stress P_off at stretch l (its nominal
 * stress P_off or P_off / l integrated in l; the rest of the elastic branch is s_el W). */
static double off_energy(deap_formulation form, double P_off, double l) {
  return P_off * (form == DEAP_FORM_QLV_CAUCHY ? log(l) : l);
}

/* Electrode nominal stress P(l) at a trial (QLV on the elastic part), its driver and dP/dl. */
static double electrode_stress(const deap__annulus *a, const coef *c, double l, double *pe,
                               double *dP) {
  double s[2], K[3], dD;
  membrane(a->law.C, l, l, s, K, NULL);
  const double D = deap__qlv_driver(a->law.form, l, s[0], K[0] + K[1], &dD);
  *pe = D;
  double S = c->s_el * D + a->law.P_off;
  if (c->hist)
    for (int k = 0; k < a->law.nk; k++) S += c->a[k] * a->he[k] + c->b[k] * (D - a->pe_e);
  const double P = deap__qlv_nominal(a->law.form, l, S);
  if (dP) *dP = a->law.form == DEAP_FORM_QLV_CAUCHY ? (c->sb * dD - P) / l : c->sb * dD;
  return P;
}

static double capacitance(const deap__annulus *a, double l) {
  return a->g.eps * M_PI * a->g.A * a->g.A * l * l * l * l / a->g.H0;
}

/* Electrode voltage at stretch l under the current drive. */
static double drive_voltage(const deap__annulus *a, double l) {
  return a->charge ? a->drive / capacitance(a, l) : a->drive;
}

/* Maxwell stress term e0 er V^2 l^3 / H0^2 (nominal, Pa) and its derivative in l: ~ l^3 at
 * fixed voltage, ~ l^-5 at fixed charge. */
static double maxwell(const deap__annulus *a, double l, double V, double *dM) {
  const double M = a->g.eps * V * V * l * l * l / (a->g.H0 * a->g.H0);
  if (dM) *dM = (a->charge ? -5.0 : 3.0) * M / l;
  return M;
}

/* Residual f (Pa m) and tangent of the trial radii rt; the electrode's equation when
 * electrode != 0. Stores the trial elastic stresses. Returns -1 outside the domain. */
static int assemble(deap__annulus *a, const coef *c, int electrode, int tangent) {
  const int N = a->ne, nk = a->law.nk;
  const deap_formulation form = a->law.form;
  const double *r = a->rt;
  for (int i = 0; i <= N; i++) a->f[i] = a->dg[i] = a->of[i] = 0;
  for (int q = 0; q < a->nq; q++) {
    const int e = a->qe[q];
    const double dR = a->R[e + 1] - a->R[e], Rq = a->qR[q], Ni = a->qN[q], Nj = 1 - Ni;
    double lr, lt;
    point_stretch(a, r, q, &lr, &lt);
    if (!(lr > 0 && lt > 0)) return -1;
    double pe[2], K[3];
    membrane(a->Cp, lr, lt, pe, K, NULL);
    const double Dr = deap__qlv_driver(form, lr, pe[0], 0, NULL);
    const double Dt = deap__qlv_driver(form, lt, pe[1], 0, NULL);
    a->per_t[q] = Dr;
    a->pet_t[q] = Dt;
    double sr = c->s_el * Dr + a->P_off_p, st = c->s_el * Dt + a->P_off_p;
    if (c->hist) {
      sr += sum_k(a->hr + q * nk, c->a, nk) + c->sumb * (Dr - a->per[q]);
      st += sum_k(a->ht + q * nk, c->a, nk) + c->sumb * (Dt - a->pet[q]);
    }
    sr = deap__qlv_nominal(form, lr, sr);
    st = deap__qlv_nominal(form, lt, st);
    const double w = a->qw[q], dN[2] = {-1 / dR, 1 / dR}, Nn[2] = {Ni, Nj};
    for (int i = 0; i < 2; i++) a->f[e + i] += w * (Rq * sr * dN[i] + st * Nn[i]);
    if (!tangent) continue;
    /* the Cauchy formulation's diagonal terms d(S_i / l_i)/dl_i - sb K_ii (0 for nominal) */
    const int cy = form == DEAP_FORM_QLV_CAUCHY;
    const double xr = cy ? (c->sb * pe[0] - sr) / lr : 0, xt = cy ? (c->sb * pe[1] - st) / lt : 0;
    double Kab[2][2];
    for (int i = 0; i < 2; i++)
      for (int j = 0; j < 2; j++) {
        const double dsr = c->sb * (K[0] * dN[j] + K[1] * Nn[j] / Rq) + xr * dN[j];
        const double dst = c->sb * (K[1] * dN[j] + K[2] * Nn[j] / Rq) + xt * Nn[j] / Rq;
        Kab[i][j] = w * (Rq * dN[i] * dsr + Nn[i] * dst);
      }
    a->dg[e] += Kab[0][0];
    a->dg[e + 1] += Kab[1][1];
    a->of[e] += Kab[0][1];
  }
  if (electrode) {
    const double A = a->g.A, l = r[0] / A;
    if (!(l > 0)) return -1;
    double pe, dP;
    const double P = electrode_stress(a, c, l, &pe, &dP);
    double dM;
    const double M = maxwell(a, l, drive_voltage(a, l), &dM);
    a->T_ann = -a->f[0] / A; /* the annulus alone */
    a->f[0] += A * (P - M - a->T_ext);
    a->dg[0] += dP - dM;
  }
  return 0;
}

/* Solve the tridiagonal system on nodes i0 .. n-1 in place of rhs; pivots kept. Returns the
 * smallest pivot. */
static double tri_solve(deap__annulus *a, int i0, int n) {
  double *d = a->piv, *x = a->rhs, pmin = INFINITY;
  for (int i = i0; i < n; i++) {
    d[i] = a->dg[i];
    if (i > i0) {
      const double m = a->of[i - 1] / d[i - 1];
      d[i] -= m * a->of[i - 1];
      x[i] -= m * x[i - 1];
    }
    pmin = fmin(pmin, d[i]);
  }
  for (int i = n - 1; i >= i0; i--) x[i] = (x[i] - (i + 1 < n ? a->of[i] * x[i + 1] : 0)) / d[i];
  return pmin;
}

static double res_norm(const deap__annulus *a, int i0, int n) {
  double s = 0;
  for (int i = i0; i < n; i++) s = fmax(s, fabs(a->f[i]));
  return s;
}

/* Newton with backtracking on the trial radii (rt holds the guess with its imposed ends). */
static int newton(deap__annulus *a, const coef *c, int electrode, deap_error *err) {
  const int N = a->ne, i0 = electrode ? 0 : 1;
  const double fscale = fabs(a->law.C[0]) * a->g.A * (1 + a->law.s_el) + 1e-300;
  if (assemble(a, c, electrode, 1)) return DEAP_FAIL(err, DEAP_EUNSTABLE, "annulus: start outside the domain");
  double fn = res_norm(a, i0, N);
  for (int it = 0; it < 60; it++) {
    if (N - i0 <= 0) return DEAP_OK;
    for (int i = i0; i < N; i++) a->rhs[i] = -a->f[i];
    const double pmin = tri_solve(a, i0, N);
    double dmax = 0;
    for (int i = i0; i < N; i++) dmax = fmax(dmax, fabs(a->rhs[i]) / a->rt[i]);
    if (!(pmin > 0) && fn < 1e-12 * fscale)
      return DEAP_FAIL(err, DEAP_EUNSTABLE, "annulus: equilibrium lost (tangent not positive)");
    if (dmax < 1e-10) {
      /* quadratic convergence: after this step the error is ~ dmax^2; check the stability */
      for (int i = i0; i < N; i++) a->rt[i] += a->rhs[i];
      if (assemble(a, c, electrode, 1)) return DEAP_FAIL(err, DEAP_ENOCONV, "annulus: left the domain");
      for (int i = i0; i < N; i++) a->rhs[i] = 0;
      if (!(tri_solve(a, i0, N) > 0))
        return DEAP_FAIL(err, DEAP_EUNSTABLE, "annulus: equilibrium not stable (tangent not positive)");
      return DEAP_OK;
    }
    double alpha = 1, fnew = INFINITY;
    for (int ls = 0; ls < 40; ls++) {
      for (int i = i0; i < N; i++) a->rt[i] += alpha * a->rhs[i];
      const int bad = assemble(a, c, electrode, 1);
      fnew = bad ? INFINITY : res_norm(a, i0, N);
      if (fnew < fn || (fnew <= 1e-13 * fscale)) break;
      for (int i = i0; i < N; i++) a->rt[i] -= alpha * a->rhs[i];
      alpha *= 0.5;
    }
    if (!isfinite(fnew)) return DEAP_FAIL(err, DEAP_ENOCONV, "annulus: Newton step left the domain");
    fn = fnew;
  }
  return DEAP_FAIL(err, DEAP_ENOCONV, "annulus: Newton did not converge in 60 iterations");
}

/* Energy of the elastic branch of the trial radii, J (the annulus's part in *passive). */
static double elastic_energy(const deap__annulus *a, const double *r, const coef *c,
                             double *passive) {
  const deap_formulation form = a->law.form;
  double E = 0;
  for (int q = 0; q < a->nq; q++) {
    double lr, lt, s[2], W;
    point_stretch(a, r, q, &lr, &lt);
    membrane(a->Cp, lr, lt, s, NULL, &W);
    /* (nominal: P_off (lr + lt), the sum rounded as before) */
    const double off = form == DEAP_FORM_QLV_CAUCHY ? off_energy(form, a->P_off_p, lr) +
                                                          off_energy(form, a->P_off_p, lt)
                                                    : a->P_off_p * (lr + lt);
    E += a->qw[q] * a->qR[q] * (c->s_el * W + off);
  }
  const double l = r[0] / a->g.A, A2 = a->g.A * a->g.A;
  double s[2], W;
  membrane(a->law.C, l, l, s, NULL, &W);
  *passive = 2 * M_PI * a->g.H0 * E;
  return *passive + M_PI * a->g.H0 * A2 * (c->s_el * W + 2 * off_energy(form, a->law.P_off, l));
}

/* Commit the solved trial: internal variables, energies, statistics. */
static void commit(deap__annulus *a, const coef *c, double lo) {
  const int nk = a->law.nk, N = a->ne;
  const deap_formulation form = a->law.form;
  const double H = 2 * M_PI * a->g.H0, A = a->g.A, l0s = a->g.stretch0;
  double Wb = 0;
  a->sup_step = 0;
  double pe0[2];
  membrane(a->Cp, l0s, l0s, pe0, NULL, NULL);
  pe0[0] = deap__qlv_driver(form, l0s, pe0[0], 0, NULL);
  pe0[1] = deap__qlv_driver(form, l0s, pe0[1], 0, NULL);
  for (int q = 0; q < a->nq; q++) {
    const int e = a->qe[q];
    const double dR = a->R[e + 1] - a->R[e], Ni = a->qN[q], Rq = a->qR[q];
    const double dlr = ((a->rt[e + 1] - a->rt[e]) - (a->r[e + 1] - a->r[e])) / dR;
    const double dlt = (Ni * (a->rt[e] - a->r[e]) + (1 - Ni) * (a->rt[e + 1] - a->r[e + 1])) / Rq;
    double *hr = a->hr + q * nk, *ht = a->ht + q * nk;
    /* the branches' nominal stresses before and after the step (trapezoid rule on their work) */
    double lr0, lt0, lr1, lt1;
    point_stretch(a, a->r, q, &lr0, &lt0);
    point_stretch(a, a->rt, q, &lr1, &lt1);
    const double hr0 = deap__qlv_nominal(form, lr0, sum_k(hr, NULL, nk));
    const double ht0 = deap__qlv_nominal(form, lt0, sum_k(ht, NULL, nk));
    for (int k = 0; k < nk; k++) {
      hr[k] = c->a[k] * hr[k] + c->b[k] * (a->per_t[q] - a->per[q]);
      ht[k] = c->a[k] * ht[k] + c->b[k] * (a->pet_t[q] - a->pet[q]);
    }
    const double hr1 = deap__qlv_nominal(form, lr1, sum_k(hr, NULL, nk));
    const double ht1 = deap__qlv_nominal(form, lt1, sum_k(ht, NULL, nk));
    Wb += a->qw[q] * Rq * 0.5 * ((hr0 + hr1) * dlr + (ht0 + ht1) * dlt);
    a->sup_step = fmax(a->sup_step, fmax(fabs(a->per_t[q] - a->per[q]), fabs(a->pet_t[q] - a->pet[q])));
    a->per[q] = a->per_t[q];
    a->pet[q] = a->pet_t[q];
    a->sup_dpe = fmax(a->sup_dpe, fmax(fabs(a->per[q] - pe0[0]), fabs(a->pet[q] - pe0[1])));
  }
  a->W_pas += H * Wb;
  const double l0 = a->r[0] / A, l1 = a->rt[0] / A;
  double pe1;
  electrode_stress(a, c, l1, &pe1, NULL);
  const double he0 = deap__qlv_nominal(form, l0, sum_k(a->he, NULL, nk));
  for (int k = 0; k < nk; k++) a->he[k] = c->a[k] * a->he[k] + c->b[k] * (pe1 - a->pe_e);
  Wb += 0.5 * A * A * (he0 + deap__qlv_nominal(form, l1, sum_k(a->he, NULL, nk))) * (l1 - l0);
  a->sup_step = fmax(a->sup_step, fabs(pe1 - a->pe_e));
  a->pe_e = pe1;
  membrane(a->law.C, l0s, l0s, pe0, NULL, NULL);
  a->sup_dpe = fmax(a->sup_dpe, fabs(pe1 - deap__qlv_driver(form, l0s, pe0[0], 0, NULL)));
  a->W_branch += H * Wb;
  /* the frame's reaction at the trial, with the new internal variables (the trial's stress) */
  a->W_bnd += H * 0.5 * (a->fN + a->f[N]) * (a->rt[N] - a->r[N]);
  a->fN = a->f[N];
  const double C0 = capacitance(a, l0), C1 = capacitance(a, l1), V = drive_voltage(a, l1);
  /* work of the electrostatic forces: 1/2 V^2 dC at voltage control, -d(Q^2 / 2C) at charge
   * control (trapezoid in V^2, and Q0 Q1 for a charge that leaks over the step) */
  if (a->charge)
    a->W_es += 0.5 * (a->V * C0) * a->drive * (1 / C0 - 1 / C1);
  else
    a->W_es += 0.25 * (a->V * a->V + V * V) * (C1 - C0);
  a->V = V;
  a->lo = lo;
  memcpy(a->r, a->rt, (size_t)(N + 1) * sizeof *a->r);
  memcpy(a->rw, a->rt, (size_t)(N + 1) * sizeof *a->r);
  a->E_el = elastic_energy(a, a->r, c, &a->E_pas);
}

static int advance(deap__annulus *a, double dt, double l_imposed, int charge, double drive,
                   double lo, deap_error *err) {
  if (!(dt >= 0) || !(lo > 0) || !isfinite(drive))
    return DEAP_FAIL(err, DEAP_EINVAL, "annulus: bad step (dt %g s, outer stretch %g, %s %g)", dt,
                     lo, charge ? "charge" : "voltage", drive);
  a->charge = charge;
  a->drive = drive;
  const int N = a->ne, electrode = !(l_imposed > 0);
  coef c;
  make_coef(&a->law, dt, 1, 0, &c);
  for (int i = 0; i <= N; i++) a->rt[i] = a->r[i] * lo / a->lo;
  if (!electrode) {
    const double d0 = a->g.A * l_imposed - a->rt[0];
    for (int i = 0; i < N; i++) a->rt[i] += d0 * a->wb[i];
  }
  int rc = newton(a, &c, electrode, err);
  if (rc) return rc;
  if (electrode && fabs(a->rt[0] - a->r[0] * lo / a->lo) > 0.5 * a->r[0])
    return DEAP_FAIL(err, DEAP_EUNSTABLE, "annulus: the electrode jumped by more than half its radius");
  /* residual with the step's stresses (needed for the reaction f_N) */
  assemble(a, &c, electrode, 0);
  if (!electrode) a->T_ann = -a->f[0] / a->g.A;
  commit(a, &c, lo);
  return DEAP_OK;
}

int deap__annulus_step(deap__annulus *a, double dt, double V, double lo, deap_error *err) {
  return advance(a, dt, 0, 0, V, lo, err);
}

int deap__annulus_step_charge(deap__annulus *a, double dt, double Q, double lo, deap_error *err) {
  return advance(a, dt, 0, 1, Q, lo, err);
}

int deap__annulus_step_interface(deap__annulus *a, double dt, double l, double V, double lo,
                                 deap_error *err) {
  if (!(l > 0)) return DEAP_FAIL(err, DEAP_EINVAL, "annulus: imposed stretch %g must be > 0", l);
  return advance(a, dt, l, 0, V, lo, err);
}

/* Schur complement of the annulus's tangent (assembled) on node 0, per unit of r(A), Pa m / m. */
static double schur0(deap__annulus *a) {
  const int N = a->ne;
  if (N < 1) return 0;
  /* eliminate interior nodes from the outside in: S = d0 - of0^2 / d1' */
  double dp = INFINITY;
  for (int i = N - 1; i >= 1; i--) dp = a->dg[i] - (i + 1 < N ? a->of[i] * a->of[i] / dp : 0);
  return a->dg[0] - (N > 1 ? a->of[0] * a->of[0] / dp : 0);
}

double deap__annulus_interface_stiffness(const deap__annulus *a_in, double k_el) {
  deap__annulus *a = (deap__annulus *)a_in; /* scratch arrays only; the state is not changed */
  coef c;
  make_coef(&a->law, 0, 1, k_el, &c);
  memcpy(a->rt, a->r, (size_t)(a->ne + 1) * sizeof *a->r);
  if (assemble(a, &c, 0, 1)) return NAN;
  return schur0(a);
}

void deap__annulus_set_load(deap__annulus *a, double T_ext) { a->T_ext = T_ext; }

int deap__annulus_residual(const deap__annulus *a_in, double dt, int electrode, const double *r,
                           double *f, double *dg, double *of) {
  deap__annulus *a = (deap__annulus *)a_in; /* scratch arrays only; T_ann restored */
  const size_t n = (size_t)a->ne + 1;
  const double T_ann = a->T_ann;
  coef c;
  make_coef(&a->law, dt, 1, 0, &c);
  memcpy(a->rt, r, n * sizeof *r);
  const int bad = assemble(a, &c, electrode, 1);
  a->T_ann = T_ann;
  if (bad) return DEAP_EINVAL;
  memcpy(f, a->f, n * sizeof *f);
  memcpy(dg, a->dg, n * sizeof *dg);
  if (n > 1) memcpy(of, a->of, (n - 1) * sizeof *of);
  return DEAP_OK;
}

int deap__annulus_pull(const deap__annulus *a_in, double dt, int history, double l, double lo,
                       double *T, double *dT, deap_error *err) {
  deap__annulus *a = (deap__annulus *)a_in; /* scratch arrays only */
  const int N = a->ne;
  coef c;
  make_coef(&a->law, dt, history, 0, &c);
  /* start from the last trial (a lumped-mass integrator calls this at nearby stretches) */
  for (int i = 0; i <= N; i++) a->rt[i] = a->rw[i] * lo / a->lo;
  const double d0 = a->g.A * l - a->rt[0];
  for (int i = 0; i < N; i++) a->rt[i] += d0 * a->wb[i];
  const int rc = newton(a, &c, 0, err);
  if (rc) {
    memcpy(a->rw, a->r, (size_t)(N + 1) * sizeof *a->r);
    return rc;
  }
  memcpy(a->rw, a->rt, (size_t)(N + 1) * sizeof *a->r);
  /* newton's last assembly is at the solution: f and the tangent are current */
  *T = -a->f[0] / a->g.A;
  if (dT) *dT = -schur0(a);
  return DEAP_OK;
}

void deap__annulus_get(const deap__annulus *a_in, deap__annulus_out *o) {
  deap__annulus *a = (deap__annulus *)a_in;
  const double A = a->g.A, l = a->r[0] / A;
  memset(o, 0, sizeof *o);
  o->stretch = l;
  o->capacitance_F = capacitance(a, l);
  o->voltage_V = a->V;
  o->outer_stretch = a->lo;
  o->elastic_J = a->E_el;
  o->branch_work_J = a->W_branch;
  o->passive_elastic_J = a->E_pas;
  o->passive_branch_work_J = a->W_pas;
  o->boundary_work_J = a->W_bnd;
  o->es_work_J = a->W_es;
  coef c;
  make_coef(&a->law, 0, 1, 0, &c);
  for (int k = 0; k < a->law.nk; k++) c.a[k] = 1, c.b[k] = 0;
  c.sb = c.s_el;
  double pe;
  o->electrode_stress_Pa = electrode_stress(a, &c, l, &pe, NULL);
  o->electrode_pe_Pa = pe;
  o->traction_Pa = a->T_ann;
  o->outer_traction_Pa = a->ne > 0 ? a->fN / a->g.B : o->traction_Pa;
  const int nk = a->law.nk;
  double smin = INFINITY;
  o->min_passive_radius_m = a->g.A;
  for (int q = 0; q < a->nq; q++) {
    double lr, lt;
    point_stretch(a, a->r, q, &lr, &lt);
    const double sr = deap__qlv_nominal(a->law.form, lr, c.s_el * a->per[q] + a->P_off_p +
                                                             sum_k(a->hr + q * nk, NULL, nk));
    const double st = deap__qlv_nominal(a->law.form, lt, c.s_el * a->pet[q] + a->P_off_p +
                                                             sum_k(a->ht + q * nk, NULL, nk));
    const double sq = fmin(lr * sr, lt * st);
    if (sq < smin) {
      smin = sq;
      o->min_passive_radius_m = a->qR[q];
      o->min_passive_dir = lt * st < lr * sr;
    }
  }
  o->min_passive_stress_Pa = smin;
  o->sup_pe_change_Pa = a->sup_dpe;
  o->sup_pe_step_Pa = a->sup_step;
}

int deap__annulus_nodes(const deap__annulus *a, const double **R, const double **r) {
  *R = a->R;
  *r = a->r;
  return a->ne + 1;
}

int deap__annulus_clone(const deap__annulus *src, deap__annulus **out, deap_error *err) {
  const int rc = deap__annulus_create(&src->law, &src->g, out, err);
  if (rc == DEAP_OK) deap__annulus_assign(*out, src);
  return rc;
}

void deap__annulus_assign(deap__annulus *dst, const deap__annulus *src) {
  /* same law and mesh (a clone): the scalars, then every array block */
  deap__annulus keep = *dst;
  *dst = *src;
  dst->R = keep.R, dst->r = keep.r, dst->rt = keep.rt, dst->f = keep.f, dst->dg = keep.dg;
  dst->of = keep.of, dst->piv = keep.piv, dst->rhs = keep.rhs, dst->rw = keep.rw, dst->wb = keep.wb;
  dst->qR = keep.qR, dst->qw = keep.qw, dst->qN = keep.qN, dst->qe = keep.qe;
  dst->hr = keep.hr, dst->ht = keep.ht, dst->per = keep.per, dst->pet = keep.pet;
  dst->per_t = keep.per_t, dst->pet_t = keep.pet_t;
  const size_t nn = (size_t)src->ne + 1, nq = (size_t)src->nq + 1;
  const size_t nk = (size_t)(src->law.nk > 0 ? src->law.nk : 1);
  memcpy(dst->R, src->R, 10 * nn * sizeof *dst->R);
  memcpy(dst->qR, src->qR, 7 * nq * sizeof *dst->qR);
  memcpy(dst->qe, src->qe, nq * sizeof *dst->qe);
  memcpy(dst->hr, src->hr, 2 * nq * nk * sizeof *dst->hr);
}

void deap__annulus_combine_terms(deap__annulus *end, const deap__annulus *start,
                                 const double *w_end, const double *w_start) {
  const int nk = end->law.nk;
  for (int k = 0; k < nk; k++) end->he[k] = w_end[k] * end->he[k] + w_start[k] * start->he[k];
  for (size_t i = 0; i < 2 * (size_t)end->nq; i++) {
    /* hr and ht are one block: point-major, term-minor (hr + q nk, ht = hr + nq nk) */
    const size_t q = i < (size_t)end->nq ? i : i - (size_t)end->nq;
    double *he = (i < (size_t)end->nq ? end->hr : end->ht) + q * (size_t)nk;
    const double *hs = (i < (size_t)end->nq ? start->hr : start->ht) + q * (size_t)nk;
    for (int k = 0; k < nk; k++) he[k] = w_end[k] * he[k] + w_start[k] * hs[k];
  }
}

double deap__annulus_term_change(const deap__annulus *a, const deap__annulus *b, int k) {
  const int nk = a->law.nk;
  if (k < 0 || k >= nk) return 0;
  double d = fabs(a->he[k] - b->he[k]);
  for (size_t q = 0; q < (size_t)a->nq; q++) {
    d = fmax(d, fabs(a->hr[q * nk + k] - b->hr[q * nk + k]));
    d = fmax(d, fabs(a->ht[q * nk + k] - b->ht[q * nk + k]));
  }
  return d;
}

double deap__annulus_term_size(const deap__annulus *a, int k) {
  const int nk = a->law.nk;
  if (k < 0 || k >= nk) return 0;
  double d = fabs(a->he[k]);
  for (size_t q = 0; q < (size_t)a->nq; q++)
    d = fmax(d, fmax(fabs(a->hr[q * nk + k]), fabs(a->ht[q * nk + k])));
  return d;
}

void deap__annulus_free(deap__annulus *a) {
  if (!a) return;
  free(a->R);
  free(a->qR);
  free(a->qe);
  free(a->hr);
  free(a);
}

int deap__annulus_create(const deap__annulus_law *law, const deap__annulus_geom *geom,
                         deap__annulus **out, deap_error *err) {
  *out = NULL;
  const deap__annulus_geom *g = geom;
  if (!(g->A > 0 && g->B >= g->A && isfinite(g->B) && g->H0 > 0 && g->eps > 0 && g->stretch0 > 0 &&
        g->passive_scale > 0 && g->n_elements >= 0))
    return DEAP_FAIL(err, DEAP_EINVAL, "annulus: bad geometry (A %g m, B %g m, H0 %g m, stretch %g)",
                     g->A, g->B, g->H0, g->stretch0);
  if (law->form != DEAP_FORM_QLV_NOMINAL && law->form != DEAP_FORM_QLV_CAUCHY)
    return DEAP_FAIL(err, DEAP_EINVAL, "annulus: unknown formulation %d", (int)law->form);
  if (law->nk < 0 || law->nk > DEAP_MAX_PRONY)
    return DEAP_FAIL(err, DEAP_EINVAL, "annulus: %d Prony terms (0..%d)", law->nk, DEAP_MAX_PRONY);
  for (int k = 0; k < law->nk; k++)
    if (!(law->tau[k] > 0)) return DEAP_FAIL(err, DEAP_EINVAL, "annulus: tau_%d must be > 0", k + 1);
  deap__annulus *a = calloc(1, sizeof *a);
  if (!a) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  a->law = *law;
  a->g = *g;
  const int N = g->B > g->A ? (g->n_elements > 0 ? g->n_elements : deap__ANNULUS_ELEMENTS) : 0;
  a->ne = N;
  a->nq = 2 * N;
  const int nk = law->nk > 0 ? law->nk : 1;
  const size_t nn = (size_t)N + 1, nq = (size_t)a->nq + 1;
  a->R = malloc(10 * nn * sizeof *a->R);  /* R r rt f dg of piv rhs rw wb */
  a->qR = malloc(7 * nq * sizeof *a->qR); /* qR qw qN per pet per_t pet_t */
  a->qe = malloc(nq * sizeof *a->qe);
  a->hr = calloc(2 * nq * (size_t)nk, sizeof *a->hr);
  if (!a->R || !a->qR || !a->qe || !a->hr) {
    deap__annulus_free(a);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  a->r = a->R + nn, a->rt = a->r + nn, a->f = a->rt + nn, a->dg = a->f + nn, a->of = a->dg + nn;
  a->piv = a->of + nn, a->rhs = a->piv + nn, a->rw = a->rhs + nn, a->wb = a->rw + nn;
  a->qw = a->qR + nq, a->qN = a->qw + nq, a->per = a->qN + nq, a->pet = a->per + nq;
  a->per_t = a->pet + nq, a->pet_t = a->per_t + nq;
  a->ht = a->hr + nq * (size_t)nk;
  for (int i = 0; i < DEAP_YEOH_N; i++) a->Cp[i] = law->C[i] * g->passive_scale;
  a->P_off_p = law->P_off * g->passive_scale;
  /* mesh uniform in log R: elements shrink towards the electrode, where the gradients are */
  for (int i = 0; i <= N; i++) {
    a->R[i] = N ? g->A * pow(g->B / g->A, (double)i / N) : g->A;
    a->r[i] = g->stretch0 * a->R[i];
  }
  if (N) a->R[N] = g->B, a->r[N] = g->stretch0 * g->B;
  /* a move of r(A) spreads like the incremental solution u = a R + b / R with u(B) = 0 (exact
   * for small moves about an equibiaxial state): the shape of the Newton start */
  for (int i = 0; i <= N; i++)
    a->wb[i] = N ? (g->B * g->B / a->R[i] - a->R[i]) / (g->B * g->B / g->A - g->A) : 1;
  memcpy(a->rw, a->r, nn * sizeof *a->r);
  const double xi = 1 / sqrt(3.0);
  double s[2];
  membrane(a->Cp, g->stretch0, g->stretch0, s, NULL, NULL);
  s[0] = deap__qlv_driver(law->form, g->stretch0, s[0], 0, NULL);
  s[1] = deap__qlv_driver(law->form, g->stretch0, s[1], 0, NULL);
  for (int e = 0; e < N; e++)
    for (int j = 0; j < 2; j++) {
      const int q = 2 * e + j;
      const double dR = a->R[e + 1] - a->R[e];
      const double u = 0.5 * (1 + (j ? xi : -xi)); /* position in the element, 0..1 */
      a->qe[q] = e;
      a->qR[q] = a->R[e] + u * dR;
      a->qN[q] = 1 - u;
      a->qw[q] = 0.5 * dR;
      a->per[q] = s[0];
      a->pet[q] = s[1];
    }
  membrane(law->C, g->stretch0, g->stretch0, s, NULL, NULL);
  a->pe_e = deap__qlv_driver(law->form, g->stretch0, s[0], 0, NULL);
  a->lo = g->stretch0;
  coef c;
  make_coef(law, 0, 1, 0, &c);
  memcpy(a->rt, a->r, nn * sizeof *a->r);
  a->charge = 0;
  a->drive = 0;
  assemble(a, &c, 1, 0);
  a->fN = N ? a->f[N] : a->f[0];
  a->E_el = elastic_energy(a, a->r, &c, &a->E_pas);
  *out = a;
  return DEAP_OK;
}
