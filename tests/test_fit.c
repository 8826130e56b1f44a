/* Yeoh identification (issue 2): recovery from noise-free synthetic data in every mode and with
 * both backends, agreement with the linear least-squares (QR) oracle on the real loading
 * branches, and coverage of the 95% intervals under known Gaussian noise. */
#define _DEFAULT_SOURCE /* alarm */
#include "testutil.h"
#include "deapfit/deapfit.h"
#include "params_internal.h"

#include <gsl/gsl_linalg.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* Illustrative VHB-like constants (not literature values): C20 < 0 as VHB fits usually give. */
static const deap_material TRUTH = {.C10 = 2.8e4, .C20 = -180.0, .C30 = 4.5, .n_prony = 0};
/* Every backend compiled in (without Ceres: gsl and lm), in the library's table order. */
#define BACKENDS (tu_backends())
#define N_BACKENDS (tu_n_backends())

static deap_record *synth(deap_mode mode, double lmax, size_t n, double noise, unsigned long seed) {
  deap_synth_options o = deap_synth_default_options();
  o.mode = mode;
  o.stretch_max = lmax;
  o.n_points = n;
  o.noise_rel = noise;
  o.seed = seed;
  deap_record *rec = NULL;
  deap_error err;
  int rc = deap_synth(&TRUTH, &o, &rec, &err);
  if (rc) fail_msg("synth: %s", err.message);
  return rec;
}

static void test_noise_free_recovery_every_mode_both_backends(void **state) {
  (void)state;
  const double lmax[DEAP_N_MODES] = {5.0, 3.5, 4.5};
  for (int m = 0; m < DEAP_N_MODES; m++) {
    deap_record *rec = synth((deap_mode)m, lmax[m], 300, 0, 0);
    for (size_t b = 0; b < N_BACKENDS; b++) {
      deap_fit_options fo = deap_fit_default_options();
      fo.backend = BACKENDS[b];
      deap_params *p = malloc(sizeof *p);
      deap_error err;
      const deap_record *rs[1] = {rec};
      int rc = deap_fit(rs, 1, &fo, p, &err);
      if (rc) fail_msg("%s/%s: %s", deap_mode_get((deap_mode)m)->name, BACKENDS[b], err.message);
      assert_true(p->converged);
      char what[64];
      snprintf(what, sizeof what, "%s %s C10", BACKENDS[b], deap_mode_get((deap_mode)m)->name);
      TU_ASSERT_REL(p->material.C10, TRUTH.C10, 1e-9, what);
      what[strlen(what) - 2] = '2';
      TU_ASSERT_REL(p->material.C20, TRUTH.C20, 1e-9, what);
      what[strlen(what) - 2] = '3';
      TU_ASSERT_REL(p->material.C30, TRUTH.C30, 1e-9, what);
      assert_true(p->rms_Pa < 1e-6 * fabs(p->inputs[0].peak_stress_Pa));
      /* exact, well-conditioned data: every constant identified */
      for (int j = 0; j < 3; j++)
        if (!p->identifiable[j]) fail_msg("%s: %s flagged on noise-free data: %s", what, p->names[j], p->warnings);
      free(p);
    }
    deap_record_free(rec);
  }
}

