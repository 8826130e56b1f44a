/* Prony helpers: NNLS (deap__nnls) against a brute-force enumeration of passive sets, exact
 * solutions and an exponential basis; the window of relaxation times (deap__prony_window) on
 * records built by hand. Split from tests/test_qlv.c. */
#include "testutil.h"
#include "deapfit/record.h"
#include "prony.h"

#include <gsl/gsl_multifit.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------------
 * NNLS. */

/* Brute force: every passive set S with |S| <= m, unconstrained least squares on A_S by SVD
 * (gsl_multifit_linear, independent of the QR inside deap__nnls), keep the best with all
 * coefficients >= 0. The NNLS optimum is attained on some such S (its support, taken linearly
 * independent), so this is the global minimum. Returns the residual norm, x receives the argmin. */
static double nnls_brute_force(const double *A, size_t m, size_t n, const double *b, double *x) {
  double best = INFINITY;
  gsl_vector_const_view bv = gsl_vector_const_view_array(b, m);
  double bb = 0;
  for (size_t i = 0; i < m; i++) bb += b[i] * b[i];
  best = sqrt(bb);
  for (size_t j = 0; j < n; j++) x[j] = 0;
  for (unsigned mask = 1; mask < (1u << n); mask++) {
    size_t idx[8], p = 0;
    for (size_t j = 0; j < n; j++)
      if (mask & (1u << j)) idx[p++] = j;
    if (p > m) continue;
    gsl_matrix *As = gsl_matrix_alloc(m, p);
    gsl_vector *c = gsl_vector_alloc(p);
    gsl_matrix *cov = gsl_matrix_alloc(p, p);
    gsl_multifit_linear_workspace *ws = gsl_multifit_linear_alloc(m, p);
    for (size_t i = 0; i < m; i++)
      for (size_t q = 0; q < p; q++) gsl_matrix_set(As, i, q, A[i * n + idx[q]]);
    double chisq;
    size_t rank;
    /* SVD with relative singular-value cut-off at machine precision */
    if (gsl_multifit_linear_tsvd(As, &bv.vector, 1e-15, c, cov, &chisq, &rank, ws) == 0 &&
        rank == p) {
      int feasible = 1;
      for (size_t q = 0; q < p; q++) feasible &= gsl_vector_get(c, q) >= 0.0;
      /* recompute the residual directly rather than trusting chisq */
      double rr = 0;
      for (size_t i = 0; i < m; i++) {
        double r = b[i];
        for (size_t q = 0; q < p; q++) r -= A[i * n + idx[q]] * gsl_vector_get(c, q);
        rr += r * r;
      }
      if (feasible && sqrt(rr) < best) {
        best = sqrt(rr);
        for (size_t j = 0; j < n; j++) x[j] = 0;
        for (size_t q = 0; q < p; q++) x[idx[q]] = gsl_vector_get(c, q);
      }
    }
    gsl_matrix_free(As);
    gsl_vector_free(c);
    gsl_matrix_free(cov);
    gsl_multifit_linear_free(ws);
  }
  return best;
}

/* KKT of min ||Ax - b|| s.t. x >= 0: x >= 0, w = A^T (b - A x) <= tol where x = 0, |w| <= tol
 * where x > 0. */
static void check_kkt(const double *A, size_t m, size_t n, const double *b, const double *x,
                      double rel_tol, const char *what) {
  double anorm = 0, bnorm = 0;
  for (size_t i = 0; i < m * n; i++) anorm += A[i] * A[i];
  for (size_t i = 0; i < m; i++) bnorm += b[i] * b[i];
  const double tol = rel_tol * sqrt(anorm) * sqrt(bnorm);
  for (size_t j = 0; j < n; j++) {
    assert_true(x[j] >= 0.0 && isfinite(x[j]));
    double w = 0;
    for (size_t i = 0; i < m; i++) {
      double r = b[i];
      for (size_t q = 0; q < n; q++) r -= A[i * n + q] * x[q];
      w += A[i * n + j] * r;
    }
    if (x[j] == 0 ? !(w <= tol) : !(fabs(w) <= tol))
      fail_msg("%s: KKT fails at %zu: x = %g, w = %g, tol = %g", what, j, x[j], w, tol);
  }
}

