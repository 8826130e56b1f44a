/* End-to-end tests of the deapfit command on data: the main job on the bundled synthetic sample
 * data against its known truth, the real Zhao files, the synth -> fit round trip, bad parameter
 * files. */
#include "cli_fixture.h"

/* ---- the main job on the bundled sample data ---- */

static int by_tau(const void *a, const void *b) {
  const double *x = a, *y = b;
  return (x[1] > y[1]) - (x[1] < y[1]);
}

/* Prony terms as (g, tau, stderr g, stderr tau) rows sorted by tau; returns the count. */
static size_t prony_terms(json_t *root, double rows[][4], size_t max, int with_stderr) {
  json_t *terms = jget(root, "prony.terms");
  if (!json_is_array(terms)) fail_msg("no prony.terms array");
  size_t n = json_array_size(terms);
  assert_true(n <= max);
  for (size_t k = 0; k < n; k++) {
    json_t *t = json_array_get(terms, k);
    rows[k][0] = jnum(t, "g.value");
    rows[k][1] = jnum(t, "tau.value");
    rows[k][2] = with_stderr ? jnum(t, "g.stderr") : NAN;
    rows[k][3] = with_stderr ? jnum(t, "tau.stderr") : NAN;
  }
  qsort(rows, n, sizeof rows[0], by_tau);
  return n;
}

static void expect_within_3se(double got, double se, double truth, const char *what) {
  if (!(se > 0) || !isfinite(se)) fail_msg("%s: standard error %g", what, se);
  if (!(fabs(got - truth) <= 3 * se))
    fail_msg("%s = %.9g, truth %.9g: %.2f standard errors (se %.3g)", what, got, truth,
             fabs(got - truth) / se, se);
}

/* The report line of parameter name (a line starting with two spaces and the name). */
static const char *report_line(const char *report, const char *name, char *buf, size_t n) {
  char pat[64];
  snprintf(pat, sizeof pat, "\n  %s ", name);
  const char *s = strstr(report, pat);
  if (!s) fail_msg("report has no line for %s:\n%.1500s", name, report);
  s += 1;
  const char *end = strchr(s, '\n');
  size_t len = end ? (size_t)(end - s) : strlen(s);
  if (len >= n) len = n - 1;
  memcpy(buf, s, len);
  buf[len] = '\0';
  return buf;
}

