/* The fit's command line against issue 13's cases, each with its expected outcome: the row cap's
 * floor (no signal from any --max-rows), the one-row-after-peak file, the --starts ceiling, the
 * same file twice, fits that explain nothing (exit 4 before simulating unless --accept-poor-fit),
 * C10 < 0 (exit 4, nothing written), a relaxation file in the tensile slot (warned), and a
 * relaxation file without a stretch column beside a tensile file at --prony-terms 3. Each test
 * runs in a fresh temporary directory; stdout and stderr are captured together. */
#define _DEFAULT_SOURCE
#include "deapfit/deapfit.h"
#include "testutil.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define SAMPLE DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic"
#define TENSILE SAMPLE "/tensile.csv"
#define RELAX SAMPLE "/relax.csv"
#define CLI_EXIT_INPUT 3

static char out[1 << 16];

/* `deapfit ARGS` run in dir; returns the exit code (-1 for a signal), output in `out`. */
static int run(const char *dir, const char *fmt, ...) {
  char args[4096], cmd[8192];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(args, sizeof args, fmt, ap);
  va_end(ap);
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' %s", dir, DEAP_CLI, args);
  return tu_run(cmd, out, sizeof out);
}

static int exists_in(const char *dir, const char *name) {
  char path[2048];
  struct stat st;
  snprintf(path, sizeof path, "%s/%s", dir, name);
  return stat(path, &st) == 0;
}

static void write_in(const char *dir, const char *name, const char *text) {
  char path[2048];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  assert_int_equal(fclose(f), 0);
}

#define EXPECT(rc, want, what)                                                                   \
  do {                                                                                           \
    if ((rc) != (want)) fail_msg("%s: exit %d, expected %d; output: %.1500s", (what), (rc), (want), out); \
  } while (0)
#define EXPECT_OUT(needle, what)                                                                 \
  do {                                                                                           \
    if (!strstr(out, (needle))) fail_msg("%s: '%s' not in: %.1500s", (what), (needle), out);     \
  } while (0)

static void test_max_rows_floor_and_one_row_after_peak(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  for (int v = 0; v <= 4; v++) {
    char what[64];
    snprintf(what, sizeof what, "fit --max-rows %d", v);
    int rc = run(dir, "fit --tensile '%s' --relax '%s' --prony-terms 1 --max-rows %d -o x.json", TENSILE, RELAX, v);
    if (v >= 1 && v <= 3) {
      EXPECT(rc, 2, what);
      EXPECT_OUT("smallest value that works is 4", what);
      assert_false(exists_in(dir, "x.json"));
    } else if (rc != 0 && rc != 3) { /* 4 rows may be too few for the parameters: a clear exit 3 */
      fail_msg("%s: exit %d; output: %.1500s", what, rc, out);
    }
    char x[2048];
    snprintf(x, sizeof x, "%s/x.json", dir);
    remove(x);
    snprintf(what, sizeof what, "main --max-rows %d", v);
    rc = run(dir, "'%s' '%s' --max-rows %d --no-simulate", TENSILE, RELAX, v);
    if (v >= 1 && v <= 3) EXPECT(rc, 2, what);
    else if (rc < 0) fail_msg("%s: killed by a signal", what);
  }
  /* the recipe: a file over the row cap with exactly one row after its peak */
  EXPECT(run(dir, "synth '%s/fits/vhb4910-synthetic.json' -o t.csv --points 5000 --stretch-max 3", DEAP_SOURCE_DIR),
         0, "synth");
  char path[2048];
  snprintf(path, sizeof path, "%s/t.csv", dir);
  FILE *f = fopen(path, "a");
  assert_non_null(f);
  fputs("40.05,2.9975,91600\n", f);
  assert_int_equal(fclose(f), 0);
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "cd '%s' && timeout 120 '%s' t.csv '%s' --prony-terms 2 --no-simulate", dir,
           DEAP_CLI, RELAX);
  EXPECT(tu_run(cmd, out, sizeof out), 0, "one row after the peak (timeout: exit 124)");
  tu_rmtree(dir);
  free(dir);
}