static void test_nnls_brute_force_random(void **state) {
  (void)state;
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 20240601);
  double A[40 * 8], b[40], x[8], xb[8];
  int n_active_bound = 0;
  for (int trial = 0; trial < 200; trial++) {
    const size_t n = 1 + (size_t)trial % 8;
    const size_t m = trial % 5 == 0 ? 1 + (size_t)gsl_rng_uniform_int(rng, 8) /* may be < n */
                                    : n + (size_t)gsl_rng_uniform_int(rng, 30);
    for (size_t i = 0; i < m * n; i++) A[i] = gsl_ran_gaussian(rng, 1.0);
    for (size_t i = 0; i < m; i++) b[i] = gsl_ran_gaussian(rng, 1.0);
    double rn;
    assert_int_equal(deap__nnls(A, m, n, b, x, &rn), 0);
    const double rb = nnls_brute_force(A, m, n, b, xb);
    double bn = 0;
    for (size_t i = 0; i < m; i++) bn += b[i] * b[i];
    bn = sqrt(bn);
    if (!(rn <= rb + 1e-10 * bn && rn >= rb - 1e-10 * bn))
      fail_msg("trial %d (m %zu n %zu): nnls residual %.15g, brute force %.15g", trial, m, n, rn,
               rb);
    /* a Gaussian A with m >= n has full column rank: the minimiser is unique */
    if (m >= n)
      for (size_t j = 0; j < n; j++) {
        assert_true(fabs(x[j] - xb[j]) <= 1e-8 * (1 + fabs(xb[j])));
        n_active_bound += xb[j] == 0;
      }
    check_kkt(A, m, n, b, x, 1e-10, "random");
    /* rnorm is the residual of the returned x */
    double rr = 0;
    for (size_t i = 0; i < m; i++) {
      double r = b[i];
      for (size_t j = 0; j < n; j++) r -= A[i * n + j] * x[j];
      rr += r * r;
    }
    TU_ASSERT_REL(rn, sqrt(rr), 1e-12, "rnorm");
  }
  assert_true(n_active_bound > 50); /* the bound x >= 0 was active in many cases */
  gsl_rng_free(rng);
}

static void test_nnls_exact_solution(void **state) {
  (void)state;
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 7);
  const size_t m = 30, n = 6;
  const double xt[6] = {1.0, 0.0, 2.0, 0.0, 0.5, 3.0};
  double A[30 * 6], b[30], x[6], rn;
  for (size_t i = 0; i < m * n; i++) A[i] = gsl_ran_gaussian(rng, 1.0);
  for (size_t i = 0; i < m; i++) {
    b[i] = 0;
    for (size_t j = 0; j < n; j++) b[i] += A[i * n + j] * xt[j];
  }
  assert_int_equal(deap__nnls(A, m, n, b, x, &rn), 0);
  for (size_t j = 0; j < n; j++) assert_true(fabs(x[j] - xt[j]) < 1e-12);
  assert_true(rn < 1e-12);
  /* b = 0 -> x = 0; A with negative-only correlation -> x = 0 */
  memset(b, 0, sizeof b);
  assert_int_equal(deap__nnls(A, m, n, b, x, &rn), 0);
  for (size_t j = 0; j < n; j++) assert_true(x[j] == 0.0);
  for (size_t i = 0; i < m; i++) b[i] = -A[i * n + 2] - A[i * n + 4];
  assert_int_equal(deap__nnls(A, m, n, b, x, &rn), 0);
  check_kkt(A, m, n, b, x, 1e-12, "negative target");
  /* errors and degenerate sizes */
  assert_int_equal(deap__nnls(NULL, m, n, b, x, &rn), DEAP_EINVAL);
  assert_int_equal(deap__nnls(A, m, n, NULL, x, &rn), DEAP_EINVAL);
  assert_int_equal(deap__nnls(A, m, 0, b, x, &rn), 0);
  /* duplicated column: rank deficient, still a KKT point with the brute-force residual */
  double A2[30 * 3];
  for (size_t i = 0; i < m; i++) {
    A2[i * 3] = A[i * n];
    A2[i * 3 + 1] = A[i * n];
    A2[i * 3 + 2] = A[i * n + 1];
    b[i] = 2 * A[i * n] + A[i * n + 1] + 0.1 * gsl_ran_gaussian(rng, 1.0);
  }
  double xb[3];
  assert_int_equal(deap__nnls(A2, m, 3, b, x, &rn), 0);
  const double rb = nnls_brute_force(A2, m, 3, b, xb);
  assert_true(fabs(rn - rb) < 1e-10);
  check_kkt(A2, m, 3, b, x, 1e-12, "duplicated column");
  gsl_rng_free(rng);
}