/* Loading-branch Yeoh least squares straight from the record's rows (independent oracle). */
static void independent_qr(const deap_record *rec, double C[3]) {
  size_t peak = 0;
  for (size_t i = 0; i < rec->n; i++)
    if (rec->stretch[i] > rec->stretch[peak]) peak = i;
  const size_t m = peak + 1;
  gsl_matrix *A = gsl_matrix_alloc(m, 3);
  gsl_vector *y = gsl_vector_alloc(m), *tau = gsl_vector_alloc(3), *x = gsl_vector_alloc(3),
             *res = gsl_vector_alloc(m);
  for (size_t i = 0; i < m; i++) {
    const double l = rec->stretch[i], xi = l * l + 2 / l - 3, f = 2 * (l - 1 / (l * l));
    gsl_matrix_set(A, i, 0, f);
    gsl_matrix_set(A, i, 1, 2 * f * xi);
    gsl_matrix_set(A, i, 2, 3 * f * xi * xi);
    gsl_vector_set(y, i, rec->stress[i]);
  }
  assert_int_equal(gsl_linalg_QR_decomp(A, tau), 0);
  assert_int_equal(gsl_linalg_QR_lssolve(A, tau, y, x, res), 0);
  for (int j = 0; j < 3; j++) C[j] = gsl_vector_get(x, (size_t)j);
  gsl_matrix_free(A);
  gsl_vector_free(y);
  gsl_vector_free(tau);
  gsl_vector_free(x);
  gsl_vector_free(res);
}

static void test_real_loading_branches_equal_qr(void **state) {
  (void)state;
  static const char *files[] = {"0d01_1d5.csv", "0d01_2d0.csv", "0d03_1d5_1.csv", "0d03_2d0_1.csv",
                                "0d03_2d5.csv", "0d05_1d5_1.csv", "0d05_2d0.csv", "0d05_2d5_2.csv"};
  char buf[1024], rel[256];
  if (!tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading", buf, sizeof buf)) {
    skip();
    return;
  }
  for (size_t f = 0; f < sizeof files / sizeof files[0]; f++) {
    snprintf(rel, sizeof rel, "vhb4910-zhao/uniaxial-loading-unloading/%s", files[f]);
    tu_shared_data(rel, buf, sizeof buf);
    deap_read_options ro = deap_read_default_options();
    ro.gauge_length_m = 0.080;
    ro.area_m2 = 22e-6;
    deap_record *rec = NULL;
    deap_error err;
    if (deap_record_read(buf, &ro, &rec, &err)) fail_msg("%s: %s", files[f], err.message);
    const deap_record *rs[1] = {rec};
    deap_fit_options fo = deap_fit_default_options();
    double Cqr[3];
    /* the oracle, built here from the formula and the raw rows (not through the fit's own row
     * selection): the loading branch is every row up to the peak stretch, uniaxial Yeoh
     * P = 2 (l - l^-2) (C10 + 2 C20 x + 3 C30 x^2), x = l^2 + 2/l - 3, solved by Householder QR */
    independent_qr(rec, Cqr);
    {
      double Clib[3];
      assert_int_equal(deap_fit_yeoh_linear(rs, 1, &fo, Clib, &err), 0);
      for (int j = 0; j < 3; j++) TU_ASSERT_REL(Clib[j], Cqr[j], 1e-10, "deap_fit_yeoh_linear vs test QR");
    }
    for (size_t b = 0; b < N_BACKENDS; b++) {
      fo.backend = BACKENDS[b];
      deap_params *p = malloc(sizeof *p);
      if (deap_fit(rs, 1, &fo, p, &err)) fail_msg("%s %s: %s", files[f], BACKENDS[b], err.message);
      const double C[3] = {p->material.C10, p->material.C20, p->material.C30};
      for (int j = 0; j < 3; j++) {
        char what[128];
        snprintf(what, sizeof what, "%s %s C%d0 vs QR", files[f], BACKENDS[b], j + 1);
        TU_ASSERT_REL(C[j], Cqr[j], 1e-9, what);
      }
      free(p);
    }
    deap_record_free(rec);
  }
}

/* With known Gaussian noise, each 95% interval must cover the true value in 90-98% of 200
 * seeded replicates (binomial sd at 95% and 200 draws: 1.5%). */
