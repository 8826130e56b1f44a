/* `--plot DIR` (src/cli/cli_plot.c) through the command: the main command on the bundled sample
 * data writes every figure (each file against the model, G(t), the correlation matrix, the cycle
 * in two planes, the operating area, energy against pre-stretch, power against frequency, the
 * energy distribution) as a valid, non-empty PNG (signature, IHDR first, IEND last) and SVG (an
 * XML document with one <svg> root), index.html references each; nothing is replaced without
 * --force; predict, simulate, sweep and measure write their figures too. Needs PLplot's cairo
 * driver. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define SAMPLE DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic"

static const char *const fit_figures[] = {
    "file1_tensile",         "file2_relaxation",     "relaxation",       "correlation",
    "cycle_stretch_voltage", "cycle_charge_voltage", "sweep_area",       "sweep_prestretch",
    "sweep_frequency",       "energy_distribution"};
#define N_FIT_FIGURES (sizeof fit_figures / sizeof fit_figures[0])

static unsigned char *read_bytes(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  const long len = ftell(f);
  fseek(f, 0, SEEK_SET);
  unsigned char *b = len > 0 ? malloc((size_t)len) : NULL;
  if (b && fread(b, 1, (size_t)len, f) != (size_t)len) {
    free(b);
    b = NULL;
  }
  fclose(f);
  *n = b ? (size_t)len : 0;
  return b;
}

static void expect_png(const char *path) {
  size_t n;
  unsigned char *b = read_bytes(path, &n);
  if (!b) fail_msg("%s: missing or empty", path);
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n < 8 + 25 + 12 || memcmp(b, sig, 8) || memcmp(b + 12, "IHDR", 4) ||
      memcmp(b + n - 8, "IEND", 4))
    fail_msg("%s: not a complete PNG (%zu bytes)", path, n);
  /* width and height (big-endian) of IHDR: the requested 1000 x 720 */
  const unsigned w = (unsigned)b[16] << 24 | b[17] << 16 | b[18] << 8 | b[19];
  const unsigned h = (unsigned)b[20] << 24 | b[21] << 16 | b[22] << 8 | b[23];
  if (w != 1000 || h != 720) fail_msg("%s: %u x %u pixels, expected 1000 x 720", path, w, h);
  free(b);
}

static void expect_svg(const char *path) {
  char *s = tu_read_file(path);
  if (!s) fail_msg("%s: missing", path);
  const size_t n = strlen(s);
  const char *end = n > 16 ? strstr(s + n - 16, "</svg>") : NULL;
  if (strncmp(s, "<?xml", 5) || !strstr(s, "<svg") || !end || !strstr(s, "<path"))
    fail_msg("%s: not a complete SVG with drawing (%zu bytes)", path, n);
  free(s);
}

/* Every figure of names in dir, and index.html referencing each PNG and SVG. */
static void expect_figures(const char *dir, const char *const *names, size_t n) {
  char path[2048];
  snprintf(path, sizeof path, "%s/index.html", dir);
  char *html = tu_read_file(path);
  if (!html) fail_msg("%s missing", path);
  assert_non_null(strstr(html, "</html>"));
  for (size_t i = 0; i < n; i++) {
    char ref[128];
    snprintf(path, sizeof path, "%s/%s.png", dir, names[i]);
    expect_png(path);
    snprintf(path, sizeof path, "%s/%s.svg", dir, names[i]);
    expect_svg(path);
    snprintf(ref, sizeof ref, "src=\"%s.png\"", names[i]);
    if (!strstr(html, ref)) fail_msg("index.html lacks %s", ref);
    snprintf(ref, sizeof ref, "href=\"%s.svg\"", names[i]);
    if (!strstr(html, ref)) fail_msg("index.html lacks %s", ref);
  }
  free(html);
}