static void test_main_job_recovers_sample_truth(void **state) {
  cli_env *e = *state;
  /* auto term selection runs 1-6 terms; under the sanitizer the same fit with the count given */
  cli_result r = cli(e, "'%s/tensile.csv' '%s/relax.csv' -o main.json --no-simulate%s", SAMPLE_DIR,
                     SAMPLE_DIR, tu_sanitized() ? " --prony-terms 3" : "");
  EXPECT_RC(r, 0, "main job");
  static const struct {
    const char *name, *unit;
  } lines[] = {{"C10", " kPa "}, {"C20", " kPa "}, {"C30", " kPa "}, {"g_1", " - "},
               {"tau_1", " s "}, {"g_2", " - "},   {"tau_2", " s "},   {"g_3", " - "},
               {"tau_3", " s "}};
  char rows[9][512];
  for (size_t i = 0; i < sizeof lines / sizeof *lines; i++) {
    report_line(r.out, lines[i].name, rows[i], sizeof rows[i]);
    EXPECT_SUBSTR(rows[i], lines[i].unit, lines[i].name);
    /* identified, with the interval the energy uses, labelled; the noise-only one not asked */
    EXPECT_SUBSTR(rows[i], "block bootstrap", lines[i].name);
    if (strstr(rows[i], "noise only")) fail_msg("noise-only interval not asked for: %s", rows[i]);
  }
  EXPECT_SUBSTR(r.out, "+- is the block-bootstrap standard error, the interval the energy uses",
                "the table's heading says which interval");
  EXPECT_SUBSTR(r.out, "main.json", "report names the parameter file");
  cli_free(&r);

  char *out = path_in(e, "main.json");
  json_t *fit = load_json_file(out);
  /* the printed +- is the parameter file's block-bootstrap standard error (the energy's), to the
   * 4 digits printed, and the 95 % interval is value +- 1.96 of it */
  for (size_t i = 0; i < sizeof lines / sizeof *lines; i++) {
    char key[64];
    snprintf(key, sizeof key, "covariance_bootstrap.stderr.%s", lines[i].name);
    const double scale = !strcmp(lines[i].unit, " kPa ") ? 1e3 : 1.0;
    const double se = jnum(fit, key) / scale;
    double v, shown, lo, hi;
    char name[16], unit[8];
    if (sscanf(rows[i], "%15s = %lf %7s +- %lf 95%% [%lf, %lf]", name, &v, unit, &shown, &lo, &hi) != 6)
      fail_msg("cannot read the row: %s", rows[i]);
    TU_ASSERT_REL(shown, se, 6e-4, lines[i].name);
    TU_ASSERT_REL(hi - lo, 2 * 1.96 * se, 2e-3, lines[i].name);
  }
  json_t *truth = load_json_file(SAMPLE_DIR "/truth-params.json");
  assert_true(json_is_true(jget(fit, "fit.converged")));
  static const char *cn[3] = {"C10", "C20", "C30"};
  for (int i = 0; i < 3; i++) {
    char v[64], s[64];
    snprintf(v, sizeof v, "yeoh.%s.value", cn[i]);
    snprintf(s, sizeof s, "yeoh.%s.stderr", cn[i]);
    expect_within_3se(jnum(fit, v), jnum(fit, s), jnum(truth, v), cn[i]);
  }
  double ft[8][4], tt[8][4];
  size_t nf = prony_terms(fit, ft, 8, 1), nt = prony_terms(truth, tt, 8, 0);
  assert_int_equal(nf, nt);
  for (size_t k = 0; k < nf; k++) {
    char what[32];
    snprintf(what, sizeof what, "g_%zu", k + 1);
    expect_within_3se(ft[k][0], ft[k][2], tt[k][0], what);
    snprintf(what, sizeof what, "tau_%zu", k + 1);
    expect_within_3se(ft[k][1], ft[k][3], tt[k][1], what);
  }
  /* g_inf = 1 - sum g_k as written */
  double gsum = 0;
  for (size_t k = 0; k < nf; k++) gsum += ft[k][0];
  TU_ASSERT_REL(jnum(fit, "prony.g_inf.value"), 1 - gsum, 1e-12, "g_inf");
  assert_int_equal(json_array_size(jget(fit, "inputs")), 2);
  assert_string_equal(jstr(fit, "inputs.0.kind"), "tensile");
  assert_string_equal(jstr(fit, "inputs.1.kind"), "relaxation");
  json_decref(fit);
  json_decref(truth);
  free(out);
}

/* ---- real data ---- */

/* Peak stretch of a Zhao file by a reader of our own: rows "t","d","F" after two header lines,
 * stretch = 1 + d / 80 mm. */
static double zhao_peak_stretch(const char *path) {
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  char line[256];
  double dmax = -INFINITY;
  while (fgets(line, sizeof line, f)) {
    double t, dmm, force;
    if (sscanf(line, "\"%lf\",\"%lf\",\"%lf\"", &t, &dmm, &force) == 3 && dmm > dmax) dmax = dmm;
  }
  fclose(f);
  assert_true(isfinite(dmax));
  return 1.0 + dmax / 80.0;
}

