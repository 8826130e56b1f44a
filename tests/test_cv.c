/* Leave-one-file-out prediction error (fit_cv.h): each fold against a separate fit of the other
 * files, thread-count independence, --criterion cv against fixed-K fits, the parameter file,
 * and the error paths. */
#include "testutil.h"
#include "deapfit/fit.h"
#include "fit_cv.h"
#include "deapfit/params.h"
#include "deapfit/synth.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The generating material has two Prony terms; the folds fit one, so a file's prediction error
 * (out of sample) is clearly above its residual (in sample): a fold that kept the file would
 * show. */
static const deap_material truth = {.C10 = 2.5e4, .C20 = 120.0, .C30 = 6.0, .n_prony = 2,
                                    .g = {0.35, 0.25}, .tau = {3.0, 60.0},
                                    .slack = DEAP_SLACK_FILM};

static deap_record *synth_named(const char *name, const deap_synth_options *o) {
  return tu_synth_named(&truth, name, o);
}

/* Relaxation at 1.8 and 2.6, a cycle to 2.2 at 0.05 1/s and one to 3 at 0.1 1/s, 1% noise. */
static size_t make_records_n(deap_record **recs, int points) {
  deap_synth_options r = deap_synth_default_options();
  r.protocol = DEAP_PROTO_RELAXATION;
  r.ramp_time = 1.0;
  r.hold_time = 300.0;
  r.n_points = points;
  r.noise_rel = 0.01;
  r.stretch_max = 1.8;
  r.seed = 11;
  recs[0] = synth_named("relax-1.8", &r);
  r.stretch_max = 2.6;
  r.seed = 12;
  recs[1] = synth_named("relax-2.6", &r);
  deap_synth_options c = deap_synth_default_options();
  c.protocol = DEAP_PROTO_CYCLIC;
  c.n_points = points;
  c.noise_rel = 0.01;
  c.stretch_max = 2.2;
  c.rate = 0.05;
  c.seed = 13;
  recs[2] = synth_named("cycle-2.2", &c);
  c.stretch_max = 3.0;
  c.rate = 0.1;
  c.seed = 14;
  recs[3] = synth_named("cycle-3.0", &c);
  return 4;
}

static size_t make_records(deap_record **recs) { return make_records_n(recs, 400); }

static void free_records(deap_record **recs, size_t n) {
  for (size_t i = 0; i < n; i++) deap_record_free(recs[i]);
}

static deap_fit_options one_term(void) {
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 1;
  return fo;
}

/* The CV error of each file equals, to 1 %, the error of predicting it from a fit of the other
 * files made separately (cold start, its own term search at the same K). */
