/* Prony / QLV identification (issue 3, "Must show"), the sum-of-exponentials hard case (NIST's
 * Lanczos data) at full precision against the generating parameters, and rounded to 6 and 5
 * digits against an independent variable-projection solve from many starts written here
 * (enumerated active sets with gsl_multifit_linear for the amplitudes, gsl_multimin nmsimplex2
 * over log tau). Hard cases and term selection:
 * tests/test_prony_terms.c; joint and real-data fits: tests/test_prony_joint.c. */
#include "prony_fixture.h"
#include "prony.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit.h>
#include <gsl/gsl_multimin.h>

/* =============================================================================================
 * 1. Sum of exponentials: y(t) = 0.0951 e^-t + 0.8607 e^-3t + 1.5576 e^-5t, t = 0, 0.05, ..., 1.15
 *    (the data of NIST StRD's Lanczos problems), as an ideal step record (no stretch column):
 *    y = sigma0 (g_inf + sum g_k exp(-t / tau_k)). */

/* Step model evaluated independently of the library: the fit's own parameters through the formula. */
static double step_rss(const deap_params *p, double sigma0, const double *t, const double *y, size_t n) {
  double rss = 0, ginf = 1;
  for (int k = 0; k < p->material.n_prony; k++) ginf -= p->material.g[k];
  for (size_t i = 0; i < n; i++) {
    double G = ginf;
    for (int k = 0; k < p->material.n_prony; k++) G += p->material.g[k] * exp(-t[i] / p->material.tau[k]);
    const double r = sigma0 * G - y[i];
    rss += r * r;
  }
  return rss;
}

static void test_lanczos_full_precision_every_backend(void **state) {
  (void)state;
  double t[LZ_N], y[LZ_N];
  lanczos_data(0, t, y);
  deap_record *rec = record_or_fail("lanczos", LZ_N, t, NULL, y);
  const double sigma0 = LZ_A[0] + LZ_A[1] + LZ_A[2]; /* 2.5134 */
  /* sorted by tau ascending: tau = 1/5, 1/3, 1 */
  const double tau_true[3] = {1 / LZ_RATE[2], 1 / LZ_RATE[1], 1 / LZ_RATE[0]};
  const double g_true[3] = {LZ_A[2] / sigma0, LZ_A[1] / sigma0, LZ_A[0] / sigma0};
  for (size_t b = 0; b < N_BACKENDS; b++) {
    int rc;
    deap_params *p = fit_step_record(rec, BACKENDS[b], 3, &rc);
    assert_all_finite(p, 0, BACKENDS[b]);
    char what[96];
    double worst = 0;
    for (int k = 0; k < 3; k++) {
      snprintf(what, sizeof what, "lanczos %s g_%d", BACKENDS[b], k + 1);
      TU_ASSERT_REL(p->material.g[k], g_true[k], 1e-7, what);
      snprintf(what, sizeof what, "lanczos %s tau_%d", BACKENDS[b], k + 1);
      TU_ASSERT_REL(p->material.tau[k], tau_true[k], 1e-7, what);
      worst = fmax(worst, fmax(tu_relerr(p->material.g[k], g_true[k]), tu_relerr(p->material.tau[k], tau_true[k])));
    }
    snprintf(what, sizeof what, "lanczos %s stress_instantaneous", BACKENDS[b]);
    TU_ASSERT_REL(p->inputs[0].stress_instantaneous_Pa, sigma0, 1e-7, what);
    worst = fmax(worst, tu_relerr(p->inputs[0].stress_instantaneous_Pa, sigma0));
    const double ginf = deap_material_g_inf(&p->material);
    if (!(fabs(ginf) < 1e-7)) fail_msg("lanczos %s: g_inf = %g, expected 0", BACKENDS[b], ginf);
    printf("lanczos full precision %-5s: rc %d, worst rel err %.2e, g_inf %.1e, cost %.3e, %d iterations (%s)\n",
           BACKENDS[b], rc, worst, ginf, p->cost, p->iterations, p->termination);
    free(p);
  }
  deap_record_free(rec);
}