static void test_real_uniaxial_files_read_and_fit(void **state) {
  cli_env *e = *state;
  char dirbuf[1024];
  const char *dir = tu_shared_data(ZHAO_UNIAXIAL, dirbuf, sizeof dirbuf);
  if (!dir) {
    print_message("skip: %s/data/%s absent\n", DEAP_SHARED_DIR, ZHAO_UNIAXIAL);
    skip();
  }
  DIR *d = opendir(dir);
  assert_non_null(d);
  struct dirent *de;
  int n = 0;
  while ((de = readdir(d)) != NULL) {
    size_t len = strlen(de->d_name);
    if (len < 5 || strcmp(de->d_name + len - 4, ".csv") != 0) continue;
    char path[1400];
    snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
    cli_result r = cli(e, "fit --tensile '%s' --gauge-length 80 --area 22 --json", path);
    EXPECT_RC(r, 0, de->d_name);
    json_t *j = json_loads(r.out, 0, NULL);
    if (!j) fail_msg("%s: stdout is not JSON", de->d_name);
    if (!json_is_true(jget(j, "fit.converged"))) fail_msg("%s: not converged", de->d_name);
    assert_true(jnum(j, "inputs.0.rows") > 100);
    double peak = jnum(j, "inputs.0.peak_stretch"), want = zhao_peak_stretch(path);
    if (!(fabs(peak - want) <= 1e-9))
      fail_msg("%s: peak_stretch %.10g, the file's data give %.10g", de->d_name, peak, want);
    assert_true(jnum(j, "yeoh.C10.value") > 0);
    assert_true(jnum(j, "fit.r2") > 0.9);
    if (!strcmp(de->d_name, "0d05_2d5_2.csv")) {
      if (!(fabs(peak - 2.0025) <= 1e-3)) fail_msg("0d05_2d5_2.csv: peak stretch %.6g", peak);
      cli_result v = cli(e, "fit --tensile '%s' --gauge-length 80 --area 22 --json -v", path);
      EXPECT_RC(v, 0, "-v");
      EXPECT_SUBSTR(v.err, "file name suggests 2.5", "-v note on 0d05_2d5_2.csv");
      cli_free(&v);
      cli_result g = cli(e, "fit --tensile '%s' --area 22 --json", path);
      EXPECT_RC(g, 3, "no --gauge-length");
      EXPECT_SUBSTR(g.err, "--gauge-length", "no --gauge-length");
      EXPECT_SUBSTR(g.err, path, "no --gauge-length");
      assert_true(g.out[0] == '\0');
      cli_free(&g);
    }
    json_decref(j);
    cli_free(&r);
    n++;
  }
  closedir(d);
  assert_true(n >= 8);
  expect_dir_holds_only(e, NULL, 0);
}

/* ---- synth round trip ---- */

