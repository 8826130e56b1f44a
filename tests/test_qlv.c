/* QLV model helpers: Jacobians against central differences, the recursion against closed forms
 * of the hereditary integral, second-order convergence, error paths, the step helper. NNLS and
 * the window of relaxation times: tests/test_nnls.c. */
#include "testutil.h"
#include "deapfit/error.h"
#include "deapfit/model.h"
#include "deapfit/record.h"
#include "prony.h"

#include <gsl/gsl_multifit.h>
#include <gsl/gsl_rng.h>
#include <gsl/gsl_randist.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NMAX 4096

/* ---------------------------------------------------------------------------------------------
 * Materials and histories. */

static deap_material material(int K, const double *g, const double *tau) {
  deap_material m = {.C10 = 2.0e4, .C20 = -150.0, .C30 = 8.0, .n_prony = K};
  for (int k = 0; k < K; k++) {
    m.g[k] = g[k];
    m.tau[k] = tau[k];
  }
  return m;
}

/* Prony sets for the Jacobian checks; dt = 0.01 s so tau = 1e-5 s gives dt/tau = 1e3 and
 * tau = 1e4 s gives dt/tau = 1e-6. */
typedef struct prony_set {
  int K;
  double g[DEAP_MAX_PRONY], tau[DEAP_MAX_PRONY];
} prony_set;

static const prony_set prony_sets[] = {
    {1, {0.6}, {0.5}},
    {2, {0.3, 0.4}, {0.05, 2.0}},
    {3, {0.2, 0.3, 0.25}, {0.02, 0.4, 8.0}},
    {4, {0.15, 0.2, 0.25, 0.3}, {1e-5, 0.1, 3.0, 1e4}},
    {1, {0.7}, {1e4}},
    {1, {0.7}, {1e-5}},
    {2, {0.5, 0.5}, {1e-5, 1e4}}, /* g_inf = 0 */
    {5, {0.1, 0.1, 0.2, 0.1, 0.2}, {0.01, 0.07, 0.3, 1.1, 5.0}},
    {6, {0.1, 0.1, 0.1, 0.1, 0.1, 0.1}, {0.01, 0.03, 0.1, 0.3, 1.0, 3.0}},
    {7, {0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1}, {0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 9.0}},
    {8, {0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1}, {1e-5, 0.03, 0.1, 0.3, 1.0, 3.0, 9.0, 1e4}},
};
#define N_PRONY_SETS (sizeof prony_sets / sizeof prony_sets[0])

enum history { H_RAMP, H_RAMP_HOLD, H_CYCLIC, N_HISTORIES };

/* Fill time and stretch; returns n. */
static size_t history(enum history h, double *time, double *stretch) {
  size_t n = 0;
  switch (h) {
  case H_RAMP: /* constant stretch rate 1 1/s from 1 to 2.5, uniform dt = 0.01 s */
    n = 151;
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.01 * (double)i;
      stretch[i] = 1.0 + time[i];
    }
    break;
  case H_RAMP_HOLD: /* ramp to 2.2 over 1 s, hold to 4 s, jittered sampling */
    n = 401;
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.01 * (double)i + 0.003 * sin(1.7 * (double)i);
      const double t = time[i] < 1.0 ? time[i] : 1.0;
      stretch[i] = 1.0 + 1.2 * (t > 0 ? t : 0.0);
    }
    break;
  case H_CYCLIC: /* triangle 1.2 -> 2.4 -> 1.2, period 2 s, twice: starts pre-stretched */
    n = 401;
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.01 * (double)i;
      const double ph = fmod(time[i], 2.0);
      stretch[i] = 1.2 + 1.2 * (ph < 1.0 ? ph : 2.0 - ph);
    }
    break;
  default:
    break;
  }
  return n;
}

static void set_param(deap_material *m, size_t p, double v) {
  if (p == 0) m->C10 = v;
  else if (p == 1) m->C20 = v;
  else if (p == 2) m->C30 = v;
  else if ((p - 3) % 2 == 0) m->g[(p - 3) / 2] = v;
  else m->tau[(p - 3) / 2] = v;
}

static double get_param(const deap_material *m, size_t p) {
  if (p == 0) return m->C10;
  if (p == 1) return m->C20;
  if (p == 2) return m->C30;
  return (p - 3) % 2 == 0 ? m->g[(p - 3) / 2] : m->tau[(p - 3) / 2];
}

