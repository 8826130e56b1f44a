/* Issue 15's must-show for the FE-consistent (Cauchy-stress) QLV formulation: a fit in that
 * formulation recovers its own synthetic data (known parameters; exactly without noise, within
 * the parameters' 95 % intervals with seeded noise), the nominal formulation does not, and the
 * fitted model's response to a step in stretch equals the nominal QLV one. */
#include "testutil.h"
#include "deapfit/error.h"
#include "deapfit/fit.h"
#include "deapfit/model.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "deapfit/synth.h"
#include "params_internal.h"

#include <gsl/gsl_linalg.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

static const deap_material truth = {.C10 = 3e4, .C20 = -200, .C30 = 5, .n_prony = 2,
                                    .g = {0.4, 0.25}, .tau = {3.0, 60.0},
                                    .formulation = DEAP_FORM_QLV_CAUCHY, .slack = DEAP_SLACK_FILM};
static const char *const names[7] = {"C10", "C20", "C30", "g_1", "tau_1", "g_2", "tau_2"};

static double truth_value(int i) {
  const double v[7] = {truth.C10, truth.C20, truth.C30, truth.g[0], truth.tau[0], truth.g[1], truth.tau[1]};
  return v[i];
}

/* A relaxation test (ramp 2 s to stretch 3, hold 300 s) and a load-unload cycle at 0.05 1/s to
 * stretch 3, both from the Cauchy-stress truth, with noise sd noise_rel of the peak. */
static void make_records(double noise_rel, deap_record *rec[2]) {
  deap_error err;
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_RELAXATION;
  o.hold_time = 300;
  o.n_points = 600;
  o.noise_rel = noise_rel;
  o.seed = 11;
  if (deap_synth(&truth, &o, &rec[0], &err)) fail_msg("synth relaxation: %s", err.message);
  o.protocol = DEAP_PROTO_CYCLIC;
  o.seed = 12;
  if (deap_synth(&truth, &o, &rec[1], &err)) fail_msg("synth cycle: %s", err.message);
}

static void fit(deap_record *rec[2], deap_formulation form, deap_params *p) {
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 2;
  fo.formulation = form;
  fo.prediction_error = 0;
  deap_error err;
  const int rc = deap_fit((const deap_record *const *)rec, 2, &fo, p, &err);
  if (rc && rc != DEAP_ENOCONV) fail_msg("fit (%s): %s", deap_formulation_name(form), err.message);
  assert_int_equal(p->material.formulation, form);
}

/* Worst relative parameter error of a fit against the truth. */
static double worst_error(const deap_params *p) {
  double worst = 0;
  for (int i = 0; i < 7; i++) {
    double v;
    assert_int_equal(deap_params_get(p, names[i], &v, NULL, NULL), 0);
    worst = fmax(worst, tu_relerr(v, truth_value(i)));
  }
  return worst;
}

/* Noise free: the Cauchy fit recovers every parameter to 1e-6; the nominal formulation, fitted to
 * the same data, cannot (the two differ on the ramps). */
static void test_cauchy_fit_recovers_noise_free(void **state) {
  (void)state;
  deap_record *rec[2];
  make_records(0.0, rec);
  deap_params *p = malloc(sizeof *p);
  fit(rec, DEAP_FORM_QLV_CAUCHY, p);
  const double wc = worst_error(p), rc = p->rms_Pa;
  fit(rec, DEAP_FORM_QLV_NOMINAL, p);
  const double wn = worst_error(p), rn = p->rms_Pa;
  printf("noise free: Cauchy fit worst parameter error %.3g (RMS %.3g Pa); nominal fit %.3g (RMS %.4g Pa)\n",
         wc, rc, wn, rn);
  if (!(wc <= 1e-6)) fail_msg("Cauchy fit: worst parameter error %.3g", wc);
  if (!(wn > 1e-2)) fail_msg("the nominal fit recovers the Cauchy data too (%.3g)", wn);
  free(p);
  for (int i = 0; i < 2; i++) deap_record_free(rec[i]);
}

/* Seeded noise (0.5 % of the peak): the truth lies within the fit's joint 95 % confidence
 * region, (p - truth)' Cov^-1 (p - truth) <= chi2_0.95(7) = 14.067 (the covariance of the fit in
 * physical units), and every parameter within 3.29 standard errors (99.9 %) of it. */
