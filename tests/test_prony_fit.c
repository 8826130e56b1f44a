/* Prony / QLV identification (issue 3, "Must show"), each against an independent oracle:
 *  1. the sum-of-exponentials hard case (NIST's Lanczos data) at full precision against the
 *     generating parameters, and rounded to 6 and 5 digits against an independent
 *     variable-projection solve from many starts written here (enumerated active sets with
 *     gsl_multifit_linear for the amplitudes, gsl_multimin nmsimplex2 over log tau);
 *  2. hard cases (close time constants, one term fitted with three, tau below the ramp time,
 *     g_inf = 0, 1% noise) with and without a stretch column: a correct fit or a clear
 *     identifiability report, never NaN;
 *  3. automatic term selection (AICc and BIC) on 2-term data;
 *  4. joint tensile + relaxation + cyclic recovery of a known 3-term material, and the coverage
 *     of the 95% intervals under noise;
 *  5. the real VHB 4910 files: relaxation + loading-unloading fit predicting every
 *     loading-unloading history. */
#define _POSIX_C_SOURCE 200809L
#include "testutil.h"
#include "deapfit/deapfit.h"
#include "prony.h"
#include "params_internal.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit.h>
#include <gsl/gsl_multimin.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static const char *BACKENDS[] = {"gsl", "ceres", "lm"};
#define N_BACKENDS (sizeof BACKENDS / sizeof BACKENDS[0])

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static deap_params *params_new(void) {
  deap_params *p = malloc(sizeof *p);
  assert_non_null(p);
  return p;
}

/* Index of a fitted parameter by name, -1 if absent. */
static int param_index(const deap_params *p, const char *name) {
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (!strcmp(p->names[i], name)) return (int)i;
  return -1;
}

static int g_index(const deap_params *p, int k) {
  char name[DEAP_NAME_LEN];
  snprintf(name, sizeof name, "g_%d", k + 1);
  return param_index(p, name);
}

static int tau_index(const deap_params *p, int k) {
  char name[DEAP_NAME_LEN];
  snprintf(name, sizeof name, "tau_%d", k + 1);
  return param_index(p, name);
}

/* Every reported number the user sees is finite (standard errors may be NAN only where the
 * parameter is flagged as not identifiable). */
static void assert_all_finite(const deap_params *p, int has_stretch, const char *what) {
  for (size_t i = 0; i < p->n_fit_params; i++) {
    if (!isfinite(p->value[i])) fail_msg("%s: %s = %g", what, p->names[i], p->value[i]);
    if (p->identifiable[i] && !isfinite(p->std_error[i]))
      fail_msg("%s: %s identifiable but std error %g", what, p->names[i], p->std_error[i]);
  }
  if (has_stretch && !(isfinite(p->material.C10) && isfinite(p->material.C20) && isfinite(p->material.C30)))
    fail_msg("%s: Yeoh constants not finite", what);
  for (int k = 0; k < p->material.n_prony; k++)
    if (!isfinite(p->material.g[k]) || !(p->material.tau[k] > 0) || !isfinite(p->material.tau[k]))
      fail_msg("%s: term %d g %g tau %g", what, k + 1, p->material.g[k], p->material.tau[k]);
  if (!isfinite(p->cost) || !isfinite(p->rms_Pa)) fail_msg("%s: cost %g rms %g", what, p->cost, p->rms_Pa);
}

static deap_record *record_or_fail(const char *label, size_t n, const double *t, const double *l,
                                   const double *y) {
  deap_record *rec = NULL;
  deap_error err;
  if (deap_record_from_arrays(label, DEAP_TEST_RELAXATION, DEAP_MODE_UNIAXIAL, n, t, l, y, &rec, &err))
    fail_msg("%s: %s", label, err.message);
  return rec;
}

/* =============================================================================================
 * 1. Sum of exponentials: y(t) = 0.0951 e^-t + 0.8607 e^-3t + 1.5576 e^-5t, t = 0, 0.05, ..., 1.15
 *    (the data of NIST StRD's Lanczos problems), as an ideal step record (no stretch column):
 *    y = sigma0 (g_inf + sum g_k exp(-t / tau_k)). */

#define LZ_N 24
static const double LZ_A[3] = {0.0951, 0.8607, 1.5576};
static const double LZ_RATE[3] = {1.0, 3.0, 5.0};

static void lanczos_data(int digits, double t[LZ_N], double y[LZ_N]) {
  for (int i = 0; i < LZ_N; i++) {
    t[i] = 0.05 * i;
    double v = 0;
    for (int k = 0; k < 3; k++) v += LZ_A[k] * exp(-LZ_RATE[k] * t[i]);
    if (digits > 0) {
      char buf[64];
      snprintf(buf, sizeof buf, "%.*e", digits - 1, v);
      v = strtod(buf, NULL);
    }
    y[i] = v;
  }
}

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

