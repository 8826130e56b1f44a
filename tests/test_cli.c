/* End-to-end tests of the deapfit command (DEAP_CLI), run in a fresh temporary directory per
 * test: the parameter file against the contract and an independent linear least-squares solve
 * (GSL QR) and sha256sum, never overwriting, exit codes and messages for bad input and usage
 * errors, non-convergence, the main job on the bundled synthetic sample data against its known
 * truth, the real Zhao files, and the synth -> fit round trip. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include <dirent.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_vector.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define SAMPLE_DIR DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic"
#define CORPUS_BAD DEAP_SOURCE_DIR "/tests/corpus/bad"
#define ZHAO_UNIAXIAL "vhb4910-zhao/uniaxial-loading-unloading"

/* Per-test state: a working directory for the program's files and a separate one for the
 * captured stdout/stderr, so listing the working directory sees only what deapfit wrote. */
typedef struct cli_env {
  char *dir;
  char *cap;
} cli_env;

/* One run of the program. */
typedef struct cli_result {
  int rc;
  char *out; /* stdout */
  char *err; /* stderr */
} cli_result;

static int setup(void **state) {
  cli_env *e = calloc(1, sizeof *e);
  if (!e) return -1;
  e->dir = tu_tempdir();
  e->cap = tu_tempdir();
  if (!e->dir || !e->cap) return -1;
  *state = e;
  return 0;
}

static int teardown(void **state) {
  cli_env *e = *state;
  tu_rmtree(e->dir);
  tu_rmtree(e->cap);
  free(e->dir);
  free(e->cap);
  free(e);
  return 0;
}

/* Whole file as a NUL-terminated string (len may be NULL); NULL if it cannot be read. */
static char *slurp(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  size_t cap = 4096, n = 0, got;
  char *buf = malloc(cap);
  while (buf && (got = fread(buf + n, 1, cap - n - 1, f)) > 0) {
    n += got;
    if (n + 1 >= cap) {
      char *nb = realloc(buf, cap *= 2);
      if (!nb) free(buf);
      buf = nb;
    }
  }
  fclose(f);
  if (!buf) return NULL;
  buf[n] = '\0';
  if (len) *len = n;
  return buf;
}

static void spit(const char *path, const char *text) {
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_true(fputs(text, f) >= 0);
  assert_int_equal(fclose(f), 0);
}

static int exists(const char *path) {
  struct stat st;
  return stat(path, &st) == 0;
}

static char *path_in(const cli_env *e, const char *name) {
  size_t n = strlen(e->dir) + strlen(name) + 2;
  char *p = malloc(n);
  assert_non_null(p);
  snprintf(p, n, "%s/%s", e->dir, name);
  return p;
}