static void test_interval_coverage(void **state) {
  (void)state;
  const int reps = 200;
  int cover[3] = {0, 0, 0};
  const double truth[3] = {TRUTH.C10, TRUTH.C20, TRUTH.C30};
  for (int r = 0; r < reps; r++) {
    deap_record *rec = synth(DEAP_MODE_UNIAXIAL, 5.0, 200, 0.005, 1000 + (unsigned long)r);
    const deap_record *rs[1] = {rec};
    deap_fit_options fo = deap_fit_default_options();
    deap_params *p = malloc(sizeof *p);
    deap_error err;
    if (deap_fit(rs, 1, &fo, p, &err)) fail_msg("replicate %d: %s", r, err.message);
    for (int j = 0; j < 3; j++)
      if (truth[j] >= p->ci95_low[j] && truth[j] <= p->ci95_high[j]) cover[j]++;
    free(p);
    deap_record_free(rec);
  }
  for (int j = 0; j < 3; j++) {
    double frac = (double)cover[j] / reps;
    if (frac < 0.90 || frac > 0.98) fail_msg("C%d0 coverage %.3f outside [0.90, 0.98]", j + 1, frac);
  }
}

/* The solver map and the analytic Jacobian agree with differences: a fit with central-difference
 * Jacobians lands on the same optimum. */
static void test_analytic_equals_numeric_jacobian_fit(void **state) {
  (void)state;
  deap_record *rec = synth(DEAP_MODE_EQUIBIAXIAL, 3.0, 150, 0.01, 7);
  const deap_record *rs[1] = {rec};
  deap_params *a = malloc(sizeof *a), *n = malloc(sizeof *n);
  deap_error err;
  deap_fit_options fo = deap_fit_default_options();
  assert_int_equal(deap_fit(rs, 1, &fo, a, &err), 0);
  fo.lsq.jacobian = DEAP_JAC_CENTRAL;
  assert_int_equal(deap_fit(rs, 1, &fo, n, &err), 0);
  TU_ASSERT_REL(n->material.C10, a->material.C10, 1e-7, "C10 numeric vs analytic");
  TU_ASSERT_REL(n->material.C20, a->material.C20, 1e-6, "C20 numeric vs analytic");
  TU_ASSERT_REL(n->material.C30, a->material.C30, 1e-6, "C30 numeric vs analytic");
  free(a);
  free(n);
  deap_record_free(rec);
}

/* Joint fit of two modes with range weights equals the weighted QR oracle. */
static void test_joint_modes_weighted_equals_qr(void **state) {
  (void)state;
  deap_record *r1 = synth(DEAP_MODE_UNIAXIAL, 4.0, 120, 0.01, 11);
  deap_record *r2 = synth(DEAP_MODE_PURE_SHEAR, 3.0, 80, 0.01, 12);
  const deap_record *rs[2] = {r1, r2};
  deap_fit_options fo = deap_fit_default_options();
  double Cqr[3];
  deap_error err;
  assert_int_equal(deap_fit_yeoh_linear(rs, 2, &fo, Cqr, &err), 0);
  deap_params *p = malloc(sizeof *p);
  assert_int_equal(deap_fit(rs, 2, &fo, p, &err), 0);
  TU_ASSERT_REL(p->material.C10, Cqr[0], 1e-9, "joint C10");
  TU_ASSERT_REL(p->material.C20, Cqr[1], 1e-9, "joint C20");
  TU_ASSERT_REL(p->material.C30, Cqr[2], 1e-9, "joint C30");
  /* weights are 1/(stress range) of each file */
  assert_true(fabs(p->inputs[0].weight * (p->inputs[0].peak_stress_Pa) - 1) < 0.05);
  free(p);
  deap_record_free(r1);
  deap_record_free(r2);
}

/* Data that cannot separate the three constants (a tiny stretch range) are flagged, not
 * reported as confident numbers. */
