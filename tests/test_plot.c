/* `--plot DIR` (src/cli/cli_plot.c) through the command: the main command on the bundled sample
 * data writes every figure (each file against the model, G(t), the correlation matrix, the cycle
 * in two planes, the operating area, energy against pre-stretch, power against frequency, the
 * energy distribution) as a valid, non-empty PNG (signature, IHDR first, IEND last) and SVG (an
 * XML document with one <svg> root), index.html references each; nothing is replaced without
 * --force; predict, simulate, sweep and measure write their figures too. Needs PLplot's cairo
 * driver. What the figures draw is checked against independent oracles (src/figure_data.h): the
 * thinning of a 90k-row relaxation keeps every ramp row and the peak and spaces the hold evenly
 * in log time; the bands' sd equals J C J^T with J from closed-form derivatives of G(t) and from
 * central differences of the QLV stress; each Monte Carlo sample's fate; the histogram's counts
 * agree with the report's. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/deapfit.h"
#include "deapfit/sim.h"
#include "deapfit/uncertainty.h"
#include "figure_data.h"

#include <math.h>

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
  /* the parameter table: every fitted parameter with both intervals */
  assert_non_null(strstr(html, "id=\"parameters\""));
  assert_non_null(strstr(html, "95 % interval (block bootstrap"));
  static const char *const names[] = {"C10", "C20", "C30", "g_1", "tau_1", "g_3", "tau_3"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
    char cell[64];
    snprintf(cell, sizeof cell, "<tr><td>%s</td>", names[i]);
    if (!strstr(html, cell)) fail_msg("index.html: no table row for %s", names[i]);
  }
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


/* ---- what the figures draw (figure_data.h) ---- */

/* A relaxation history as the shared files have it: a 0.2 s ramp sampled every 2 ms (101 rows)
 * to stretch 1.5, then a hold to 1800 s every 20 ms (90k rows); the stress peaks at the ramp's
 * end. The thinned rows: every ramp row, the peak, at most max_points, ascending, and the hold
 * spaced evenly in log10(time): no two consecutive kept rows further apart than two bins unless
 * they are adjacent rows of the file. */
static void test_thin_keeps_ramp_and_peak(void **state) {
  (void)state;
  enum { RAMP = 101, MAXP = 3000 };
  const size_t n = RAMP + 89990;
  double *t = malloc(n * sizeof *t), *l = malloc(n * sizeof *l), *P = malloc(n * sizeof *P);
  size_t *keep = malloc(MAXP * sizeof *keep);
  assert_non_null(keep);
  size_t peak = 0;
  for (size_t i = 0; i < n; i++) {
    if (i < RAMP) t[i] = 0.002 * (double)i, l[i] = 1 + 0.5 * t[i] / 0.2;
    else t[i] = 0.2 + 0.02 * (double)(i - RAMP + 1), l[i] = 1.5;
    P[i] = i < RAMP ? 67e3 * (l[i] - 1) / 0.5 : 67e3 * (0.3 + 0.7 * exp(-(t[i] - 0.2) / 5));
    if (P[i] > P[peak]) peak = i;
  }
  const size_t m = deap_figure_thin(t, l, P, n, 1, MAXP, keep);
  assert_true(m <= MAXP);
  assert_true(m > MAXP / 2);
  for (size_t k = 1; k < m; k++) assert_true(keep[k] > keep[k - 1]);
  /* every ramp row with t > 0 (row 0 is at t = 0: not on a log axis) */
  for (size_t i = 1; i < RAMP; i++) {
    int found = 0;
    for (size_t k = 0; k < m && !found; k++) found = keep[k] == i;
    if (!found) fail_msg("ramp row %zu not kept", i);
  }
  int has_peak = 0;
  for (size_t k = 0; k < m; k++) has_peak |= keep[k] == peak;
  assert_true(has_peak);
  assert_int_equal(keep[m - 1], n - 1);
  const double w = (log10(t[n - 1]) - log10(t[RAMP])) / (double)(MAXP - RAMP - 4);
  for (size_t k = 1; k < m; k++) {
    const size_t a = keep[k - 1], b = keep[k];
    if (a < RAMP || b == a + 1) continue;
    const double gap = log10(t[b]) - log10(t[a]);
    if (gap > 2 * w) fail_msg("rows %zu and %zu are %.4g decades apart (bin %.4g)", a, b, gap, w);
  }
  /* a tensile history: one row in k, the peak and the last row kept */
  const size_t mt = deap_figure_thin(t, l, P, n, 0, MAXP, keep);
  assert_true(mt <= MAXP);
  has_peak = 0;
  for (size_t k = 0; k < mt; k++) has_peak |= keep[k] == peak;
  assert_true(has_peak);
  assert_int_equal(keep[mt - 1], n - 1);
  /* never more rows than asked for, whatever the length (keep[] has room for MAXP only) */
  static const size_t lengths[] = {MAXP + 1, MAXP + 2, 2 * MAXP - 1, 2 * MAXP + 1, 10007, 45678};
  for (size_t j = 0; j < sizeof lengths / sizeof lengths[0]; j++)
    for (int mode = 0; mode < 4; mode++) { /* log time or not; the ramp and hold, or a hold */
      const size_t off = mode / 2 ? n - lengths[j] : 0;
      const size_t mj =
          deap_figure_thin(t + off, l + off, P + off, lengths[j], mode % 2, MAXP, keep);
      if (mj > MAXP) fail_msg("%zu rows kept of %zu (mode %d)", mj, lengths[j], mode);
    }
  free(t);
  free(l);
  free(P);
  free(keep);
}