/* Central-difference step: P is linear in C and in g (g_inf = 1 - sum g), so those steps may be
 * large (only roundoff matters); tau enters nonlinearly, 1e-4 relative balances truncation
 * (~1e-8) and roundoff (~1e-12 / 1e-4). */
static double fd_step(const deap_material *m, size_t p) {
  if (p < 3) return 1e-2 * (fabs(get_param(m, p)) + 1e-2 * fabs(m->C10));
  if ((p - 3) % 2 == 0) return 1e-3;
  return 1e-4 * get_param(m, p);
}

/* Compare every column of jac (n x np) with central differences of f; column-normalised error. */
typedef int (*model_fn)(const deap_material *m, const void *ctx, double *stress, double *jac);

static void check_jacobian(const deap_material *mat, const void *ctx, model_fn f, size_t n,
                           size_t np, double tol, const char *what) {
  double *jac = malloc(n * np * sizeof *jac);
  double *sp = malloc(n * sizeof *sp), *sm = malloc(n * sizeof *sm), *s0 = malloc(n * sizeof *s0);
  assert_non_null(jac);
  assert_int_equal(f(mat, ctx, s0, jac), 0);
  for (size_t p = 0; p < np; p++) {
    deap_material mp = *mat, mm = *mat;
    const size_t mpar = p;
    const double h = fd_step(mat, mpar), v = get_param(mat, mpar);
    set_param(&mp, mpar, v + h);
    set_param(&mm, mpar, v - h);
    assert_int_equal(f(&mp, ctx, sp, NULL), 0);
    assert_int_equal(f(&mm, ctx, sm, NULL), 0);
    double scale = 0.0, worst = 0.0;
    size_t worst_i = 0;
    for (size_t i = 0; i < n; i++) {
      const double fd = (sp[i] - sm[i]) / (2 * h);
      if (fabs(fd) > scale) scale = fabs(fd);
    }
    for (size_t i = 0; i < n; i++) {
      const double fd = (sp[i] - sm[i]) / (2 * h);
      const double e = fabs(jac[i * np + p] - fd);
      if (e > worst) {
        worst = e;
        worst_i = i;
      }
    }
    if (!(worst <= tol * scale + 1e-300))
      fail_msg("%s: param %zu row %zu: analytic %.12g vs fd %.12g (err %.3g, col scale %.3g)",
               what, p, worst_i, jac[worst_i * np + p], (sp[worst_i] - sm[worst_i]) / (2 * h),
               worst, scale);
    assert_true(scale > 0.0); /* every parameter moves the stress somewhere */
  }
  free(jac);
  free(sp);
  free(sm);
  free(s0);
}

typedef struct qlv_ctx {
  deap_mode mode;
  const double *time, *stretch;
  size_t n;
} qlv_ctx;

static int qlv_fn(const deap_material *m, const void *ctx, double *stress, double *jac) {
  const qlv_ctx *c = ctx;
  return deap_qlv_stress(m, c->mode, c->time, c->stretch, c->n, stress, jac);
}

static void test_jacobian_vs_central_differences(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX];
  for (int h = 0; h < N_HISTORIES; h++) {
    const size_t n = history((enum history)h, time, stretch);
    for (int mode = 0; mode < DEAP_N_MODES; mode++)
      for (size_t s = 0; s < N_PRONY_SETS; s++) {
        const deap_material m = material(prony_sets[s].K, prony_sets[s].g, prony_sets[s].tau);
        const qlv_ctx ctx = {.mode = (deap_mode)mode, .time = time, .stretch = stretch, .n = n};
        char what[96];
        snprintf(what, sizeof what, "history %d mode %d prony set %zu", h, mode, s);
        check_jacobian(&m, &ctx, qlv_fn, n, deap_material_n_params(&m), 1e-6, what);
      }
  }
}

/* The Jacobian is the derivative of the stress the function returns, and that stress does not
 * depend on whether the Jacobian was asked for. */
