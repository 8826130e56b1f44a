/* Prony / QLV identification: joint tensile + relaxation + cyclic recovery of a known 3-term
 * material and the coverage of the 95% intervals under noise; the real VHB 4910 files (relaxation
 * + loading-unloading fit predicting every loading-unloading history); step records beside
 * stretch records; exact data converging with every backend; cancellation and limits. */
#include "prony_fixture.h"

/* =============================================================================================
 * 4. Joint viscoelastic recovery: tensile (constant rate) + relaxation (ramp + hold) + cyclic
 *    records of a known 3-term material, taus inside the window the records resolve. */

static deap_material joint_truth(void) {
  const double g[3] = {0.25, 0.2, 0.15}, tau[3] = {1.5, 15.0, 120.0};
  deap_material m = material_with(3, g, tau);
  m.slack = DEAP_SLACK_FILM; /* the fit's default model: the cycle goes slack while unloading */
  return m;
}

static void joint_records(const deap_material *m, double noise, unsigned long seed, deap_record *recs[3]) {
  deap_synth_options t = deap_synth_default_options();
  t.protocol = DEAP_PROTO_TENSILE;
  t.stretch_max = 4.0;
  t.rate = 0.05;
  t.n_points = 300;
  t.noise_rel = noise;
  t.seed = seed;
  recs[0] = synth_or_fail(m, &t);
  deap_synth_options r = relaxation_protocol(1.0, 300.0, 1200, noise, seed + 1000, 0);
  recs[1] = synth_or_fail(m, &r);
  deap_synth_options c = deap_synth_default_options();
  c.protocol = DEAP_PROTO_CYCLIC;
  c.stretch_max = 3.0;
  c.rate = 0.1;
  c.n_cycles = 2;
  c.n_points = 400;
  c.noise_rel = noise;
  c.seed = seed + 2000;
  recs[2] = synth_or_fail(m, &c);
}

static const char *joint_names[9] = {"C10", "C20", "C30", "g_1", "tau_1", "g_2", "tau_2", "g_3", "tau_3"};

static void joint_truth_values(const deap_material *m, double v[9]) {
  v[0] = m->C10;
  v[1] = m->C20;
  v[2] = m->C30;
  for (int k = 0; k < 3; k++) {
    v[3 + 2 * k] = m->g[k];
    v[4 + 2 * k] = m->tau[k];
  }
}

static void test_joint_noise_free_recovery(void **state) {
  (void)state;
  const deap_material m = joint_truth();
  deap_record *recs[3];
  joint_records(&m, 0, 1, recs);
  double lo = INFINITY, hi = 0;
  for (int i = 0; i < 3; i++) {
    double a, z;
    deap__prony_window(recs[i], &a, &z);
    lo = fmin(lo, a);
    hi = fmax(hi, z);
  }
  for (int k = 0; k < 3; k++) assert_true(m.tau[k] > 1.5 * lo && m.tau[k] < hi / 1.5);
  double truth[9];
  joint_truth_values(&m, truth);
  int passed = 0;
  char failures[1024] = "";
  for (size_t b = 0; b < N_BACKENDS; b++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.backend = BACKENDS[b];
    fo.prony_terms = 3;
    deap_params *p = params_new();
    deap_error err;
    const double t0 = now_s();
    const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
    const double dt = now_s() - t0;
    if (rc && rc != DEAP_ENOCONV) fail_msg("joint %s: %s", BACKENDS[b], err.message);
    assert_all_finite(p, 1, BACKENDS[b]);
    double worst = 0;
    int worst_i = 0;
    for (int i = 0; i < 9; i++) {
      const int j = param_index(p, joint_names[i]);
      assert_true(j >= 0);
      const double e = tu_relerr(p->value[j], truth[i]);
      if (e > worst) {
        worst = e;
        worst_i = i;
      }
    }
    printf("joint noise-free %-5s (window [%.3g, %.3g] s): rc %d, worst rel err %.2e (%s), %d iterations, %.3f s\n",
           BACKENDS[b], lo, hi, rc, worst, joint_names[worst_i], p->iterations, dt);
    if (worst <= 1e-6) passed++;
    else
      snprintf(failures + strlen(failures), sizeof failures - strlen(failures), " %s: %s rel err %.3g (rc %d);",
               BACKENDS[b], joint_names[worst_i], worst, rc);
    free(p);
  }
  for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
  if (passed < (int)N_BACKENDS)
    fail_msg("joint noise-free recovery to 1e-6 with only %d of %d backends:%s", passed, (int)N_BACKENDS, failures);
}