static void test_cauchy_fit_recovers_noisy(void **state) {
  (void)state;
  deap_record *rec[2];
  make_records(0.005, rec);
  deap_params *p = malloc(sizeof *p);
  fit(rec, DEAP_FORM_QLV_CAUCHY, p);
  assert_int_equal(deap_params_count(p), 7);
  double cov[49], d[7];
  assert_int_equal(deap_params_covariance(p, cov, 49, NULL), 0);
  for (int i = 0; i < 7; i++) {
    double v, se;
    int id;
    assert_string_equal(deap_params_name(p, (size_t)i), names[i]);
    assert_int_equal(deap_params_get(p, names[i], &v, &se, &id), 0);
    d[i] = v - truth_value(i);
    const double z = d[i] / se;
    printf("%-6s fitted %.6g, truth %.6g, standard error %.3g, z = %+.2f\n", names[i], v, truth_value(i), se, z);
    assert_true(id);
    if (!(isfinite(se) && se > 0 && fabs(z) <= 3.29)) fail_msg("%s: z = %.2f", names[i], z);
  }
  gsl_matrix_view C = gsl_matrix_view_array(cov, 7, 7);
  gsl_vector_view dv = gsl_vector_view_array(d, 7);
  double x[7];
  gsl_vector_view xv = gsl_vector_view_array(x, 7);
  assert_int_equal(gsl_linalg_cholesky_decomp1(&C.matrix), 0);
  assert_int_equal(gsl_linalg_cholesky_solve(&C.matrix, &dv.vector, &xv.vector), 0);
  double chi2 = 0;
  for (int i = 0; i < 7; i++) chi2 += d[i] * x[i];
  printf("joint: chi2 = %.3f (95 %% region: <= 14.067)\n", chi2);
  if (!(chi2 <= 14.067)) fail_msg("truth outside the joint 95 %% region (chi2 %.3f)", chi2);
  free(p);
  for (int i = 0; i < 2; i++) deap_record_free(rec[i]);
}

/* A step in stretch (every row at stretch 2.5 from t = 0): the fitted Cauchy model and the same
 * parameters in the nominal formulation give the same relaxation, P = Pe(2.5) G(t), to 1e-12. */
static void test_cauchy_step_equals_nominal(void **state) {
  (void)state;
  deap_record *rec[2];
  make_records(0.0, rec);
  deap_params *p = malloc(sizeof *p);
  fit(rec, DEAP_FORM_QLV_CAUCHY, p);
  enum { N = 400 };
  double time[N], stretch[N], Pc[N], Pn[N];
  for (int i = 0; i < N; i++) time[i] = 0.5 * i, stretch[i] = 2.5;
  deap_material mc = p->material, mn = p->material;
  mn.formulation = DEAP_FORM_QLV_NOMINAL;
  assert_int_equal(deap_qlv_stress(&mc, DEAP_MODE_UNIAXIAL, time, stretch, N, Pc, NULL), 0);
  assert_int_equal(deap_qlv_stress(&mn, DEAP_MODE_UNIAXIAL, time, stretch, N, Pn, NULL), 0);
  const double C[DEAP_YEOH_N] = {mc.C10, mc.C20, mc.C30};
  const double Pe = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, 2.5, NULL, NULL);
  double worst = 0;
  for (int i = 0; i < N; i++) {
    double G = deap_material_g_inf(&mc);
    for (int k = 0; k < mc.n_prony; k++) G += mc.g[k] * exp(-time[i] / mc.tau[k]);
    TU_ASSERT_REL(Pc[i], Pe * G, 1e-12, "Cauchy step = Pe G(t)");
    worst = fmax(worst, fabs(Pc[i] - Pn[i]) / fabs(Pn[i]));
  }
  printf("step response: worst |Cauchy - nominal| / nominal = %.3g\n", worst);
  assert_true(worst <= 1e-12);
  free(p);
  for (int i = 0; i < 2; i++) deap_record_free(rec[i]);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cauchy_fit_recovers_noise_free),
      cmocka_unit_test(test_cauchy_fit_recovers_noisy),
      cmocka_unit_test(test_cauchy_step_equals_nominal),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