/* A covariance of the 3 + 2 * 2 material parameters with correlations (positive definite:
 * diagonally dominant). */
static void example_covariance(const deap_material *m, double *cov) {
  const double sd[7] = {2e3, 100, 5, 0.02, 0.3, 0.01, 6};
  (void)m;
  for (int a = 0; a < 7; a++)
    for (int b = 0; b < 7; b++)
      cov[a * DEAP_UQ_MAX_P + b] = (a == b ? 1.0 : (a + b) % 2 ? 0.3 : -0.2) * sd[a] * sd[b];
}

static double quad(const double *J, const double *cov, int n) {
  double q = 0;
  for (int a = 0; a < n; a++)
    for (int b = 0; b < n; b++) q += J[a] * cov[a * DEAP_UQ_MAX_P + b] * J[b];
  return q;
}

/* The band of G(t): sd(t)^2 = J C J^T with dG/dg_k = exp(-t/tau_k) - 1 (g_inf = 1 - sum g) and
 * dG/dtau_k = g_k t / tau_k^2 exp(-t/tau_k), written out here. */
static void test_relaxation_band(void **state) {
  (void)state;
  const deap_material m = {.C10 = 50e3, .n_prony = 2, .g = {0.5, 0.3}, .tau = {2, 60}};
  static double cov[DEAP_UQ_MAX_P * DEAP_UQ_MAX_P];
  example_covariance(&m, cov);
  const double t[5] = {0, 0.5, 2, 60, 1000};
  double G[5], sd[5];
  assert_int_equal(deap_figure_relaxation(&m, t, 5, cov, DEAP_UQ_MAX_P, G, sd), 0);
  for (int i = 0; i < 5; i++) {
    double J[7] = {0}, g = 1 - m.g[0] - m.g[1];
    for (int k = 0; k < 2; k++) {
      const double e = exp(-t[i] / m.tau[k]);
      g += m.g[k] * e;
      J[3 + 2 * k] = e - 1;
      J[4 + 2 * k] = m.g[k] * t[i] / (m.tau[k] * m.tau[k]) * e;
    }
    TU_ASSERT_REL(G[i], g, 1e-12, "G(t)");
    const double want = sqrt(quad(J, cov, 7));
    if (t[i] == 0) assert_true(sd[i] < 1e-12);
    else TU_ASSERT_REL(sd[i], want, 1e-9, "sd of G(t)");
  }
}

/* The band of a fitted QLV curve: sd^2 = J C J^T with J by central differences of
 * deap_qlv_stress (not its analytic Jacobian, which the band uses) on a ramp-and-hold history. */