/* 0.5% noise, 30 seeded replicates: the fraction of 95% intervals covering the truth. Binomial
 * sd at 95% over 30 draws is 4%, so per parameter [0.80, 1.00]; over the 120 pooled intervals of
 * C10 and g_1..g_3 (sd 2%), [0.85, 0.99]. */
static void test_joint_interval_coverage(void **state) {
  (void)state;
  const deap_material m = joint_truth();
  double truth[9];
  joint_truth_values(&m, truth);
  const int reps = 30;
  int cover[9] = {0}, flagged[9] = {0};
  const double t0 = now_s();
  for (int r = 0; r < reps; r++) {
    deap_record *recs[3];
    joint_records(&m, 0.005, 500 + (unsigned long)r, recs);
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 3;
    deap_params *p = params_new();
    deap_error err;
    const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
    if (rc && rc != DEAP_ENOCONV) fail_msg("replicate %d: %s", r, err.message);
    assert_all_finite(p, 1, "coverage replicate");
    for (int i = 0; i < 9; i++) {
      const int j = param_index(p, joint_names[i]);
      if (truth[i] >= p->ci95_low[j] && truth[i] <= p->ci95_high[j]) cover[i]++;
      flagged[i] += !p->identifiable[j];
    }
    free(p);
    for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
  }
  printf("joint coverage over %d replicates (0.5%% noise, %.2f s):", reps, now_s() - t0);
  int pooled = 0;
  for (int i = 0; i < 9; i++) printf(" %s %d/%d (flagged %d)", joint_names[i], cover[i], reps, flagged[i]);
  printf("\n");
  const int judged[4] = {0, 3, 5, 7}; /* C10, g_1, g_2, g_3 */
  for (int q = 0; q < 4; q++) {
    const int i = judged[q];
    pooled += cover[i];
    if (cover[i] < (int)ceil(0.80 * reps))
      fail_msg("%s: 95%% interval covered the truth in %d of %d replicates", joint_names[i], cover[i], reps);
  }
  const double frac = (double)pooled / (4.0 * reps);
  if (frac < 0.85 || frac > 0.99) fail_msg("pooled coverage of C10 and g_k %.3f outside [0.85, 0.99]", frac);
}

/* =============================================================================================
 * 5. Real VHB 4910 data (Zhao): the 5 single-step relaxation files jointly with 3
 *    loading-unloading files, 3 Prony terms, every file downsampled to about 2000 rows
 *    (max_rows_per_file; 500 under the sanitizer build), then every loading-unloading history
 *    predicted in full with deap_qlv_stress. Gauge length 80 mm, cross-section 22 mm^2. */

#define ZHAO_GAUGE_M 0.080
#define ZHAO_AREA_M2 22e-6

static deap_record *read_zhao(const char *rel, deap_test_kind kind) {
  char buf[1024];
  if (!tu_shared_data(rel, buf, sizeof buf)) fail_msg("%s missing", rel);
  deap_read_options ro = deap_read_default_options();
  ro.kind = kind;
  ro.gauge_length_m = ZHAO_GAUGE_M;
  ro.area_m2 = ZHAO_AREA_M2;
  deap_record *rec = NULL;
  deap_error err;
  if (deap_record_read(buf, &ro, &rec, &err)) fail_msg("%s: %s", rel, err.message);
  return rec;
}