/* ---- the oracle: variable projection written independently of src/fit.c ----
 * For fixed (tau_1, tau_2, tau_3) the model A_inf + sum A_k exp(-t/tau_k) is linear in the
 * amplitudes; the non-negative least-squares optimum (A >= 0, i.e. g_k >= 0 and g_inf >= 0 with
 * sigma0 = sum A > 0) is the best of the unconstrained least-squares solutions on every subset of
 * columns that come out non-negative (the NNLS optimum is the unconstrained solution on its own
 * support). Then Nelder-Mead over z, ln tau = lo + (hi - lo)(1 + sin z)/2: the window
 * [lo, hi] = deap__prony_window(record) that deapfit also imposes, so both solve the same problem. */
typedef struct vp_problem {
  const double *t, *y;
  size_t n;
  double ln_lo, ln_hi;
  long evals;
} vp_problem;

static double vp_amplitudes(const vp_problem *vp, const double tau[3], double A[4]) {
  const size_t n = vp->n;
  double best = INFINITY;
  double Abest[4] = {0, 0, 0, 0};
  int full_feasible = 0;
  /* all columns first: if that solution is feasible it is the NNLS optimum (convex problem) */
  for (unsigned mask = 15; mask >= 1 && !(mask < 15 && best < INFINITY && full_feasible); mask--) {
    size_t cols[4], m = 0;
    for (size_t c = 0; c < 4; c++)
      if (mask & (1u << c)) cols[m++] = c;
    gsl_matrix *X = gsl_matrix_alloc(n, m), *cov = gsl_matrix_alloc(m, m);
    gsl_vector *yv = gsl_vector_alloc(n), *c = gsl_vector_alloc(m);
    gsl_multifit_linear_workspace *ws = gsl_multifit_linear_alloc(n, m);
    for (size_t i = 0; i < n; i++) {
      gsl_vector_set(yv, i, vp->y[i]);
      for (size_t j = 0; j < m; j++)
        gsl_matrix_set(X, i, j, cols[j] == 0 ? 1.0 : exp(-vp->t[i] / tau[cols[j] - 1]));
    }
    double chisq;
    int ok = gsl_multifit_linear(X, yv, c, cov, &chisq, ws) == GSL_SUCCESS;
    double a[4] = {0, 0, 0, 0};
    for (size_t j = 0; j < m && ok; j++) {
      a[cols[j]] = gsl_vector_get(c, j);
      if (a[cols[j]] < 0) ok = 0;
    }
    if (ok) {
      double rss = 0;
      for (size_t i = 0; i < n; i++) {
        double f = a[0];
        for (int k = 0; k < 3; k++) f += a[k + 1] * exp(-vp->t[i] / tau[k]);
        rss += (f - vp->y[i]) * (f - vp->y[i]);
      }
      if (rss < best) {
        best = rss;
        memcpy(Abest, a, sizeof a);
      }
      if (mask == 15) full_feasible = 1;
    }
    gsl_matrix_free(X);
    gsl_matrix_free(cov);
    gsl_vector_free(yv);
    gsl_vector_free(c);
    gsl_multifit_linear_free(ws);
  }
  if (A) memcpy(A, Abest, sizeof Abest);
  return best;
}

static void vp_z_to_tau(const vp_problem *vp, const double *z, double tau[3]) {
  for (int k = 0; k < 3; k++) tau[k] = exp(vp->ln_lo + (vp->ln_hi - vp->ln_lo) * 0.5 * (1 + sin(z[k])));
}

static double vp_f(const gsl_vector *z, void *user) {
  vp_problem *vp = user;
  double tau[3];
  vp_z_to_tau(vp, z->data, tau);
  vp->evals++;
  return vp_amplitudes(vp, tau, NULL);
}