/* Exponential basis exp(-t / tau_k), tau_k log-spaced 1e-3 .. 1e3 s: condition number in the
 * 1e10+ range. 8 columns are brute-forced; 43 columns contain those 8, so their NNLS residual can
 * only be lower, and the 43-column solution must satisfy KKT. */
static void exp_basis(double *A, const double *t, size_t m, size_t n) {
  for (size_t k = 0; k < n; k++) {
    const double tau = pow(10.0, -3.0 + 6.0 * (double)k / (double)(n - 1));
    for (size_t i = 0; i < m; i++) A[i * n + k] = exp(-t[i] / tau);
  }
}

static void test_nnls_exponential_basis(void **state) {
  (void)state;
  const size_t m = 1200, n8 = 8, n43 = 43;
  double *t = malloc(m * sizeof *t), *b = malloc(m * sizeof *b);
  double *A8 = malloc(m * n8 * sizeof *A8), *A43 = malloc(m * n43 * sizeof *A43);
  double x8[8], xb[8], x43[43], r8, r43;
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 11);
  for (size_t i = 0; i < m; i++) t[i] = 0.01 * (double)i; /* 0 .. 12 s */
  exp_basis(A8, t, m, n8);
  exp_basis(A43, t, m, n43);
  for (int c = 0; c < 3; c++) {
    for (size_t i = 0; i < m; i++) {
      if (c == 0) /* the sum-of-exponentials data of the issue, plus 0.1% noise */
        b[i] = 0.0951 * exp(-t[i]) + 0.8607 * exp(-3 * t[i]) + 1.5576 * exp(-5 * t[i]);
      else if (c == 1) /* completely monotone, not in the span */
        b[i] = 1.0 / (1.0 + t[i]);
      else /* a constant plus decay: the slowest columns are near-dependent here */
        b[i] = 0.3 + 0.7 * exp(-t[i] / 2.5);
      b[i] *= 1.0 + 1e-3 * gsl_ran_gaussian(rng, 1.0);
    }
    assert_int_equal(deap__nnls(A8, m, n8, b, x8, &r8), 0);
    const double rb = nnls_brute_force(A8, m, n8, b, xb);
    double bn = 0;
    for (size_t i = 0; i < m; i++) bn += b[i] * b[i];
    bn = sqrt(bn);
    if (!(r8 <= rb * (1 + 1e-8) + 1e-13 * bn))
      fail_msg("case %d: 8 columns: nnls %.15g worse than brute force %.15g", c, r8, rb);
    check_kkt(A8, m, n8, b, x8, 1e-9, "exp 8");
    assert_int_equal(deap__nnls(A43, m, n43, b, x43, &r43), 0);
    if (!(r43 <= rb * (1 + 1e-8) + 1e-13 * bn))
      fail_msg("case %d: 43 columns: nnls %.15g worse than the 8-column optimum %.15g", c, r43,
               rb);
    check_kkt(A43, m, n43, b, x43, 1e-9, "exp 43");
  }
  gsl_rng_free(rng);
  free(t);
  free(b);
  free(A8);
  free(A43);
}

/* ---------------------------------------------------------------------------------------------
 * Window, on records built by hand (only the fields the window reads). */