static deap_params *fit_step_record(const deap_record *rec, const char *backend, int K, int *rc) {
  deap_fit_options fo = deap_fit_default_options();
  fo.backend = backend;
  fo.prony_terms = K;
  deap_params *p = params_new();
  deap_error err;
  const deap_record *rs[1] = {rec};
  *rc = deap_fit(rs, 1, &fo, p, &err);
  if (*rc && *rc != DEAP_ENOCONV) fail_msg("%s: deap_fit: %s", backend, err.message);
  return p;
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


/* =============================================================================================
 * 2. Hard cases: a correct fit or a clear identifiability report, never NaN or a crash. */

static const deap_material YEOH = {.C10 = 2.8e4, .C20 = -180.0, .C30 = 4.5, .n_prony = 0};

static deap_material material_with(int K, const double *g, const double *tau) {
  deap_material m = YEOH;
  m.n_prony = K;
  for (int k = 0; k < K; k++) {
    m.g[k] = g[k];
    m.tau[k] = tau[k];
  }
  return m;
}

static deap_record *synth_or_fail(const deap_material *mat, const deap_synth_options *o) {
  deap_record *rec = NULL;
  deap_error err;
  if (deap_synth(mat, o, &rec, &err)) fail_msg("synth: %s", err.message);
  return rec;
}

static deap_synth_options relaxation_protocol(double ramp_time, double hold_time, size_t n, double noise,
                                              unsigned long seed, int omit_stretch) {
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_RELAXATION;
  o.stretch_max = 3.0;
  o.ramp_time = ramp_time;
  o.hold_time = hold_time;
  o.n_points = n;
  o.noise_rel = noise;
  o.seed = seed;
  o.omit_stretch = omit_stretch;
  return o;
}

/* |value - truth| within max(rel * |truth|, 3 standard errors). */
static int within(double value, double truth, double se, double rel) {
  double tol = rel * fabs(truth);
  if (isfinite(se) && 3 * se > tol) tol = 3 * se;
  return fabs(value - truth) <= tol;
}

typedef struct hard_case {
  const char *name;
  deap_material truth;
  int K;            /* terms fitted */
  int omit_stretch; /* ideal step record */
  double ramp_time, hold_time;
  size_t n_points;
  double noise;
  double rel;       /* recovery tolerance (relative) */
  const char *flags; /* the exact set of parameters reported not identifiable, in parameter
                        order, space-separated ("" = none): the fit with seed 42 is deterministic */
  int unresolvable; /* the truth has a term below the window: the fastest fitted term must sit on
                       the lower bound, and no term may come back as a confident fast tau; the
                       slow term's tau (to slow_rel) and (with stretch) its stress amplitude g_2 C10
                       (to 3%) are recovered, the other constants are conditional on the bound (the
                       instantaneous stress hides behind the unresolved term) and not compared */
  double slow_rel;  /* unresolvable: relative tolerance on the slow term's tau */
} hard_case;

/* The names of the parameters reported not identifiable, space-separated, into buf. */
static const char *flag_set(const deap_params *p, char *buf, size_t size) {
  buf[0] = '\0';
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (!p->identifiable[i])
      snprintf(buf + strlen(buf), size - strlen(buf), "%s%s", buf[0] ? " " : "", p->names[i]);
  return buf;
}

/* The true term a fitted term k stands for: every one of its identifiable parameters (all of
 * them with all_params) within tolerance of that term's; -1 if none. */
static int matching_term(const hard_case *hc, const deap_params *p, int k, int all_params,
                         const int *matched) {
  const int ig = g_index(p, k), it = tau_index(p, k);
  for (int j = 0; j < hc->truth.n_prony; j++) {
    if (matched[j]) continue;
    const int g_ok = within(p->material.g[k], hc->truth.g[j], all_params ? 0 : p->std_error[ig], hc->rel);
    const int t_ok = within(p->material.tau[k], hc->truth.tau[j], all_params ? 0 : p->std_error[it], hc->rel);
    if ((g_ok || (!all_params && !p->identifiable[ig])) && (t_ok || (!all_params && !p->identifiable[it])))
      return j;
  }
  return -1;
}

/* The unresolvable rule: the fastest fitted term on its lower bound and named in a warning, no
 * confident fast tau, the slow term's tau (and stress amplitude g_2 C10) recovered. */
static void check_unresolvable(const hard_case *hc, const deap_params *p, double lo) {
  for (int k = 0; k < p->material.n_prony; k++)
    for (int j = 0; j < hc->truth.n_prony; j++)
      if (hc->truth.tau[j] < lo && p->identifiable[tau_index(p, k)] && p->material.tau[k] < 2 * lo)
        fail_msg("%s: tau_%d = %.4g s reported identifiable near the window bound %.4g s while the "
                 "true %.3g s term is unresolvable", hc->name, k + 1, p->material.tau[k], lo, hc->truth.tau[j]);
  const int it1 = tau_index(p, 0), it2 = tau_index(p, 1);
  if (!p->at_bound[it1]) fail_msg("%s: fastest term tau_1 = %.4g s not at its bound", hc->name, p->material.tau[0]);
  if (!strstr(p->warnings, "tau_1")) fail_msg("%s: no warning names tau_1: %s", hc->name, p->warnings);
  /* conditional on the bound: the unresolved term biases the slow one (by 4% behind a ramp, 15%
   * for the step: more than its standard error, which assumes the model holds; the warning says
   * the constants are conditional on the bound) */
  const double tau2 = hc->truth.tau[hc->truth.n_prony - 1];
  if (!p->identifiable[it2] || !(tu_relerr(p->material.tau[1], tau2) < hc->slow_rel))
    fail_msg("%s: slow term tau_2 = %.5g +- %.3g s, truth %.5g s", hc->name, p->material.tau[1],
             p->std_error[it2], tau2);
  if (!hc->omit_stretch) {
    const double amp = p->material.g[1] * p->material.C10;
    const double amp_true = hc->truth.g[hc->truth.n_prony - 1] * hc->truth.C10;
    if (!(tu_relerr(amp, amp_true) < 0.03))
      fail_msg("%s: slow-term stress amplitude g_2 C10 = %.5g Pa, truth %.5g Pa", hc->name, amp, amp_true);
  }
}

/* The outcome rule: rc 0 or DEAP_ENOCONV; every value finite; every tau inside the window; the
 * exact expected set of flagged parameters, each flagged parameter with a warning text; every
 * fitted term's identifiable parameters match one true term's, and an identifiable C10 (records
 * with stretch) the truth's (within the tolerance or 3 standard errors); noise-free data: every
 * true term and C10 recovered to the tolerance, flagged or not. Returns the number of flagged
 * parameters. */
static int check_hard_case(const hard_case *hc, const deap_record *rec, const deap_params *p, int rc) {
  if (rc != 0 && rc != DEAP_ENOCONV) fail_msg("%s: rc %d", hc->name, rc);
  assert_all_finite(p, !hc->omit_stretch, hc->name);
  double lo, hi;
  deap__prony_window(rec, &lo, &hi);
  char flags[512];
  int flagged = 0, matched[DEAP_MAX_PRONY] = {0};
  for (size_t i = 0; i < p->n_fit_params; i++) flagged += !p->identifiable[i];
  if (strcmp(flag_set(p, flags, sizeof flags), hc->flags))
    fail_msg("%s: flagged {%s}, expected {%s}; warnings: %s", hc->name, flags, hc->flags, p->warnings);
  if (flagged && !p->warnings[0]) fail_msg("%s: %d parameters flagged without a warning", hc->name, flagged);
  for (int k = 0; k < p->material.n_prony; k++) {
    const double tau = p->material.tau[k];
    if (!(tau >= lo * (1 - 1e-9) && tau <= hi * (1 + 1e-9)))
      fail_msg("%s: tau_%d = %g outside the window [%g, %g]", hc->name, k + 1, tau, lo, hi);
  }
  if (hc->unresolvable) {
    check_unresolvable(hc, p, lo);
    return flagged;
  }
  for (int k = 0; k < p->material.n_prony; k++) {
    const int ig = g_index(p, k), it = tau_index(p, k);
    if (!p->identifiable[ig] && !p->identifiable[it]) continue;
    const int found = matching_term(hc, p, k, 0, matched);
    if (found < 0)
      fail_msg("%s: term %d (g %.6g +- %.3g, tau %.6g +- %.3g s) reported identifiable but matches no "
               "true term; warnings: %s", hc->name, k + 1, p->material.g[k], p->std_error[ig],
               p->material.tau[k], p->std_error[it], p->warnings);
    matched[found] = 1;
  }
  const int ic = hc->omit_stretch ? -1 : param_index(p, "C10");
  if (!hc->omit_stretch) assert_true(ic >= 0);
  if (ic >= 0 && p->identifiable[ic] && !within(p->material.C10, hc->truth.C10, p->std_error[ic], hc->rel))
    fail_msg("%s: C10 %.6g +- %.3g reported identifiable, truth %.6g", hc->name, p->material.C10,
             p->std_error[ic], hc->truth.C10);
  if (hc->noise == 0) {
    int exact[DEAP_MAX_PRONY] = {0}, n_exact = 0;
    for (int k = 0; k < p->material.n_prony; k++) {
      const int j = matching_term(hc, p, k, 1, exact);
      if (j >= 0) exact[j] = 1, n_exact++;
    }
    if (n_exact != hc->truth.n_prony)
      fail_msg("%s: noise-free data, only %d of %d true terms recovered to %g", hc->name, n_exact,
               hc->truth.n_prony, hc->rel);
    if (ic >= 0 && !(tu_relerr(p->material.C10, hc->truth.C10) <= hc->rel))
      fail_msg("%s: noise-free data, C10 %.8g, truth %.8g", hc->name, p->material.C10, hc->truth.C10);
  }
  return flagged;
}

static void run_hard_case(const hard_case *hc) {
  deap_synth_options so = relaxation_protocol(hc->ramp_time, hc->hold_time, hc->n_points, hc->noise, 42, hc->omit_stretch);
  deap_record *rec = synth_or_fail(&hc->truth, &so);
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = hc->K;
  deap_params *p = params_new();
  deap_error err;
  const deap_record *rs[1] = {rec};
  const int rc = deap_fit(rs, 1, &fo, p, &err);
  double lo, hi;
  deap__prony_window(rec, &lo, &hi);
  printf("%s (window [%.3g, %.3g] s): rc %d", hc->name, lo, hi, rc);
  for (int k = 0; k < p->material.n_prony; k++)
    printf("; g_%d %.5g%s tau_%d %.5g%s", k + 1, p->material.g[k], p->identifiable[g_index(p, k)] ? "" : "(flag)",
           k + 1, p->material.tau[k], p->identifiable[tau_index(p, k)] ? "" : (p->at_bound[tau_index(p, k)] ? "(bound)" : "(flag)"));
  if (!hc->omit_stretch)
    printf("; C10 %.6g%s", p->material.C10, p->identifiable[0] ? "" : "(flag)");
  if (hc->unresolvable && !hc->omit_stretch)
    printf("; slow-term stress amplitude g_2 C10 %.5g (truth %.5g), C10 (1 - g_1) %.5g (truth %.5g)",
           p->material.g[1] * p->material.C10, hc->truth.g[1] * hc->truth.C10,
           (1 - p->material.g[0]) * p->material.C10, (1 - hc->truth.g[0]) * hc->truth.C10);
  const int flagged = check_hard_case(hc, rec, p, rc);
  printf("; %d flagged; warnings: %.300s\n", flagged, p->warnings[0] ? p->warnings : "(none)");
  free(p);
  deap_record_free(rec);
}

/* A 2-term truth fitted with 2 terms in four variants: ramp + hold or ideal step, noise-free or
 * 0.2% noise (1 s ramp, 800 rows). */
static void run_hard_grid(const char *label, const deap_material *m, double hold_time, const char *flags) {
  for (int omit = 0; omit < 2; omit++)
    for (int noisy = 0; noisy < 2; noisy++) {
      char name[96];
      snprintf(name, sizeof name, "%s, %s, %s", label, omit ? "step" : "ramp+hold", noisy ? "0.2% noise" : "noise-free");
      hard_case hc = {.name = name, .truth = *m, .K = 2, .omit_stretch = omit, .ramp_time = 1.0,
                      .hold_time = hold_time, .n_points = 800, .noise = noisy ? 0.002 : 0, .rel = 1e-3,
                      .flags = flags};
      run_hard_case(&hc);
    }
}

static void test_hard_close_time_constants(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.3}, tau[2] = {10.0, 20.0};
  const deap_material m = material_with(2, g, tau);
  run_hard_grid("close taus 10/20 s", &m, 200.0, "g_1 g_2");
}

