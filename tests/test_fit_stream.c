/* deap_fit_stream: a purely hyperelastic fit of files read in one streaming pass, against
 * deap_record_read + deap_fit on the same files (bit-identical while dips after a peak stay under
 * a chunk, equal to rounding otherwise), against a fit of the loading rows alone (the branch's
 * end found without knowing the peak in advance), from a FIFO, and its refusals. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/fit.h"
#include "deapfit/model.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "params_internal.h" /* the fitted set's fields are what these tests compare */

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

static const double TRUTH[3] = {30e3, -300.0, 8.0}; /* Pa: VHB-like Yeoh constants */

/* A tensile history: stretch(i) by kind; stress Yeoh(TRUTH) plus a deterministic noise of 1% of
 * 30 kPa (an LCG). kind 0: ramp to 4 then unloading; 1: a ramp with a 60-row dip (under one
 * chunk) at one third; 2: a ramp with a 700-row dip; 3: the loading ramp of kind 0 only. */
static double stretch_of(int kind, size_t i, size_t n) {
  const double x = (double)i / (double)(n - 1);
  if (kind == 0 || kind == 3) return x < 0.6 ? 1 + 3 * x / 0.6 : 4 - 2.5 * (x - 0.6) / 0.4;
  const size_t dip = kind == 1 ? 60 : 700, at = n / 3;
  const double base = 1 + 3 * x;
  if (i >= at && i < at + dip) return 1 + 3 * (double)at / (double)(n - 1) - 0.05 * sin(M_PI * (double)(i - at) / (double)dip);
  return base;
}

static const char *write_history(const char *dir, const char *name, int kind, size_t n, char *path,
                                 size_t np) {
  snprintf(path, np, "%s/%s", dir, name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "time [s],stretch,stress [kPa]\n");
  unsigned long s = 12345;
  const size_t rows = kind == 3 ? (size_t)(0.6 * (double)(n - 1)) + 1 : n;
  for (size_t i = 0; i < rows; i++) {
    s = s * 6364136223846793005UL + 1442695040888963407UL;
    const double u = (double)(s >> 11) / 9007199254740992.0 - 0.5;
    const double l = stretch_of(kind, i, n);
    const double p = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, TRUTH, l, NULL, NULL) + 300.0 * u;
    fprintf(f, "%.17g,%.17g,%.17g\n", 0.01 * (double)i, l, p / 1e3);
  }
  fclose(f);
  return path;
}

typedef struct fixture {
  char *dir;
  deap_params *a, *b;
} fixture;

static int setup(void **state) {
  fixture *fx = calloc(1, sizeof *fx);
  if (!fx || !(fx->dir = tu_tempdir())) return -1;
  fx->a = deap_params_alloc();
  fx->b = deap_params_alloc();
  *state = fx;
  return fx->a && fx->b ? 0 : -1;
}

static int teardown(void **state) {
  fixture *fx = *state;
  tu_rmtree(fx->dir);
  free(fx->dir);
  deap_params_free(fx->a);
  deap_params_free(fx->b);
  free(fx);
  return 0;
}

/* deap_record_read + deap_fit of the files into p. */
static void fit_records(const char *const *paths, size_t n, const deap_fit_options *fo, deap_params *p) {
  deap_record *recs[4] = {NULL};
  deap_error err;
  for (size_t f = 0; f < n; f++)
    if (deap_record_read(paths[f], NULL, &recs[f], &err)) fail_msg("%s", err.message);
  if (deap_fit((const deap_record *const *)recs, n, fo, p, &err)) fail_msg("deap_fit: %s", err.message);
  for (size_t f = 0; f < n; f++) deap_record_free(recs[f]);
}

static void fit_streamed(const char *const *paths, size_t n, const deap_fit_options *fo, deap_params *p) {
  deap_read_options ro[4];
  for (size_t f = 0; f < n; f++) ro[f] = deap_read_default_options();
  deap_error err;
  size_t bad = 99;
  if (deap_fit_stream(paths, ro, n, fo, p, NULL, &bad, &err)) fail_msg("deap_fit_stream: %s", err.message);
  assert_int_equal(bad, n);
}

