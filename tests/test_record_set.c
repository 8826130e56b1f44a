/* Files of several curves keyed by an id column, with a stretch-rate column instead of time
 * (deap_record_read_set): synthetic files whose time, built from the rate, is exact in binary
 * floating point (steps of 0.25 in stretch at 0.25 or 0.5 1/s), the error locations, and the
 * digitised Hossain 2012 curves against an independent sscanf parse of their text. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/record.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define skip_msg(why)                                                                          \
  do {                                                                                         \
    print_message("skipped: %s\n", (why));                                                     \
    skip();                                                                                    \
  } while (0)

static deap_record **read_set(const char *path, const deap_read_options *o, size_t *n) {
  deap_record **recs = NULL;
  deap_error err;
  const int rc = deap_record_read_set(path, o, &recs, n, &err);
  if (rc) fail_msg("%s", err.message);
  return recs;
}

/* The error of a read that must fail: its code, line and column. */
static void expect_error(const char *path, const deap_read_options *o, int code, long line,
                         long column, const char *words) {
  deap_record **recs = (deap_record **)1;
  size_t n = 7;
  deap_error err;
  const int rc = deap_record_read_set(path, o, &recs, &n, &err);
  assert_int_equal(rc, code);
  assert_null(recs);
  assert_int_equal(n, 0);
  assert_int_equal(err.line, line);
  assert_int_equal(err.column, column);
  assert_non_null(strstr(err.file, "c.csv"));
  if (!strstr(err.message, words)) fail_msg("message '%s' lacks '%s'", err.message, words);
}

/* Two curves, the second interleaved with the first: split by id in order of first
 * appearance, time from each curve's own rate (closed form: t_i = sum |d stretch| / rate). */
static void test_two_curves(void **state) {
  tu_dir_fixture *fx = *state;
  const char *path = TU_WRITE(fx, "c.csv",
                              "id,stretch,stress [kPa],rate\n"
                              "7,1,0,0.25\n"
                              "7,1.25,10,0.25\n"
                              "9,1,0,0.5\n"
                              "7,1.5,20,0.25\n"
                              "9,1.5,15,0.5\n"
                              "7,1.75,30,0.25\n"
                              "9,2,25,0.5\n"
                              "7,1.5,12,0.25\n"
                              "9,1.5,9,0.5\n"
                              "7,1.25,4,0.25\n");
  const deap_read_options o = deap_read_default_options();
  size_t n = 0;
  deap_record **r = read_set(path, &o, &n);
  assert_int_equal(n, 2);
  static const double t7[] = {0, 1, 2, 3, 4, 5}, s7[] = {0, 10e3, 20e3, 30e3, 12e3, 4e3};
  static const double l7[] = {1, 1.25, 1.5, 1.75, 1.5, 1.25};
  static const long line7[] = {2, 3, 5, 7, 9, 11};
  static const double t9[] = {0, 1, 2, 3}, s9[] = {0, 15e3, 25e3, 9e3}, l9[] = {1, 1.5, 2, 1.5};
  static const long line9[] = {4, 6, 8, 10};
  assert_int_equal(r[0]->n, 6);
  assert_int_equal(r[1]->n, 4);
  assert_non_null(r[0]->time);
  for (size_t i = 0; i < 6; i++) {
    assert_true(r[0]->time[i] == t7[i]);
    assert_true(r[0]->stretch[i] == l7[i]);
    assert_true(r[0]->stress[i] == s7[i]);
    assert_int_equal(r[0]->line[i], line7[i]);
  }
  for (size_t i = 0; i < 4; i++) {
    assert_true(r[1]->time[i] == t9[i]);
    assert_true(r[1]->stretch[i] == l9[i]);
    assert_true(r[1]->stress[i] == s9[i]);
    assert_int_equal(r[1]->line[i], line9[i]);
  }
  assert_true(r[0]->peak_stretch == 1.75);
  assert_int_equal(r[0]->peak_index, 3);
  assert_true(r[1]->peak_stretch == 2);
  assert_non_null(strstr(r[0]->path, "c.csv#id=7"));
  assert_non_null(strstr(r[1]->path, "c.csv#id=9"));
  assert_non_null(strstr(r[0]->notes, "0.25 1/s"));
  assert_non_null(strstr(r[1]->notes, "curve id 9 of 2"));
  /* each curve its own digest, stable from read to read */
  assert_string_not_equal(r[0]->sha256, r[1]->sha256);
  size_t n2 = 0;
  deap_record **again = read_set(path, &o, &n2);
  assert_string_equal(again[0]->sha256, r[0]->sha256);
  deap_record_set_free(again, n2);
  deap_record_set_free(r, n);
}

