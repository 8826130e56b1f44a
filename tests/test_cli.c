/* End-to-end tests of the deapfit command (DEAP_CLI), run in a fresh temporary directory per
 * test: the parameter file against the contract and an independent linear least-squares solve
 * (GSL QR) and sha256sum, never overwriting, exit codes and messages for bad input and usage
 * errors, non-convergence. The main job, real data and round trips: tests/test_cli_data.c. */
#include "cli_fixture.h"

/* ---- fit -o: the contract and the numbers ---- */

static void test_fit_writes_contract_file_equal_to_linear_solve(void **state) {
  cli_env *e = *state;
  double stretch[TENSILE_ROWS], stress[TENSILE_ROWS];
  char *csv = path_in(e, "t.csv"), *out = path_in(e, "p.json");
  write_tensile(csv, 1.0, stretch, stress);
  for (int b = 0; b < 2; b++) {
    const char *backend = b ? "ceres" : "gsl";
    if (!tu_has_backend(backend)) continue;
    cli_result r = cli(e, "fit --tensile t.csv --backend %s -o p.json --force", backend);
    EXPECT_RC(r, 0, backend);
    cli_free(&r);
    json_t *j = load_json_file(out);
    static const char *keys[] = {
        "schema", "yeoh.C10.value", "yeoh.C10.stderr", "yeoh.C20.value", "yeoh.C30.value",
        "covariance.names", "covariance.matrix", "fit.backend", "fit.iterations",
        "fit.termination", "fit.converged", "fit.cost", "fit.rms_Pa", "fit.r2", "inputs",
        "tool.name", "tool.version", "inputs.0.path", "inputs.0.sha256", "inputs.0.mode",
        "inputs.0.rows", "yeoh.C20.stderr", "yeoh.C30.stderr"};
    for (size_t k = 0; k < sizeof keys / sizeof *keys; k++)
      if (!jget(j, keys[k])) fail_msg("%s: parameter file lacks \"%s\"", backend, keys[k]);
    assert_string_equal(jstr(j, "schema"), "deapfit.params/1");
    assert_string_equal(jstr(j, "tool.name"), "deapfit");
    assert_string_equal(jstr(j, "fit.backend"), backend);
    assert_true(json_is_integer(jget(j, "fit.iterations")));
    assert_true(strlen(jstr(j, "fit.termination")) > 0);
    assert_true(json_is_true(jget(j, "fit.converged")));
    assert_string_equal(jstr(j, "inputs.0.mode"), "uniaxial");
    assert_int_equal((int)jnum(j, "inputs.0.rows"), TENSILE_ROWS);
    assert_true(json_array_size(jget(j, "inputs")) == 1);

    double C[3], ssr, sst, cu[9];
    linear_yeoh_fit(stretch, stress, TENSILE_ROWS, C, &ssr, &sst, cu);
    static const char *names[3] = {"C10", "C20", "C30"};
    const double s2 = ssr / (TENSILE_ROWS - 3);
    json_t *cov_names = jget(j, "covariance.names"), *cov = jget(j, "covariance.matrix");
    assert_int_equal(json_array_size(cov_names), 3);
    assert_int_equal(json_array_size(cov), 3);
    for (int i = 0; i < 3; i++) {
      char key[64], what[64];
      snprintf(key, sizeof key, "yeoh.%s.value", names[i]);
      snprintf(what, sizeof what, "%s %s vs QR", backend, names[i]);
      TU_ASSERT_REL(jnum(j, key), C[i], 1e-8, what);
      /* standard error: sqrt(s^2 (X^T X)^-1_ii), s^2 = SSR / (n - 3) */
      snprintf(key, sizeof key, "yeoh.%s.stderr", names[i]);
      snprintf(what, sizeof what, "%s %s stderr vs QR", backend, names[i]);
      TU_ASSERT_REL(jnum(j, key), sqrt(s2 * cu[i * 4]), 1e-6, what);
      assert_string_equal(json_string_value(json_array_get(cov_names, (size_t)i)), names[i]);
      for (int k = 0; k < 3; k++) {
        snprintf(what, sizeof what, "%s covariance[%d][%d]", backend, i, k);
        TU_ASSERT_REL(json_number_value(json_array_get(json_array_get(cov, (size_t)i), (size_t)k)),
                      s2 * cu[i * 3 + k], 1e-6, what);
      }
    }
    TU_ASSERT_REL(jnum(j, "fit.rms_Pa"), sqrt(ssr / TENSILE_ROWS), 1e-7, "rms_Pa");
    TU_ASSERT_REL(jnum(j, "fit.cost"), 0.5 * ssr, 1e-7, "cost (one file, unit weight)");
    TU_ASSERT_REL(jnum(j, "fit.r2"), 1.0 - ssr / sst, 1e-10, "r2");

    char hex[65];
    sha256_of(csv, hex);
    assert_string_equal(jstr(j, "inputs.0.sha256"), hex);
    json_decref(j);
  }
  static const char *left[] = {"t.csv", "p.json"};
  expect_dir_holds_only(e, left, 2);
  free(csv);
  free(out);
}