static void test_hard_one_term_fitted_with_three(void **state) {
  (void)state;
  const double g[1] = {0.5}, tau[1] = {5.0};
  const deap_material m = material_with(1, g, tau);
  for (int omit = 0; omit < 2; omit++) {
    char name[96];
    snprintf(name, sizeof name, "one term (tau 5 s) fitted with three, %s", omit ? "step" : "ramp+hold");
    hard_case hc = {.name = name, .truth = m, .K = 3, .omit_stretch = omit, .ramp_time = 1.0,
                    .hold_time = 100.0, .n_points = 600, .noise = 0.001, .rel = 1e-3,
                    .flags = omit ? "g_2 tau_2 g_3 tau_3" : "g_2 tau_2 g_3 tau_3"};
    run_hard_case(&hc);
  }
}

/* True tau 0.2 s behind a 2 s ramp (window from 2/3 s): the term cannot come back as a confident
 * 0.2 s. Without stretch the same with sampling every 0.5 s (window from 1 s). */
static void test_hard_tau_below_ramp_time(void **state) {
  (void)state;
  const double g[2] = {0.4, 0.2}, tau[2] = {0.2, 20.0};
  const deap_material m = material_with(2, g, tau);
  hard_case hc = {.name = "tau 0.2 s below a 2 s ramp", .truth = m, .K = 2, .ramp_time = 2.0,
                  .hold_time = 200.0, .n_points = 800, .noise = 0.001, .rel = 1e-3, .flags = "tau_1",
                  .unresolvable = 1, .slow_rel = 0.05};
  run_hard_case(&hc);
  hard_case hs = {.name = "tau 0.2 s below the 0.5 s sampling (step)", .truth = m, .K = 2, .omit_stretch = 1,
                  .ramp_time = 2.0, .hold_time = 200.0, .n_points = 401, .noise = 0.001, .rel = 1e-3,
                  .flags = "tau_1", .unresolvable = 1, .slow_rel = 0.2};
  run_hard_case(&hs);
}