static void test_synth_round_trip_recovers_truth(void **state) {
  cli_env *e = *state;
  const double C[3] = {2.8e4, -180.0, 4.5};
  char *truth = path_in(e, "truth.json"), *s_csv = path_in(e, "s.csv");
  char text[512];
  snprintf(text, sizeof text,
           "{\"schema\": \"deapfit.params/1\", \"yeoh\": {\"C10\": {\"value\": %.17g}, "
           "\"C20\": {\"value\": %.17g}, \"C30\": {\"value\": %.17g}}}\n", C[0], C[1], C[2]);
  spit(truth, text);
  /* Every mode at several peak stretches, every backend (noise-free data: zero-residual optima,
   * where a solver must still report convergence). */
  static const struct {
    const char *mode, *backend;
    double lmax;
  } cases[] = {{"uniaxial", "ceres", 4.0},    {"uniaxial", "gsl", 4.0},     {"uniaxial", "lm", 2.5},
               {"uniaxial", "gsl", 3.5},      {"equibiaxial", "ceres", 3.0}, {"equibiaxial", "gsl", 2.5},
               {"equibiaxial", "lm", 4.0},    {"pure-shear", "ceres", 2.5},  {"pure-shear", "gsl", 2.5},
               {"pure-shear", "lm", 4.0}};
  for (size_t c = 0; c < sizeof cases / sizeof *cases; c++) {
    if (!tu_has_backend(cases[c].backend)) continue;
    char what[96];
    snprintf(what, sizeof what, "%s to %g, %s", cases[c].mode, cases[c].lmax, cases[c].backend);
    cli_result r = cli(e, "synth truth.json --protocol tensile --mode %s --stretch-max %g "
                          "--rate 0.05 --points 200 -o s.csv --force", cases[c].mode, cases[c].lmax);
    EXPECT_RC(r, 0, what);
    cli_free(&r);
    if (!strcmp(cases[c].mode, "uniaxial")) {
      /* the virtual test itself against the closed form */
      FILE *f = fopen(s_csv, "rb");
      assert_non_null(f);
      char line[256];
      assert_non_null(fgets(line, sizeof line, f));
      EXPECT_SUBSTR(line, "stretch", "synth header");
      int rows = 0;
      double lmax = 0;
      while (fgets(line, sizeof line, f)) {
        double t, l, p, b[3];
        assert_int_equal(sscanf(line, "%lf,%lf,%lf", &t, &l, &p), 3);
        yeoh_uniaxial_basis(l, b);
        double want = C[0] * b[0] + C[1] * b[1] + C[2] * b[2];
        if (!(fabs(p - want) <= 1e-9 * fabs(want) + 1e-9))
          fail_msg("synth row %d: stress %.17g at stretch %.17g, closed form %.17g", rows, p, l, want);
        if (l > lmax) lmax = l;
        rows++;
      }
      fclose(f);
      assert_int_equal(rows, 200);
      TU_ASSERT_REL(lmax, cases[c].lmax, 1e-12, "synth peak stretch");
    }
    /* --mode applies to the files after it (in every command) */
    r = cli(e, "fit --mode %s --tensile s.csv --backend %s --json", cases[c].mode, cases[c].backend);
    EXPECT_RC(r, 0, what);
    json_t *j = json_loads(r.out, 0, NULL);
    assert_non_null(j);
    assert_true(json_is_true(jget(j, "fit.converged")));
    static const char *cn[3] = {"C10", "C20", "C30"};
    for (int i = 0; i < 3; i++) {
      char key[64], w[160];
      snprintf(key, sizeof key, "yeoh.%s.value", cn[i]);
      snprintf(w, sizeof w, "%s: %s", what, cn[i]);
      TU_ASSERT_REL(jnum(j, key), C[i], 1e-9, w);
    }
    assert_string_equal(jstr(j, "inputs.0.mode"), cases[c].mode);
    json_decref(j);
    cli_free(&r);
  }
  free(truth);
  free(s_csv);
}

/* ---- bad parameter files ---- */

/* Hand-written parameter files that describe no physical material are refused by every reader
 * (exit 3), with the key and the reason, and nothing is written. */
