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

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(hard_small_strain),
      cmocka_unit_test(hard_stretch8_scales),
      cmocka_unit_test(hard_g_inf_at_bound),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