static void test_prony_window(void **state) {
  (void)state;
  static double time[100000], stretch[100000];
  deap_record rec;
  double lo, hi;
  /* ramp 2 s at 0.02 s sampling, hold to 1800 s: tau_min = t_r / 3, tau_max = 2 D */
  memset(&rec, 0, sizeof rec);
  rec.n = 90001;
  for (size_t i = 0; i < rec.n; i++) {
    time[i] = 0.02 * (double)i;
    stretch[i] = 1.0 + 0.25 * fmin(time[i], 2.0);
  }
  rec.time = time;
  rec.stretch = stretch;
  rec.peak_index = 100;
  rec.peak_stretch = 1.5;
  deap__prony_window(&rec, &lo, &hi);
  TU_ASSERT_REL(lo, 2.0 / 3.0, 1e-12, "tau_min ramp");
  TU_ASSERT_REL(hi, 3600.0, 1e-12, "tau_max");
  /* near-step ramp (one sample): the sampling step bounds tau_min, 2 dt */
  rec.peak_index = 1;
  deap__prony_window(&rec, &lo, &hi);
  TU_ASSERT_REL(lo, 0.04, 1e-9, "tau_min sampling");
  /* dense sampling around the peak, sparse later: dt where the decay starts counts */
  rec.n = 2000;
  for (size_t i = 0; i < rec.n; i++) time[i] = i < 200 ? 1e-3 * (double)i : 0.2 + 0.5 * (double)(i - 200);
  rec.peak_index = 150; /* ramp 0.15 s */
  deap__prony_window(&rec, &lo, &hi);
  TU_ASSERT_REL(lo, 0.05, 1e-9, "tau_min from ramp, dense sampling");
  rec.peak_index = 10; /* ramp 0.01 s: 2 * 1 ms */
  deap__prony_window(&rec, &lo, &hi);
  TU_ASSERT_REL(lo, 0.01 / 3.0 > 2e-3 ? 0.01 / 3.0 : 2e-3, 1e-9, "tau_min dense");
  TU_ASSERT_REL(hi, 2.0 * time[rec.n - 1], 1e-12, "tau_max dense");
  /* time not starting at 0 with a stretch column: everything relative to time[0] */
  for (size_t i = 0; i < rec.n; i++) time[i] = 100.0 + 0.1 * (double)i;
  rec.peak_index = 30;
  deap__prony_window(&rec, &lo, &hi);
  TU_ASSERT_REL(lo, 1.0, 1e-9, "tau_min offset");
  TU_ASSERT_REL(hi, 2.0 * 0.1 * (double)(rec.n - 1), 1e-9, "tau_max offset");
  /* no stretch column (ideal step at t = 0): the sum-of-exponentials sampling 0, 0.05, .. 1.15 */
  rec.stretch = NULL;
  rec.peak_index = 0;
  rec.n = 24;
  for (size_t i = 0; i < rec.n; i++) time[i] = 0.05 * (double)i;
  deap__prony_window(&rec, &lo, &hi);
  TU_ASSERT_REL(lo, 0.1, 1e-9, "step tau_min");
  TU_ASSERT_REL(hi, 2.3, 1e-9, "step tau_max");
  assert_true(lo < 1.0 / 5.0 && hi > 1.0); /* the tau = 1/5, 1/3, 1 are inside */
  /* first sample late after the step: time[0] / 3 */
  for (size_t i = 0; i < rec.n; i++) time[i] = 3.0 + 0.05 * (double)i;
  deap__prony_window(&rec, &lo, &hi);
  TU_ASSERT_REL(lo, 1.0, 1e-9, "step late first sample");
  TU_ASSERT_REL(hi, 2.0 * time[rec.n - 1], 1e-12, "step late tau_max");
  /* unusable records */
  rec.n = 1;
  deap__prony_window(&rec, &lo, &hi);
  assert_true(isnan(lo) && isnan(hi));
  rec.n = 10;
  rec.time = NULL;
  deap__prony_window(&rec, &lo, &hi);
  assert_true(isnan(lo) && isnan(hi));
  deap__prony_window(NULL, &lo, &hi);
  assert_true(isnan(lo) && isnan(hi));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_nnls_brute_force_random),
      cmocka_unit_test(test_nnls_exact_solution),
      cmocka_unit_test(test_nnls_exponential_basis),
      cmocka_unit_test(test_prony_window),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