static void test_stress_same_with_and_without_jacobian(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], s1[NMAX], s2[NMAX], jac[NMAX * 11];
  const size_t n = history(H_CYCLIC, time, stretch);
  const deap_material m = material(prony_sets[3].K, prony_sets[3].g, prony_sets[3].tau);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, n, s1, NULL), 0);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, n, s2, jac), 0);
  for (size_t i = 0; i < n; i++) assert_true(s1[i] == s2[i]);
}

/* ---------------------------------------------------------------------------------------------
 * Independent oracles. */

static double G_closed(const deap_material *m, double t) {
  double G = deap_material_g_inf(m);
  for (int k = 0; k < m->n_prony; k++) G += m->g[k] * exp(-t / m->tau[k]);
  return G;
}

static void test_step_in_stretch(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], stress[NMAX];
  const prony_set *ps = &prony_sets[2];
  const deap_material m = material(ps->K, ps->g, ps->tau);
  const double C[3] = {m.C10, m.C20, m.C30}, L = 2.0;
  for (int mode = 0; mode < DEAP_N_MODES; mode++) {
    const double Pe = deap_yeoh_stress((deap_mode)mode, C, L, NULL, NULL);
    /* jump at time[0] = 0.3 s, then hold: P = Pe G(t - time[0]) exactly */
    const size_t n = 1000;
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.3 + 0.013 * (double)i + 1e-3 * (double)(i % 3); /* non-uniform */
      stretch[i] = L;
    }
    assert_int_equal(deap_qlv_stress(&m, (deap_mode)mode, time, stretch, n, stress, NULL), 0);
    for (size_t i = 0; i < n; i++)
      TU_ASSERT_REL(stress[i], Pe * G_closed(&m, time[i] - time[0]), 1e-12, "jump at time[0]");
    /* one-sample jump from rest: the recursion sees Pe rise linearly over [0, dt]; the exact
     * hereditary integral of that ramp is Pe [g_inf + sum g_k (tau_k/dt)(1 - e^{-dt/tau_k})
     * e^{-(t-dt)/tau_k}], which tends to Pe G(t) as dt -> 0. */
    const double dt = 1e-3;
    time[0] = 0.0;
    stretch[0] = 1.0;
    for (size_t i = 1; i < n; i++) {
      time[i] = dt + 0.01 * (double)(i - 1);
      stretch[i] = L;
    }
    assert_int_equal(deap_qlv_stress(&m, (deap_mode)mode, time, stretch, n, stress, NULL), 0);
    assert_true(fabs(stress[0]) < 1e-9 * Pe);
    for (size_t i = 1; i < n; i++) {
      double P = deap_material_g_inf(&m);
      for (int k = 0; k < m.n_prony; k++)
        P += m.g[k] * (m.tau[k] / dt) * (1 - exp(-dt / m.tau[k])) *
             exp(-(time[i] - dt) / m.tau[k]);
      TU_ASSERT_REL(stress[i], Pe * P, 1e-12, "one-sample jump");
      /* and close to the ideal step, to first order in dt/tau_min */
      assert_true(fabs(stress[i] - Pe * G_closed(&m, time[i])) <= 0.05 * Pe);
    }
  }
}

/* Stretch at which Pe = target: bracketing bisection to a tight interval, then Newton polish on
 * the analytic dPe/dl (Pe is monotone for these constants). */
static double invert_pe(deap_mode mode, const double C[3], double target) {
  double lo = 1.0, hi = 6.0;
  for (int it = 0; it < 60; it++) {
    const double mid = 0.5 * (lo + hi);
    if (deap_yeoh_stress(mode, C, mid, NULL, NULL) < target) lo = mid;
    else hi = mid;
  }
  double l = 0.5 * (lo + hi);
  for (int it = 0; it < 3; it++) {
    double d;
    const double P = deap_yeoh_stress(mode, C, l, NULL, &d);
    l -= (P - target) / d;
  }
  return l;
}

/* F(y) = 1 - e^-y (1 + y) = d/dtau [tau (1 - e^{-t/tau})], y = t/tau; series for small y (the
 * direct form cancels), terms to y^14 so that the truncation is < 1e-17 relative at y = 0.1. */
static double F_closed(double y) {
  if (y >= 0.1) return -expm1(-y) - y * exp(-y);
  double sum = 0, term = 1; /* term = (-y)^n / n! */
  for (int nn = 1; nn <= 16; nn++) {
    term *= -y / nn;
    if (nn >= 2) sum += (double)(nn - 1) * term; /* (-1)^n (n-1) y^n / n! */
  }
  return sum;
}