static void test_unidentifiable_flagged(void **state) {
  (void)state;
  deap_record *rec = synth(DEAP_MODE_UNIAXIAL, 1.05, 50, 0.001, 3);
  const deap_record *rs[1] = {rec};
  deap_fit_options fo = deap_fit_default_options();
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  int rc = deap_fit(rs, 1, &fo, p, &err);
  assert_true(rc == 0 || rc == DEAP_ENOCONV);
  int flagged = 0;
  for (size_t i = 0; i < p->n_fit_params; i++) flagged += !p->identifiable[i];
  assert_true(flagged >= 2);
  assert_true(strstr(p->warnings, "not identifiable") || strstr(p->warnings, "near-singular"));
  free(p);
  deap_record_free(rec);
}

/* Stability scan against a direct evaluation: a strongly negative C20 loses Drucker stability,
 * and the reported stretch is where the tangent changes sign. */
static void test_stability_scan(void **state) {
  (void)state;
  const double C[3] = {2e4, -800, 0};
  deap_stability st[DEAP_N_MODES];
  deap_stability_scan(C, 1.0, 6.0, st);
  for (int m = 0; m < DEAP_N_MODES; m++) {
    double l = st[m].first_unstable_stretch;
    assert_true(isfinite(l));
    assert_true(deap_drucker_tangent((deap_mode)m, C, l * (1 - 1e-6)) > 0);
    assert_true(deap_drucker_tangent((deap_mode)m, C, l * (1 + 1e-6)) <= 0);
  }
  const double nh[3] = {2e4, 0, 0};
  deap_stability_scan(nh, 1.0, 6.0, st);
  for (int m = 0; m < DEAP_N_MODES; m++) assert_true(isnan(st[m].first_unstable_stretch));
}

/* A slack specimen: cyclic data whose QLV stress would turn compressive at the end of unloading,
 * measured as 0 there. With tension_only the fit recovers the generating material (noise-free
 * known answer); without it, the compressive rows bias the fit. */
static void test_tension_only_recovers_slack_cycle(void **state) {
  (void)state;
  const deap_material truth = {.C10 = 3e4, .C20 = -200, .C30 = 5, .n_prony = 2,
                               .g = {0.4, 0.2}, .tau = {20.0, 120.0}};
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_CYCLIC;
  o.stretch_max = 3.0;
  o.rate = 0.05;
  o.n_cycles = 2;
  o.n_points = 800;
  deap_record *raw = NULL;
  deap_error err;
  assert_int_equal(deap_synth(&truth, &o, &raw, &err), 0);
  size_t slack = 0;
  double *cut = malloc(raw->n * sizeof *cut);
  for (size_t i = 0; i < raw->n; i++) {
    cut[i] = raw->stress[i] < 0 ? 0.0 : raw->stress[i];
    slack += raw->stress[i] < 0;
  }
  assert_true(slack > 10); /* the case exists: the model goes compressive while unloading */
  deap_record *rec = NULL;
  assert_int_equal(deap_record_from_arrays("slack-cycle", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, raw->n,
                                           raw->time, raw->stretch, cut, &rec, &err), 0);
  const deap_record *rs[1] = {rec};
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 2;
  fo.slack = DEAP_SLACK_CUT;
  deap_params *p = malloc(sizeof *p);
  if (deap_fit(rs, 1, &fo, p, &err)) fail_msg("tension-only fit: %s", err.message);
  TU_ASSERT_REL(p->material.C10, truth.C10, 1e-6, "tension-only C10");
  TU_ASSERT_REL(p->material.g[0], truth.g[0], 1e-6, "tension-only g_1");
  TU_ASSERT_REL(p->material.tau[1], truth.tau[1], 1e-6, "tension-only tau_2");
  fo.slack = DEAP_SLACK_NONE;
  deap_params *q = malloc(sizeof *q);
  int rc = deap_fit(rs, 1, &fo, q, &err);
  assert_true(rc == 0 || rc == DEAP_ENOCONV);
  assert_true(tu_relerr(q->material.C10, truth.C10) > 1e-4 || tu_relerr(q->material.g[0], truth.g[0]) > 1e-4);
  free(p);
  free(q);
  free(cut);
  deap_record_free(rec);
  deap_record_free(raw);
}