static void test_real_relaxation_plus_loading_unloading(void **state) {
  (void)state;
  char buf[1024];
  if (!tu_shared_data("vhb4910-zhao/single-step-relaxation", buf, sizeof buf) ||
      !tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading", buf, sizeof buf))
  {
    print_message("skipped: DEAP_SHARED_DIR/data/vhb4910-zhao absent: real-data test skipped\n");
    skip();
    return;
  }
  static const char *relax[5] = {"1d5.csv", "2d0.csv", "3d0.csv", "4d0.csv", "6d0.csv"};
  static const char *lu[8] = {"0d01_1d5.csv", "0d01_2d0.csv", "0d03_1d5_1.csv", "0d03_2d0_1.csv",
                              "0d03_2d5.csv", "0d05_1d5_1.csv", "0d05_2d0.csv", "0d05_2d5_2.csv"};
  static const int lu_fitted[3] = {1, 4, 6}; /* 0d01_2d0, 0d03_2d5, 0d05_2d0 */
  deap_record *recs[13];
  char rel[256];
  double t0 = now_s();
  for (int i = 0; i < 5; i++) {
    snprintf(rel, sizeof rel, "vhb4910-zhao/single-step-relaxation/%s", relax[i]);
    recs[i] = read_zhao(rel, DEAP_TEST_RELAXATION);
  }
  for (int i = 0; i < 8; i++) {
    snprintf(rel, sizeof rel, "vhb4910-zhao/uniaxial-loading-unloading/%s", lu[i]);
    recs[5 + i] = read_zhao(rel, DEAP_TEST_TENSILE);
  }
  const double t_read = now_s() - t0;
  const deap_record *fit_recs[8];
  for (int i = 0; i < 5; i++) fit_recs[i] = recs[i];
  for (int i = 0; i < 3; i++) fit_recs[5 + i] = recs[5 + lu_fitted[i]];
  double lo = INFINITY, hi = 0;
  for (int i = 0; i < 8; i++) {
    double a, z;
    deap__prony_window(fit_recs[i], &a, &z);
    lo = fmin(lo, a);
    hi = fmax(hi, z);
  }
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 3;
  fo.max_rows_per_file = tu_sanitized() ? 500 : 2000;
  deap_params *p = params_new();
  deap_error err;
  t0 = now_s();
  const int rc = deap_fit(fit_recs, 8, &fo, p, &err);
  const double t_fit = now_s() - t0;
  if (rc && rc != DEAP_ENOCONV) fail_msg("real joint fit: %s", err.message);
  assert_all_finite(p, 1, "real joint fit");
  const deap_material *m = &p->material;
  printf("real data: 5 relaxation + 3 loading-unloading files (0d01_2d0, 0d03_2d5, 0d05_2d0), "
         "3 Prony terms, max_rows_per_file %zu; read %.2f s, fit %.2f s, rc %d (%s)\n",
         fo.max_rows_per_file, t_read, t_fit, rc, p->termination);
  printf("  C10 %.6g C20 %.6g C30 %.6g Pa, g_inf %.4g, window [%.4g, %.4g] s\n", m->C10, m->C20, m->C30,
         deap_material_g_inf(m), lo, hi);
  for (int k = 0; k < m->n_prony; k++)
    printf("  g_%d %.5g +- %.2g tau_%d %.5g +- %.2g s%s\n", k + 1, m->g[k], p->stderr_g[k], k + 1, m->tau[k],
           p->stderr_tau[k], p->at_bound[tau_index(p, k)] ? " (at bound)" : "");
  printf("  warnings: %s\n", p->warnings[0] ? p->warnings : "(none)");
  /* not the degenerate optimum (tau_1 = 2 ms, g_1 = 0.99, C10 = 4 MPa) */
  if (!(m->tau[0] >= lo * (1 - 1e-9)))
    fail_msg("tau_1 = %.4g s below the window minimum %.4g s", m->tau[0], lo);
  if (m->tau[0] < 0.01 && m->g[0] > 0.9) fail_msg("degenerate optimum: tau_1 %.3g s, g_1 %.3g", m->tau[0], m->g[0]);
  printf("  prediction of every loading-unloading file (full history, deap_qlv_stress):\n");
  printf("  | file | rows | fitted | peak stress (kPa) | RMS error (kPa) | RMS / peak |\n");
  double worst = 0;
  for (int i = 0; i < 8; i++) {
    const deap_record *r = recs[5 + i];
    double *pred = malloc(r->n * sizeof *pred);
    assert_non_null(pred);
    assert_int_equal(deap_qlv_stress(m, r->mode, r->time, r->stretch, r->n, pred, NULL), 0);
    double ss = 0, peak = 0;
    for (size_t j = 0; j < r->n; j++) {
      if (!isfinite(pred[j])) fail_msg("%s: prediction not finite at row %zu", lu[i], j);
      ss += (pred[j] - r->stress[j]) * (pred[j] - r->stress[j]);
      peak = fmax(peak, r->stress[j]);
    }
    const double rms = sqrt(ss / (double)r->n), frac = rms / peak;
    const int fitted = i == 1 || i == 4 || i == 6;
    printf("  | %s | %zu | %s | %.2f | %.3f | %.2f%% |\n", lu[i], r->n, fitted ? "yes" : "no", 1e-3 * peak,
           1e-3 * rms, 100 * frac);
    worst = fmax(worst, frac);
    free(pred);
    if (!(frac < 0.11)) fail_msg("%s: RMS error %.2f%% of peak stress (limit 11%%)", lu[i], 100 * frac);
  }
  printf("  worst %.2f%% of peak\n", 100 * worst);
  free(p);
  for (int i = 0; i < 13; i++) deap_record_free(recs[i]);
}

/* =============================================================================================
 * 6. Robustness (issue 13): a step record (no stretch column) with tensile and cyclic records at a
 * fixed K (the elastic start uses the records with stretch only), a cancelled fit, the n_starts
 * ceiling, the row-cap floor and the one-row-after-peak selection. */

static void test_step_record_with_stretch_records_fixed_K(void **state) {
  (void)state;
  const deap_material m = joint_truth();
  deap_record *recs[3];
  joint_records(&m, 0, 1, recs);
  deap_record_free(recs[1]);
  deap_synth_options r = relaxation_protocol(1.0, 300.0, 1200, 0, 1001, 1); /* ideal step */
  recs[1] = synth_or_fail(&m, &r);
  assert_null(recs[1]->stretch);
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 3;
  deap_params *p = params_new();
  deap_error err;
  const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
  if (rc) fail_msg("step + stretch records, K = 3: rc %d (%s)", rc, err.message);
  double truth[9];
  joint_truth_values(&m, truth);
  for (int i = 0; i < 9; i++) {
    const int j = param_index(p, joint_names[i]);
    assert_true(j >= 0);
    TU_ASSERT_REL(p->value[j], truth[i], 1e-6, joint_names[i]);
  }
  /* the step record's own sigma0 is fitted too */
  assert_true(param_index(p, "sigma0_2") >= 0);
  free(p);
  for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
}

static int cancel_at_once(const char *stage, double fraction, void *user) {
  (void)stage;
  (void)fraction;
  ++*(int *)user;
  return 1;
}

static void test_cancel_starts_rows_limits(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  deap_synth_options so = relaxation_protocol(1.0, 300.0, 800, 0.002, 3, 0);
  deap_record *rec = synth_or_fail(&m, &so);
  const deap_record *rs[1] = {rec};
  deap_params *p = params_new();
  deap_error err;
  deap_fit_options fo = deap_fit_default_options();
  int calls = 0;
  fo.progress = cancel_at_once;
  fo.progress_data = &calls;
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), DEAP_ECANCELED);
  assert_int_equal(calls, 1);
  fo = deap_fit_default_options();
  fo.n_starts = DEAP_MAX_STARTS + 1;
  assert_int_equal(deap_fit(rs, 1, &fo, p, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "n_starts"));
  /* a row cap below the floor is refused in the library's terms; 0 and the floor work */
  for (size_t cap = 0; cap <= DEAP_MIN_ROWS_PER_FILE + 2; cap++) {
    fo = deap_fit_default_options();
    fo.prony_terms = 1;
    fo.max_rows_per_file = cap;
    const int rc = deap_fit(rs, 1, &fo, p, &err);
    if (cap > 0 && cap < DEAP_MIN_ROWS_PER_FILE) {
      assert_int_equal(rc, DEAP_EINVAL);
      assert_non_null(strstr(err.message, "max_rows_per_file"));
    } else if (rc && rc != DEAP_ENOCONV && rc != DEAP_EDATA) {
      fail_msg("cap %zu: rc %d (%s)", cap, rc, err.message);
    } else if (cap == 0) {
      assert_int_equal(p->inputs[0].rows_used, rec->n);
    }
  }
  free(p);
  deap_record_free(rec);
}