/* Every fitted value, error, statistic and input statistic of a and b within rel (0: identical). */
static void expect_same(const deap_params *a, const deap_params *b, double rel) {
  assert_int_equal(a->n_fit_params, b->n_fit_params);
  for (size_t i = 0; i < a->n_fit_params; i++) {
    if (rel == 0) {
      if (a->value[i] != b->value[i] || a->std_error[i] != b->std_error[i])
        fail_msg("%s: %.17g +- %.17g vs %.17g +- %.17g", a->names[i], a->value[i], a->std_error[i],
                 b->value[i], b->std_error[i]);
    } else {
      TU_ASSERT_REL(b->value[i], a->value[i], rel, a->names[i]);
      TU_ASSERT_REL(b->std_error[i], a->std_error[i], 1e3 * rel, "std error");
    }
  }
  TU_ASSERT_REL(b->rms_Pa, a->rms_Pa, rel > 0 ? rel * 1e3 : 0, "rms");
  TU_ASSERT_REL(b->r2, a->r2, rel > 0 ? rel * 1e3 : 0, "r2");
  assert_int_equal(a->n_inputs, b->n_inputs);
  assert_int_equal(a->n_observations, b->n_observations);
  for (size_t f = 0; f < a->n_inputs; f++) {
    assert_string_equal(a->inputs[f].sha256, b->inputs[f].sha256);
    assert_int_equal(a->inputs[f].rows, b->inputs[f].rows);
    assert_int_equal(a->inputs[f].rows_used, b->inputs[f].rows_used);
    assert_true(a->inputs[f].weight == b->inputs[f].weight);
    assert_true(a->inputs[f].peak_stretch == b->inputs[f].peak_stretch);
    assert_true(a->inputs[f].peak_stress_Pa == b->inputs[f].peak_stress_Pa);
  }
  assert_string_equal(a->warnings, b->warnings);
}

/* Loading then unloading; a dip shorter than a chunk; both branches: bit-identical to the
 * record path. A 700-row dip (merged as a factor): equal to 1e-12. */
static void test_stream_matches_records(void **state) {
  fixture *fx = *state;
  char p0[1024], p1[1024], p2[1024];
  const char *unload = write_history(fx->dir, "unload.csv", 0, 20000, p0, sizeof p0);
  const char *shortdip = write_history(fx->dir, "dip60.csv", 1, 20000, p1, sizeof p1);
  const char *longdip = write_history(fx->dir, "dip700.csv", 2, 20000, p2, sizeof p2);
  deap_fit_options fo = deap_fit_default_options();
  const char *one[1] = {unload};
  fit_records(one, 1, &fo, fx->a);
  fit_streamed(one, 1, &fo, fx->b);
  expect_same(fx->a, fx->b, 0);
  assert_int_equal(fx->b->inputs[0].rows, 20000);
  assert_int_equal(fx->b->inputs[0].rows_used, 11999 + 1); /* rows 0..peak (x = 0.6) */
  fo.branch = DEAP_BRANCH_ALL;
  fit_records(one, 1, &fo, fx->a);
  fit_streamed(one, 1, &fo, fx->b);
  expect_same(fx->a, fx->b, 0);
  assert_int_equal(fx->b->inputs[0].rows_used, 20000);
  fo.branch = DEAP_BRANCH_AUTO;
  one[0] = shortdip;
  fit_records(one, 1, &fo, fx->a);
  fit_streamed(one, 1, &fo, fx->b);
  expect_same(fx->a, fx->b, 0);
  assert_int_equal(fx->b->inputs[0].rows_used, 20000);
  one[0] = longdip;
  fit_records(one, 1, &fo, fx->a);
  fit_streamed(one, 1, &fo, fx->b);
  expect_same(fx->a, fx->b, 1e-12);
  /* two files, weighted 1/range each, without the prediction error */
  const char *two[2] = {unload, shortdip};
  fo.prediction_error = 0;
  fit_records(two, 2, &fo, fx->a);
  fit_streamed(two, 2, &fo, fx->b);
  expect_same(fx->a, fx->b, 0);
  assert_true(fx->b->inputs[0].weight != 1.0);
}