/* The fit's statistics come from QR factors, not from the rows: check them against sums over
 * the rows computed here from the fitted constants (two files, range weights, the default
 * loading branch = every row of these monotonic ramps). */
static void test_statistics_equal_row_sums(void **state) {
  (void)state;
  deap_record *r1 = synth(DEAP_MODE_UNIAXIAL, 4.0, 500, 0.02, 21);
  deap_record *r2 = synth(DEAP_MODE_EQUIBIAXIAL, 2.5, 333, 0.02, 22);
  const deap_record *rs[2] = {r1, r2};
  deap_fit_options fo = deap_fit_default_options();
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  assert_int_equal(deap_fit(rs, 2, &fo, p, &err), 0);
  const double C[3] = {p->material.C10, p->material.C20, p->material.C30};
  double cost = 0, ss_all = 0, sum_all = 0, n_all = 0;
  for (int f = 0; f < 2; f++) {
    const deap_record *r = rs[f];
    double lo = INFINITY, hi = -INFINITY, mean = 0, ss = 0, st = 0;
    for (size_t i = 0; i < r->n; i++) {
      lo = fmin(lo, r->stress[i]);
      hi = fmax(hi, r->stress[i]);
      mean += r->stress[i] / (double)r->n;
    }
    const double w = 1.0 / (hi - lo);
    for (size_t i = 0; i < r->n; i++) {
      const double e = deap_yeoh_stress(r->mode, C, r->stretch[i], NULL, NULL) - r->stress[i];
      ss += e * e;
      st += (r->stress[i] - mean) * (r->stress[i] - mean);
      cost += 0.5 * w * w * e * e;
      sum_all += r->stress[i];
    }
    ss_all += ss;
    n_all += (double)r->n;
    assert_int_equal(p->inputs[f].rows_used, r->n);
    TU_ASSERT_REL(p->inputs[f].weight, w, 1e-14, "weight");
    TU_ASSERT_REL(p->inputs[f].peak_stress_Pa, hi, 1e-15, "peak stress");
    TU_ASSERT_REL(p->inputs[f].rms_Pa, sqrt(ss / (double)r->n), 1e-9, "file rms");
    TU_ASSERT_REL(p->inputs[f].r2, 1 - ss / st, 1e-9, "file r2");
  }
  const double mean_all = sum_all / n_all;
  double st_all = 0;
  for (int f = 0; f < 2; f++)
    for (size_t i = 0; i < rs[f]->n; i++) st_all += (rs[f]->stress[i] - mean_all) * (rs[f]->stress[i] - mean_all);
  TU_ASSERT_REL(p->cost, cost, 1e-9, "weighted cost");
  TU_ASSERT_REL(p->rms_Pa, sqrt(ss_all / n_all), 1e-9, "overall rms");
  TU_ASSERT_REL(p->r2, 1 - ss_all / st_all, 1e-9, "overall r2");
  assert_int_equal(p->dof, (int)n_all - 3);
  free(p);
  deap_record_free(r1);
  deap_record_free(r2);
}

/* A row cap (--max-rows) on a file with a time column subsamples it. With noise, the rows kept
 * matter: the fit must equal the QR solve of the same subsample (deap_fit_yeoh_linear takes the
 * stored-rows path, with its own Householder QR), and differ from the fit of all rows. */