/* Run `deapfit ARGS` with the working directory as cwd; stdout and stderr captured apart. */
static cli_result cli(const cli_env *e, const char *fmt, ...) {
  char args[4096], cmd[8192], outp[1024], errp[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(args, sizeof args, fmt, ap);
  va_end(ap);
  snprintf(outp, sizeof outp, "%s/stdout", e->cap);
  snprintf(errp, sizeof errp, "%s/stderr", e->cap);
  snprintf(cmd, sizeof cmd, "( cd '%s' && '%s' %s >'%s' 2>'%s' )", e->dir, DEAP_CLI, args, outp, errp);
  char junk[256];
  cli_result r;
  r.rc = tu_run(cmd, junk, sizeof junk);
  r.out = slurp(outp, NULL);
  r.err = slurp(errp, NULL);
  if (!r.out) r.out = calloc(1, 1);
  if (!r.err) r.err = calloc(1, 1);
  return r;
}

static void cli_free(cli_result *r) {
  free(r->out);
  free(r->err);
  r->out = r->err = NULL;
}

/* Fails with the command's stderr when the exit code is not the expected one. */
#define EXPECT_RC(r, want, what)                                                               \
  do {                                                                                         \
    if ((r).rc != (want))                                                                      \
      fail_msg("%s: exit %d, expected %d; stderr: %.600s", (what), (r).rc, (want), (r).err);   \
  } while (0)

#define EXPECT_SUBSTR(hay, needle, what)                                                       \
  do {                                                                                         \
    if (!strstr((hay), (needle)))                                                              \
      fail_msg("%s: '%s' not found in: %.800s", (what), (needle), (hay));                      \
  } while (0)

/* Names in the working directory other than the given ones (a leftover file is a failure). */
static void expect_dir_holds_only(const cli_env *e, const char *const *names, size_t n) {
  DIR *d = opendir(e->dir);
  assert_non_null(d);
  struct dirent *de;
  while ((de = readdir(d)) != NULL) {
    if (!strcmp(de->d_name, ".") || !strcmp(de->d_name, "..")) continue;
    int known = 0;
    for (size_t i = 0; i < n; i++) known |= !strcmp(de->d_name, names[i]);
    if (!known) {
      closedir(d);
      fail_msg("unexpected file '%s' left in the working directory", de->d_name);
    }
  }
  closedir(d);
}

static json_t *load_json_file(const char *path) {
  json_error_t je;
  json_t *j = json_load_file(path, 0, &je);
  if (!j) fail_msg("%s: not valid JSON: %s (line %d)", path, je.text, je.line);
  return j;
}

/* Follow a dotted path ("fit.converged", "inputs.0.sha256"); NULL if absent. */
static json_t *jget(json_t *root, const char *dotted) {
  char buf[256];
  snprintf(buf, sizeof buf, "%s", dotted);
  json_t *o = root;
  for (char *tok = strtok(buf, "."); tok && o; tok = strtok(NULL, ".")) {
    if (json_is_array(o)) o = json_array_get(o, strtoul(tok, NULL, 10));
    else o = json_object_get(o, tok);
  }
  return o;
}

static double jnum(json_t *root, const char *dotted) {
  json_t *v = jget(root, dotted);
  if (!json_is_number(v)) fail_msg("\"%s\" is not a number", dotted);
  return json_number_value(v);
}

static const char *jstr(json_t *root, const char *dotted) {
  json_t *v = jget(root, dotted);
  if (!json_is_string(v)) fail_msg("\"%s\" is not a string", dotted);
  return json_string_value(v);
}

/* Yeoh uniaxial nominal stress (model.md): P = 2 (l - l^-2) (C10 + 2 C20 x + 3 C30 x^2),
 * x = I1 - 3 = l^2 + 2/l - 3. Its three basis functions of C give the linear oracle. */
static void yeoh_uniaxial_basis(double stretch, double basis[3]) {
  const double x = stretch * stretch + 2.0 / stretch - 3.0;
  const double k = 2.0 * (stretch - 1.0 / (stretch * stretch));
  basis[0] = k;
  basis[1] = k * 2.0 * x;
  basis[2] = k * 3.0 * x * x;
}

/* A uniaxial tensile CSV (stretch, stress in kPa) with deterministic pseudo-noise, and the
 * stretch/stress values (Pa) as the file states them, for the oracle. */
#define TENSILE_ROWS 60
static void write_tensile(const char *path, double scale, double stretch[TENSILE_ROWS],
                          double stress_Pa[TENSILE_ROWS]) {
  const double C[3] = {3.0e4 * scale, -220.0 * scale, 5.5 * scale};
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  fprintf(f, "stretch,stress [kPa]\n");
  for (int i = 0; i < TENSILE_ROWS; i++) {
    double l = 1.0 + 3.5 * i / (TENSILE_ROWS - 1), b[3];
    yeoh_uniaxial_basis(l, b);
    double p = C[0] * b[0] + C[1] * b[1] + C[2] * b[2] + 400.0 * sin(7.3 * i + 1.0);
    char ls[64], ps[64];
    snprintf(ls, sizeof ls, "%.17g", l);
    snprintf(ps, sizeof ps, "%.17g", p / 1e3);
    fprintf(f, "%s,%s\n", ls, ps);
    stretch[i] = strtod(ls, NULL);
    stress_Pa[i] = strtod(ps, NULL) * 1e3;
  }
  assert_int_equal(fclose(f), 0);
}

/* Least-squares C by Householder QR; also the residual sum of squares, the total sum of squares
 * about the mean and the unscaled covariance (X^T X)^-1. */
static void linear_yeoh_fit(const double *stretch, const double *stress, size_t n, double C[3],
                            double *ssr, double *sst, double cov_unscaled[9]) {
  gsl_matrix *X = gsl_matrix_alloc(n, 3);
  gsl_vector *y = gsl_vector_alloc(n), *tau = gsl_vector_alloc(3), *c = gsl_vector_alloc(3),
             *res = gsl_vector_alloc(n);
  for (size_t i = 0; i < n; i++) {
    double b[3];
    yeoh_uniaxial_basis(stretch[i], b);
    for (int j = 0; j < 3; j++) gsl_matrix_set(X, i, (size_t)j, b[j]);
    gsl_vector_set(y, i, stress[i]);
  }
  gsl_matrix *QR = gsl_matrix_alloc(n, 3);
  gsl_matrix_memcpy(QR, X);
  assert_int_equal(gsl_linalg_QR_decomp(QR, tau), 0);
  assert_int_equal(gsl_linalg_QR_lssolve(QR, tau, y, c, res), 0);
  double mean = 0;
  for (size_t i = 0; i < n; i++) mean += stress[i] / (double)n;
  *ssr = *sst = 0;
  for (size_t i = 0; i < n; i++) {
    *ssr += gsl_vector_get(res, i) * gsl_vector_get(res, i);
    *sst += (stress[i] - mean) * (stress[i] - mean);
  }
  for (int j = 0; j < 3; j++) C[j] = gsl_vector_get(c, (size_t)j);
  /* (X^T X)^-1 = R^-1 R^-T from the upper triangle R of the QR factors. */
  double Rinv[9] = {0};
  for (int j = 0; j < 3; j++) {
    for (int i = j; i >= 0; i--) {
      double s = (i == j) ? 1.0 : 0.0;
      for (int k = i + 1; k <= j; k++) s -= gsl_matrix_get(QR, (size_t)i, (size_t)k) * Rinv[k * 3 + j];
      Rinv[i * 3 + j] = s / gsl_matrix_get(QR, (size_t)i, (size_t)i);
    }
  }
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) {
      double s = 0;
      for (int k = 0; k < 3; k++) s += Rinv[i * 3 + k] * Rinv[j * 3 + k];
      cov_unscaled[i * 3 + j] = s;
    }
  gsl_matrix_free(X);
  gsl_matrix_free(QR);
  gsl_vector_free(y);
  gsl_vector_free(tau);
  gsl_vector_free(c);
  gsl_vector_free(res);
}

