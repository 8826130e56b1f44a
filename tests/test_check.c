/* deapfit check: a batch against itself passes, C10 doubled fails, curves scaled by 2 and 0.6
 * fail the QA form, the CLI's exit codes (0 PASS, 8 WARN, 9 FAIL, 2 usage, 3 bad input), and the
 * nearest-set search leaving out the batch's own fit. */
#include "deapfit/check.h"
#include "deapfit/deapfit.h"
#include "testutil.h"

#include <jansson.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TRUTH DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic/truth-params.json"

static void load(deap_param_dist *d) {
  deap_error err;
  assert_int_equal(deap_uq_dist_read(TRUTH, d, &err), 0);
  d->fitted_stretch_max[DEAP_MODE_UNIAXIAL] = 3;
}

static void test_models(void **state) {
  (void)state;
  deap_param_dist *a = malloc(sizeof *a), *b = malloc(sizeof *b);
  deap_check_report *r = malloc(sizeof *r);
  deap_error err;
  load(a);
  load(b);
  assert_int_equal(deap_check_models(a, b, NULL, r, &err), 0);
  assert_int_equal(r->verdict, DEAP_PASS);
  assert_int_equal(r->n_criteria, 4);
  for (size_t i = 0; i < r->n_criteria; i++) assert_true(r->crit[i].metric < 1e-9);
  b->material.C10 *= 2;
  assert_int_equal(deap_check_models(a, b, NULL, r, &err), 0);
  assert_int_equal(r->verdict, DEAP_FAIL);
  assert_int_equal(r->crit[0].verdict, DEAP_FAIL); /* uniaxial stress */
  /* only C20 differs: the curves fail where (I1 - 3) is large */
  load(b);
  b->material.C20 += 2000;
  assert_int_equal(deap_check_models(a, b, NULL, r, &err), 0);
  assert_int_equal(r->crit[0].verdict, DEAP_FAIL);
  assert_int_equal(r->crit[2].verdict, DEAP_PASS); /* the relaxation function is the same */
  /* only the relaxation function differs: that criterion decides */
  load(b);
  b->material.g[0] *= 0.5;
  assert_int_equal(deap_check_models(a, b, NULL, r, &err), 0);
  assert_int_equal(r->crit[0].verdict, DEAP_PASS);
  assert_int_equal(r->crit[2].verdict, DEAP_FAIL);
  char *js = deap_check_report_to_json(r, "x");
  assert_non_null(strstr(js, "\"verdict\": \"FAIL\""));
  free(js);
  free(a);
  free(b);
  free(r);
}

/* A loading-unloading history of the truth, measured stress scaled by `scale`. */
static deap_record *history(const deap_material *m, double scale) {
  enum { N = 201 };
  double t[N], l[N], P[N];
  for (int i = 0; i < N; i++) {
    t[i] = 0.5 * i;
    l[i] = 1 + 1.5 * (1 - fabs(1 - 2.0 * i / (N - 1)));
  }
  assert_int_equal(deap_qlv_stress(m, DEAP_MODE_UNIAXIAL, t, l, N, P, NULL), 0);
  for (int i = 0; i < N; i++) P[i] *= scale;
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_record_from_arrays("h.csv", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, N, t, l,
                                           P, &rec, &err), 0);
  return rec;
}

static void test_records(void **state) {
  (void)state;
  deap_param_dist *a = malloc(sizeof *a);
  deap_check_report *r = malloc(sizeof *r);
  deap_error err;
  load(a);
  const double scales[3] = {1, 2, 0.6};
  const deap_verdict want[3] = {DEAP_PASS, DEAP_FAIL, DEAP_FAIL};
  for (int k = 0; k < 3; k++) {
    deap_record *rec = history(&a->material, scales[k]);
    assert_int_equal(deap_check_records(a, (const deap_record *const *)&rec, 1, NULL, r, &err), 0);
    printf("scale %.1f: relative RMS %.4f -> %s\n", scales[k], r->crit[0].metric,
           deap_verdict_name(r->verdict));
    assert_int_equal(r->verdict, want[k]);
    deap_record_free(rec);
  }
  free(a);
  free(r);
}

static void write_scaled(const char *path, double c10_factor) {
  FILE *in = fopen(TRUTH, "r"), *out = fopen(path, "w");
  char line[512];
  while (fgets(line, sizeof line, in)) {
    if (strstr(line, "\"C10\"")) fprintf(out, "    \"C10\": {\"value\": %.1f, \"unit\": \"Pa\"},\n", 35000.0 * c10_factor);
    else fputs(line, out);
  }
  fclose(in);
  fclose(out);
}