/* The loading branch found while streaming equals a fit of a file holding only the loading rows
 * (an oracle that needs no peak logic), and the fit recovers the truth to its noise. */
static void test_stream_branch_oracle(void **state) {
  fixture *fx = *state;
  char p0[1024], p3[1024];
  const char *full[1] = {write_history(fx->dir, "full.csv", 0, 20000, p0, sizeof p0)};
  const char *loading[1] = {write_history(fx->dir, "loading.csv", 3, 20000, p3, sizeof p3)};
  deap_fit_options fo = deap_fit_default_options();
  fit_streamed(full, 1, &fo, fx->a);
  fit_records(loading, 1, &fo, fx->b);
  for (int j = 0; j < 3; j++) assert_true(fx->a->value[j] == fx->b->value[j]);
  TU_ASSERT_REL(fx->a->value[0], TRUTH[0], 5e-3, "C10 against the truth");
}

/* A FIFO (no second pass possible) gives the same fit as the regular file. */
static void test_stream_fifo(void **state) {
  fixture *fx = *state;
  char p0[1024], fifo[1100];
  const char *file[1] = {write_history(fx->dir, "f.csv", 0, 5000, p0, sizeof p0)};
  snprintf(fifo, sizeof fifo, "%s/pipe.csv", fx->dir);
  assert_int_equal(mkfifo(fifo, 0600), 0);
  char *text = tu_read_file(p0);
  assert_non_null(text);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    FILE *w = fopen(fifo, "w");
    if (w) fputs(text, w);
    _exit(w && fclose(w) == 0 ? 0 : 1);
  }
  free(text);
  deap_fit_options fo = deap_fit_default_options();
  const char *pipe[1] = {fifo};
  fit_streamed(pipe, 1, &fo, fx->b);
  int status = 0;
  waitpid(pid, &status, 0);
  assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  fit_records(file, 1, &fo, fx->a);
  for (int j = 0; j < 3; j++) assert_true(fx->a->value[j] == fx->b->value[j]);
  assert_string_equal(fx->a->inputs[0].sha256, fx->b->inputs[0].sha256);
}

/* What the streamed fit refuses: options that need the records, a relaxation file, the same
 * file twice, a file failing the reader's checks (named, with its index). */
static void test_stream_refusals(void **state) {
  fixture *fx = *state;
  char p0[1024];
  const char *good = write_history(fx->dir, "g.csv", 0, 2000, p0, sizeof p0);
  char bad[1100];
  snprintf(bad, sizeof bad, "%s/bad.csv", fx->dir);
  FILE *f = fopen(bad, "w");
  assert_non_null(f);
  fprintf(f, "time [s],stretch,stress [Pa]\n0,1,0\n1,1.1,10\n0.5,1.2,20\n2,1.3,30\n3,1.4,40\n");
  fclose(f);
  deap_read_options ro[2] = {deap_read_default_options(), deap_read_default_options()};
  deap_error err;
  size_t idx = 99;
  const char *paths[2] = {good, bad};
  deap_fit_options fo = deap_fit_default_options();
  fo.prediction_error = 0;
  assert_int_equal(deap_fit_stream(paths, ro, 2, &fo, fx->a, NULL, &idx, &err), DEAP_EDATA);
  assert_int_equal(idx, 1);
  assert_non_null(strstr(err.file, "bad.csv"));
  assert_int_equal(err.line, 4);
  paths[1] = good;
  assert_int_equal(deap_fit_stream(paths, ro, 2, &fo, fx->a, NULL, &idx, &err), DEAP_EINVAL);
  assert_int_equal(idx, 2);
  assert_non_null(strstr(err.message, "same data"));
  fo.prediction_error = 1;
  assert_int_equal(deap_fit_stream(paths, ro, 2, &fo, fx->a, NULL, NULL, &err), DEAP_EINVAL);
  fo = deap_fit_default_options();
  fo.prony_terms = 2;
  assert_int_equal(deap_fit_stream(paths, ro, 1, &fo, fx->a, NULL, NULL, &err), DEAP_EINVAL);
  fo = deap_fit_default_options();
  fo.max_rows_per_file = 100;
  assert_int_equal(deap_fit_stream(paths, ro, 1, &fo, fx->a, NULL, NULL, &err), DEAP_EINVAL);
  fo = deap_fit_default_options();
  ro[0].kind = DEAP_TEST_RELAXATION;
  assert_int_equal(deap_fit_stream(paths, ro, 1, &fo, fx->a, NULL, &idx, &err), DEAP_EINVAL);
  assert_int_equal(idx, 0);
}