static void test_starts_ceiling_and_same_file_twice(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  EXPECT(run(dir, "fit --tensile '%s' --relax '%s' --starts 1000000 -o x.json", TENSILE, RELAX), 2, "--starts 1e6");
  EXPECT_OUT("--starts expects a whole number from 1 to 64, got '1000000'", "--starts 1e6");
  EXPECT(run(dir, "fit --tensile '%s' --tensile '%s' -o x.json", TENSILE, TENSILE), 3, "same file twice");
  EXPECT_OUT("same data", "same file twice");
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "cp '%s' '%s/copy.csv'", TENSILE, dir);
  EXPECT(tu_run(cmd, out, sizeof out), 0, "cp");
  EXPECT(run(dir, "'%s' copy.csv --tensile '%s' --no-simulate", TENSILE, TENSILE), 3, "a copy under another name");
  assert_false(exists_in(dir, "x.json"));
  tu_rmtree(dir);
  free(dir);
}

/* A CSV of stretch and stress for n rows from 1.5 to 3.5. */
static void write_stress_csv(const char *dir, const char *name, double (*stress)(double l, int i)) {
  char text[1 << 14];
  size_t len = (size_t)snprintf(text, sizeof text, "stretch [-],stress [Pa]\n");
  for (int i = 0; i < 200; i++) {
    const double l = 1.5 + 2.0 * i / 199.0;
    len += (size_t)snprintf(text + len, sizeof text - len, "%.17g,%.17g\n", l, stress(l, i));
  }
  write_in(dir, name, text);
}

static double noise_only(double l, int i) {
  (void)l;
  return 1000.0 + 100.0 * sin(12.9898 * i + 78.233 * i * i);
}

static double negative_c10(double l, int i) {
  (void)i;
  const double x = l * l + 2 / l - 3, f = 2 * (l - 1 / (l * l));
  return f * (-1000.0 + 2 * 5000.0 * x);
}

static void test_poor_fits_and_nonphysical_material(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  write_stress_csv(dir, "noise.csv", noise_only);
  EXPECT(run(dir, "noise.csv"), 4, "main command, noise-only stress");
  EXPECT_OUT("explains nothing", "main command, noise-only stress");
  if (strstr(out, "energy")) fail_msg("simulated a fit that explains nothing: %.800s", out);
  EXPECT(run(dir, "fit --tensile noise.csv -o x.json"), 4, "fit, noise-only stress");
  assert_false(exists_in(dir, "x.json"));
  EXPECT(run(dir, "fit --tensile noise.csv -o x.json --accept-poor-fit"), 0, "fit --accept-poor-fit");
  EXPECT_OUT("not identified", "fit --accept-poor-fit");
  if (strstr(out, "95%")) fail_msg("an interval for a fit that explains nothing: %.1500s", out);
  assert_true(exists_in(dir, "x.json"));
  write_stress_csv(dir, "neg.csv", negative_c10);
  EXPECT(run(dir, "fit --tensile neg.csv -o y.json"), 4, "fit, C10 < 0");
  EXPECT_OUT("C10", "fit, C10 < 0");
  EXPECT_OUT("no parameter file written", "fit, C10 < 0");
  assert_false(exists_in(dir, "y.json"));
  EXPECT(run(dir, "fit --tensile neg.csv --json"), 4, "fit --json, C10 < 0");
  tu_rmtree(dir);
  free(dir);
}

static void test_relaxation_files_in_either_slot(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  EXPECT(run(dir, "'%s' --no-simulate", RELAX), 0, "relaxation file in the tensile slot");
  EXPECT_OUT("looks like a relaxation test", "relaxation file in the tensile slot");
  EXPECT(run(dir, "synth '%s/fits/vhb4910-synthetic.json' --protocol relaxation --no-stretch --points 800 "
                  "--hold-time 300 -o step.csv", DEAP_SOURCE_DIR), 0, "synth step");
  EXPECT(run(dir, "fit --tensile '%s' --relax step.csv --prony-terms 3 -o x.json", TENSILE), 0,
         "a step file beside a tensile file at --prony-terms 3");
  assert_true(exists_in(dir, "x.json"));
  tu_rmtree(dir);
  free(dir);
}