static void test_cli_exit(void **state) {
  (void)state;
  char *dir = tu_tempdir(), cmd[2048], out[8192], p2[600], p125[600];
  snprintf(p2, sizeof p2, "%s/doubled.json", dir);
  snprintf(p125, sizeof p125, "%s/plus25.json", dir);
  write_scaled(p2, 2);
  write_scaled(p125, 1.25);
  snprintf(cmd, sizeof cmd, "%s check %s --against %s", DEAP_CLI, TRUTH, TRUTH);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  snprintf(cmd, sizeof cmd, "%s check %s --against %s --json", DEAP_CLI, p2, TRUTH);
  assert_int_equal(tu_run(cmd, out, sizeof out), 9); /* FAIL: 9, apart from the error codes */
  assert_non_null(strstr(out, "\"verdict\": \"FAIL\""));
  snprintf(cmd, sizeof cmd, "%s check %s --against %s --z-warn 2 --z-fail 3", DEAP_CLI, p125, TRUTH);
  const int warn = tu_run(cmd, out, sizeof out);
  printf("%s", out);
  assert_int_equal(warn, 8); /* WARN: 8 */
  snprintf(cmd, sizeof cmd, "%s check %s/missing.json", DEAP_CLI, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  /* usage errors exit 2, as in every command (not 3, the bad-input code) */
  snprintf(cmd, sizeof cmd, "%s check %s --z-warn abc", DEAP_CLI, TRUTH);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2);
  snprintf(cmd, sizeof cmd, "%s check %s --bogus", DEAP_CLI, TRUTH);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2);
  snprintf(cmd, sizeof cmd, "%s check --tensile %s --gauge-length 0", DEAP_CLI, TRUTH);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2); /* refused, as fit refuses it */
  assert_non_null(strstr(out, "--gauge-length expects a value > 0 mm, got '0'"));
  snprintf(cmd, sizeof cmd, "%s check %s", DEAP_CLI, TRUTH); /* literature context, no verdict */
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_non_null(strstr(out, "Literature context (not a verdict"));
  assert_null(strstr(out, "nearest"));
  assert_null(strstr(out, "Check against"));
  snprintf(cmd, sizeof cmd, "%s check %s --json", DEAP_CLI, TRUTH);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_non_null(strstr(out, "deapfit.check-context/1"));
  assert_null(strstr(out, "\n  \"verdict\"")); /* only the criteria's own */
  tu_rmtree(dir);
  free(dir);
}

/* A constant the fit flagged not identifiable is never printed as a confident number: the batch
 * file is the bundled fit with C20 marked "identifiable": false (as the fit marks it on the
 * shared data); check prints "not identified" for it, and its JSON says so. */
static void test_flagged_constant_not_printed(void **state) {
  (void)state;
  char *dir = tu_tempdir(), cmd[2048], out[16384], path[600];
  assert_non_null(dir);
  snprintf(path, sizeof path, "%s/flagged.json", dir);
  json_error_t je;
  json_t *root = json_load_file(DEAP_SOURCE_DIR "/fits/vhb4910-synthetic.json", 0, &je);
  assert_non_null(root);
  json_t *c20 = json_object_get(json_object_get(root, "yeoh"), "C20");
  assert_non_null(c20);
  json_object_set_new(c20, "identifiable", json_false());
  assert_int_equal(json_dump_file(root, path, JSON_INDENT(2)), 0);
  json_decref(root);
  snprintf(cmd, sizeof cmd, "%s check %s --against %s", DEAP_CLI, path, TRUTH);
  tu_run(cmd, out, sizeof out);
  const char *c = strstr(out, "    C20    batch ");
  assert_non_null(c);
  assert_true(!strncmp(c, "    C20    batch not identified", 31));
  assert_non_null(strstr(out, "    C10    batch         35 +-")); /* the others as numbers */
  snprintf(cmd, sizeof cmd, "%s check %s --against %s --json", DEAP_CLI, path, TRUTH);
  tu_run(cmd, out, sizeof out);
  assert_non_null(strstr(out, "\"batch_identified\": false"));
  tu_rmtree(dir);
  free(dir);
}

/* The literature context leaves out a bundled set fitted to the batch's own input files (by the
 * inputs' SHA-256) and says so: deapfit's own fit of the shared files, given as the batch, would
 * otherwise be compared with itself (distance 0); and the QA form on the bundled sample files,
 * with the sample fit among the sets, skips that fit. */