static void test_hard_g_inf_zero(void **state) {
  (void)state;
  const double g[2] = {0.45, 0.55}, tau[2] = {3.0, 30.0};
  const deap_material m = material_with(2, g, tau);
  run_hard_grid("g_inf = 0", &m, 300.0, "g_1 g_2");
}

static void test_hard_one_percent_noise(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  for (int omit = 0; omit < 2; omit++) {
    char name[96];
    snprintf(name, sizeof name, "1%% noise, %s", omit ? "step" : "ramp+hold");
    hard_case hc = {.name = name, .truth = m, .K = 2, .omit_stretch = omit, .ramp_time = 1.0,
                    .hold_time = 300.0, .n_points = 800, .noise = 0.01, .rel = 1e-3, .flags = ""};
    run_hard_case(&hc);
  }
}

/* =============================================================================================
 * 3. Automatic term selection: 2-term data with 0.2% noise, 10 seeds, AICc and BIC. */

static void test_auto_terms_picks_two(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  const deap_criterion crit[2] = {DEAP_CRIT_AICC, DEAP_CRIT_BIC};
  const char *crit_name[2] = {"AICc", "BIC"};
  int hits[2] = {0, 0};
  for (int c = 0; c < 2; c++) {
    printf("auto terms, %s, picks per seed:", crit_name[c]);
    for (unsigned long seed = 1; seed <= 10; seed++) {
      deap_synth_options so = relaxation_protocol(1.0, 300.0, 800, 0.002, seed, 0);
      deap_record *rec = synth_or_fail(&m, &so);
      deap_fit_options fo = deap_fit_default_options();
      fo.prony_terms = DEAP_PRONY_AUTO;
      fo.criterion = crit[c];
      deap_params *p = params_new();
      deap_error err;
      const deap_record *rs[1] = {rec};
      const int rc = deap_fit(rs, 1, &fo, p, &err);
      if (rc && rc != DEAP_ENOCONV) fail_msg("seed %lu %s: %s", seed, crit_name[c], err.message);
      assert_all_finite(p, 1, "auto terms");
      printf(" %d", p->material.n_prony);
      if (p->material.n_prony == 2) hits[c]++;
      else printf("(%s)", p->prony_selection);
      free(p);
      deap_record_free(rec);
    }
    printf(" -> %d of 10\n", hits[c]);
  }
  if (hits[0] < 9) fail_msg("AICc picked 2 terms in %d of 10 seeds", hits[0]);
  if (hits[1] < 9) fail_msg("BIC picked 2 terms in %d of 10 seeds", hits[1]);
}