static void test_model_band(void **state) {
  (void)state;
  const deap_material m = {.C10 = 50e3, .C20 = -1e3, .C30 = 40, .n_prony = 2, .g = {0.5, 0.3},
                           .tau = {2, 60}};
  static double cov[DEAP_UQ_MAX_P * DEAP_UQ_MAX_P];
  example_covariance(&m, cov);
  enum { N = 60 };
  double t[N], l[N], P[N], model[N], sd[N];
  for (int i = 0; i < N; i++) {
    t[i] = 0.1 * i * (i < 20 ? 1 : 10);
    if (i >= 20) t[i] = 2 + 5.0 * (i - 20);
    l[i] = i < 20 ? 1 + 1.0 * i / 19 : 2;
    P[i] = 0;
  }
  deap_record rec = {.kind = DEAP_TEST_RELAXATION, .mode = DEAP_MODE_UNIAXIAL, .n = N,
                     .time = t, .stretch = l, .stress = P};
  assert_int_equal(deap_figure_model(&m, &rec, NAN, cov, DEAP_UQ_MAX_P, model, sd), 0);
  double plus[N], minus[N], J[N][7];
  for (int a = 0; a < 7; a++) {
    deap_material mp = m, mm = m;
    double *vp = a == 0 ? &mp.C10 : a == 1 ? &mp.C20 : a == 2 ? &mp.C30
                 : a % 2 ? &mp.g[(a - 3) / 2] : &mp.tau[(a - 3) / 2];
    double *vm = a == 0 ? &mm.C10 : a == 1 ? &mm.C20 : a == 2 ? &mm.C30
                 : a % 2 ? &mm.g[(a - 3) / 2] : &mm.tau[(a - 3) / 2];
    const double h = 1e-5 * fabs(*vp);
    *vp += h, *vm -= h;
    assert_int_equal(deap_qlv_stress(&mp, DEAP_MODE_UNIAXIAL, t, l, N, plus, NULL), 0);
    assert_int_equal(deap_qlv_stress(&mm, DEAP_MODE_UNIAXIAL, t, l, N, minus, NULL), 0);
    for (int i = 0; i < N; i++) J[i][a] = (plus[i] - minus[i]) / (2 * h);
  }
  for (int i = 1; i < N; i++) TU_ASSERT_REL(sd[i], sqrt(quad(J[i], cov, 7)), 1e-5, "sd of P");
  /* without a covariance: the model alone, the same values */
  double model2[N];
  assert_int_equal(deap_figure_model(&m, &rec, NAN, NULL, 0, model2, NULL), 0);
  for (int i = 0; i < N; i++) TU_ASSERT_REL(model2[i], model[i], 1e-15, "model");
}

/* Each sample's fate from its outputs: failed (NAN energy) before slack before any other limit. */
static void test_sample_fate(void **state) {
  (void)state;
  double row[DEAP_UQ_N_OUTPUTS];
  for (int k = 0; k < DEAP_UQ_N_OUTPUTS; k++) row[k] = 0.5;
  assert_int_equal(deap_figure_sample_fate(row), DEAP_SAMPLE_WITHIN);
  row[DEAP_UQ_MARGIN0 + DEAP_LIMIT_PULL_IN] = -0.1;
  assert_int_equal(deap_figure_sample_fate(row), DEAP_SAMPLE_CROSSED);
  row[DEAP_UQ_MARGIN0 + DEAP_LIMIT_TENSION] = -1;
  assert_int_equal(deap_figure_sample_fate(row), DEAP_SAMPLE_SLACK);
  row[DEAP_UQ_ENERGY_HARVESTED] = NAN;
  assert_int_equal(deap_figure_sample_fate(row), DEAP_SAMPLE_FAILED);
  for (int k = 0; k < DEAP_UQ_N_OUTPUTS; k++) row[k] = 0.5;
  row[DEAP_UQ_MARGIN0 + DEAP_LIMIT_RUPTURE] = -1e-9;
  assert_int_equal(deap_figure_sample_fate(row), DEAP_SAMPLE_CROSSED);
}

/* The energy histogram's counts on a fit of two shared files, where many samples lose tension
 * and some fail to simulate: the caption's failed and slack counts equal the report's (its
 * "N failed to simulate" and the loss-of-tension share of the samples). Skips without
 * ../shared/data. */