static void test_row_cap_subsample_equals_qr(void **state) {
  (void)state;
  deap_record *rec = synth(DEAP_MODE_PURE_SHEAR, 4.0, 2000, 0.01, 5);
  assert_non_null(rec->time);
  const deap_record *rs[1] = {rec};
  deap_fit_options fo = deap_fit_default_options();
  fo.max_rows_per_file = 100;
  deap_params *p = malloc(sizeof *p), *all = malloc(sizeof *all);
  deap_error err;
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), 0);
  assert_true(p->inputs[0].rows_used >= 50 && p->inputs[0].rows_used <= 200);
  double Cqr[3];
  assert_int_equal(deap_fit_yeoh_linear(rs, 1, &fo, Cqr, &err), 0);
  TU_ASSERT_REL(p->material.C10, Cqr[0], 1e-9, "capped C10 vs QR of the same rows");
  TU_ASSERT_REL(p->material.C20, Cqr[1], 1e-9, "capped C20 vs QR of the same rows");
  TU_ASSERT_REL(p->material.C30, Cqr[2], 1e-9, "capped C30 vs QR of the same rows");
  fo.max_rows_per_file = 0;
  assert_int_equal(deap_fit(rs, 1, &fo, all, &err), 0);
  assert_int_equal(all->inputs[0].rows_used, rec->n);
  assert_true(fabs(all->material.C10 / p->material.C10 - 1) > 1e-9); /* the subsample is used */
  free(p);
  free(all);
  deap_record_free(rec);
}

/* A fit whose C10 comes out <= 0 says it is not a physical material (and the parameter file
 * readers refuse it, tests/test_cli.c). Data: the Yeoh stress of C10 = -1 kPa, C20 = 5 kPa. */
static void test_negative_c10_warned(void **state) {
  (void)state;
  enum { N = 200 };
  double l[N], P[N];
  const double C[3] = {-1000.0, 5000.0, 0.0};
  for (int i = 0; i < N; i++) {
    l[i] = 1.5 + 2.5 * i / (N - 1.0);
    P[i] = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, l[i], NULL, NULL);
  }
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_record_from_arrays("negative-c10", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, N,
                                           NULL, l, P, &rec, &err), 0);
  const deap_record *rs[1] = {rec};
  deap_fit_options fo = deap_fit_default_options();
  deap_params *p = malloc(sizeof *p);
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), 0);
  TU_ASSERT_REL(p->material.C10, C[0], 1e-9, "C10");
  assert_non_null(strstr(p->warnings, "not a physical material"));
  free(p);
  deap_record_free(rec);
}

/* Allocation failure: with malloc failing at its n-th call during deap_fit (n = 1, 2, ... until
 * the fit succeeds), every failure is DEAP_ENOMEM with a message, never a result without its
 * covariance. glibc only (malloc interposed over __libc_malloc); not under a sanitizer, whose
 * runtime owns malloc. */
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#define TEST_ALLOC_FAILURE 1
extern void *__libc_malloc(size_t n);
static long malloc_countdown = -1; /* < 0: never fail; 0: fail this call */
void *malloc(size_t n) {
  if (malloc_countdown == 0) return NULL;
  if (malloc_countdown > 0) malloc_countdown--;
  return __libc_malloc(n);
}
#endif

static void test_alloc_failure_is_enomem(void **state) {
  (void)state;
#ifndef TEST_ALLOC_FAILURE
  skip();
#else
  deap_record *rec = synth(DEAP_MODE_UNIAXIAL, 4.0, 300, 0.01, 3);
  const deap_record *rs[1] = {rec};
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  int rc = -1, failures = 0;
  for (long n = 0; n < 1000 && rc != 0; n++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.backend = "lm";
    deap_error_clear(&err);
    malloc_countdown = n;
    rc = deap_fit(rs, 1, &fo, p, &err);
    malloc_countdown = -1;
    if (rc == 0) break;
    if (rc != DEAP_ENOMEM) fail_msg("malloc failing at call %ld: rc %d (%s), expected DEAP_ENOMEM", n + 1, rc, err.message);
    if (!err.message[0]) fail_msg("malloc failing at call %ld: no message", n + 1);
    failures++;
  }
  assert_int_equal(rc, 0);
  assert_true(p->has_covariance);
  printf("deap_fit with malloc failing at calls 1..%d: DEAP_ENOMEM each time\n", failures);
  assert_true(failures >= 3); /* the problem, its factors and the covariance's workspace */
  free(p);
  deap_record_free(rec);
#endif
}