/* The auto search fits several term counts at once on threads; the parameters, the selection
 * text and the log must be the same for 1, 2 and 7 threads (results are taken in K order). */
static void test_auto_terms_thread_count_invariant(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  deap_synth_options so = relaxation_protocol(1.0, 300.0, 800, 0.002, 3, 0);
  deap_record *rec = synth_or_fail(&m, &so);
  const deap_record *rs[1] = {rec};
  const int threads[3] = {1, 2, 7};
  deap_params *p[3];
  char *logs[3];
  size_t log_len[3];
  for (int t = 0; t < 3; t++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = DEAP_PRONY_AUTO;
    fo.threads = threads[t];
    fo.log = open_memstream(&logs[t], &log_len[t]);
    assert_non_null(fo.log);
    p[t] = params_new();
    deap_error err;
    const int rc = deap_fit(rs, 1, &fo, p[t], &err);
    fclose(fo.log);
    if (rc) fail_msg("threads %d: %s", threads[t], err.message);
  }
  for (int t = 1; t < 3; t++) {
    assert_int_equal(p[t]->material.n_prony, p[0]->material.n_prony);
    assert_memory_equal(&p[t]->material, &p[0]->material, sizeof p[0]->material);
    assert_memory_equal(p[t]->covariance, p[0]->covariance, sizeof p[0]->covariance);
    assert_string_equal(p[t]->prony_selection, p[0]->prony_selection);
    assert_int_equal(p[t]->iterations, p[0]->iterations);
    assert_int_equal(log_len[t], log_len[0]);
    assert_memory_equal(logs[t], logs[0], log_len[0]);
  }
  assert_non_null(strstr(logs[0], "K=1:"));
  for (int t = 0; t < 3; t++) {
    free(p[t]);
    free(logs[t]);
  }
  deap_record_free(rec);
}

/* =============================================================================================
 * 4. Joint viscoelastic recovery: tensile (constant rate) + relaxation (ramp + hold) + cyclic
 *    records of a known 3-term material, taus inside the window the records resolve. */

static deap_material joint_truth(void) {
  const double g[3] = {0.25, 0.2, 0.15}, tau[3] = {1.5, 15.0, 120.0};
  deap_material m = material_with(3, g, tau);
  m.slack = DEAP_SLACK_FILM; /* the fit's default model: the cycle goes slack while unloading */
  return m;
}

static void joint_records(const deap_material *m, double noise, unsigned long seed, deap_record *recs[3]) {
  deap_synth_options t = deap_synth_default_options();
  t.protocol = DEAP_PROTO_TENSILE;
  t.stretch_max = 4.0;
  t.rate = 0.05;
  t.n_points = 300;
  t.noise_rel = noise;
  t.seed = seed;
  recs[0] = synth_or_fail(m, &t);
  deap_synth_options r = relaxation_protocol(1.0, 300.0, 1200, noise, seed + 1000, 0);
  recs[1] = synth_or_fail(m, &r);
  deap_synth_options c = deap_synth_default_options();
  c.protocol = DEAP_PROTO_CYCLIC;
  c.stretch_max = 3.0;
  c.rate = 0.1;
  c.n_cycles = 2;
  c.n_points = 400;
  c.noise_rel = noise;
  c.seed = seed + 2000;
  recs[2] = synth_or_fail(m, &c);
}

static const char *joint_names[9] = {"C10", "C20", "C30", "g_1", "tau_1", "g_2", "tau_2", "g_3", "tau_3"};

static void joint_truth_values(const deap_material *m, double v[9]) {
  v[0] = m->C10;
  v[1] = m->C20;
  v[2] = m->C30;
  for (int k = 0; k < 3; k++) {
    v[3 + 2 * k] = m->g[k];
    v[4 + 2 * k] = m->tau[k];
  }
}