static void test_context_excludes_own_fit(void **state) {
  (void)state;
  char *dir = tu_tempdir(), cmd[4096], out[16384];
  snprintf(cmd, sizeof cmd, "cp '%s/datasets/literature/deapfit-zhao-8files.json' '%s/batch.json'",
           DEAP_SOURCE_DIR, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  snprintf(cmd, sizeof cmd, "%s check '%s/batch.json'", DEAP_CLI, dir);
  tu_run(cmd, out, sizeof out);
  if (strstr(out, "Context: deapfit-zhao-8files") ||
      !strstr(out, "deapfit-zhao-8files: not compared (fitted to 8 of this batch's input files)"))
    fail_msg("the batch's own fit was not left out of the context: %.800s", out);
  /* asked for by name it is still used */
  snprintf(cmd, sizeof cmd, "%s check '%s/batch.json' --against deapfit-zhao-8files", DEAP_CLI, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  snprintf(cmd, sizeof cmd, "mkdir '%s/lit' && cp '%s/datasets/literature/hossain2012-digitised.json' "
           "'%s/fits/vhb4910-synthetic.json' '%s/lit/'", dir, DEAP_SOURCE_DIR, DEAP_SOURCE_DIR, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  snprintf(cmd, sizeof cmd, "DEAPFIT_LITERATURE_DIR='%s/lit' %s check --tensile "
           "'%s/datasets/vhb4910-synthetic/tensile.csv' --relax '%s/datasets/vhb4910-synthetic/relax.csv'",
           dir, DEAP_CLI, DEAP_SOURCE_DIR, DEAP_SOURCE_DIR);
  tu_run(cmd, out, sizeof out);
  if (!strstr(out, "vhb4910-synthetic: not compared (fitted to 2 of this batch's input files)") ||
      !strstr(out, "Context: hossain2012-digitised (valid to stretch 3)"))
    fail_msg("QA form: the sample fit was not excluded: %.800s", out);
  tu_rmtree(dir);
  free(dir);
}

/* Each bundled set is compared inside the tests, modes and stretch range its "valid_for" states,
 * and a set stating none is not compared; the hossain2012 standard errors are the published 95 %
 * margins / 1.96 (oracle: the margins quoted in its "source", 0.24, 3.4, 3.2 kPa on the three
 * shear moduli, C10 = sum / 2). */
static void test_literature_valid_for(void **state) {
  (void)state;
  char cmd[4096], out[16384];
  /* the sample fit reached stretch 4 */
  snprintf(cmd, sizeof cmd, "%s check '%s/fits/vhb4910-synthetic.json' --against hossain2012-digitised", DEAP_CLI,
           DEAP_SOURCE_DIR);
  tu_run(cmd, out, sizeof out);
  assert_non_null(strstr(out, "hossain2012-digitised (valid to stretch 3)"));
  if (!strstr(out, "stretch 1 to 3)")) fail_msg("%.2000s", out);
  assert_null(strstr(out, "equibiaxial")); /* uniaxial tests only */
  snprintf(cmd, sizeof cmd, "%s check '%s/fits/vhb4910-synthetic.json' --against liu2025-jmps-table1", DEAP_CLI,
           DEAP_SOURCE_DIR);
  tu_run(cmd, out, sizeof out);
  assert_non_null(strstr(out, "stretch 1 to 1.5)"));
  snprintf(cmd, sizeof cmd, "%s check %s --against wang2016", DEAP_CLI, TRUTH);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  assert_non_null(strstr(out, "states no tests or stretch range"));
  /* the QA form leaves out files beyond the set's range: the sample tensile file reaches 4 */
  snprintf(cmd, sizeof cmd, "%s check --tensile '%s/datasets/vhb4910-synthetic/tensile.csv' --against liu2025-jmps-table1",
           DEAP_CLI, DEAP_SOURCE_DIR);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  assert_non_null(strstr(out, "no file inside the reference's valid range"));
  char path[1024];
  snprintf(path, sizeof path, "%s/datasets/literature/hossain2012-digitised.json", DEAP_SOURCE_DIR);
  deap_param_dist *d = malloc(sizeof *d);
  deap_error err;
  assert_int_equal(deap_uq_dist_read(path, d, &err), 0);
  const double margin_C10 = sqrt(0.24 * 0.24 + 3.4 * 3.4 + 3.2 * 3.2) / 2 * 1e3;
  TU_ASSERT_REL(sqrt(d->covariance[0]), margin_C10 / 1.96, 1e-12, "C10 stderr = margin / 1.96");
  TU_ASSERT_REL(sqrt(d->covariance[(DEAP_YEOH_N + 1) * DEAP_UQ_MAX_P + DEAP_YEOH_N + 1]), 1.9 / 1.96, 1e-12,
                "tau_1 stderr = 1.9 s / 1.96");
  free(d);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_models),
      cmocka_unit_test(test_records),
      cmocka_unit_test(test_cli_exit),
      cmocka_unit_test(test_flagged_constant_not_printed),
      cmocka_unit_test(test_context_excludes_own_fit),
      cmocka_unit_test(test_literature_valid_for),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