static void cv_equals_separate_fits(int points, int newton_expected) {
  deap_record *recs[4];
  const size_t n = make_records_n(recs, points);
  deap_fit_options fo = one_term();
  deap_params *p = malloc(sizeof *p), *q = malloc(sizeof *q);
  deap_error err;
  if (deap_fit((const deap_record *const *)recs, n, &fo, p, &err)) fail_msg("full fit: %s", err.message);
  const deap_prediction_error *e = &p->prediction_error;
  assert_string_equal(e->method, "leave-one-file-out");
  assert_int_equal(e->n_files, n);
  double worst = 0;
  int by_newton = 0; /* folds finished by Newton steps from the full fit (fit_cv.c) */
  for (size_t i = 0; i < n; i++) {
    const deap_record *others[3];
    size_t m = 0;
    for (size_t b = 0; b < n; b++)
      if (b != i) others[m++] = recs[b];
    deap_fit_options fs = one_term();
    fs.prediction_error = 0;
    if (deap_fit(others, m, &fs, q, &err)) fail_msg("fit without %zu: %s", i, err.message);
    assert_string_equal(q->prediction_error.method, ""); /* off */
    double rms_Pa, rms_pct;
    assert_int_equal(deap_predict_record(&q->material, recs[i], NULL, &rms_Pa, &rms_pct), 0);
    printf("%-10s CV %.4f%%, separate fit %.4f%%, in-sample residual %.4f%% of peak (%s)\n",
           recs[i]->path, e->per_file[i].rms_pct, rms_pct,
           100 * p->inputs[i].rms_Pa / p->inputs[i].peak_stress_Pa, e->per_file[i].termination);
    by_newton += strstr(e->per_file[i].termination, "Newton") != NULL;
    assert_string_equal(e->per_file[i].path, recs[i]->path);
    TU_ASSERT_REL(e->per_file[i].rms_pct, rms_pct, 0.01, "CV error vs a separate fit of the others");
    TU_ASSERT_REL(e->per_file[i].rms_Pa, rms_Pa, 0.01, "CV error (Pa) vs a separate fit");
    worst = fmax(worst, rms_pct);
  }
  TU_ASSERT_REL(e->worst_pct, worst, 0.01, "worst CV error");
  /* small problems refit every fold; large ones go by Newton steps (fit_cv.c) */
  if (newton_expected) assert_true(by_newton >= 1);
  else assert_int_equal(by_newton, 0);
  /* the folds predict out of sample: at least one file is predicted much worse than it is fitted */
  int out_of_sample = 0;
  for (size_t i = 0; i < n; i++)
    out_of_sample |= e->per_file[i].rms_pct > 1.5 * 100 * p->inputs[i].rms_Pa / p->inputs[i].peak_stress_Pa;
  assert_true(out_of_sample);
  free(p);
  free(q);
  free_records(recs, n);
}

static void test_cv_equals_separate_fits(void **state) {
  (void)state;
  cv_equals_separate_fits(400, 0);
}

/* The same with 6000 rows per file: the folds by Newton steps from the full fit. */
static void test_cv_newton_equals_separate_fits(void **state) {
  (void)state;
  cv_equals_separate_fits(6000, 1);
}

/* Folds on 1 or 3 threads give identical numbers; the public call on a fitted set reproduces the
 * fit's own. */
static void test_cv_thread_independent(void **state) {
  (void)state;
  deap_record *recs[4];
  const size_t n = make_records(recs);
  deap_fit_options fo = one_term();
  fo.prediction_error = 0;
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  if (deap_fit((const deap_record *const *)recs, n, &fo, p, &err)) fail_msg("fit: %s", err.message);
  deap_prediction_error a, b;
  fo.threads = 1;
  assert_int_equal(deap__fit_prediction_error((const deap_record *const *)recs, n, &fo, p, &a, &err), 0);
  fo.threads = 3;
  assert_int_equal(deap__fit_prediction_error((const deap_record *const *)recs, n, &fo, p, &b, &err), 0);
  for (size_t i = 0; i < n; i++) assert_true(a.per_file[i].rms_Pa == b.per_file[i].rms_Pa);
  assert_true(a.worst_pct == b.worst_pct);
  free(p);
  free_records(recs, n);
}

/* --criterion cv picks the term count whose worst CV error is lowest among the fixed-K fits, and
 * the selection text names AICc's choice beside it. */
static void test_criterion_cv(void **state) {
  (void)state;
  deap_record *recs[4];
  const size_t n = make_records(recs);
  deap_fit_options fo = deap_fit_default_options();
  fo.criterion = DEAP_CRIT_CV;
  fo.prony_terms_max = 3;
  deap_params *p = malloc(sizeof *p), *q = malloc(sizeof *q);
  deap_error err;
  if (deap_fit((const deap_record *const *)recs, n, &fo, p, &err)) fail_msg("cv fit: %s", err.message);
  printf("selection: %s\n", p->prony_selection);
  assert_non_null(strstr(p->prony_selection, "CV worst"));
  assert_non_null(strstr(p->prony_selection, "AICc"));
  assert_true(strstr(p->prony_selection, "AICc agrees") || strstr(p->prony_selection, "disagree"));
  double best = INFINITY;
  int best_K = 0;
  for (int K = 1; K <= 3; K++) {
    deap_fit_options fk = deap_fit_default_options();
    fk.prony_terms = K;
    if (deap_fit((const deap_record *const *)recs, n, &fk, q, &err)) fail_msg("K=%d: %s", K, err.message);
    if (q->prediction_error.worst_pct < best) best = q->prediction_error.worst_pct, best_K = K;
  }
  assert_int_equal(p->material.n_prony, best_K);
  TU_ASSERT_REL(p->prediction_error.worst_pct, best, 1e-9, "chosen K's worst CV error");
  free(p);
  free(q);
  free_records(recs, n);
}