static void test_json_stdout_is_the_parameter_file(void **state) {
  cli_env *e = *state;
  double stretch[TENSILE_ROWS], stress[TENSILE_ROWS];
  char *csv = path_in(e, "t.csv"), *out = path_in(e, "p.json");
  write_tensile(csv, 1.0, stretch, stress);
  cli_result r = cli(e, "fit --tensile t.csv --json");
  EXPECT_RC(r, 0, "fit --json");
  json_error_t je;
  json_t *from_stdout = json_loads(r.out, 0, &je); /* the whole of stdout: no report around it */
  if (!from_stdout) fail_msg("--json stdout is not JSON: %s; stdout: %.300s", je.text, r.out);
  assert_string_equal(jstr(from_stdout, "schema"), "deapfit.params/1");
  cli_free(&r);
  static const char *only_csv[] = {"t.csv"};
  expect_dir_holds_only(e, only_csv, 1); /* --json alone writes no file */
  r = cli(e, "fit --tensile t.csv --json -o p.json");
  EXPECT_RC(r, 0, "fit --json -o");
  json_t *again = json_loads(r.out, 0, &je);
  assert_non_null(again);
  json_t *file = load_json_file(out);
  assert_true(json_equal(again, file));
  assert_true(json_equal(from_stdout, file));
  cli_free(&r);
  json_decref(again);
  json_decref(file);
  json_decref(from_stdout);
  free(csv);
  free(out);
}

/* ---- never overwrite ---- */

static void test_existing_output_is_kept_without_force(void **state) {
  cli_env *e = *state;
  double stretch[TENSILE_ROWS], stress[TENSILE_ROWS];
  char *t1 = path_in(e, "t.csv"), *t2 = path_in(e, "t2.csv"), *out = path_in(e, "p.json");
  write_tensile(t1, 1.0, stretch, stress);
  write_tensile(t2, 1.5, stretch, stress);
  cli_result r = cli(e, "fit --tensile t.csv -o p.json");
  EXPECT_RC(r, 0, "first fit");
  cli_free(&r);
  size_t len1;
  char *first = tu_read_file_len(out, &len1);
  assert_non_null(first);

  r = cli(e, "fit --tensile t2.csv -o p.json");
  EXPECT_RC(r, 5, "second fit without --force");
  EXPECT_SUBSTR(r.err, "p.json", "the refusal names the file");
  cli_free(&r);
  r = cli(e, "fit --tensile t2.csv -o p.json --json");
  EXPECT_RC(r, 5, "second fit without --force, --json");
  cli_free(&r);
  size_t len2;
  char *second = tu_read_file_len(out, &len2);
  assert_non_null(second);
  assert_int_equal(len1, len2);
  assert_memory_equal(first, second, len1);
  static const char *left[] = {"t.csv", "t2.csv", "p.json"};
  expect_dir_holds_only(e, left, 3); /* no p.json.tmp.* */

  r = cli(e, "fit --tensile t2.csv -o p.json --force");
  EXPECT_RC(r, 0, "fit --force");
  cli_free(&r);
  json_t *j = load_json_file(out);
  const char *path = jstr(j, "inputs.0.path");
  assert_true(strlen(path) >= 6 && !strcmp(path + strlen(path) - 6, "t2.csv"));
  char hex[65];
  sha256_of(t2, hex);
  assert_string_equal(jstr(j, "inputs.0.sha256"), hex);
  json_decref(j);
  expect_dir_holds_only(e, left, 3);

  /* synth obeys the same rule */
  r = cli(e, "synth p.json -o t.csv");
  EXPECT_RC(r, 5, "synth onto an existing file");
  cli_free(&r);
  char *t1_now = tu_read_file_len(t1, NULL);
  assert_non_null(t1_now);
  assert_true(!strncmp(t1_now, "stretch,stress [kPa]\n", 21));
  free(t1_now);
  free(first);
  free(second);
  free(t1);
  free(t2);
  free(out);
}

/* ---- bad input ---- */

