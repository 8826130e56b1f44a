/* Fixtures shared by the end-to-end tests of the deapfit command (tests/test_cli.c,
 * tests/test_cli_data.c): a fresh temporary directory per test, the command runner with stdout and
 * stderr captured apart, JSON lookups, a tensile file with its independent linear solve (GSL QR),
 * sha256sum. */
#ifndef DEAP_TEST_CLI_FIXTURE_H
#define DEAP_TEST_CLI_FIXTURE_H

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

static inline int setup(void **state) {
  cli_env *e = calloc(1, sizeof *e);
  if (!e) return -1;
  e->dir = tu_tempdir();
  e->cap = tu_tempdir();
  if (!e->dir || !e->cap) return -1;
  *state = e;
  return 0;
}

static inline int teardown(void **state) {
  cli_env *e = *state;
  tu_rmtree(e->dir);
  tu_rmtree(e->cap);
  free(e->dir);
  free(e->cap);
  free(e);
  return 0;
}

static inline void spit(const char *path, const char *text) {
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_true(fputs(text, f) >= 0);
  assert_int_equal(fclose(f), 0);
}

static inline int exists(const char *path) {
  struct stat st;
  return stat(path, &st) == 0;
}

static inline char *path_in(const cli_env *e, const char *name) {
  size_t n = strlen(e->dir) + strlen(name) + 2;
  char *p = malloc(n);
  assert_non_null(p);
  snprintf(p, n, "%s/%s", e->dir, name);
  return p;
}

/* Run `deapfit ARGS` with the working directory as cwd; stdout and stderr captured apart. */
static inline cli_result cli(const cli_env *e, const char *fmt, ...) {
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
  r.out = tu_read_file_len(outp, NULL);
  r.err = tu_read_file_len(errp, NULL);
  if (!r.out) r.out = calloc(1, 1);
  if (!r.err) r.err = calloc(1, 1);
  return r;
}

static inline void cli_free(cli_result *r) {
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
static inline void expect_dir_holds_only(const cli_env *e, const char *const *names, size_t n) {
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

static inline json_t *load_json_file(const char *path) {
  json_error_t je;
  json_t *j = json_load_file(path, 0, &je);
  if (!j) fail_msg("%s: not valid JSON: %s (line %d)", path, je.text, je.line);
  return j;
}

/* Follow a dotted path ("fit.converged", "inputs.0.sha256"); NULL if absent. */
static inline json_t *jget(json_t *root, const char *dotted) {
  char buf[256];
  snprintf(buf, sizeof buf, "%s", dotted);
  json_t *o = root;
  for (char *tok = strtok(buf, "."); tok && o; tok = strtok(NULL, ".")) {
    if (json_is_array(o)) o = json_array_get(o, strtoul(tok, NULL, 10));
    else o = json_object_get(o, tok);
  }
  return o;
}

static inline double jnum(json_t *root, const char *dotted) {
  json_t *v = jget(root, dotted);
  if (!json_is_number(v)) fail_msg("\"%s\" is not a number", dotted);
  return json_number_value(v);
}

static inline const char *jstr(json_t *root, const char *dotted) {
  json_t *v = jget(root, dotted);
  if (!json_is_string(v)) fail_msg("\"%s\" is not a string", dotted);
  return json_string_value(v);
}

/* Yeoh uniaxial nominal stress (model.md): P = 2 (l - l^-2) (C10 + 2 C20 x + 3 C30 x^2),
 * x = I1 - 3 = l^2 + 2/l - 3. Its three basis functions of C give the linear oracle. */
static inline void yeoh_uniaxial_basis(double stretch, double basis[3]) {
  const double x = stretch * stretch + 2.0 / stretch - 3.0;
  const double k = 2.0 * (stretch - 1.0 / (stretch * stretch));
  basis[0] = k;
  basis[1] = k * 2.0 * x;
  basis[2] = k * 3.0 * x * x;
}

/* A uniaxial tensile CSV (stretch, stress in kPa) with deterministic pseudo-noise, and the
 * stretch/stress values (Pa) as the file states them, for the oracle. */
#define TENSILE_ROWS 60
static inline void write_tensile(const char *path, double scale, double stretch[TENSILE_ROWS],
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
static inline void linear_yeoh_fit(const double *stretch, const double *stress, size_t n, double C[3],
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
static inline void sha256_of(const char *path, char hex[65]) {
  char cmd[2048], out[512];
  snprintf(cmd, sizeof cmd, "sha256sum '%s'", path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_true(strlen(out) >= 64);
  memcpy(hex, out, 64);
  hex[64] = '\0';
}

#endif