/* Exact (zero-residual) data: every backend must report convergence, not DEAP_ENOCONV. */
static void test_zero_residual_fits_converge(void **state) {
  (void)state;
  double t[LZ_N], y[LZ_N];
  lanczos_data(0, t, y);
  deap_record *rec = record_or_fail("lanczos", LZ_N, t, NULL, y);
  for (size_t b = 0; b < N_BACKENDS; b++) {
    int rc;
    deap_params *p = fit_step_record(rec, BACKENDS[b], 3, &rc);
    if (rc || !p->converged)
      fail_msg("lanczos %s: rc %d after %d iterations (%s), cost %g", BACKENDS[b], rc, p->iterations,
               p->termination, p->cost);
    free(p);
  }
  deap_record_free(rec);
  const deap_material m = joint_truth();
  deap_record *recs[3];
  joint_records(&m, 0, 1, recs);
  for (size_t b = 0; b < N_BACKENDS; b++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.backend = BACKENDS[b];
    fo.prony_terms = 3;
    deap_params *p = params_new();
    deap_error err;
    const int rc = deap_fit((const deap_record *const *)recs, 3, &fo, p, &err);
    if (rc || !p->converged)
      fail_msg("joint %s: rc %d after %d iterations (%s), cost %g", BACKENDS[b], rc, p->iterations,
               p->termination, p->cost);
    free(p);
  }
  for (int i = 0; i < 3; i++) deap_record_free(recs[i]);
}