/* sha256sum's digest of a file (the independent oracle for inputs[].sha256). */
static void sha256_of(const char *path, char hex[65]) {
  char cmd[2048], out[512];
  snprintf(cmd, sizeof cmd, "sha256sum '%s'", path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_true(strlen(out) >= 64);
  memcpy(hex, out, 64);
  hex[64] = '\0';
}

/* ---- fit -o: the contract and the numbers ---- */

static void test_fit_writes_contract_file_equal_to_linear_solve(void **state) {
  cli_env *e = *state;
  double stretch[TENSILE_ROWS], stress[TENSILE_ROWS];
  char *csv = path_in(e, "t.csv"), *out = path_in(e, "p.json");
  write_tensile(csv, 1.0, stretch, stress);
  for (int b = 0; b < 2; b++) {
    const char *backend = b ? "ceres" : "gsl";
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
  char *first = slurp(out, &len1);
  assert_non_null(first);

  r = cli(e, "fit --tensile t2.csv -o p.json");
  EXPECT_RC(r, 5, "second fit without --force");
  EXPECT_SUBSTR(r.err, "p.json", "the refusal names the file");
  cli_free(&r);
  r = cli(e, "fit --tensile t2.csv -o p.json --json");
  EXPECT_RC(r, 5, "second fit without --force, --json");
  cli_free(&r);
  size_t len2;
  char *second = slurp(out, &len2);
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
  char *t1_now = slurp(t1, NULL);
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
  char *text = slurp(expect_path, NULL);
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
  for (size_t i = 0; i < sizeof lines / sizeof *lines; i++) {
    char buf[512];
    report_line(r.out, lines[i].name, buf, sizeof buf);
    EXPECT_SUBSTR(buf, lines[i].unit, lines[i].name);
    EXPECT_SUBSTR(buf, "95% CI", lines[i].name); /* identified, with an interval */
  }
  EXPECT_SUBSTR(r.out, "main.json", "report names the parameter file");
  cli_free(&r);

  char *out = path_in(e, "main.json");
  json_t *fit = load_json_file(out);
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
    r = cli(e, "fit --tensile s.csv --mode %s --backend %s --json", cases[c].mode, cases[c].backend);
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

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_fit_writes_contract_file_equal_to_linear_solve, setup, teardown),
      cmocka_unit_test_setup_teardown(test_json_stdout_is_the_parameter_file, setup, teardown),
      cmocka_unit_test_setup_teardown(test_existing_output_is_kept_without_force, setup, teardown),
      cmocka_unit_test_setup_teardown(test_bad_input_exits_3_naming_file_and_line, setup, teardown),
      cmocka_unit_test_setup_teardown(test_usage_errors_exit_2, setup, teardown),
      cmocka_unit_test_setup_teardown(test_help_and_version, setup, teardown),
      cmocka_unit_test_setup_teardown(test_no_convergence_exits_4_without_file, setup, teardown),
      cmocka_unit_test_setup_teardown(test_main_job_recovers_sample_truth, setup, teardown),
      cmocka_unit_test_setup_teardown(test_real_uniaxial_files_read_and_fit, setup, teardown),
      cmocka_unit_test_setup_teardown(test_synth_round_trip_recovers_truth, setup, teardown),
      cmocka_unit_test_setup_teardown(test_bad_parameter_files_exit_3, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