/* The CLI flags that give the reader options an .expect file sets, and its expected line. */
static void expect_to_flags(const char *expect_path, char *flags, size_t n, long *line,
                            const char **file_flag) {
  char *text = tu_read_file_len(expect_path, NULL);
  assert_non_null(text);
  flags[0] = '\0';
  *line = 0;
  *file_flag = "--tensile";
  size_t used = 0;
  for (char *s = strtok(text, "\n"); s; s = strtok(NULL, "\n")) {
    char *v = strchr(s, ' ');
    if (s[0] == '#' || !v) continue;
    *v++ = '\0';
    const char *add = NULL;
    char tmp[600];
    if (!strcmp(s, "line")) *line = strtol(v, NULL, 10);
    else if (!strcmp(s, "kind") && !strcmp(v, "relaxation")) *file_flag = "--relax";
    else if (!strcmp(s, "gauge_mm")) snprintf(tmp, sizeof tmp, " --gauge-length %s", v), add = tmp;
    else if (!strcmp(s, "area_mm2")) snprintf(tmp, sizeof tmp, " --area %s", v), add = tmp;
    else if (!strcmp(s, "columns")) snprintf(tmp, sizeof tmp, " --columns '%s'", v), add = tmp;
    else if (!strcmp(s, "allow_compression") && !strcmp(v, "1")) add = " --allow-compression";
    else if (!strcmp(s, "allow_nonrelaxing") && !strcmp(v, "1")) add = " --allow-nonrelaxing";
    if (add && used + strlen(add) + 1 < n) {
      memcpy(flags + used, add, strlen(add) + 1);
      used += strlen(add);
    }
  }
  free(text);
}

static void test_bad_input_exits_3_naming_file_and_line(void **state) {
  cli_env *e = *state;
  DIR *d = opendir(CORPUS_BAD);
  assert_non_null(d);
  struct dirent *de;
  int tried = 0, k = 0;
  /* Under the (slow) sanitizer build every third case; the checks stay the same. */
  const int stride = tu_sanitized() ? 3 : 1;
  while ((de = readdir(d)) != NULL) {
    size_t len = strlen(de->d_name);
    if (len < 5 || strcmp(de->d_name + len - 4, ".csv") != 0) continue;
    if (k++ % stride) continue;
    char csv[1024], expect[1024], flags[1024];
    snprintf(csv, sizeof csv, "%s/%s", CORPUS_BAD, de->d_name);
    snprintf(expect, sizeof expect, "%s/%.*s.expect", CORPUS_BAD, (int)(len - 4), de->d_name);
    if (!exists(expect)) continue;
    long line;
    const char *file_flag;
    expect_to_flags(expect, flags, sizeof flags, &line, &file_flag);
    cli_result r = cli(e, "fit %s '%s'%s -o out.json", file_flag, csv, flags);
    if (r.rc != 3)
      fail_msg("%s: exit %d, expected 3 (bad input); stderr: %.400s", de->d_name, r.rc, r.err);
    char where[1100];
    if (line > 0) snprintf(where, sizeof where, "%s:%ld:", csv, line);
    else snprintf(where, sizeof where, "%s", csv);
    EXPECT_SUBSTR(r.err, where, de->d_name);
    expect_dir_holds_only(e, NULL, 0); /* neither out.json nor a temp file */
    cli_free(&r);
    tried++;
  }
  closedir(d);
  assert_true(tried >= (tu_sanitized() ? 6 : 20));
}