/* The settle rule of fit_solve.c (a first pass that ran out of iterations stops when the
 * Gauss-Newton step left and the last accepted step's gain are below 0.05 standard errors) stops
 * where it says: on the shared VHB files (the 8-file joint 3-term fit on every row, where the
 * backends creep along a flat valley; on 1000 or 4000 rows per file they converge by ftol before
 * 30 iterations and the rule never fires), a gsl fit capped at 24 or 30 iterations that reports
 * "settled" is within 0.05 standard errors, in every parameter, of ceres' fit, which stops by its
 * own tolerances (the oracle), and the rule fires for one of the caps. Without the gain condition
 * the cap-24 fit settles 0.099 standard errors away (mid-creep) and this test fails. */
static void test_settle_rule_stops_where_it_says(void **state) {
  (void)state;
  char buf[1024];
  if (!tu_shared_data("vhb4910-zhao/single-step-relaxation", buf, sizeof buf) ||
      !tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading", buf, sizeof buf)) {
    print_message("skipped: DEAP_SHARED_DIR/data/vhb4910-zhao absent: real-data test skipped\n");
    skip();
    return;
  }
  if (!tu_has_backend("ceres") || tu_sanitized()) { /* the oracle is ceres; three all-rows fits */
    print_message("skipped: needs the ceres backend and a Release build (three fits of 306k rows)\n");
    skip();
    return;
  }
  static const char *files[8] = {
      "single-step-relaxation/1d5.csv", "single-step-relaxation/2d0.csv",
      "single-step-relaxation/3d0.csv", "single-step-relaxation/4d0.csv",
      "single-step-relaxation/6d0.csv", "uniaxial-loading-unloading/0d01_2d0.csv",
      "uniaxial-loading-unloading/0d03_2d5.csv", "uniaxial-loading-unloading/0d05_2d0.csv"};
  deap_record *recs[8];
  char rel[256];
  for (int i = 0; i < 8; i++) {
    snprintf(rel, sizeof rel, "vhb4910-zhao/%s", files[i]);
    recs[i] = read_zhao(rel, i < 5 ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE);
  }
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 3;
  fo.max_rows_per_file = 0;
  fo.prediction_error = 0;
  fo.backend = "ceres";
  deap_params *ref = params_new(), *p = params_new();
  deap_error err;
  if (deap_fit((const deap_record *const *)recs, 8, &fo, ref, &err))
    fail_msg("ceres: %s", err.message);
  assert_null(strstr(ref->termination, "standard errors")); /* the oracle stops on its own */
  fo.backend = "gsl";
  int settled = 0;
  for (int cap = 24; cap <= 30; cap += 6) {
    fo.lsq.max_iterations = cap;
    const int rc = deap_fit((const deap_record *const *)recs, 8, &fo, p, &err);
    if (rc && rc != DEAP_ENOCONV) fail_msg("gsl cap %d: %s", cap, err.message);
    if (!strstr(p->termination, "settled")) continue;
    settled++;
    double worst = 0;
    for (size_t i = 0; i < ref->n_fit_params; i++) {
      const int j = param_index(p, ref->names[i]);
      assert_true(j >= 0);
      double se;
      assert_int_equal(deap_params_get(ref, ref->names[i], NULL, &se, NULL), 0);
      if (isfinite(se) && se > 0) worst = fmax(worst, fabs(p->value[j] - ref->value[i]) / se);
    }
    printf("settle cap %d: %d iterations, worst distance to ceres %.3g standard errors\n", cap,
           p->iterations, worst);
    if (!(worst <= 0.05))
      fail_msg("cap %d settled %.3g standard errors from the optimum", cap, worst);
  }
  printf("settle: %d of 2 caps settled (ceres: %d iterations, %s)\n", settled, ref->iterations,
         ref->termination);
  assert_true(settled > 0);
  free(ref);
  free(p);
  for (int i = 0; i < 8; i++) deap_record_free(recs[i]);
}