/* Issue 10: a file without a time column is a constant-rate loading-unloading test given
 * --stretch-rate R (1/s). A synthetic cyclic curve at 0.1 1/s whose peak is a row, with its time
 * column cut off: fit (beside a relaxation file) recovers the parameters of the file with the
 * time column, and predict gives the same RMS; without the option predict refuses the file. The
 * reconstructed time differs from the written one by rounding only, hence the 1e-8. */
static double material_value(const char *path, int i) {
  deap_params *p = deap_params_alloc();
  deap_error e;
  assert_non_null(p);
  if (deap_params_read(path, p, &e)) fail_msg("%s: %s", path, e.message);
  const deap_material *m = deap_params_material(p);
  const double v = i == 0 ? m->C10 : i == 1 ? m->C20 : i == 2 ? m->C30
                   : i % 2 ? m->g[(i - 3) / 2] : m->tau[(i - 4) / 2];
  deap_params_free(p);
  return v;
}

static double worst_rms(void) {
  const char *k = strstr(out, "\"worst_rms_pct\": ");
  if (!k) fail_msg("no worst_rms_pct in: %.1500s", out);
  return strtod(k + strlen("\"worst_rms_pct\": "), NULL);
}

static void test_stretch_rate_replaces_a_missing_time_column(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  EXPECT(run(dir, "synth '%s/fits/vhb4910-synthetic.json' --protocol cyclic --rate 0.1 "
                  "--stretch-max 3 --points 401 --noise-rel 0.005 -o cyc.csv", DEAP_SOURCE_DIR), 0,
         "synth cyclic");
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "cd '%s' && cut -d, -f2- cyc.csv > notime.csv", dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  EXPECT(run(dir, "fit --tensile cyc.csv --relax '%s' --prony-terms 3 -o a.json", RELAX), 0,
         "fit with the time column");
  EXPECT(run(dir, "fit --tensile notime.csv --relax '%s' --prony-terms 3 --stretch-rate 0.1 "
                  "-o b.json", RELAX), 0, "fit without it, --stretch-rate 0.1");
  char a[2048], b[2048];
  snprintf(a, sizeof a, "%s/a.json", dir);
  snprintf(b, sizeof b, "%s/b.json", dir);
  for (int i = 0; i < 9; i++) {
    const double va = material_value(a, i), vb = material_value(b, i);
    if (!(fabs(va - vb) <= 1e-8 * fabs(va))) fail_msg("parameter %d: %.12g with time, %.12g without", i, va, vb);
  }
  EXPECT(run(dir, "predict a.json --tensile cyc.csv --json"), 0, "predict with the time column");
  const double rms_a = worst_rms();
  EXPECT(run(dir, "predict a.json --tensile notime.csv --stretch-rate 0.1 --json"), 0,
         "predict without it");
  const double rms_b = worst_rms();
  if (!(fabs(rms_a - rms_b) <= 1e-8 * rms_a)) fail_msg("RMS %.12g %% with time, %.12g %% without", rms_a, rms_b);
  /* the rate matters: at half the rate the same curve relaxes more (a different fit) */
  EXPECT(run(dir, "predict a.json --tensile notime.csv --stretch-rate 0.05 --json"), 0, "half rate");
  if (!(fabs(worst_rms() - rms_a) > 1e-3 * rms_a)) fail_msg("the rate did not change the prediction");
  EXPECT(run(dir, "predict a.json --tensile notime.csv"), CLI_EXIT_INPUT, "no time, no rate");
  EXPECT_OUT("no time column", "no time, no rate");
  EXPECT(run(dir, "fit --tensile notime.csv --stretch-rate 0 -o c.json"), 2, "rate 0");
  /* the file records the option, so refit replays the same fit */
  EXPECT(run(dir, "refit b.json -o r.json"), 0, "refit of the fit without a time column");
  snprintf(a, sizeof a, "%s/r.json", dir);
  if (!(material_value(a, 0) == material_value(b, 0))) fail_msg("refit C10 differs");
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_max_rows_floor_and_one_row_after_peak),
      cmocka_unit_test(test_starts_ceiling_and_same_file_twice),
      cmocka_unit_test(test_poor_fits_and_nonphysical_material),
      cmocka_unit_test(test_relaxation_files_in_either_slot),
      cmocka_unit_test(test_stretch_rate_replaces_a_missing_time_column),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