static void test_usage_errors_exit_2(void **state) {
  cli_env *e = *state;
  double stretch[TENSILE_ROWS], stress[TENSILE_ROWS];
  char *csv = path_in(e, "t.csv");
  write_tensile(csv, 1.0, stretch, stress);
  static const struct {
    const char *args, *says;
  } cases[] = {
      {"fit --tensile t.csv --bogus -o p.json", "--bogus"},
      {"fit --tensile", "--tensile"},
      {"fit --tensile t.csv -o", "-o"},
      {"fit --tensile t.csv --gauge-length -o p.json", "--gauge-length"},
      {"fit --tensile t.csv --mode torsion -o p.json", "torsion"},
      {"fit --tensile t.csv --prony-terms 99 -o p.json", "--prony-terms"},
      {"fit --tensile t.csv --prony-terms -1 -o p.json", "--prony-terms"},
      {"fit --tensile t.csv --backend nope -o p.json", "--backend"},
      {"fit --tensile t.csv --max-iterations 0 -o p.json", NULL}, /* exits 2 silently */
      {"fit --tensile t.csv --gauge-length 0 -o p.json", NULL},   /* exits 2 silently */
      {"fit --tensile t.csv --gauge-length abc -o p.json", "--gauge-length"},
      {"fit --tensile t.csv", "-o"},
      {"fit -o p.json", "--tensile"},
      {"fit t.csv -o p.json", "t.csv"},
      {"t.csv --bogus", "--bogus"},
      {"synth", "synth"},
      {"synth p.json --protocol twist -o s.csv", "--protocol"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
    cli_result r = cli(e, "%s", cases[i].args);
    EXPECT_RC(r, 2, cases[i].args);
    if (cases[i].says) EXPECT_SUBSTR(r.err, cases[i].says, cases[i].args);
    assert_true(r.out[0] == '\0'); /* errors go to stderr only */
    cli_free(&r);
  }
  cli_result r = cli(e, "%s", "");
  EXPECT_RC(r, 2, "no arguments");
  cli_free(&r);
  static const char *only_csv[] = {"t.csv"};
  expect_dir_holds_only(e, only_csv, 1);
  free(csv);
}

static void test_help_and_version(void **state) {
  cli_env *e = *state;
  cli_result r = cli(e, "--help");
  EXPECT_RC(r, 0, "--help");
  EXPECT_SUBSTR(r.out, "Units", "--help");
  EXPECT_SUBSTR(r.out, "Pa", "--help");
  EXPECT_SUBSTR(r.out, "tau in s", "--help");
  cli_free(&r);
  r = cli(e, "help fit");
  EXPECT_RC(r, 0, "help fit");
  EXPECT_SUBSTR(r.out, "--tensile", "help fit");
  EXPECT_SUBSTR(r.out, "kPa", "help fit");
  EXPECT_SUBSTR(r.out, "MM2", "help fit");
  EXPECT_SUBSTR(r.out, "--gauge-length MM", "help fit");
  cli_free(&r);
  r = cli(e, "fit --help");
  EXPECT_RC(r, 0, "fit --help");
  EXPECT_SUBSTR(r.out, "--tensile", "fit --help");
  cli_free(&r);
  r = cli(e, "help synth");
  EXPECT_RC(r, 0, "help synth");
  EXPECT_SUBSTR(r.out, "1/s", "help synth");
  cli_free(&r);

  /* --version agrees with the version the parameter file records */
  r = cli(e, "--version");
  EXPECT_RC(r, 0, "--version");
  EXPECT_SUBSTR(r.out, "deapfit ", "--version");
  double stretch[TENSILE_ROWS], stress[TENSILE_ROWS];
  char *csv = path_in(e, "t.csv");
  write_tensile(csv, 1.0, stretch, stress);
  cli_result f = cli(e, "fit --tensile t.csv --json");
  EXPECT_RC(f, 0, "fit --json");
  json_t *j = json_loads(f.out, 0, NULL);
  assert_non_null(j);
  char want[128];
  snprintf(want, sizeof want, "deapfit %s\n", jstr(j, "tool.version"));
  assert_string_equal(r.out, want);
  json_decref(j);
  cli_free(&f);
  cli_free(&r);
  free(csv);
}

/* ---- a fit that cannot converge ---- */

static void test_no_convergence_exits_4_without_file(void **state) {
  cli_env *e = *state;
  cli_result r = cli(e, "fit --relax '%s/relax.csv' --prony-terms 3 --max-iterations 1 -o p.json",
                     SAMPLE_DIR);
  EXPECT_RC(r, 4, "--max-iterations 1");
  EXPECT_SUBSTR(r.err, "not converge", "--max-iterations 1");
  cli_free(&r);
  r = cli(e, "'%s/tensile.csv' '%s/relax.csv' --prony-terms 2 --max-iterations 1 -o p.json "
             "--no-simulate", SAMPLE_DIR, SAMPLE_DIR);
  EXPECT_RC(r, 4, "main job, --max-iterations 1");
  cli_free(&r);
  expect_dir_holds_only(e, NULL, 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_fit_writes_contract_file_equal_to_linear_solve, setup, teardown),
      cmocka_unit_test_setup_teardown(test_json_stdout_is_the_parameter_file, setup, teardown),
      cmocka_unit_test_setup_teardown(test_existing_output_is_kept_without_force, setup, teardown),
      cmocka_unit_test_setup_teardown(test_bad_input_exits_3_naming_file_and_line, setup, teardown),
      cmocka_unit_test_setup_teardown(test_usage_errors_exit_2, setup, teardown),
      cmocka_unit_test_setup_teardown(test_help_and_version, setup, teardown),
      cmocka_unit_test_setup_teardown(test_no_convergence_exits_4_without_file, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