/* A fold reported converged is at its optimum: a backend stop on ftol counts only when the
 * Gauss-Newton step left is below 0.05 standard errors (fit_solve.c resume; else the backend is
 * restarted, or the fold is reported not converged). The case: the bundled synthetic files with 2
 * Prony terms (500 rows per file, range weights); the refit without relax.csv is the tensile file
 * alone, a flat, creeping problem, which gsl, warm-started from the full fit, stops on ftol. The
 * oracle: lm on the tensile file alone (the same rows and weights) with the default tolerances
 * (1e-14) and 3000 iterations. A fold that says converged must have the oracle's cost to the gain
 * of a 0.05-standard-error step, 0.05^2 cost / (n - p), and predict relax.csv as the oracle does
 * to 1 % (issue 14's bound); a fold that does not must say so in the warnings. (Without the
 * resume the fold stops on ftol after 432 iterations with a Gauss-Newton step of 4.4 SE left, yet
 * its cost is 2e-12 above the oracle's, inside the bound: this test does not catch the resume's
 * removal; it guards the verdict a resumed fold ends with.) */
static void test_converged_fold_is_the_optimum(void **state) {
  (void)state;
  deap_record *rec[2] = {NULL, NULL};
  deap_error err;
  const char *names[2] = {"tensile", "relax"};
  for (int i = 0; i < 2; i++) {
    char path[1024];
    snprintf(path, sizeof path, "%s/datasets/vhb4910-synthetic/%s.csv", DEAP_SOURCE_DIR, names[i]);
    deap_read_options ro = deap_read_default_options();
    ro.kind = i == 0 ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
    if (deap_record_read(path, &ro, &rec[i], &err)) fail_msg("%s", err.message);
  }
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 2;
  fo.max_rows_per_file = 500;
  fo.weighting = DEAP_WEIGHT_RANGE;
  deap_params *ref = params_new(), *p = params_new();
  if (deap_fit((const deap_record *const *)rec, 2, &fo, p, &err) && !p->prediction_error.method[0])
    fail_msg("fit: %s", err.message);
  fo.backend = "lm";
  fo.lsq.max_iterations = 3000;
  fo.prediction_error = 0;
  if (deap_fit((const deap_record *const *)rec, 1, &fo, ref, &err) || !ref->converged)
    fail_msg("oracle lm fit: %s (%s)", err.message, ref->termination);
  double rms_Pa, rms_pct;
  assert_int_equal(deap_predict_record(&ref->material, rec[1], NULL, &rms_Pa, &rms_pct), 0);
  const deap_file_prediction *f = &p->prediction_error.per_file[1];
  const double thr = 0.05 * 0.05 / (double)(ref->n_observations - ref->n_fit_params) * ref->cost;
  if (f->converged && !(f->cost - ref->cost <= thr))
    fail_msg("the fold says converged (%s) at cost %.12g, %.3g above the optimum %.12g (bound %.3g)",
             f->termination, f->cost, f->cost - ref->cost, ref->cost, thr);
  if (f->converged && !(fabs(f->rms_pct - rms_pct) <= 0.01 * rms_pct))
    fail_msg("the fold says converged (%s) and predicts relax.csv %.4g %%, the optimum %.4g %%",
             f->termination, f->rms_pct, rms_pct);
  if (!f->converged) assert_non_null(strstr(p->warnings, "the refit without file 2 did not converge"));
  free(ref);
  free(p);
  for (int i = 0; i < 2; i++) deap_record_free(rec[i]);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_joint_noise_free_recovery),
      cmocka_unit_test(test_joint_interval_coverage),
      cmocka_unit_test(test_zero_residual_fits_converge),
      cmocka_unit_test(test_real_relaxation_plus_loading_unloading),
      cmocka_unit_test(test_step_record_with_stretch_records_fixed_K),
      cmocka_unit_test(test_cancel_starts_rows_limits),
      cmocka_unit_test(test_settle_rule_stops_where_it_says),
      cmocka_unit_test(test_converged_fold_is_the_optimum),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