enum { GRID_JITTER, GRID_REL_1E6, GRID_DECIMAL, N_GRIDS };

/* Pe = rate (t - t0) up to t0 + T, then held: piecewise linear with the kink on a sample, for
 * which the recursion is exact, and so is its Jacobian against the closed-form derivatives
 *   ramp: P = rate [g_inf t + sum g tau (1 - e^{-t/tau})]
 *   hold: P = rate [g_inf T + sum g tau (e^{-(t-T)/tau} - e^{-t/tau})]
 *   dP/dg_k = rate [-t + tau (1 - e^{-t/tau})] resp. rate [-T + tau (e^{-s/tau} - e^{-t/tau})]
 *   dP/dtau_k = rate g_k F(t/tau) resp. rate g_k [F(t/tau) - F(s/tau)], s = t - T.
 * Grids: alternating jitter (coefficients recomputed every step); steps alternating by 1e-6
 * relative (must not be mistaken for a constant step); decimal time stamps at t0 = 1000 s as read
 * from a 4-decimal file (a constant step up to rounding, which the coefficient cache reuses). */
static void test_linear_pe_closed_form(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], stress[NMAX], jac[NMAX * 19];
  const double C[3] = {2.0e4, 150.0, 8.0}; /* monotone Pe(l) in every mode */
  const double rate = 4.0e4;               /* Pa/s */
  const size_t n = 700;
  for (int grid = 0; grid < N_GRIDS; grid++) {
    double t0 = grid == GRID_DECIMAL ? 1000.0 : 0.0;
    for (size_t i = 0; i < n; i++) {
      if (grid == GRID_JITTER) time[i] = 0.004 * (double)i + 0.0013 * (double)(i % 2);
      else if (grid == GRID_REL_1E6) time[i] = i ? time[i - 1] + 0.004 * (1 + 1e-6 * (double)(i % 2)) : 0.0;
      else time[i] = round((t0 + 0.004 * (double)i) * 1e4) / 1e4;
    }
    size_t i_kink = 0;
    while (i_kink + 1 < n && time[i_kink + 1] - t0 <= 1.5) i_kink++;
    const double T = time[i_kink] - t0;
    for (int mode = 0; mode < DEAP_N_MODES; mode++) {
      for (size_t i = 0; i < n; i++) {
        const double target = rate * (i < i_kink ? time[i] - t0 : T);
        stretch[i] = i == 0 ? 1.0 : invert_pe((deap_mode)mode, C, target);
      }
      for (size_t s = 0; s < N_PRONY_SETS; s++) {
        const prony_set *ps = &prony_sets[s];
        deap_material m = material(ps->K, ps->g, ps->tau);
        m.C10 = C[0];
        m.C20 = C[1];
        m.C30 = C[2];
        const size_t np = deap_material_n_params(&m);
        assert_int_equal(deap_qlv_stress(&m, (deap_mode)mode, time, stretch, n, stress, jac), 0);
        const double g_inf = deap_material_g_inf(&m);
        double dg_scale[DEAP_MAX_PRONY] = {0}, dtau_scale[DEAP_MAX_PRONY] = {0};
        double dg_err[DEAP_MAX_PRONY] = {0}, dtau_err[DEAP_MAX_PRONY] = {0};
        for (size_t i = 0; i < n; i++) {
          const double t = time[i] - t0, hold = i > i_kink ? t - T : 0.0;
          double P = g_inf * (i > i_kink ? T : t);
          for (int k = 0; k < m.n_prony; k++) {
            const double tau = m.tau[k];
            double Pk, dtau;
            if (i <= i_kink) {
              Pk = tau * -expm1(-t / tau);
              dtau = F_closed(t / tau);
            } else {
              Pk = tau * (exp(-hold / tau) - exp(-t / tau));
              dtau = F_closed(t / tau) - F_closed(hold / tau);
            }
            P += m.g[k] * Pk;
            const double dg = rate * (Pk - (i > i_kink ? T : t));
            dtau *= rate * m.g[k];
            dg_scale[k] = fmax(dg_scale[k], fabs(dg));
            dtau_scale[k] = fmax(dtau_scale[k], fabs(dtau));
            dg_err[k] = fmax(dg_err[k], fabs(jac[i * np + 3 + 2 * k] - dg));
            dtau_err[k] = fmax(dtau_err[k], fabs(jac[i * np + 4 + 2 * k] - dtau));
          }
          P *= rate;
          if (!(fabs(stress[i] - P) <= 1e-10 * rate * T))
            fail_msg("grid %d set %zu mode %d t=%g: %.17g vs %.17g", grid, s, mode, t, stress[i],
                     P);
        }
        for (int k = 0; k < m.n_prony; k++)
          /* dP/dg_k = u_k - Pe is a difference of two numbers of the size of Pe (nearly equal
           * for a frozen term, tau = 1e4 s): its absolute accuracy is ~ n eps |Pe|. */
          if (!(dg_err[k] <= 1e-10 * dg_scale[k] + 1e-12 * rate * T &&
                dtau_err[k] <= 1e-9 * dtau_scale[k]))
            fail_msg("grid %d set %zu mode %d term %d: dP/dg err %.3g (scale %.3g), dP/dtau err "
                     "%.3g (scale %.3g)", grid, s, mode, k, dg_err[k], dg_scale[k], dtau_err[k],
                     dtau_scale[k]);
      }
    }
  }
}