/* Issue 13, the row selection: a file over the row cap with exactly one row after its peak
 * (the geometric spacing's ratio is 1) finishes, and its fit equals the QR solve of the rows it
 * kept; the default cap keeps every row of a purely hyperelastic fit. alarm() turns a hang into a
 * failure. */
static void test_row_selection_one_row_after_peak_and_auto_cap(void **state) {
  (void)state;
  enum { N = 5001 };
  double *t = malloc((N + 1) * sizeof *t), *l = malloc((N + 1) * sizeof *l), *P = malloc((N + 1) * sizeof *P);
  const double C[3] = {TRUTH.C10, TRUTH.C20, TRUTH.C30};
  for (int i = 0; i < N; i++) {
    t[i] = 0.01 * i;
    l[i] = 1.0 + 2.0 * i / (N - 1.0);
    P[i] = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, l[i], NULL, NULL) * (1 + 0.01 * sin(7.3 * i));
  }
  t[N] = t[N - 1] + 0.01, l[N] = 2.9975, P[N] = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, l[N], NULL, NULL);
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_record_from_arrays("one-after-peak", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, N + 1,
                                           t, l, P, &rec, &err), 0);
  const deap_record *rs[1] = {rec};
  deap_params *p = malloc(sizeof *p);
  deap_fit_options fo = deap_fit_default_options();
  fo.branch = DEAP_BRANCH_ALL;
  fo.max_rows_per_file = 4000;
  alarm(60);
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), 0);
  alarm(0);
  assert_true(p->inputs[0].rows_used < 4100 && p->inputs[0].rows_used > 1000);
  double Cqr[3];
  assert_int_equal(deap_fit_yeoh_linear(rs, 1, &fo, Cqr, &err), 0);
  TU_ASSERT_REL(p->material.C10, Cqr[0], 1e-9, "one row after the peak: C10 vs QR of the rows kept");
  /* the default cap (DEAP_MAX_ROWS_AUTO): a purely hyperelastic fit keeps every loading row */
  fo = deap_fit_default_options();
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), 0);
  assert_int_equal(p->inputs[0].rows_used, rec->peak_index + 1);
  assert_true(rec->peak_index + 1 > DEAP_MAX_ROWS_PRONY);
  free(p);
  free(t);
  free(l);
  free(P);
  deap_record_free(rec);
}

/* Issue 13: the same file twice (identical sha256) is refused; a fit that explains nothing
 * (stress that is a constant plus noise, a stretch range of 3e-9, constant stress) returns
 * DEAP_ENOFIT with every constant flagged; a relaxation-shaped tensile file is fitted with a
 * warning. */