/* Without id and rate columns: the one record deap_record_read gives; a rate column without
 * an id column: one curve with time from it. */
static void test_one_curve(void **state) {
  tu_dir_fixture *fx = *state;
  const deap_read_options o = deap_read_default_options();
  const char *plain = TU_WRITE(fx, "p.csv", "time,stretch,stress [Pa]\n0,1,0\n1,1.5,5\n2,2,9\n"
                                            "3,1.5,4\n");
  size_t n = 0;
  deap_record **r = read_set(plain, &o, &n);
  deap_record *one = tu_read_record(plain, &o);
  assert_int_equal(n, 1);
  assert_int_equal(r[0]->n, one->n);
  assert_string_equal(r[0]->path, one->path);
  assert_string_equal(r[0]->sha256, one->sha256);
  for (size_t i = 0; i < one->n; i++) assert_true(r[0]->time[i] == one->time[i]);
  deap_record_free(one);
  deap_record_set_free(r, n);
  const char *rated = TU_WRITE(fx, "r.csv", "stretch,stress [Pa],stretch rate\n1,0,0.5\n"
                                            "1.5,5,0.5\n2,9,0.5\n1.5,4,0.5\n1,0,0.5\n");
  r = read_set(rated, &o, &n);
  assert_int_equal(n, 1);
  static const double t[] = {0, 1, 2, 3, 4};
  for (size_t i = 0; i < 5; i++) assert_true(r[0]->time[i] == t[i]);
  assert_non_null(strstr(r[0]->notes, "stretch rate column, 0.5 1/s"));
  deap_record_set_free(r, n);
}

/* Bad curves are refused at the line and column of the fault. */
static void test_errors(void **state) {
  tu_dir_fixture *fx = *state;
  const deap_read_options o = deap_read_default_options();
  const char *p = TU_WRITE(fx, "c.csv", "id,stretch,stress [Pa],rate\n1,1,0,0.1\n1,1.2,5,0.1\n"
                                        "1,1.4,9,0.2\n1,1.2,4,0.1\n");
  expect_error(p, &o, DEAP_EDATA, 4, 4, "differs from the 0.1 1/s of curve id 1 on line 2");
  p = TU_WRITE(fx, "c.csv", "id,stretch,stress [Pa],rate\n1,1,0,0.1\n1,1.2,5,0\n1,1.4,9,0.1\n"
                            "1,1.2,4,0.1\n");
  expect_error(p, &o, DEAP_EDATA, 3, 4, "expected a number > 0");
  p = TU_WRITE(fx, "c.csv", "id,stretch,stress [Pa],rate\n1,1,0,0.1\n1,1.2,5,0.1\n,1.4,9,0.1\n"
                            "1,1.2,4,0.1\n");
  expect_error(p, &o, DEAP_EPARSE, 4, 1, "empty id");
  /* a curve of three rows is too short to fit; the reader names its last line */
  p = TU_WRITE(fx, "c.csv", "id,stretch,stress [Pa],rate\n1,1,0,0.1\n1,1.2,5,0.1\n1,1.4,9,0.1\n"
                            "1,1.2,4,0.1\n2,1,0,0.1\n2,1.2,5,0.1\n2,1.1,3,0.1\n");
  deap_record **recs = NULL;
  size_t n = 0;
  deap_error err;
  assert_int_equal(deap_record_read_set(p, &o, &recs, &n, &err), DEAP_EDATA);
  assert_int_equal(err.line, 8);
  assert_null(recs);
  /* compression in one curve: its line, unless allowed */
  p = TU_WRITE(fx, "c.csv", "id,stretch,stress [Pa],rate\n1,1,0,0.1\n1,1.2,5,0.1\n1,1.4,9,0.1\n"
                            "1,0.9,4,0.1\n");
  assert_int_equal(deap_record_read_set(p, &o, &recs, &n, &err), DEAP_EDATA);
  assert_int_equal(err.line, 5);
  deap_read_options oc = o;
  oc.allow_compression = 1;
  recs = read_set(p, &oc, &n);
  assert_int_equal(n, 1);
  deap_record_set_free(recs, n);
  /* several curves with a time column: refused at the id column */
  p = TU_WRITE(fx, "c.csv", "time,id,stretch,stress [Pa]\n0,1,1,0\n1,1,1.2,5\n2,1,1.4,9\n"
                            "3,1,1.2,4\n");
  expect_error(p, &o, DEAP_EPARSE, 1, 2, "not supported");
  expect_error("/nonexistent/c.csv", &o, DEAP_EIO, 0, 0, "cannot open");
  assert_int_equal(deap_record_read_set(NULL, &o, &recs, &n, &err), DEAP_EINVAL);
}

