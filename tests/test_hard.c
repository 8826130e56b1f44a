/* Hard cases of the fit (issue 11): each case states the behaviour it must show, a correct answer
 * or a clear diagnosis, never NaN, a crash or a confident wrong number. The oracle of each case
 * is the generating material (synthetic data with known noise), a closed-form optimum, or, for
 * the real pair, the eligibility rule itself re-checked from the reported flags.
 *
 * The cases are one table (cases[] at the end): name, the behaviour it must show (one sentence),
 * function. Each prints one line
 *   hard-case NAME | BEHAVIOUR | OUTCOME
 * with OUTCOME "passed: what it showed", "FAILED" or "skipped: why"; tools/bench_all.sh lists
 * those lines (of this test and of test_hard_sim, same format) in BENCHMARKS.md. */
#include "testutil.h"
#include "deapfit/fit.h"
#include "deapfit/lsq.h"
#include "deapfit/params.h"
#include "deapfit/synth.h"
#include "fit_internal.h"
#include "params_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* One case of the table and what it showed (the outcome line's last field). */
typedef struct hard_run {
  const char *name;
  const char *behaviour;
  void (*run)(struct hard_run *h);
  char outcome[256];
  double t_start; /* s, timespec_get */
} hard_run;

static double now_s(void) {
  struct timespec ts;
  timespec_get(&ts, TIME_UTC);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The case's outcome: "passed: " and the text. */
static void passed(hard_run *h, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  char text[sizeof h->outcome - 16];
  vsnprintf(text, sizeof text, fmt, ap);
  va_end(ap);
  snprintf(h->outcome, sizeof h->outcome, "passed: %s", text);
}

static deap_record *synth(const deap_material *m, const deap_synth_options *o) {
  deap_record *rec = NULL;
  deap_error err;
  if (deap_synth(m, o, &rec, &err)) fail_msg("synth: %s", err.message);
  return rec;
}

/* Every reported value and standard error is a number or flagged: never a NaN beside a
 * confident flag. */
static void assert_no_confident_nan(const deap_params *p) {
  for (size_t a = 0; a < p->n_fit_params; a++) {
    if (!isfinite(p->value[a])) fail_msg("%s = %g", p->names[a], p->value[a]);
    if (p->identifiable[a] && !isfinite(p->std_error[a]))
      fail_msg("%s identifiable with standard error %g", p->names[a], p->std_error[a]);
  }
}

static int find(const deap_params *p, const char *name) {
  for (size_t a = 0; a < p->n_fit_params; a++)
    if (!strcmp(p->names[a], name)) return (int)a;
  fail_msg("no parameter %s", name);
  return -1;
}

static int fit(deap_record **recs, size_t n, deap_fit_options *fo, deap_params *p) {
  deap_error err;
  deap_error_clear(&err);
  const int rc = deap_fit((const deap_record *const *)recs, n, fo, p, &err);
  if (rc && rc != DEAP_ENOCONV) print_message("fit: %s\n", err.message);
  return rc;
}

/* Small-strain-only tensile data (stretch <= 1.03): C10 to 2 %, C20 and C30 flagged. */
static void hard_small_strain(hard_run *h) {
  const deap_material m = {.C10 = 3e4, .C20 = 500, .C30 = 10};
  deap_synth_options o = deap_synth_default_options();
  o.stretch_max = 1.03;
  o.n_points = 400;
  o.noise_rel = 1e-3;
  deap_record *r = synth(&m, &o);
  deap_params *p = deap_params_alloc();
  deap_fit_options fo = deap_fit_default_options();
  assert_int_equal(fit(&r, 1, &fo, p), 0);
  assert_no_confident_nan(p);
  TU_ASSERT_REL(p->material.C10, m.C10, 0.02, "C10");
  assert_false(p->identifiable[find(p, "C20")]);
  assert_false(p->identifiable[find(p, "C30")]);
  passed(h, "C10 %.2g %% from the truth, C20 and C30 flagged",
         100 * tu_relerr(p->material.C10, m.C10));
  deap_params_free(p);
  deap_record_free(r);
}

/* The curve of r written to dir/name as "stretch,stress [unit]" with the stress divided by
 * unit_Pa (%.17g: exact round trip), read back as a tensile file. */
static deap_record *via_file(const deap_record *r, const char *dir, const char *unit,
                             double unit_Pa) {
  char path[512];
  snprintf(path, sizeof path, "%s/stress_%s.csv", dir, unit);
  FILE *f = fopen(path, "w");
  if (!f) fail_msg("cannot write %s", path);
  fprintf(f, "stretch,stress [%s]\n", unit);
  for (size_t i = 0; i < r->n; i++)
    fprintf(f, "%.17g,%.17g\n", r->stretch[i], r->stress[i] / unit_Pa);
  fclose(f);
  deap_read_options ro = deap_read_default_options();
  ro.kind = DEAP_TEST_TENSILE;
  return tu_read_record(path, &ro);
}

/* Stretch up to 8, noise-free (a zero-residual fit), with the stress numbers at GPa scale (a
 * 1 GPa material in Pa: stresses of 3e10), at VHB scale in Pa (C10 = 30 kPa, stresses to 8e5)
 * and that film's stress written in GPa (C10 = 3e-5, stresses to 8e-4); then the film's curve
 * as files with a "stress [Pa]" and a "stress [GPa]" column: the constants to 1e-6 at every
 * scale and from either file, a zero cost, no NaN. */
static void hard_stretch8_scales(hard_run *h) {
  const double scales[3] = {1e9 / 3e4, 1.0, 1e-9};
  char *dir = tu_tempdir();
  if (!dir) fail_msg("no temporary directory");
  double worst = 0;
  for (int s = 0; s < 5; s++) {
    const double k = s < 3 ? scales[s] : 1.0;
    const deap_material m = {.C10 = 3e4 * k, .C20 = -200 * k, .C30 = 4 * k};
    deap_synth_options o = deap_synth_default_options();
    o.stretch_max = 8.0;
    o.n_points = 300;
    deap_record *r = synth(&m, &o);
    if (s >= 3) {
      deap_record *rf = via_file(r, dir, s == 3 ? "Pa" : "GPa", s == 3 ? 1.0 : 1e9);
      deap_record_free(r);
      r = rf;
    }
    deap_params *p = deap_params_alloc();
    deap_fit_options fo = deap_fit_default_options();
    assert_int_equal(fit(&r, 1, &fo, p), 0);
    assert_no_confident_nan(p);
    TU_ASSERT_REL(p->material.C10, m.C10, 1e-6, "C10");
    TU_ASSERT_REL(p->material.C20, m.C20, 1e-6, "C20");
    TU_ASSERT_REL(p->material.C30, m.C30, 1e-6, "C30");
    assert_true(p->rms_Pa <= 1e-8 * fabs(m.C10) * 100);
    worst = fmax(worst,
                 fmax(tu_relerr(p->material.C10, m.C10),
                      fmax(tu_relerr(p->material.C20, m.C20), tu_relerr(p->material.C30, m.C30))));
    deap_params_free(p);
    deap_record_free(r);
  }
  tu_rmtree(dir);
  free(dir);
  passed(h,
         "C10 = 1e9, 3e4 and 3e-5 Pa, and the film's files in Pa and in GPa: worst relative "
         "error %.1g, no NaN",
         worst);
}

/* Full relaxation (g_inf = 0, a parameter on its bound), noise-free and with 0.1 % noise: g_inf
 * on its bound with the diagnosis "g_inf = 0 (on its bound)" for exact data; with noise, that
 * diagnosis or an interval that reaches 0: never a confident non-zero g_inf. */
static void hard_g_inf_at_bound(hard_run *h) {
  const deap_material m = {.C10 = 2e4, .n_prony = 2, .g = {0.6, 0.4}, .tau = {2.0, 30.0}};
  char shown[2][96];
  for (int noisy = 0; noisy < 2; noisy++) {
    deap_synth_options o = deap_synth_default_options();
    o.protocol = DEAP_PROTO_RELAXATION;
    o.stretch_max = 2.0;
    o.ramp_time = 0.5;
    o.hold_time = 300;
    o.n_points = 600;
    o.noise_rel = noisy ? 1e-3 : 0;
    o.seed = 3;
    deap_record *r = synth(&m, &o);
    deap_params *p = deap_params_alloc();
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 2;
    assert_int_equal(fit(&r, 1, &fo, p), 0);
    assert_no_confident_nan(p);
    const double gi = deap_material_g_inf(&p->material);
    const int flagged = strstr(p->warnings, "g_inf = 0 (on its bound)") != NULL;
    if (!(gi < (noisy ? 1e-3 : 1e-9)) || (!noisy && !flagged))
      fail_msg("%s data: g_inf %g +- %g, warnings: %s", noisy ? "noisy" : "exact", gi,
               p->stderr_g_inf, p->warnings);
    if (!flagged && !(gi - 1.96 * p->stderr_g_inf <= 0))
      fail_msg("g_inf %g +- %g, warnings: %s", gi, p->stderr_g_inf, p->warnings);
    snprintf(shown[noisy], sizeof shown[noisy],
             flagged ? "g_inf = %.2g flagged on its bound" : "g_inf = %.2g +- %.2g (reaches 0)", gi,
             p->stderr_g_inf);
    deap_params_free(p);
    deap_record_free(r);
  }
  passed(h, "exact data: %s; 0.1 %% noise: %s", shown[0], shown[1]);
}

/* The term-count search's eligibility rule, re-checked from the reported flags: no Prony term
 * flagged (the fastest on the window's lower bound excepted, which carries its warning) and no
 * two terms on one time constant. */
static void assert_eligible(const deap_params *p) {
  const deap_material *m = &p->material;
  for (int k = 0; k < m->n_prony; k++) {
    char g[16], t[16];
    snprintf(g, sizeof g, "g_%d", k + 1);
    snprintf(t, sizeof t, "tau_%d", k + 1);
    const int ig = find(p, g), it = find(p, t);
    const int fastest_on_lo = k == 0 && p->at_bound[it] && strstr(p->warnings, "lower bound");
    if (!fastest_on_lo && (!p->identifiable[ig] || !p->identifiable[it]))
      fail_msg("K=%d chosen with %s flagged (%s)", m->n_prony, p->identifiable[ig] ? t : g,
               p->prony_selection);
    if (k > 0 && fabs(log(m->tau[k] / m->tau[k - 1])) < 1e-3)
      fail_msg("tau_%d = tau_%d = %g s", k, k + 1, m->tau[k]);
  }
}

/* Time constants outside the data window (a 1e5 s term in a 200 s hold): the search does not
 * answer with a flagged term, and nothing beyond the window is reported as identified. */
static void hard_tau_outside_window(hard_run *h) {
  const deap_material m = {.C10 = 2e4, .n_prony = 2, .g = {0.3, 0.3}, .tau = {5.0, 1e5}};
  deap_record *r[2];
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_RELAXATION;
  o.stretch_max = 2.0;
  o.ramp_time = 0.5;
  o.hold_time = 200;
  o.n_points = 500;
  o.noise_rel = 2e-3;
  o.seed = 5;
  r[0] = synth(&m, &o);
  o.stretch_max = 2.5;
  o.seed = 6;
  r[1] = synth(&m, &o);
  deap_params *p = deap_params_alloc();
  deap_fit_options fo = deap_fit_default_options();
  fo.prediction_error = 0;
  assert_int_equal(fit(r, 2, &fo, p), 0);
  assert_no_confident_nan(p);
  assert_eligible(p);
  for (int k = 0; k < p->material.n_prony; k++)
    if (p->material.tau[k] > 10 * o.hold_time) {
      char t[16];
      snprintf(t, sizeof t, "tau_%d", k + 1);
      assert_false(p->identifiable[find(p, t)]);
    }
  passed(h, "K=%d chosen, slowest tau %.3g s, no flagged term", p->material.n_prony,
         p->material.tau[p->material.n_prony - 1]);
  deap_params_free(p);
  deap_record_free(r[0]);
  deap_record_free(r[1]);
}

/* Lanczos's sum of exponentials (0.0951 e^-t + 0.8607 e^-3t + 1.5576 e^-5t, Lanczos, Applied
 * Analysis, 1956, as quoted by Istratov & Vyvenko, Rev. Sci. Instrum. 70 (1999) 1233; not
 * checked against the primary text), as an ideal-step relaxation, noise-free: the fit
 * reproduces the curve to 1e-6 of its peak, with no NaN; the 3-term answer is either the truth
 * (taus to 5 %) or flagged. */
static void hard_lanczos(hard_run *h) {
  const double a[3] = {1.5576, 0.8607, 0.0951}, rate[3] = {5, 3, 1}, top = 2.6;
  deap_material m = {.C10 = 1e4, .n_prony = 3};
  for (int k = 0; k < 3; k++) m.g[k] = a[k] / top, m.tau[k] = 1.0 / rate[k];
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_RELAXATION;
  o.omit_stretch = 1;
  o.stretch_max = 2.0;
  o.hold_time = 1.2;
  o.n_points = 200;
  deap_record *r = synth(&m, &o);
  deap_params *p = deap_params_alloc();
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 3;
  const int rc = fit(&r, 1, &fo, p);
  assert_true(rc == 0 || rc == DEAP_ENOCONV);
  assert_no_confident_nan(p);
  double peak = 0;
  for (size_t i = 0; i < r->n; i++) peak = fmax(peak, fabs(r->stress[i]));
  if (!(p->rms_Pa <= 1e-6 * peak)) fail_msg("rms %g Pa of peak %g Pa", p->rms_Pa, peak);
  int n_id = 0;
  for (int k = 0; k < 3; k++) {
    char t[16];
    snprintf(t, sizeof t, "tau_%d", k + 1);
    const int it = find(p, t);
    if (p->identifiable[it] && !(tu_relerr(p->material.tau[k], m.tau[k]) <= 0.05))
      fail_msg("%s = %g s reported identified, truth %g s", t, p->material.tau[k], m.tau[k]);
    n_id += p->identifiable[it];
  }
  passed(h, "rms %.2g of the peak, %d of 3 time constants identified (to 5 %%), %s",
         p->rms_Pa / peak, n_id, rc ? "not converged (stated)" : "converged");
  deap_params_free(p);
  deap_record_free(r);
}

/* An unloading branch whose stress goes negative near zero force (a QLV cycle without slack,
 * the negative part as measured, 0.1 % noise): fitted with the model that allows it (slack none)
 * and with the default slack film (which cannot go negative, so those rows stay misfit), the
 * constants to the truth (C10 1 %, g_1 2 %, tau_1 5 %) and finite numbers; R^2 > 0.999 and
 * > 0.9. */
static void hard_negative_unloading(hard_run *h) {
  const deap_material m = {
      .C10 = 2e4, .n_prony = 1, .g = {0.5}, .tau = {10.0}, .slack = DEAP_SLACK_NONE};
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_CYCLIC;
  o.stretch_max = 2.5;
  o.rate = 0.1;
  o.n_points = 400;
  o.noise_rel = 1e-3;
  deap_record *r = synth(&m, &o);
  double smin = 0, smax = 0;
  for (size_t i = 0; i < r->n; i++)
    smin = fmin(smin, r->stress[i]), smax = fmax(smax, r->stress[i]);
  if (!(smin < -0.1 * smax))
    fail_msg("min stress %g Pa of peak %g Pa: no negative branch", smin, smax);
  double r2[2];
  for (int film = 0; film < 2; film++) {
    deap_params *p = deap_params_alloc();
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 1;
    if (!film) fo.slack = DEAP_SLACK_NONE;
    assert_int_equal(fit(&r, 1, &fo, p), 0);
    assert_no_confident_nan(p);
    TU_ASSERT_REL(p->material.C10, m.C10, 0.01, "C10");
    TU_ASSERT_REL(p->material.g[0], m.g[0], 0.02, "g_1");
    TU_ASSERT_REL(p->material.tau[0], m.tau[0], 0.05, "tau_1");
    r2[film] = p->r2;
    if (!(p->r2 > (film ? 0.9 : 0.999)))
      fail_msg("slack %s: R^2 = %.6f", film ? "film" : "none", p->r2);
    deap_params_free(p);
  }
  deap_record_free(r);
  passed(h,
         "min stress %.3g Pa; constants to the truth, R^2 = %.6f (slack none), %.4f (slack "
         "film), finite numbers",
         smin, r2[0], r2[1]);
}

/* The real pairs (../shared/data, skipped when absent): the term-count search answers with an
 * eligible model. */
static void hard_real_pairs(hard_run *h) {
  static const char *pairs[3][2] = {{"0d03_2d5", "3d0"}, {"0d01_2d0", "2d0"}, {"0d05_2d0", "6d0"}};
  const int n_pairs = tu_sanitized() ? 1 : 3;
  char chosen[160] = "";
  for (int i = 0; i < n_pairs; i++) {
    char rel[2][160], path[2][600];
    snprintf(rel[0], sizeof rel[0], "vhb4910-zhao/uniaxial-loading-unloading/%s.csv", pairs[i][0]);
    snprintf(rel[1], sizeof rel[1], "vhb4910-zhao/single-step-relaxation/%s.csv", pairs[i][1]);
    deap_record *r[2] = {NULL, NULL};
    for (int f = 0; f < 2; f++) {
      if (!tu_shared_data(rel[f], path[f], sizeof path[f])) {
        print_message("skipped: ../shared/data/%s is absent\n", rel[f]);
        snprintf(h->outcome, sizeof h->outcome, "skipped: ../shared/data is absent");
        skip();
      }
      deap_read_options ro = deap_read_default_options();
      ro.kind = f ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE;
      ro.gauge_length_m = 0.080;
      ro.area_m2 = 22e-6;
      deap_error err;
      if (deap_record_read(path[f], &ro, &r[f], &err)) fail_msg("%s: %s", path[f], err.message);
    }
    deap_params *p = deap_params_alloc();
    deap_fit_options fo = deap_fit_default_options();
    fo.prediction_error = 0;
    assert_int_equal(fit(r, 2, &fo, p), 0);
    assert_no_confident_nan(p);
    assert_eligible(p);
    /* every pair's AICc falls by thousands from K=2 to K=3 with the fastest term on the window's
     * lower bound: a search that sets that term aside answers with too few terms */
    if (p->material.n_prony < 3) fail_msg("K=%d: %s", p->material.n_prony, p->prony_selection);
    /* chosen as eligible, not as the fallback when every count was set aside */
    if (strstr(p->prony_selection, "no count was eligible")) fail_msg("%s", p->prony_selection);
    print_message("%s + %s: %s\n", pairs[i][0], pairs[i][1], p->prony_selection);
    size_t len = strlen(chosen);
    snprintf(chosen + len, sizeof chosen - len, "%s%s + %s K=%d", i ? ", " : "", pairs[i][0],
             pairs[i][1], p->material.n_prony);
    deap_params_free(p);
    deap_record_free(r[0]);
    deap_record_free(r[1]);
  }
  passed(h, "%s, every term eligible", chosen);
}

/* ---- zero-residual fits ------------------------------------------------------------------ */

/* Every reported number of an exact fit: values, standard errors, covariance and correlation
 * finite (zero where the data fix a value exactly), and the residual statistics finite. */
static void assert_exact_report(const deap_params *p, const char *what) {
  assert_no_confident_nan(p);
  const size_t np = p->n_fit_params;
  if (!(p->residual_variance >= 0 && isfinite(p->residual_variance) && isfinite(p->rms_Pa) &&
        isfinite(p->r2)))
    fail_msg("%s: residual variance %g, rms %g Pa, R^2 %g", what, p->residual_variance, p->rms_Pa,
             p->r2);
  assert_true(p->has_covariance);
  for (size_t a = 0; a < np; a++) {
    if (!isfinite(p->std_error[a])) fail_msg("%s: sd(%s) = %g", what, p->names[a], p->std_error[a]);
    for (size_t b = 0; b < np; b++)
      if (!isfinite(p->covariance[a * MAX_P + b]) || !isfinite(p->correlation[a * MAX_P + b]))
        fail_msg("%s: cov(%s, %s) = %g, correlation %g", what, p->names[a], p->names[b],
                 p->covariance[a * MAX_P + b], p->correlation[a * MAX_P + b]);
  }
  if (p->material.n_prony > 0 && !isfinite(p->stderr_g_inf))
    fail_msg("%s: sd(g_inf) = %g", what, p->stderr_g_inf);
}

/* Exact synthetic data (no noise), a Yeoh tensile record, a one-term QLV cycle and a two-term
 * relaxation (ramp and hold), each fitted by every backend: converged (status 0) to the
 * generating constants (1e-6), with no NaN anywhere in the report. */
static void hard_zero_residual(hard_run *h) {
  enum { N_MODELS = 3 };
  static const char *label[N_MODELS] = {"Yeoh", "QLV K=1 cycle", "QLV K=2 relaxation"};
  const deap_material mats[N_MODELS] = {
      {.C10 = 3e4, .C20 = -200, .C30 = 4},
      {.C10 = 2e4, .C20 = -100, .C30 = 2, .n_prony = 1, .g = {0.4}, .tau = {5.0}},
      {.C10 = 2e4, .C20 = -100, .C30 = 2, .n_prony = 2, .g = {0.3, 0.2}, .tau = {2.0, 40.0}}};
  deap_record *recs[N_MODELS];
  for (int i = 0; i < N_MODELS; i++) {
    deap_synth_options o = deap_synth_default_options();
    o.protocol = i == 0 ? DEAP_PROTO_TENSILE : i == 1 ? DEAP_PROTO_CYCLIC : DEAP_PROTO_RELAXATION;
    o.stretch_max = i == 0 ? 4.0 : 3.0;
    o.rate = 0.2;
    o.ramp_time = 1.0;
    o.hold_time = 200;
    o.n_points = i == 2 ? 400 : 200;
    recs[i] = synth(&mats[i], &o);
  }
  double worst = 0;
  for (size_t k = 0; k < tu_n_backends(); k++)
    for (int i = 0; i < N_MODELS; i++) {
      const deap_material *m = &mats[i];
      char what[64];
      snprintf(what, sizeof what, "%s, %s", tu_backends()[k], label[i]);
      deap_params *p = deap_params_alloc();
      deap_fit_options fo = deap_fit_default_options();
      fo.backend = tu_backends()[k];
      fo.prony_terms = m->n_prony;
      deap_error err;
      deap_error_clear(&err);
      const int rc = deap_fit((const deap_record *const *)&recs[i], 1, &fo, p, &err);
      if (rc) fail_msg("%s: status %d (%s)", what, rc, err.message);
      assert_exact_report(p, what);
      double e[3 + 2 * DEAP_MAX_PRONY] = {tu_relerr(p->material.C10, m->C10),
                                          tu_relerr(p->material.C20, m->C20),
                                          tu_relerr(p->material.C30, m->C30)};
      for (int t = 0; t < m->n_prony; t++) {
        e[3 + 2 * t] = tu_relerr(p->material.g[t], m->g[t]);
        e[4 + 2 * t] = tu_relerr(p->material.tau[t], m->tau[t]);
      }
      for (int j = 0; j < 3 + 2 * m->n_prony; j++) {
        if (!(e[j] <= 1e-6)) fail_msg("%s: relative error %g in parameter %d", what, e[j], j);
        worst = fmax(worst, e[j]);
      }
      deap_params_free(p);
    }
  for (int i = 0; i < N_MODELS; i++) deap_record_free(recs[i]);
  passed(h,
         "%zu backends x {Yeoh, QLV K=1 cycle, QLV K=2 relaxation}: converged, worst relative "
         "error %.1g, no NaN",
         tu_n_backends(), worst);
}

/* ---- starting points that produce NaN ----------------------------------------------------- */

/* r1 = ln x + ln 100, r2 = 0.1 (x - 0.01): minimum 0 at x = 0.01; NaN for x < 0, -inf at 0.
 * With user->sqrt_form: r1 = sqrt(x) - 1, r2 = 0.1 (x - 1), minimum at 1, dr1/dx infinite at 0. */
typedef struct nan_problem {
  int sqrt_form;
} nan_problem;

static int nan_residual(const double *x, double *r, void *user) {
  const nan_problem *q = user;
  r[0] = q->sqrt_form ? sqrt(x[0]) - 1 : log(x[0]) + log(100.0);
  r[1] = q->sqrt_form ? 0.1 * (x[0] - 1) : 0.1 * (x[0] - 0.01);
  return 0;
}

static int nan_jacobian(const double *x, double *r, double *J, void *user) {
  const nan_problem *q = user;
  if (r) nan_residual(x, r, user);
  J[0] = q->sqrt_form ? 0.5 / sqrt(x[0]) : 1.0 / x[0];
  J[1] = 0.1;
  return 0;
}

/* One user-supplied start through deap_lsq_solve: it must recover (x_true to 1e-8) or fail with
 * the diagnosis that culprit ("residuals", "Jacobian") is not finite at the initial point, x left
 * as given; never a NaN x. Returns 1 if it recovered. */
static int lsq_from(const char *backend, nan_problem *q, deap_jacobian_kind jac, double x0,
                    double x_true, const char *culprit) {
  deap_lsq_problem pb = {.n_residuals = 2,
                         .n_params = 1,
                         .residual = nan_residual,
                         .jacobian = nan_jacobian,
                         .user_data = q};
  deap_lsq_options lo = deap_lsq_default_options();
  lo.jacobian = jac;
  double x[1] = {x0};
  deap_lsq_summary s;
  deap_error err;
  deap_error_clear(&err);
  const int rc = deap_lsq_solve(backend, &pb, &lo, x, &s, &err);
  if (!isfinite(x[0])) fail_msg("%s from %g: x = %g (status %d)", backend, x0, x[0], rc);
  if (rc) {
    print_message("%s from x = %g: %s\n", backend, x0, err.message);
    if (!strstr(err.message, "not finite") || !strstr(err.message, "initial") ||
        !strstr(err.message, culprit))
      fail_msg("%s from %g: status %d without the diagnosis (%s not finite at the initial point): "
               "%s",
               backend, x0, rc, culprit, err.message);
    if (x[0] != x0) fail_msg("%s from %g: a failed solve moved x to %g", backend, x0, x[0]);
    return 0;
  }
  if (!(tu_relerr(x[0], x_true) <= 1e-8))
    fail_msg("%s from %g: status 0 at x = %.10g, truth %g (%s)", backend, x0, x[0], x_true,
             s.termination);
  return 1;
}

/* User-supplied starts of every backend, analytic and central-difference Jacobians: residuals NaN
 * (x = -1) or -inf (x = 0) at the start are refused with a diagnosis, a first step that lands in
 * the NaN region (x = 1) is rejected and the solve recovers, an infinite Jacobian at the start
 * (sqrt at 0) is refused or recovered from. */
static void hard_nan_start_lsq(hard_run *h) {
  int recovered = 0, refused = 0;
  for (size_t k = 0; k < tu_n_backends(); k++)
    for (int jk = 0; jk < 2; jk++) {
      const char *b = tu_backends()[k];
      const deap_jacobian_kind jac = jk ? DEAP_JAC_CENTRAL : DEAP_JAC_ANALYTIC;
      nan_problem lg = {.sqrt_form = 0}, sq = {.sqrt_form = 1};
      if (lsq_from(b, &lg, jac, -1.0, 0.01, "residuals")) fail_msg("%s: recovered from NaN?", b);
      if (lsq_from(b, &lg, jac, 0.0, 0.01, "residuals")) fail_msg("%s: recovered from -inf?", b);
      refused += 2;
      if (!lsq_from(b, &lg, jac, 1.0, 0.01, ""))
        fail_msg("%s: no recovery from a NaN first step", b);
      recovered++;
      const int ok = lsq_from(b, &sq, jac, 0.0, 1.0, "Jacobian");
      recovered += ok;
      refused += !ok;
    }
  passed(h, "%zu backends x 2 Jacobians: %d starts refused with a diagnosis, %d recovered, no NaN",
         tu_n_backends(), refused, recovered);
}

/* The fit from a perturbed start (fit_internal.h: the starts deap_fit makes are finite by
 * construction, so the perturbation goes in below it): a Yeoh start of NaN or of an overflowing
 * C10 (1e306 Pa: the stress at stretch 3 is finite, its square is not) into the start of a
 * one-term QLV fit (deap__fit_fixed_K), and the same overflowing C10 as the solver's start
 * (deap__solve_from), for every backend. Returns 1 if it recovered (the truth to 1e-6). */
static int fit_from(const char *backend, deap_record *r, const deap_material *truth, int direct,
                    double C10) {
  deap_fit_options fo = deap_fit_default_options();
  fo.backend = backend;
  fo.prony_terms = 1;
  problem pb;
  deap_error err;
  deap_error_clear(&err);
  if (deap__problem_build((const deap_record *const *)&r, 1, &fo, 1, 1, &pb, &err))
    fail_msg("problem: %s", err.message);
  deap__problem_scale(&pb);
  const double Cstart[3] = {C10, 0, 0};
  candidate c = {.K = 1};
  int rc;
  if (direct) {
    deap_material m = *truth;
    m.C10 = C10;
    deap__phys_to_u(&pb, &m, NULL, c.u, 1);
    rc = deap__solve_from(&pb, &fo, c.u, &c.summary, &err);
  } else {
    rc = deap__fit_fixed_K(&pb, &fo, Cstart, &c, &err);
  }
  deap_material m;
  deap__u_to_phys(&pb, c.u, &m, NULL);
  deap__problem_free(&pb);
  if (rc) {
    if (!strstr(err.message, "not finite") || !strstr(err.message, "initial"))
      fail_msg("%s, C10 start %g: status %d without a diagnosis (%s)", backend, C10, rc,
               err.message);
    return 0;
  }
  if (!(tu_relerr(m.C10, truth->C10) <= 1e-6) || !(tu_relerr(m.tau[0], truth->tau[0]) <= 1e-6))
    fail_msg("%s, C10 start %g: status 0 at C10 = %g Pa, tau = %g s (truth %g, %g)", backend, C10,
             m.C10, m.tau[0], truth->C10, truth->tau[0]);
  return 1;
}

/* fit_from's three perturbed starts, for every backend, on an exact one-term QLV cycle. No CLI
 * counterpart: deapfit has no option that sets a start (--starts only counts grid starts). */
static void hard_nan_start_fit(hard_run *h) {
  const deap_material m = {
      .C10 = 2e4, .C20 = -100, .C30 = 2, .n_prony = 1, .g = {0.4}, .tau = {5.0}};
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_CYCLIC;
  o.stretch_max = 3.0;
  o.rate = 0.2;
  o.n_points = 200;
  deap_record *r = synth(&m, &o);
  int recovered = 0, refused = 0;
  for (size_t k = 0; k < tu_n_backends(); k++) {
    const char *b = tu_backends()[k];
    const int got[3] = {fit_from(b, r, &m, 0, NAN), fit_from(b, r, &m, 0, 1e306),
                        fit_from(b, r, &m, 1, 1e306)};
    for (int j = 0; j < 3; j++) recovered += got[j], refused += !got[j];
  }
  deap_record_free(r);
  passed(h, "%zu backends x 3 starts: %d refused with a diagnosis, %d recovered, no NaN",
         tu_n_backends(), refused, recovered);
}

/* A case's cmocka body: the table entry is its state. */
static void run_case(void **state) {
  hard_run *h = *state;
  snprintf(h->outcome, sizeof h->outcome, "FAILED");
  h->t_start = now_s();
  h->run(h);
}

/* Runs after the body, also when it failed or skipped: the outcome line. */
static int print_outcome(void **state) {
  const hard_run *h = *state;
  printf("hard-case %s | %s | %s (%.2f s)\n", h->name, h->behaviour, h->outcome,
         now_s() - h->t_start);
  fflush(stdout);
  return 0;
}

#define CASE(fn, text)                                                                             \
  { .name = #fn, .behaviour = text, .run = fn }
static hard_run cases[] = {
    CASE(hard_small_strain, "small-strain-only tensile data (stretch <= 1.03): C10 to 2 %, C20 and "
                            "C30 flagged not identifiable"),
    CASE(hard_stretch8_scales, "stretch up to 8, stress numbers from 1e-3 to 1e10 and files with "
                               "stress in GPa or in Pa, noise-free: C10, C20, C30 to 1e-6, no NaN"),
    CASE(hard_zero_residual, "exact data, every backend, Yeoh and QLV: converged to the truth, "
                             "standard errors, covariance and correlation finite (no NaN)"),
    CASE(hard_g_inf_at_bound, "full relaxation (g_inf = 0, on its bound): g_inf near 0 with the "
                              "on-bound diagnosis, never a confident non-zero g_inf"),
    CASE(hard_nan_start_lsq, "user-supplied starts where residuals or Jacobian are NaN or inf, "
                             "every backend: recovered, or refused with a not-finite diagnosis"),
    CASE(hard_nan_start_fit, "the QLV fit from a NaN or overflowing Yeoh start, every backend: "
                             "recovered to the truth, or refused with a not-finite diagnosis"),
    CASE(hard_tau_outside_window, "a time constant far beyond the data window: no flagged term "
                                  "chosen, nothing beyond the window reported identified"),
    CASE(hard_lanczos, "Lanczos's sum of three exponentials, noise-free: curve to 1e-6 of its "
                       "peak, each time constant either the truth to 5 % or flagged"),
    CASE(hard_negative_unloading, "an unloading branch with negative stress near zero force: the "
                                  "constants to the truth with either slack model, finite numbers"),
    CASE(hard_real_pairs, "the real VHB 4910 pairs: the term-count search answers with an "
                          "eligible model of 3 terms or more"),
};
#define N_CASES (sizeof cases / sizeof cases[0])

int main(void) {
  struct CMUnitTest tests[N_CASES];
  for (size_t i = 0; i < N_CASES; i++)
    tests[i] = (struct CMUnitTest){.name = cases[i].name,
                                   .test_func = run_case,
                                   .teardown_func = print_outcome,
                                   .initial_state = &cases[i]};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