static void test_limits(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], stress[NMAX], jac[NMAX * 7];
  const size_t n = history(H_CYCLIC, time, stretch);
  /* no Prony term: the Yeoh stress itself, Jacobian = the Yeoh basis */
  deap_material m = material(0, NULL, NULL);
  for (int mode = 0; mode < DEAP_N_MODES; mode++) {
    const double C[3] = {m.C10, m.C20, m.C30};
    assert_int_equal(deap_qlv_stress(&m, (deap_mode)mode, time, stretch, n, stress, jac), 0);
    for (size_t i = 0; i < n; i++) {
      double dC[3];
      assert_true(stress[i] == deap_yeoh_stress((deap_mode)mode, C, stretch[i], dC, NULL));
      for (int j = 0; j < 3; j++) assert_true(jac[i * 3 + j] == dC[j]);
    }
  }
  /* g_inf = 0: a long hold relaxes to zero */
  const double g[2] = {0.4, 0.6}, tau[2] = {0.2, 1.0};
  m = material(2, g, tau);
  const size_t nh = 3000;
  for (size_t i = 0; i < nh; i++) {
    time[i] = 0.02 * (double)i; /* 60 s hold = 60 tau_max */
    stretch[i] = 1.0 + (time[i] < 1.0 ? 1.5 * time[i] : 1.5);
  }
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, nh, stress, NULL), 0);
  double peak = 0;
  for (size_t i = 0; i < nh; i++) peak = fmax(peak, stress[i]);
  assert_true(peak > 1e4);
  assert_true(fabs(stress[nh - 1]) < 1e-15 * peak + 1e-20);
  assert_true(stress[nh - 1] >= 0.0);
  /* extreme relaxation times stay finite: dt/tau overflowing to inf (tau = smallest subnormal)
   * relaxes the term within the step, tau = 1e300 freezes it */
  const double g2[2] = {0.5, 0.3}, tau2[2] = {4.9406564584124654e-324, 1e300};
  m = material(2, g2, tau2);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, nh, stress, jac), 0);
  const double C[3] = {m.C10, m.C20, m.C30};
  for (size_t i = 0; i < nh; i++) {
    for (size_t p = 0; p < 7; p++) assert_true(isfinite(jac[i * 7 + p]));
    /* term 1 relaxed, term 2 frozen: P = (g_inf + g_2) Pe */
    TU_ASSERT_REL(stress[i], 0.5 * deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, stretch[i], NULL, NULL),
                  1e-12, "extreme tau");
  }
}

/* Halving dt on a smooth nonlinear history: the recursion integrates the piecewise-linear
 * interpolant of Pe(t) exactly, so the error is O(dt^2). */