/* The digitised Hossain 2012 curves (id,stretch,stress,rate; stress in Pa without a unit, so a
 * columns override names it) against an independent parse: 11 curves, their row counts,
 * first and last lines, and the time at their end, sum |d stretch| / rate. */
static void test_hossain(void **state) {
  (void)state;
  char buf[1024];
  const char *path = tu_shared_data("hossain2012-digitised/cyclic-loading.csv", buf, sizeof buf);
  if (!path) skip_msg("../shared/data absent");
  FILE *f = fopen(path, "r");
  assert_non_null(f);
  char line[256];
  int ids[16];
  size_t rows[16] = {0}, nc = 0;
  long first[16], last[16], lineno = 0;
  double t_end[16] = {0}, prev[16], rate_of[16], stress_last[16];
  while (fgets(line, sizeof line, f)) {
    ++lineno;
    int id;
    double s, p, rate;
    if (sscanf(line, "%d,%lf,%lf,%lf", &id, &s, &p, &rate) != 4) continue;
    size_t c = 0;
    while (c < nc && ids[c] != id) ++c;
    if (c == nc) ids[nc] = id, first[nc] = lineno, prev[nc] = s, rate_of[nc] = rate, ++nc;
    t_end[c] += fmax(fabs(s - prev[c]) / rate, 1e-9) * (rows[c] > 0);
    prev[c] = s;
    last[c] = lineno;
    stress_last[c] = p;
    rows[c]++;
  }
  fclose(f);
  assert_int_equal(nc, 11);
  deap_read_options o = deap_read_default_options();
  o.columns = "skip,stretch,stress[Pa],skip";
  size_t n = 0;
  deap_record **r = read_set(path, &o, &n);
  assert_int_equal(n, nc);
  for (size_t c = 0; c < n; c++) {
    char want[32];
    snprintf(want, sizeof want, "#id=%d", ids[c]);
    assert_non_null(strstr(r[c]->path, want));
    assert_int_equal(r[c]->n, rows[c]);
    assert_int_equal(r[c]->line[0], first[c]);
    assert_int_equal(r[c]->line[r[c]->n - 1], last[c]);
    assert_true(tu_relerr(r[c]->time[r[c]->n - 1], t_end[c]) < 1e-12);
    assert_true(r[c]->stress[r[c]->n - 1] == stress_last[c]);
    char rate[32];
    snprintf(rate, sizeof rate, "%g 1/s", rate_of[c]);
    assert_non_null(strstr(r[c]->notes, rate));
  }
  deap_record_set_free(r, n);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_two_curves, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_one_curve, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_errors, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test(test_hossain),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