static void test_duplicate_and_uninformative_fits(void **state) {
  (void)state;
  deap_read_options ro = deap_read_default_options();
  deap_record *r1 = NULL, *r2 = NULL;
  deap_error err;
  const char *path = DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic/tensile.csv";
  assert_int_equal(deap_record_read(path, &ro, &r1, &err), 0);
  assert_int_equal(deap_record_read(path, &ro, &r2, &err), 0);
  const deap_record *twice[2] = {r1, r2};
  deap_params *p = malloc(sizeof *p);
  deap_fit_options fo = deap_fit_default_options();
  assert_int_equal(deap_fit(twice, 2, &fo, p, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "same data"));
  deap_record_free(r1);
  deap_record_free(r2);

  enum { N = 200 };
  double l[N], P[N];
  const char *cases[3] = {"constant plus noise", "stretch range 3e-9", "constant stress"};
  const char *why[3] = {"R^2 =", "stretch varies by", "R^2 is undefined"};
  for (int c = 0; c < 3; c++) {
    for (int i = 0; i < N; i++) {
      l[i] = c == 1 ? 1.5 + 3e-9 * i / (N - 1.0) : 1.5 + 2.0 * i / (N - 1.0);
      const double noise = 100.0 * sin(12.9898 * i + 78.233 * i * i); /* deterministic, zero-mean-ish */
      P[i] = c == 0 ? 1000.0 + noise : c == 1 ? 5e4 + 1e-3 * i + 0.1 * noise : 2000.0;
    }
    deap_record *rec = NULL;
    assert_int_equal(deap_record_from_arrays(cases[c], DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, N, NULL, l,
                                             P, &rec, &err), 0);
    const deap_record *rs[1] = {rec};
    const int rc = deap_fit(rs, 1, &fo, p, &err);
    if (rc != DEAP_ENOFIT) fail_msg("%s: rc %d (%s), expected DEAP_ENOFIT; R^2 %g", cases[c], rc, err.message, p->r2);
    if (!strstr(err.message, why[c])) fail_msg("%s: message '%s' lacks '%s'", cases[c], err.message, why[c]);
    for (size_t j = 0; j < p->n_fit_params; j++)
      if (p->identifiable[j]) fail_msg("%s: %s still identifiable", cases[c], p->names[j]);
    assert_non_null(strstr(p->warnings, "explains nothing"));
    printf("%s: DEAP_ENOFIT, %s\n", cases[c], err.message);
    deap_record_free(rec);
  }
  free(p);
}

/* A relaxation test (ramp, then a long hold) given as a tensile file gets a warning saying so;
 * the tensile ramp of the sample data does not. */
static void test_relaxation_shaped_tensile_warned(void **state) {
  (void)state;
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_RELAXATION;
  o.ramp_time = 1.0;
  o.hold_time = 100.0;
  o.n_points = 400;
  deap_material m = TRUTH;
  m.n_prony = 1, m.g[0] = 0.3, m.tau[0] = 5.0;
  deap_record *relax = NULL, *rec = NULL;
  deap_error err;
  assert_int_equal(deap_synth(&m, &o, &relax, &err), 0);
  assert_int_equal(deap_record_from_arrays("relax-as-tensile", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, relax->n,
                                           relax->time, relax->stretch, relax->stress, &rec, &err), 0);
  const deap_record *rs[1] = {rec};
  deap_params *p = malloc(sizeof *p);
  deap_fit_options fo = deap_fit_default_options();
  const int rc = deap_fit(rs, 1, &fo, p, &err);
  if (rc) fail_msg("relaxation-shaped tensile: rc %d (%s)", rc, err.message);
  if (!strstr(p->warnings, "looks like a relaxation test")) fail_msg("no warning: %s", p->warnings);
  deap_record *ramp = synth(DEAP_MODE_UNIAXIAL, 4.0, 300, 0.01, 9);
  rs[0] = ramp;
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), 0);
  assert_null(strstr(p->warnings, "looks like a relaxation test"));
  free(p);
  deap_record_free(ramp);
  deap_record_free(rec);
  deap_record_free(relax);
}


int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_alloc_failure_is_enomem),
      cmocka_unit_test(test_noise_free_recovery_every_mode_both_backends),
      cmocka_unit_test(test_real_loading_branches_equal_qr),
      cmocka_unit_test(test_interval_coverage),
      cmocka_unit_test(test_analytic_equals_numeric_jacobian_fit),
      cmocka_unit_test(test_joint_modes_weighted_equals_qr),
      cmocka_unit_test(test_unidentifiable_flagged),
      cmocka_unit_test(test_stability_scan),
      cmocka_unit_test(test_tension_only_recovers_slack_cycle),
      cmocka_unit_test(test_statistics_equal_row_sums),
      cmocka_unit_test(test_row_cap_subsample_equals_qr),
      cmocka_unit_test(test_negative_c10_warned),
      cmocka_unit_test(test_row_selection_one_row_after_peak_and_auto_cap),
      cmocka_unit_test(test_duplicate_and_uninformative_fits),
      cmocka_unit_test(test_relaxation_shaped_tensile_warned),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