static void qlv_smooth(const deap_material *m, deap_mode mode, size_t N, double *time,
                       double *stretch, double *stress) {
  const double T = 3.0;
  for (size_t i = 0; i <= N; i++) {
    time[i] = T * (double)i / (double)N;
    stretch[i] = 1.0 + 0.9 * sin(3.14159265358979323846 * time[i] / T) + 0.2 * time[i] / T;
  }
  assert_int_equal(deap_qlv_stress(m, mode, time, stretch, N + 1, stress, NULL), 0);
}

static void test_second_order_convergence(void **state) {
  (void)state;
  const size_t N0 = 50, Nref = 50 * 512;
  double *time = malloc((Nref + 1) * sizeof *time), *stretch = malloc((Nref + 1) * sizeof *time);
  double *ref = malloc((Nref + 1) * sizeof *time), *st = malloc((Nref + 1) * sizeof *time);
  const prony_set *ps = &prony_sets[2];
  const deap_material m = material(ps->K, ps->g, ps->tau);
  for (int mode = 0; mode < DEAP_N_MODES; mode++) {
    qlv_smooth(&m, (deap_mode)mode, Nref, time, stretch, ref);
    double err_prev = 0;
    for (size_t N = N0, lvl = 0; N <= 8 * N0; N *= 2, lvl++) {
      qlv_smooth(&m, (deap_mode)mode, N, time, stretch, st);
      double err = 0; /* max over the coarse grid, which is a subset of the reference grid */
      for (size_t i = 0; i <= N; i++) err = fmax(err, fabs(st[i] - ref[i * (Nref / N)]));
      if (lvl > 0) {
        const double ratio = err_prev / err;
        if (!(ratio > 3.6 && ratio < 4.4))
          fail_msg("mode %d N=%zu: error ratio %.3f, expected ~4 (second order)", mode, N, ratio);
      }
      err_prev = err;
    }
  }
  free(time);
  free(stretch);
  free(ref);
  free(st);
}

static void test_error_paths(void **state) {
  (void)state;
  double time[4] = {0, 1, 2, 3}, stretch[4] = {1, 1.1, 1.2, 1.3}, stress[4], jac[4 * 5];
  const double g[1] = {0.5}, tau[1] = {1.0};
  deap_material m = material(1, g, tau);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, 0, stress, jac),
                   DEAP_EINVAL);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, 4, stress, jac), 0);
  double t_eq[4] = {0, 1, 1, 3}, t_dec[4] = {0, 1, 0.5, 3}, t_nan[4] = {0, NAN, 2, 3};
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, t_eq, stretch, 4, stress, jac),
                   DEAP_EINVAL);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, t_dec, stretch, 4, stress, NULL),
                   DEAP_EINVAL);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, t_nan, stretch, 4, stress, NULL),
                   DEAP_EINVAL);
  assert_int_equal(deap_qlv_stress(&m, (deap_mode)7, time, stretch, 4, stress, NULL),
                   DEAP_EINVAL);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, NULL, stretch, 4, stress, NULL),
                   DEAP_EINVAL);
  assert_int_equal(deap_qlv_stress(NULL, DEAP_MODE_UNIAXIAL, time, stretch, 4, stress, NULL),
                   DEAP_EINVAL);
  const double bad_tau[] = {0.0, -1.0, NAN, INFINITY};
  for (size_t i = 0; i < sizeof bad_tau / sizeof bad_tau[0]; i++) {
    m.tau[0] = bad_tau[i];
    assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, 4, stress, jac),
                     DEAP_EINVAL);
    assert_int_equal(deap_qlv_step_stress(&m, 1.0, time, 4, stress, jac), DEAP_EINVAL);
  }
  m.tau[0] = 1.0;
  m.n_prony = DEAP_MAX_PRONY + 1;
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, 4, stress, NULL),
                   DEAP_EINVAL);
  m.n_prony = -1;
  assert_int_equal(deap_qlv_step_stress(&m, 1.0, time, 4, stress, NULL), DEAP_EINVAL);
  m.n_prony = 1;
  /* a single sample is legal: the instantaneous response */
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time + 3, stretch + 3, 1, stress, jac),
                   0);
  const double C[3] = {m.C10, m.C20, m.C30};
  TU_ASSERT_REL(stress[0], deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, 1.3, NULL, NULL), 1e-15,
                "single sample");
  assert_true(jac[3] == 0.0 && jac[4] == 0.0);
  /* step helper */
  assert_int_equal(deap_qlv_step_stress(&m, 1.0, time, 0, stress, jac), DEAP_EINVAL);
  assert_int_equal(deap_qlv_step_stress(&m, 1.0, t_eq, 4, stress, jac), DEAP_EINVAL);
  assert_int_equal(deap_qlv_step_stress(&m, 1.0, t_dec, 4, stress, NULL), DEAP_EINVAL);
  double t_neg[4] = {-0.1, 1, 2, 3};
  assert_int_equal(deap_qlv_step_stress(&m, 1.0, t_neg, 4, stress, NULL), DEAP_EINVAL);
  assert_int_equal(deap_qlv_step_stress(&m, 1.0, NULL, 4, stress, NULL), DEAP_EINVAL);
}

