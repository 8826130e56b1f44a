/* Hard cases of the fit (issue 11): each case states the behaviour it must show, a correct answer
 * or a clear diagnosis, never NaN, a crash or a confident wrong number. The oracle of each case
 * is the generating material (synthetic data with known noise) or, for the real pair, the
 * eligibility rule itself re-checked from the reported flags. */
#include "testutil.h"
#include "deapfit/fit.h"
#include "deapfit/params.h"
#include "deapfit/synth.h"
#include "params_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
static void hard_small_strain(void **state) {
  (void)state;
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
  deap_params_free(p);
  deap_record_free(r);
}

/* Stretch up to 8 with the stress in GPa or in Pa, noise-free (a zero-residual fit): the
 * constants to 1e-6 at either scale, a zero cost, no NaN. */
static void hard_stretch8_scales(void **state) {
  (void)state;
  const double scales[2] = {1e9 / 3e4, 1.0 / 3e4};
  for (int s = 0; s < 2; s++) {
    const deap_material m = {.C10 = 3e4 * scales[s], .C20 = -200 * scales[s], .C30 = 4 * scales[s]};
    deap_synth_options o = deap_synth_default_options();
    o.stretch_max = 8.0;
    o.n_points = 300;
    deap_record *r = synth(&m, &o);
    deap_params *p = deap_params_alloc();
    deap_fit_options fo = deap_fit_default_options();
    assert_int_equal(fit(&r, 1, &fo, p), 0);
    assert_no_confident_nan(p);
    TU_ASSERT_REL(p->material.C10, m.C10, 1e-6, "C10");
    TU_ASSERT_REL(p->material.C20, m.C20, 1e-6, "C20");
    TU_ASSERT_REL(p->material.C30, m.C30, 1e-6, "C30");
    assert_true(p->rms_Pa <= 1e-8 * fabs(m.C10) * 100);
    deap_params_free(p);
    deap_record_free(r);
  }
}

/* Full relaxation (g_inf = 0, a parameter on its bound): g_inf near 0 and not a confident
 * non-zero number. */
static void hard_g_inf_at_bound(void **state) {
  (void)state;
  const deap_material m = {.C10 = 2e4, .n_prony = 2, .g = {0.6, 0.4}, .tau = {2.0, 30.0}};
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_RELAXATION;
  o.stretch_max = 2.0;
  o.ramp_time = 0.5;
  o.hold_time = 300;
  o.n_points = 600;
  o.noise_rel = 1e-3;
  o.seed = 3;
  deap_record *r = synth(&m, &o);
  deap_params *p = deap_params_alloc();
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 2;
  assert_int_equal(fit(&r, 1, &fo, p), 0);
  assert_no_confident_nan(p);
  assert_true(deap_material_g_inf(&p->material) < 1e-3);
  /* on its bound (flagged), or an interval that reaches 0: never a confident non-zero g_inf */
  const double gi = deap_material_g_inf(&p->material);
  if (!strstr(p->warnings, "g_inf = 0") && !(gi - 1.96 * p->stderr_g_inf <= 0))
    fail_msg("g_inf %g +- %g, warnings: %s", gi, p->stderr_g_inf, p->warnings);
  deap_params_free(p);
  deap_record_free(r);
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
static void hard_tau_outside_window(void **state) {
  (void)state;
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
  deap_params_free(p);
  deap_record_free(r[0]);
  deap_record_free(r[1]);
}

/* Lanczos's sum of exponentials (0.0951 e^-t + 0.8607 e^-3t + 1.5576 e^-5t, Lanczos, Applied
 * Analysis, 1956, as quoted by Istratov & Vyvenko, Rev. Sci. Instrum. 70 (1999) 1233; not
 * checked against the primary text), as an ideal-step relaxation, noise-free: the fit
 * reproduces the curve to 1e-6 of its peak, with no NaN; the 3-term answer is either the truth
 * (taus to 5 %) or flagged. */
static void hard_lanczos(void **state) {
  (void)state;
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
  for (int k = 0; k < 3; k++) {
    char t[16];
    snprintf(t, sizeof t, "tau_%d", k + 1);
    const int it = find(p, t);
    if (p->identifiable[it] && !(tu_relerr(p->material.tau[k], m.tau[k]) <= 0.05))
      fail_msg("%s = %g s reported identified, truth %g s", t, p->material.tau[k], m.tau[k]);
  }
  deap_params_free(p);
  deap_record_free(r);
}

/* An unloading branch whose stress goes negative near zero force (a QLV cycle without slack,
 * the negative part as measured): the fit finishes with finite numbers and R^2 > 0.9. */
static void hard_negative_unloading(void **state) {
  (void)state;
  const deap_material m = {.C10 = 2e4, .n_prony = 1, .g = {0.5}, .tau = {10.0},
                           .slack = DEAP_SLACK_NONE};
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_CYCLIC;
  o.stretch_max = 2.5;
  o.rate = 0.1;
  o.n_points = 400;
  o.noise_rel = 1e-3;
  deap_record *r = synth(&m, &o);
  double smin = 0;
  for (size_t i = 0; i < r->n; i++) smin = fmin(smin, r->stress[i]);
  assert_true(smin < 0); /* the case exists */
  deap_params *p = deap_params_alloc();
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 1;
  assert_int_equal(fit(&r, 1, &fo, p), 0);
  assert_no_confident_nan(p);
  assert_true(p->r2 > 0.9);
  deap_params_free(p);
  deap_record_free(r);
}

/* The real pairs (../shared/data, skipped when absent): the term-count search answers with an
 * eligible model. */
static void hard_real_pairs(void **state) {
  (void)state;
  static const char *pairs[3][2] = {{"0d03_2d5", "3d0"}, {"0d01_2d0", "2d0"}, {"0d05_2d0", "6d0"}};
  const int n_pairs = tu_sanitized() ? 1 : 3;
  for (int i = 0; i < n_pairs; i++) {
    char rel[2][160], path[2][600];
    snprintf(rel[0], sizeof rel[0], "vhb4910-zhao/uniaxial-loading-unloading/%s.csv", pairs[i][0]);
    snprintf(rel[1], sizeof rel[1], "vhb4910-zhao/single-step-relaxation/%s.csv", pairs[i][1]);
    deap_record *r[2] = {NULL, NULL};
    for (int f = 0; f < 2; f++) {
      if (!tu_shared_data(rel[f], path[f], sizeof path[f])) {
        print_message("skipped: ../shared/data/%s is absent\n", rel[f]);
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
    deap_params_free(p);
    deap_record_free(r[0]);
    deap_record_free(r[1]);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(hard_small_strain),
      cmocka_unit_test(hard_stretch8_scales),
      cmocka_unit_test(hard_g_inf_at_bound),
      cmocka_unit_test(hard_tau_outside_window),
      cmocka_unit_test(hard_lanczos),
      cmocka_unit_test(hard_negative_unloading),
      cmocka_unit_test(hard_real_pairs),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