static void test_bad_parameter_files_exit_3(void **state) {
  cli_env *e = *state;
  static const struct {
    const char *json, *needle;
  } cases[] = {
      {"{\"schema\": \"deapfit.params/1\", \"yeoh\": {\"C10\": {\"value\": -5}, \"C20\": {\"value\": 0}, "
       "\"C30\": {\"value\": 0}}}", "\"yeoh.C10.value\" is -5 Pa: it must be > 0"},
      {"{\"schema\": \"deapfit.params/1\", \"yeoh\": {\"C10\": {\"value\": 0}, \"C20\": {\"value\": 0}, "
       "\"C30\": {\"value\": 0}}}", "must be > 0"},
      {"{\"schema\": \"deapfit.params/1\", \"yeoh\": {\"C10\": {\"value\": 1e4}, \"C20\": {\"value\": 0}, "
       "\"C30\": {\"value\": 0}}, \"prony\": {\"terms\": [{\"g\": {\"value\": 0.7}, \"tau\": {\"value\": 1}}, "
       "{\"g\": {\"value\": 0.6}, \"tau\": {\"value\": 10}}]}}", "sum of g_k = 1.3 exceeds 1"},
      {"{\"schema\": \"deapfit.params/1\", \"yeoh\": {\"C10\": {\"value\": 1e4}, \"C20\": {\"value\": 0}, "
       "\"C30\": {\"value\": 0}}, \"prony\": {\"terms\": [{\"g\": {\"value\": 0.2}, \"tau\": {\"value\": -1}}]}}",
       "tau > 0"},
      {"{\"schema\": \"deapfit.params/9\", \"yeoh\": {}}", "\"schema\" must be \"deapfit.params/1\""},
  };
  char *pf = path_in(e, "bad.json");
  for (size_t c = 0; c < sizeof cases / sizeof *cases; c++) {
    spit(pf, cases[c].json);
    static const char *cmds[] = {"simulate bad.json", "synth bad.json --protocol tensile -o out.csv"};
    for (size_t k = 0; k < 2; k++) {
      cli_result r = cli(e, "%s", cmds[k]);
      EXPECT_RC(r, 3, cmds[k]);
      EXPECT_SUBSTR(r.err, "bad.json", cmds[k]);
      EXPECT_SUBSTR(r.err, cases[c].needle, cmds[k]);
      cli_free(&r);
    }
    static const char *const keep[] = {"bad.json"};
    expect_dir_holds_only(e, keep, 1);
  }
  free(pf);
}

/* A digitised file of several curves keyed by id (Hossain 2012: id,stretch,stress,rate, stress
 * in Pa without a unit): one test per id in fit, predict, reference and check. */
static void test_digitised_curves_by_id(void **state) {
  cli_env *e = *state;
  char buf[1024];
  const char *h = tu_shared_data("hossain2012-digitised/cyclic-loading.csv", buf, sizeof buf);
  if (!h) {
    print_message("skip: %s/data/hossain2012-digitised absent\n", DEAP_SHARED_DIR);
    skip();
  }
  const char *cols = "--columns 'skip,stretch,stress[Pa],skip'";
  cli_result r = cli(e, "fit %s --tensile '%s' --prony-terms 1 -o h.json", cols, h);
  EXPECT_RC(r, 0, "fit of the Hossain curves");
  EXPECT_SUBSTR(r.out, "fit of 11 files", "one test per id");
  EXPECT_SUBSTR(r.out, "cyclic-loading.csv#id=20 (tensile, uniaxial): 120 rows", "last curve");
  cli_free(&r);
  r = cli(e, "predict h.json %s --tensile '%s' --json", cols, h);
  EXPECT_RC(r, 0, "predict");
  json_t *j = json_loads(r.out, 0, NULL);
  if (!j) fail_msg("predict --json: not JSON:\n%.800s", r.out);
  assert_int_equal(json_array_size(json_object_get(j, "files")), 11);
  json_decref(j);
  cli_free(&r);
  r = cli(e, "reference %s --tensile '%s' -o ref.json", cols, h);
  EXPECT_RC(r, 0, "reference");
  EXPECT_SUBSTR(r.out, "Reference from 11 specimens", "reference of 11 curves");
  EXPECT_SUBSTR(r.out, "rate 0.01 /s: 4 specimens", "rates from the rate column");
  cli_free(&r);
  r = cli(e, "check --against ref.json %s --tensile '%s'", cols, h);
  EXPECT_SUBSTR(r.err, "cyclic-loading.csv#id=10: the same numbers as the reference", "check");
  cli_free(&r);
  /* a batch directory of check --history holding the file: split by id too */
  char *hist = path_in(e, "hist/01");
  char cmd[2400];
  snprintf(cmd, sizeof cmd, "mkdir -p '%s' && cp '%s' '%s/'", hist, h, hist);
  assert_int_equal(system(cmd), 0);
  free(hist);
  r = cli(e, "check --history hist --against ref.json %s", cols);
  EXPECT_RC(r, 3, "history of the reference's own curves");
  EXPECT_SUBSTR(r.err, "cyclic-loading.csv#id=10: the same numbers as the reference", "history");
  cli_free(&r);
  /* a curve whose rate changes: refused at its line and column, nothing written */
  char *bad = path_in(e, "bad.csv"), *badj = path_in(e, "bad.json");
  FILE *f = fopen(bad, "w");
  assert_non_null(f);
  fputs("id,stretch,stress [Pa],rate\n1,1,0,0.1\n1,1.2,5,0.1\n1,1.4,9,0.2\n1,1.2,4,0.1\n", f);
  fclose(f);
  r = cli(e, "fit --tensile bad.csv -o bad.json");
  EXPECT_RC(r, 3, "rate changing within a curve");
  EXPECT_SUBSTR(r.err, "bad.csv:4:4 (column 'rate'): stretch rate 0.2 1/s differs", "location");
  assert_int_equal(access(badj, F_OK), -1);
  cli_free(&r);
  free(bad);
  free(badj);
}