static void test_joint_noise_free_recovery(void **state) {
  (void)state;
  const deap_material m = joint_truth();
  deap_record *recs[3];
  joint_records(&m, 0, 1, recs);
  double lo = INFINITY, hi = 0;
  for (int i = 0; i < 3; i++) {
    double a, z;
    deap__prony_window(recs[i], &a, &z);
    lo = fmin(lo, a);
    hi = fmax(hi, z);
  }
  for (int k = 0; k < 3; k++) assert_true(m.tau[k] > 1.5 * lo && m.tau[k] < hi / 1.5);
  double truth[9];
  joint_truth_values(&m, truth);
  int passed = 0;
  char failures[1024] = "";
  for (size_t b = 0; b < N_BACKENDS; b++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.backend = BACKENDS[b];
    fo.prony_terms = 3;
    deap_params *p = params_new();
    deap_error err;
    const double t0 = now_s();
    const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
    const double dt = now_s() - t0;
    if (rc && rc != DEAP_ENOCONV) fail_msg("joint %s: %s", BACKENDS[b], err.message);
    assert_all_finite(p, 1, BACKENDS[b]);
    double worst = 0;
    int worst_i = 0;
    for (int i = 0; i < 9; i++) {
      const int j = param_index(p, joint_names[i]);
      assert_true(j >= 0);
      const double e = tu_relerr(p->value[j], truth[i]);
      if (e > worst) {
        worst = e;
        worst_i = i;
      }
    }
    printf("joint noise-free %-5s (window [%.3g, %.3g] s): rc %d, worst rel err %.2e (%s), %d iterations, %.3f s\n",
           BACKENDS[b], lo, hi, rc, worst, joint_names[worst_i], p->iterations, dt);
    if (worst <= 1e-6) passed++;
    else
      snprintf(failures + strlen(failures), sizeof failures - strlen(failures), " %s: %s rel err %.3g (rc %d);",
               BACKENDS[b], joint_names[worst_i], worst, rc);
    free(p);
  }
  for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
  if (passed < (int)N_BACKENDS)
    fail_msg("joint noise-free recovery to 1e-6 with only %d of %d backends:%s", passed, (int)N_BACKENDS, failures);
}

/* 0.5% noise, 30 seeded replicates: the fraction of 95% intervals covering the truth. Binomial
 * sd at 95% over 30 draws is 4%, so per parameter [0.80, 1.00]; over the 120 pooled intervals of
 * C10 and g_1..g_3 (sd 2%), [0.85, 0.99]. */
static void test_joint_interval_coverage(void **state) {
  (void)state;
  const deap_material m = joint_truth();
  double truth[9];
  joint_truth_values(&m, truth);
  const int reps = 30;
  int cover[9] = {0}, flagged[9] = {0};
  const double t0 = now_s();
  for (int r = 0; r < reps; r++) {
    deap_record *recs[3];
    joint_records(&m, 0.005, 500 + (unsigned long)r, recs);
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 3;
    deap_params *p = params_new();
    deap_error err;
    const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
    if (rc && rc != DEAP_ENOCONV) fail_msg("replicate %d: %s", r, err.message);
    assert_all_finite(p, 1, "coverage replicate");
    for (int i = 0; i < 9; i++) {
      const int j = param_index(p, joint_names[i]);
      if (truth[i] >= p->ci95_low[j] && truth[i] <= p->ci95_high[j]) cover[i]++;
      flagged[i] += !p->identifiable[j];
    }
    free(p);
    for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
  }
  printf("joint coverage over %d replicates (0.5%% noise, %.2f s):", reps, now_s() - t0);
  int pooled = 0;
  for (int i = 0; i < 9; i++) printf(" %s %d/%d (flagged %d)", joint_names[i], cover[i], reps, flagged[i]);
  printf("\n");
  const int judged[4] = {0, 3, 5, 7}; /* C10, g_1, g_2, g_3 */
  for (int q = 0; q < 4; q++) {
    const int i = judged[q];
    pooled += cover[i];
    if (cover[i] < (int)ceil(0.80 * reps))
      fail_msg("%s: 95%% interval covered the truth in %d of %d replicates", joint_names[i], cover[i], reps);
  }
  const double frac = (double)pooled / (4.0 * reps);
  if (frac < 0.85 || frac > 0.99) fail_msg("pooled coverage of C10 and g_k %.3f outside [0.85, 0.99]", frac);
}

/* Exact (zero-residual) data: every backend must report convergence, not DEAP_ENOCONV. */
static void test_zero_residual_fits_converge(void **state) {
  (void)state;
  double t[LZ_N], y[LZ_N];
  lanczos_data(0, t, y);
  deap_record *rec = record_or_fail("lanczos", LZ_N, t, NULL, y);
  for (size_t b = 0; b < N_BACKENDS; b++) {
    int rc;
    deap_params *p = fit_step_record(rec, BACKENDS[b], 3, &rc);
    if (rc || !p->converged)
      fail_msg("lanczos %s: rc %d after %d iterations (%s), cost %g", BACKENDS[b], rc, p->iterations,
               p->termination, p->cost);
    free(p);
  }
  deap_record_free(rec);
  const deap_material m = joint_truth();
  deap_record *recs[3];
  joint_records(&m, 0, 1, recs);
  for (size_t b = 0; b < N_BACKENDS; b++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.backend = BACKENDS[b];
    fo.prony_terms = 3;
    deap_params *p = params_new();
    deap_error err;
    const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
    if (rc || !p->converged)
      fail_msg("joint %s: rc %d after %d iterations (%s), cost %g", BACKENDS[b], rc, p->iterations,
               p->termination, p->cost);
    free(p);
  }
  for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
}

/* =============================================================================================
 * 5. Real VHB 4910 data (Zhao): the 5 single-step relaxation files jointly with 3
 *    loading-unloading files, 3 Prony terms, every file downsampled to about 2000 rows
 *    (max_rows_per_file; 500 under the sanitizer build), then every loading-unloading history
 *    predicted in full with deap_qlv_stress. Gauge length 80 mm, cross-section 22 mm^2. */