/* The parameter file carries fit.prediction_error and model; model reads back. */
static void test_parameter_file(void **state) {
  (void)state;
  deap_record *recs[4];
  const size_t n = make_records(recs);
  deap_fit_options fo = one_term();
  fo.formulation = DEAP_FORM_QLV_CAUCHY;
  fo.slack = DEAP_SLACK_CUT;
  deap_params *p = malloc(sizeof *p), *q = malloc(sizeof *q);
  deap_error err;
  int rc = deap_fit((const deap_record *const *)recs, n, &fo, p, &err);
  assert_true(rc == 0);
  char *json = deap_params_to_json(p);
  assert_non_null(strstr(json, "\"prediction_error\""));
  assert_non_null(strstr(json, "\"leave-one-file-out\""));
  assert_non_null(strstr(json, "\"per_file\""));
  assert_non_null(strstr(json, "\"worst_pct\""));
  assert_non_null(strstr(json, "\"path\": \"cycle-3.0\""));
  assert_non_null(strstr(json, "\"formulation\": \"cauchy\""));
  assert_non_null(strstr(json, "\"slack\": \"cut\""));
  assert_int_equal(deap_params_parse(json, "test", q, &err), 0);
  assert_int_equal(q->material.formulation, DEAP_FORM_QLV_CAUCHY);
  assert_int_equal(q->material.slack, DEAP_SLACK_CUT);
  /* a bad model value is named */
  char *bad = malloc(strlen(json) + 8);
  strcpy(bad, json);
  char *s = strstr(bad, "\"slack\": \"cut\"");
  memcpy(s, "\"slack\": \"cat\"", 14);
  assert_int_equal(deap_params_parse(bad, "bad", q, &err), DEAP_EPARSE);
  assert_non_null(strstr(err.message, "model.slack"));
  free(bad);
  free(json);
  free(p);
  free(q);
  free_records(recs, n);
}

static void test_errors(void **state) {
  (void)state;
  deap_record *recs[4];
  const size_t n = make_records(recs);
  deap_fit_options fo = one_term();
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  /* one file: no prediction error, no failure */
  assert_int_equal(deap_fit((const deap_record *const *)recs, 1, &fo, p, &err), 0);
  assert_string_equal(p->prediction_error.method, "");
  deap_prediction_error e;
  assert_int_equal(deap__fit_prediction_error((const deap_record *const *)recs, 1, &fo, p, &e, &err), DEAP_EINVAL);
  fo.criterion = DEAP_CRIT_CV;
  fo.prony_terms = DEAP_PRONY_AUTO;
  assert_int_equal(deap_fit((const deap_record *const *)recs, 1, &fo, p, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "two files"));
  /* a record without stretch cannot be predicted */
  deap_record *step = NULL;
  assert_int_equal(deap_record_from_arrays("step", DEAP_TEST_RELAXATION, DEAP_MODE_UNIAXIAL, recs[0]->n,
                                           recs[0]->time, NULL, recs[0]->stress, &step, &err), 0);
  assert_int_equal(deap_predict_record(&truth, step, NULL, NULL, NULL), DEAP_EDATA);
  deap_record_free(step);
  free(p);
  free_records(recs, n);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cv_equals_separate_fits),
      cmocka_unit_test(test_cv_newton_equals_separate_fits),
      cmocka_unit_test(test_cv_thread_independent),
      cmocka_unit_test(test_criterion_cv),
      cmocka_unit_test(test_parameter_file),
      cmocka_unit_test(test_errors),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