/* Nelder-Mead from z0 with initial step; z0 receives the minimiser, returns the RSS. */
static double vp_minimise(vp_problem *vp, double z0[3], double step) {
  gsl_multimin_fminimizer *m = gsl_multimin_fminimizer_alloc(gsl_multimin_fminimizer_nmsimplex2, 3);
  gsl_vector *z = gsl_vector_alloc(3), *st = gsl_vector_alloc(3);
  for (int k = 0; k < 3; k++) {
    gsl_vector_set(z, (size_t)k, z0[k]);
    gsl_vector_set(st, (size_t)k, step);
  }
  gsl_multimin_function f = {.f = vp_f, .n = 3, .params = vp};
  gsl_multimin_fminimizer_set(m, &f, z, st);
  for (int it = 0; it < 4000; it++) {
    if (gsl_multimin_fminimizer_iterate(m)) break;
    if (gsl_multimin_test_size(gsl_multimin_fminimizer_size(m), 1e-11) == GSL_SUCCESS) break;
  }
  for (int k = 0; k < 3; k++) z0[k] = gsl_vector_get(gsl_multimin_fminimizer_x(m), (size_t)k);
  const double fmin = gsl_multimin_fminimizer_minimum(m);
  gsl_multimin_fminimizer_free(m);
  gsl_vector_free(z);
  gsl_vector_free(st);
  return fmin;
}

typedef struct vp_solution {
  double rss;
  double tau[3], A[4]; /* tau ascending with their amplitudes, A[0] = A_inf */
} vp_solution;

static vp_solution vp_solution_at(vp_problem *vp, const double z[3]) {
  vp_solution s;
  double tau[3], A[4];
  vp_z_to_tau(vp, z, tau);
  s.rss = vp_amplitudes(vp, tau, A);
  s.A[0] = A[0];
  int order[3] = {0, 1, 2};
  for (int a = 0; a < 3; a++)
    for (int b = a + 1; b < 3; b++)
      if (tau[order[b]] < tau[order[a]]) {
        int x = order[a];
        order[a] = order[b];
        order[b] = x;
      }
  for (int k = 0; k < 3; k++) {
    s.tau[k] = tau[order[k]];
    s.A[k + 1] = A[order[k] + 1];
  }
  return s;
}

/* Global search: every ordered triple of an 8-point log grid over the window (56 starts), each
 * minimised, the best polished by restarts with shrinking steps. *second receives the best local
 * minimum that is a different point (some tau differs by more than 1e-3 relative, and not a
 * degenerate copy with a vanished amplitude), to judge uniqueness. */
static vp_solution vp_global(vp_problem *vp, vp_solution *second, int *n_starts) {
  const int G = 8;
  vp_solution sols[64];
  int ns = 0;
  for (int a = 0; a < G; a++)
    for (int b = a + 1; b < G; b++)
      for (int c = b + 1; c < G; c++) {
        const int idx[3] = {a, b, c};
        double z[3];
        for (int k = 0; k < 3; k++) z[k] = asin(2 * ((idx[k] + 0.5) / G) - 1);
        vp_minimise(vp, z, 0.3);
        sols[ns++] = vp_solution_at(vp, z);
      }
  *n_starts = ns;
  int best = 0;
  for (int i = 1; i < ns; i++)
    if (sols[i].rss < sols[best].rss) best = i;
  /* polish the best: restart from it until no improvement */
  double z[3];
  for (int k = 0; k < 3; k++) {
    const double q = (log(sols[best].tau[k]) - vp->ln_lo) / (vp->ln_hi - vp->ln_lo);
    z[k] = asin(fmin(1.0, fmax(-1.0, 2 * q - 1)));
  }
  vp_solution top = sols[best];
  for (int r = 0; r < 6; r++) {
    double zz[3] = {z[0], z[1], z[2]};
    vp_minimise(vp, zz, r % 2 ? 1e-3 : 0.05);
    vp_solution s = vp_solution_at(vp, zz);
    if (s.rss < top.rss) {
      top = s;
      memcpy(z, zz, sizeof z);
    }
  }
  second->rss = INFINITY;
  for (int i = 0; i < ns; i++) {
    int differs = 0;
    for (int k = 0; k < 3; k++)
      if (fabs(sols[i].tau[k] / top.tau[k] - 1) > 1e-3 && sols[i].A[k + 1] > 1e-9 * top.A[k + 1]) differs = 1;
    if (differs && sols[i].rss < second->rss) *second = sols[i];
  }
  return top;
}