#define ZHAO_GAUGE_M 0.080
#define ZHAO_AREA_M2 22e-6

static deap_record *read_zhao(const char *rel, deap_test_kind kind) {
  char buf[1024];
  if (!tu_shared_data(rel, buf, sizeof buf)) fail_msg("%s missing", rel);
  deap_read_options ro = deap_read_default_options();
  ro.kind = kind;
  ro.gauge_length_m = ZHAO_GAUGE_M;
  ro.area_m2 = ZHAO_AREA_M2;
  deap_record *rec = NULL;
  deap_error err;
  if (deap_record_read(buf, &ro, &rec, &err)) fail_msg("%s: %s", rel, err.message);
  return rec;
}

static void test_real_relaxation_plus_loading_unloading(void **state) {
  (void)state;
  char buf[1024];
  if (!tu_shared_data("vhb4910-zhao/single-step-relaxation", buf, sizeof buf) ||
      !tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading", buf, sizeof buf))
  {
    print_message("skipped: DEAP_SHARED_DIR/data/vhb4910-zhao absent: real-data test skipped\n");
    skip();
    return;
  }
  static const char *relax[5] = {"1d5.csv", "2d0.csv", "3d0.csv", "4d0.csv", "6d0.csv"};
  static const char *lu[8] = {"0d01_1d5.csv", "0d01_2d0.csv", "0d03_1d5_1.csv", "0d03_2d0_1.csv",
                              "0d03_2d5.csv", "0d05_1d5_1.csv", "0d05_2d0.csv", "0d05_2d5_2.csv"};
  static const int lu_fitted[3] = {1, 4, 6}; /* 0d01_2d0, 0d03_2d5, 0d05_2d0 */
  deap_record *recs[13];
  char rel[256];
  double t0 = now_s();
  for (int i = 0; i < 5; i++) {
    snprintf(rel, sizeof rel, "vhb4910-zhao/single-step-relaxation/%s", relax[i]);
    recs[i] = read_zhao(rel, DEAP_TEST_RELAXATION);
  }
  for (int i = 0; i < 8; i++) {
    snprintf(rel, sizeof rel, "vhb4910-zhao/uniaxial-loading-unloading/%s", lu[i]);
    recs[5 + i] = read_zhao(rel, DEAP_TEST_TENSILE);
  }
  const double t_read = now_s() - t0;
  const deap_record *fit_recs[8];
  for (int i = 0; i < 5; i++) fit_recs[i] = recs[i];
  for (int i = 0; i < 3; i++) fit_recs[5 + i] = recs[5 + lu_fitted[i]];
  double lo = INFINITY, hi = 0;
  for (int i = 0; i < 8; i++) {
    double a, z;
    deap__prony_window(fit_recs[i], &a, &z);
    lo = fmin(lo, a);
    hi = fmax(hi, z);
  }
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 3;
  fo.max_rows_per_file = tu_sanitized() ? 500 : 2000;
  deap_params *p = params_new();
  deap_error err;
  t0 = now_s();
  const int rc = deap_fit(fit_recs, 8, &fo, p, &err);
  const double t_fit = now_s() - t0;
  if (rc && rc != DEAP_ENOCONV) fail_msg("real joint fit: %s", err.message);
  assert_all_finite(p, 1, "real joint fit");
  const deap_material *m = &p->material;
  printf("real data: 5 relaxation + 3 loading-unloading files (0d01_2d0, 0d03_2d5, 0d05_2d0), "
         "3 Prony terms, max_rows_per_file %zu; read %.2f s, fit %.2f s, rc %d (%s)\n",
         fo.max_rows_per_file, t_read, t_fit, rc, p->termination);
  printf("  C10 %.6g C20 %.6g C30 %.6g Pa, g_inf %.4g, window [%.4g, %.4g] s\n", m->C10, m->C20, m->C30,
         deap_material_g_inf(m), lo, hi);
  for (int k = 0; k < m->n_prony; k++)
    printf("  g_%d %.5g +- %.2g tau_%d %.5g +- %.2g s%s\n", k + 1, m->g[k], p->stderr_g[k], k + 1, m->tau[k],
           p->stderr_tau[k], p->at_bound[tau_index(p, k)] ? " (at bound)" : "");
  printf("  warnings: %s\n", p->warnings[0] ? p->warnings : "(none)");
  /* not the degenerate optimum (tau_1 = 2 ms, g_1 = 0.99, C10 = 4 MPa) */
  if (!(m->tau[0] >= lo * (1 - 1e-9)))
    fail_msg("tau_1 = %.4g s below the window minimum %.4g s", m->tau[0], lo);
  if (m->tau[0] < 0.01 && m->g[0] > 0.9) fail_msg("degenerate optimum: tau_1 %.3g s, g_1 %.3g", m->tau[0], m->g[0]);
  printf("  prediction of every loading-unloading file (full history, deap_qlv_stress):\n");
  printf("  | file | rows | fitted | peak stress (kPa) | RMS error (kPa) | RMS / peak |\n");
  double worst = 0;
  for (int i = 0; i < 8; i++) {
    const deap_record *r = recs[5 + i];
    double *pred = malloc(r->n * sizeof *pred);
    assert_non_null(pred);
    assert_int_equal(deap_qlv_stress(m, r->mode, r->time, r->stretch, r->n, pred, NULL), 0);
    double ss = 0, peak = 0;
    for (size_t j = 0; j < r->n; j++) {
      if (!isfinite(pred[j])) fail_msg("%s: prediction not finite at row %zu", lu[i], j);
      ss += (pred[j] - r->stress[j]) * (pred[j] - r->stress[j]);
      peak = fmax(peak, r->stress[j]);
    }
    const double rms = sqrt(ss / (double)r->n), frac = rms / peak;
    const int fitted = i == 1 || i == 4 || i == 6;
    printf("  | %s | %zu | %s | %.2f | %.3f | %.2f%% |\n", lu[i], r->n, fitted ? "yes" : "no", 1e-3 * peak,
           1e-3 * rms, 100 * frac);
    worst = fmax(worst, frac);
    free(pred);
    if (!(frac < 0.11)) fail_msg("%s: RMS error %.2f%% of peak stress (limit 11%%)", lu[i], 100 * frac);
  }
  printf("  worst %.2f%% of peak\n", 100 * worst);
  free(p);
  for (int i = 0; i < 13; i++) deap_record_free(recs[i]);
}

/* =============================================================================================
 * 6. Robustness (issue 13): a step record (no stretch column) with tensile and cyclic records at a
 * fixed K (the elastic start uses the records with stretch only), a cancelled fit, the n_starts
 * ceiling, the row-cap floor and the one-row-after-peak selection. */

static void test_step_record_with_stretch_records_fixed_K(void **state) {
  (void)state;
  const deap_material m = joint_truth();
  deap_record *recs[3];
  joint_records(&m, 0, 1, recs);
  deap_record_free(recs[1]);
  deap_synth_options r = relaxation_protocol(1.0, 300.0, 1200, 0, 1001, 1); /* ideal step */
  recs[1] = synth_or_fail(&m, &r);
  assert_null(recs[1]->stretch);
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 3;
  deap_params *p = params_new();
  deap_error err;
  const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
  if (rc) fail_msg("step + stretch records, K = 3: rc %d (%s)", rc, err.message);
  double truth[9];
  joint_truth_values(&m, truth);
  for (int i = 0; i < 9; i++) {
    const int j = param_index(p, joint_names[i]);
    assert_true(j >= 0);
    TU_ASSERT_REL(p->value[j], truth[i], 1e-6, joint_names[i]);
  }
  /* the step record's own sigma0 is fitted too */
  assert_true(param_index(p, "sigma0_2") >= 0);
  free(p);
  for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
}

static int cancel_at_once(const char *stage, double fraction, void *user) {
  (void)stage;
  (void)fraction;
  ++*(int *)user;
  return 1;
}

static void test_cancel_starts_rows_limits(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  deap_synth_options so = relaxation_protocol(1.0, 300.0, 800, 0.002, 3, 0);
  deap_record *rec = synth_or_fail(&m, &so);
  const deap_record *rs[1] = {rec};
  deap_params *p = params_new();
  deap_error err;
  deap_fit_options fo = deap_fit_default_options();
  int calls = 0;
  fo.progress = cancel_at_once;
  fo.progress_data = &calls;
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), DEAP_ECANCELED);
  assert_int_equal(calls, 1);
  fo = deap_fit_default_options();
  fo.n_starts = DEAP_MAX_STARTS + 1;
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "n_starts"));
  /* a row cap below the floor is refused in the library's terms; 0 and the floor work */
  for (size_t cap = 0; cap <= DEAP_MIN_ROWS_PER_FILE + 2; cap++) {
    fo = deap_fit_default_options();
    fo.prony_terms = 1;
    fo.max_rows_per_file = cap;
    const int rc = deap_fit(rs, 1, &fo, p, &err);
    if (cap > 0 && cap < DEAP_MIN_ROWS_PER_FILE) {
      assert_int_equal(rc, DEAP_EINVAL);
      assert_non_null(strstr(err.message, "max_rows_per_file"));
    } else if (rc && rc != DEAP_ENOCONV && rc != DEAP_EDATA) {
      fail_msg("cap %zu: rc %d (%s)", cap, rc, err.message);
    } else if (cap == 0) {
      assert_int_equal(p->inputs[0].rows_used, rec->n);
    }
  }
  free(p);
  deap_record_free(rec);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lanczos_full_precision_every_backend),
      cmocka_unit_test(test_lanczos_6_digits_is_ls_optimum),
      cmocka_unit_test(test_lanczos_5_digits_is_ls_optimum),
      cmocka_unit_test(test_hard_close_time_constants),
      cmocka_unit_test(test_hard_one_term_fitted_with_three),
      cmocka_unit_test(test_hard_tau_below_ramp_time),
      cmocka_unit_test(test_hard_g_inf_zero),
      cmocka_unit_test(test_hard_one_percent_noise),
      cmocka_unit_test(test_auto_terms_picks_two),
      cmocka_unit_test(test_auto_terms_thread_count_invariant),
      cmocka_unit_test(test_joint_noise_free_recovery),
      cmocka_unit_test(test_joint_interval_coverage),
      cmocka_unit_test(test_zero_residual_fits_converge),
      cmocka_unit_test(test_real_relaxation_plus_loading_unloading),
      cmocka_unit_test(test_step_record_with_stretch_records_fixed_K),
      cmocka_unit_test(test_cancel_starts_rows_limits),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