/* The shared Zhao batch (8 loading-unloading files) against the published Hossain curves: within
 * the published range; its stress x1.5 and x0.6 (the area 22 mm^2 given as 22/1.5 and 22/0.6)
 * is not (exit 9); a relaxation ramp at 0.25 /s is not covered (exit 0, "NOT COVERED"). */
static void test_batch_against_published_curves(void **state) {
  cli_env *e = *state;
  char dirbuf[1024];
  const char *dir = tu_shared_data(ZHAO_UNIAXIAL, dirbuf, sizeof dirbuf);
  if (!dir) {
    print_message("skip: %s/data/%s absent\n", DEAP_SHARED_DIR, ZHAO_UNIAXIAL);
    skip();
  }
  static const char *const names[] = {"0d01_1d5", "0d01_2d0", "0d03_1d5_1", "0d03_2d0_1",
                                      "0d03_2d5", "0d05_1d5_1", "0d05_2d0", "0d05_2d5_2"};
  char files[4096] = "";
  for (size_t i = 0; i < 8; i++) {
    const size_t used = strlen(files);
    snprintf(files + used, sizeof files - used, " --tensile '%s/%s.csv'", dir, names[i]);
  }
  static const struct {
    const char *area;
    int rc;
    const char *verdict;
  } cases[] = {{"22", 0, "): PASS\n"}, {"14.6666667", 9, "): FAIL\n"}, {"36.6666667", 9, "): FAIL\n"}};
  for (size_t i = 0; i < 3; i++) {
    cli_result r = cli(e, "check --against hossain2012-curves --gauge-length 80 --area %s%s",
                       cases[i].area, files);
    EXPECT_RC(r, cases[i].rc, cases[i].area);
    EXPECT_SUBSTR(r.out, cases[i].verdict, cases[i].area);
    EXPECT_SUBSTR(r.out, "over 55 points of 8 batch curves", cases[i].area);
    EXPECT_SUBSTR(r.out, "spread between the published specimens", cases[i].area);
    cli_free(&r);
  }
  char relax[1100];
  snprintf(relax, sizeof relax, "%s/../single-step-relaxation/1d5.csv", dir);
  cli_result r = cli(e, "check --against hossain2012-curves --json --gauge-length 80 --area 22 "
                        "--tensile '%s'", relax);
  EXPECT_RC(r, 0, "not covered");
  EXPECT_SUBSTR(r.out, "\"verdict\": \"not covered\"", "not covered");
  cli_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_main_job_recovers_sample_truth, setup, teardown),
      cmocka_unit_test_setup_teardown(test_real_uniaxial_files_read_and_fit, setup, teardown),
      cmocka_unit_test_setup_teardown(test_synth_round_trip_recovers_truth, setup, teardown),
      cmocka_unit_test_setup_teardown(test_bad_parameter_files_exit_3, setup, teardown),
      cmocka_unit_test_setup_teardown(test_digitised_curves_by_id, setup, teardown),
      cmocka_unit_test_setup_teardown(test_batch_against_published_curves, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