/* Peak resident memory (kB) of a child process running the streamed (stream 1) or the record
 * fit (stream 0) of path, above the test process's own at the fork. */
static long child_rss_kB(const char *path, int stream) {
  struct rusage self;
  getrusage(RUSAGE_SELF, &self);
  fflush(NULL);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    deap_params *p = deap_params_alloc();
    deap_fit_options fo = deap_fit_default_options();
    deap_read_options ro = deap_read_default_options();
    deap_error err;
    deap_record *rec = NULL;
    int rc = !p ? 1
             : stream ? deap_fit_stream(&path, &ro, 1, &fo, p, NULL, NULL, &err)
                      : deap_record_read(path, &ro, &rec, &err) ||
                            deap_fit((const deap_record *const *)&rec, 1, &fo, p, &err);
    _exit(rc ? 1 : 0);
  }
  int status = 0;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  struct rusage ch;
  getrusage(RUSAGE_CHILDREN, &ch);
  return ch.ru_maxrss - self.ru_maxrss;
}

/* Memory flat in the row count: a 600,000-row file (32 MB) fitted streamed stays within 8 MB of
 * the test process, the record fit of the same file takes over 15 MB more (its arrays: 32 bytes
 * a row), so the measurement can tell them apart. The record fit runs second: RUSAGE_CHILDREN is
 * the largest child so far. Skipped under the sanitizers (their shadow memory). */
static void test_stream_memory_flat(void **state) {
  fixture *fx = *state;
  if (tu_sanitized()) skip();
  char path[1024];
  snprintf(path, sizeof path, "%s/big.csv", fx->dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "stretch,stress [Pa]\n");
  const size_t n = 600000;
  for (size_t i = 0; i < n; i++) {
    const double l = 1 + 3 * (double)i / (double)n;
    fprintf(f, "%.9f,%.3f\n", l, deap_yeoh_stress(DEAP_MODE_UNIAXIAL, TRUTH, l, NULL, NULL) + (double)(i % 7));
  }
  fclose(f);
  const long streamed = child_rss_kB(path, 1), recorded = child_rss_kB(path, 0);
  print_message("peak RSS above the test process: streamed %ld kB, records %ld kB\n", streamed, recorded);
  if (!(streamed < 8 * 1024)) fail_msg("the streamed fit took %ld kB", streamed);
  if (!(recorded > streamed + 15 * 1024)) fail_msg("the record fit took only %ld kB (streamed %ld kB)", recorded, streamed);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_stream_matches_records, setup, teardown),
      cmocka_unit_test_setup_teardown(test_stream_branch_oracle, setup, teardown),
      cmocka_unit_test_setup_teardown(test_stream_fifo, setup, teardown),
      cmocka_unit_test_setup_teardown(test_stream_refusals, setup, teardown),
      cmocka_unit_test_setup_teardown(test_stream_memory_flat, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