static void lanczos_rounded(int digits) {
  double t[LZ_N], y[LZ_N];
  lanczos_data(digits, t, y);
  deap_record *rec = record_or_fail("lanczos-rounded", LZ_N, t, NULL, y);
  double lo, hi;
  deap__prony_window(rec, &lo, &hi);
  vp_problem vp = {.t = t, .y = y, .n = LZ_N, .ln_lo = log(lo), .ln_hi = log(hi)};
  vp_solution second;
  int n_starts;
  const double t0 = now_s();
  vp_solution oracle = vp_global(&vp, &second, &n_starts);
  const double t_oracle = now_s() - t0;
  const double sig_o = oracle.A[0] + oracle.A[1] + oracle.A[2] + oracle.A[3];
  /* unique if the best distinct local minimum costs clearly more */
  const int unique = second.rss > oracle.rss * (1 + 1e-3);
  printf("lanczos %d digits: window [%.4g, %.4g] s (deap__prony_window, imposed on both); oracle from %d "
         "starts (%ld evaluations, %.2f s): RSS %.10e, tau %.9g %.9g %.9g, A_inf %.3g, sigma0 %.9g; "
         "next distinct minimum RSS %.6e (%s)\n",
         digits, lo, hi, n_starts, vp.evals, t_oracle, oracle.rss, oracle.tau[0], oracle.tau[1],
         oracle.tau[2], oracle.A[0], sig_o, second.rss, unique ? "unique" : "NOT unique");
  for (size_t b = 0; b < N_BACKENDS; b++) {
    int rc;
    deap_params *p = fit_step_record(rec, BACKENDS[b], 3, &rc);
    char what[128];
    snprintf(what, sizeof what, "lanczos %d digits %s", digits, BACKENDS[b]);
    assert_all_finite(p, 0, what);
    const double sigma0 = p->inputs[0].stress_instantaneous_Pa;
    const double rss_fit = step_rss(p, sigma0, t, y, LZ_N);
    printf("  %-5s rc %d: RSS %.10e (reported 2*cost %.10e), ratio to oracle %.9f, tau %.9g %.9g %.9g\n",
           BACKENDS[b], rc, rss_fit, 2 * p->cost, rss_fit / oracle.rss, p->material.tau[0],
           p->material.tau[1], p->material.tau[2]);
    if (!(rss_fit <= oracle.rss * (1 + 1e-6)))
      fail_msg("%s: RSS %.12e above the oracle's %.12e (ratio %.9f)", what, rss_fit, oracle.rss, rss_fit / oracle.rss);
    TU_ASSERT_REL(2 * p->cost, rss_fit, 1e-6, "reported cost vs recomputed");
    if (unique) {
      for (int k = 0; k < 3; k++) {
        char w2[160];
        snprintf(w2, sizeof w2, "%s tau_%d vs oracle", what, k + 1);
        TU_ASSERT_REL(p->material.tau[k], oracle.tau[k], 1e-4, w2);
        snprintf(w2, sizeof w2, "%s g_%d vs oracle", what, k + 1);
        TU_ASSERT_REL(p->material.g[k], oracle.A[k + 1] / sig_o, 1e-4, w2);
      }
      TU_ASSERT_REL(sigma0, sig_o, 1e-4, "sigma0 vs oracle");
      const double ginf = deap_material_g_inf(&p->material);
      if (!(fabs(ginf - oracle.A[0] / sig_o) < 1e-4))
        fail_msg("%s: g_inf %.9g vs oracle %.9g", what, ginf, oracle.A[0] / sig_o);
    }
    free(p);
  }
  deap_record_free(rec);
}

static void test_lanczos_6_digits_is_ls_optimum(void **state) {
  (void)state;
  lanczos_rounded(6);
}

static void test_lanczos_5_digits_is_ls_optimum(void **state) {
  (void)state;
  lanczos_rounded(5);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lanczos_full_precision_every_backend),
      cmocka_unit_test(test_lanczos_6_digits_is_ls_optimum),
      cmocka_unit_test(test_lanczos_5_digits_is_ls_optimum),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