static void test_main_command_plots(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[4096], out[65536], plots[1024], path[1100];
  snprintf(plots, sizeof plots, "%s/figs", dir);
  snprintf(cmd, sizeof cmd, "'%s' '%s/tensile.csv' '%s/relax.csv' --prony-terms 3 --plot '%s'",
           DEAP_CLI, SAMPLE, SAMPLE, plots);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("main command failed: %.3000s", out);
  expect_figures(plots, fit_figures, N_FIT_FIGURES);
  snprintf(path, sizeof path, "%s/index.html", plots);
  char *html = tu_read_file(path);
  assert_non_null(strstr(html, "C10 = "));
  assert_non_null(strstr(html, "harvested"));
  /* again without --force: refused (exit 5), index.html untouched; with --force: replaced */
  if (tu_run(cmd, out, sizeof out) != 5) fail_msg("second run did not exit 5: %.2000s", out);
  assert_non_null(strstr(out, "not replaced (use --force)"));
  char *again = tu_read_file(path);
  assert_string_equal(html, again);
  free(again);
  free(html);
  strcat(cmd, " --force");
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("--force run failed: %.2000s", out);
  expect_figures(plots, fit_figures, N_FIT_FIGURES);
  /* a file where the directory should be */
  snprintf(cmd, sizeof cmd, "'%s' '%s/tensile.csv' --plot '%s/index.html'", DEAP_CLI, SAMPLE,
           plots);
  assert_int_equal(tu_run(cmd, out, sizeof out), 5);
  assert_non_null(strstr(out, "not a directory"));
  tu_rmtree(dir);
  free(dir);
}

static void test_predict_and_simulate_plots(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[4096], out[65536], plots[1024];
  snprintf(plots, sizeof plots, "%s/predict", dir);
  snprintf(cmd, sizeof cmd,
           "'%s' predict '%s/truth-params.json' --tensile '%s/tensile.csv' "
           "--relax '%s/relax.csv' --plot '%s'",
           DEAP_CLI, SAMPLE, SAMPLE, SAMPLE, plots);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("predict failed: %.3000s", out);
  expect_figures(plots, fit_figures, 2);
  /* a fitted file (with standard errors): the cycle, the sweeps and the energy distribution */
  snprintf(plots, sizeof plots, "%s/simulate", dir);
  snprintf(cmd, sizeof cmd, "'%s' simulate '%s/fits/vhb4910-synthetic.json' --samples 200 --plot '%s'",
           DEAP_CLI, DEAP_SOURCE_DIR, plots);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("simulate failed: %.3000s", out);
  expect_figures(plots, fit_figures + 4, 6);
  /* the truth (no covariance): no uncertainty, so no energy distribution */
  snprintf(plots, sizeof plots, "%s/truth", dir);
  snprintf(cmd, sizeof cmd, "'%s' simulate '%s/truth-params.json' --plot '%s'", DEAP_CLI, SAMPLE,
           plots);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("simulate failed: %.3000s", out);
  expect_figures(plots, fit_figures + 4, 5);
  char path[1100];
  snprintf(path, sizeof path, "%s/energy_distribution.png", plots);
  struct stat st;
  assert_int_not_equal(stat(path, &st), 0);
  /* sweep --plot: the one figure of its kind */
  snprintf(plots, sizeof plots, "%s/sweep", dir);
  snprintf(cmd, sizeof cmd, "'%s' sweep '%s/truth-params.json' --kind area -o '%s/area.csv' --plot '%s'",
           DEAP_CLI, SAMPLE, dir, plots);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("sweep failed: %.3000s", out);
  expect_figures(plots, fit_figures + 6, 1);
  tu_rmtree(dir);
  free(dir);
}

/* measure --plot on the bundled bench trace: the trace with its phases and V against q. */
static void test_measure_plots(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[4096], out[65536], plots[1024];
  static const char *const names[] = {"measure_trace", "measure_charge_voltage"};
  snprintf(plots, sizeof plots, "%s/measure", dir);
  snprintf(cmd, sizeof cmd, "'%s' measure '%s/datasets/bench-trace/trace.csv' --draws 20 --plot '%s'",
           DEAP_CLI, DEAP_SOURCE_DIR, plots);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("measure failed: %.3000s", out);
  expect_figures(plots, names, 2);
  if (tu_run(cmd, out, sizeof out) != 5) fail_msg("second run did not exit 5: %.2000s", out);
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_main_command_plots),
      cmocka_unit_test(test_predict_and_simulate_plots),
      cmocka_unit_test(test_measure_plots),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