/* ---------------------------------------------------------------------------------------------
 * Step helper. */

static void test_step_helper(void **state) {
  (void)state;
  static double time[NMAX], stress[NMAX], jac[NMAX * 17], s2[NMAX], stretch[NMAX];
  for (size_t s = 0; s < N_PRONY_SETS; s++) {
    const deap_material m = material(prony_sets[s].K, prony_sets[s].g, prony_sets[s].tau);
    const double sigma0 = 3.2e5;
    const size_t n = 300;
    for (size_t i = 0; i < n; i++) time[i] = (s % 2 ? 0.0 : 0.05) + 0.01 * (double)i;
    assert_int_equal(deap_qlv_step_stress(&m, sigma0, time, n, stress, NULL), 0);
    for (size_t i = 0; i < n; i++)
      TU_ASSERT_REL(stress[i], sigma0 * G_closed(&m, time[i]), 1e-14, "step closed form");
    /* Jacobian: sigma0 (linear, checked exactly), then (g, tau) pairs by central differences,
     * numbered like the material's parameters 3, 4, ... */
    const size_t np = 1 + 2 * (size_t)m.n_prony;
    assert_int_equal(deap_qlv_step_stress(&m, sigma0, time, n, stress, jac), 0);
    for (size_t i = 0; i < n; i++) TU_ASSERT_REL(jac[i * np], G_closed(&m, time[i]), 1e-14, "dP/ds0");
    for (size_t p = 1; p < np; p++) {
      deap_material mp = m, mm = m;
      const size_t mpar = p + 2;
      const double h = fd_step(&m, mpar), v = get_param(&m, mpar);
      set_param(&mp, mpar, v + h);
      set_param(&mm, mpar, v - h);
      double scale = 0, worst = 0;
      assert_int_equal(deap_qlv_step_stress(&mp, sigma0, time, n, s2, NULL), 0);
      assert_int_equal(deap_qlv_step_stress(&mm, sigma0, time, n, stress, NULL), 0);
      for (size_t i = 0; i < n; i++) scale = fmax(scale, fabs((s2[i] - stress[i]) / (2 * h)));
      for (size_t i = 0; i < n; i++)
        worst = fmax(worst, fabs(jac[i * np + p] - (s2[i] - stress[i]) / (2 * h)));
      if (!(worst <= 1e-6 * scale || (scale == 0 && worst == 0)))
        fail_msg("step set %zu param %zu: err %.3g, scale %.3g", s, p, worst, scale);
    }
    /* the QLV model with the stretch jump at time[0] is the same step response */
    const double C[3] = {m.C10, m.C20, m.C30};
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.01 * (double)i;
      stretch[i] = 1.8;
    }
    const double Pe = deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, 1.8, NULL, NULL);
    assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_EQUIBIAXIAL, time, stretch, n, s2, NULL), 0);
    assert_int_equal(deap_qlv_step_stress(&m, Pe, time, n, stress, NULL), 0);
    for (size_t i = 0; i < n; i++) TU_ASSERT_REL(s2[i], stress[i], 1e-12, "qlv jump = step");
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_jacobian_vs_central_differences),
      cmocka_unit_test(test_stress_same_with_and_without_jacobian),
      cmocka_unit_test(test_step_in_stretch),
      cmocka_unit_test(test_linear_pe_closed_form),
      cmocka_unit_test(test_limits),
      cmocka_unit_test(test_second_order_convergence),
      cmocka_unit_test(test_error_paths),
      cmocka_unit_test(test_step_helper),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