static void test_energy_histogram_counts(void **state) {
  (void)state;
  char tens[1024], relax[1024];
  if (!tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading/0d01_2d0.csv", tens, sizeof tens) ||
      !tu_shared_data("vhb4910-zhao/single-step-relaxation/2d0.csv", relax, sizeof relax)) {
    printf("skipped: ../shared/data/vhb4910-zhao not present\n");
    return;
  }
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[4096], out[65536], path[1100];
  snprintf(cmd, sizeof cmd, "'%s' '%s' '%s' --gauge-length 80 --area 22 --prony-terms 3 "
           "--no-prediction-error --no-simulate -o '%s/p.json'", DEAP_CLI, tens, relax, dir);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("fit failed: %.3000s", out);
  snprintf(cmd, sizeof cmd, "'%s' simulate '%s/p.json' --samples 200 --plot '%s/figs'", DEAP_CLI,
           dir, dir);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("simulate failed: %.3000s", out);
  int failed = -1;
  double slack_pct = NAN;
  const char *a = strstr(out, "seed-reproducible, "), *lim = strstr(out, "share of samples crossing a limit:");
  const char *b = lim ? strstr(lim, "loss-of-tension ") : NULL;
  /* over 10 % failures stop the Monte Carlo early (no interval, no share line): the caption
   * must then count the report's failures, the samples never run apart, and give no interval */
  const int early = strstr(out, "stopped early: more than") != NULL;
  assert_non_null(a);
  assert_int_equal(sscanf(a, "seed-reproducible, %d failed", &failed), 1);
  if (!early) {
    assert_non_null(b);
    assert_int_equal(sscanf(b, "loss-of-tension %lf%%", &slack_pct), 1);
  }
  if (!(failed > 0 && (early || slack_pct > 10))) /* the case this test is for */
    fail_msg("expected failures and slack samples: %d, %g\n%.3000s", failed, slack_pct, out);
  snprintf(path, sizeof path, "%s/figs/index.html", dir);
  char *html = tu_read_file(path);
  assert_non_null(html);
  const char *cap = strstr(html, "<figcaption>Distribution of the energy");
  assert_non_null(cap);
  size_t n_ok = 0, within = 0, crossed = 0, slack = 0, n_failed = 0;
  const char *c = strstr(cap, "stacked) of ");
  assert_non_null(c);
  assert_int_equal(sscanf(c, "stacked) of %zu Monte Carlo samples that simulated: %zu within "
                             "every limit, %zu crossing rupture, breakdown or pull-in, %zu losing "
                             "tension; %zu failed",
                          &n_ok, &within, &crossed, &slack, &n_failed), 5);
  assert_int_equal(n_failed, failed);
  assert_int_equal(within + crossed + slack, n_ok);
  if (early) {
    size_t not_run = 0;
    const char *nr = strstr(cap, "(of 200, ");
    assert_non_null(nr);
    assert_int_equal(sscanf(nr, "(of 200, %zu not run", &not_run), 1);
    assert_int_equal(n_ok + n_failed + not_run, 200);
    assert_non_null(strstr(cap, "no 95 % interval"));
    assert_null(strstr(cap, "[nan"));
  } else {
    assert_int_equal(n_ok + n_failed, 200);
    assert_int_equal(slack, (size_t)lround(slack_pct * 2)); /* % of 200 */
  }
  free(html);
  tu_rmtree(dir);
  free(dir);
}

/* The band the figure draws is 1.96 sd of the delta method on the block-bootstrap covariance the
 * energy used (the one the parameter file stores): the caption's largest half-width equals that
 * of deap_figure_model on the stored covariance and the same record, to the 3 digits printed. */
static void test_band_in_figure(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[4096], out[65536], path[1100];
  snprintf(cmd, sizeof cmd, "'%s' '%s/tensile.csv' '%s/relax.csv' --prony-terms 3 --no-simulate "
           "-o '%s/p.json' --plot '%s/figs'", DEAP_CLI, SAMPLE, SAMPLE, dir, dir);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("main command failed: %.3000s", out);
  snprintf(path, sizeof path, "%s/p.json", dir);
  deap_param_dist *d = malloc(sizeof *d);
  assert_non_null(d);
  deap_error err;
  deap_error_clear(&err);
  assert_int_equal(deap_uq_dist_read(path, d, &err), 0);
  assert_int_equal(d->method, DEAP_UQ_BLOCK_BOOTSTRAP);
  deap_read_options ro = deap_read_default_options();
  ro.kind = DEAP_TEST_TENSILE;
  deap_record *rec = NULL;
  assert_int_equal(deap_record_read(SAMPLE "/tensile.csv", &ro, &rec, &err), 0);
  double *model = malloc(2 * rec->n * sizeof *model);
  assert_non_null(model);
  assert_int_equal(deap_figure_model(&d->material, rec, NAN, d->covariance, DEAP_UQ_MAX_P, model,
                                     model + rec->n), 0);
  double half = 0;
  for (size_t i = 0; i < rec->n; i++) half = fmax(half, 1.96 * model[rec->n + i]);
  char want[96];
  snprintf(want, sizeof want, "shaded: 95 %% band (block bootstrap, delta method), half-width up "
           "to %.3g kPa", half / 1e3);
  snprintf(path, sizeof path, "%s/figs/index.html", dir);
  char *html = tu_read_file(path);
  assert_non_null(html);
  const char *cap = strstr(html, "<figcaption>File [1]");
  assert_non_null(cap);
  if (!strstr(cap, want)) fail_msg("caption lacks '%s': %.600s", want, cap);
  free(html);
  free(model);
  deap_record_free(rec);
  free(d);
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_main_command_plots),
      cmocka_unit_test(test_predict_and_simulate_plots),
      cmocka_unit_test(test_measure_plots),
      cmocka_unit_test(test_thin_keeps_ramp_and_peak),
      cmocka_unit_test(test_relaxation_band),
      cmocka_unit_test(test_model_band),
      cmocka_unit_test(test_sample_fate),
      cmocka_unit_test(test_energy_histogram_counts),
      cmocka_unit_test(test_band_in_figure),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
