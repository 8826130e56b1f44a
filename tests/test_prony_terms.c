/* Prony / QLV identification, hard cases (close time constants, one term fitted with three, tau
 * below the ramp time, g_inf = 0, 1% noise) with and without a stretch column: a correct fit or a
 * clear identifiability report, never NaN; automatic term selection (AICc and BIC) on 2-term
 * data. */
#include "prony_fixture.h"

/* =============================================================================================
 * 2. Hard cases: a correct fit or a clear identifiability report, never NaN or a crash. */

typedef struct hard_case {
  const char *name;
  deap_material truth;
  int K;            /* terms fitted */
  int omit_stretch; /* ideal step record */
  double ramp_time, hold_time;
  size_t n_points;
  double noise;
  double rel;       /* recovery tolerance (relative) */
  const char *flags; /* the exact set of parameters reported not identifiable, in parameter
                        order, space-separated ("" = none): the fit with seed 42 is deterministic */
  int unresolvable; /* the truth has a term below the window: the fastest fitted term must sit on
                       the lower bound, and no term may come back as a confident fast tau; the
                       slow term's tau (to slow_rel) and (with stretch) its stress amplitude g_2 C10
                       (to 3%) are recovered, the other constants are conditional on the bound (the
                       instantaneous stress hides behind the unresolved term) and not compared */
  double slow_rel;  /* unresolvable: relative tolerance on the slow term's tau */
} hard_case;

/* The names of the parameters reported not identifiable, space-separated, into buf. */
static const char *flag_set(const deap_params *p, char *buf, size_t size) {
  buf[0] = '\0';
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (!p->identifiable[i])
      snprintf(buf + strlen(buf), size - strlen(buf), "%s%s", buf[0] ? " " : "", p->names[i]);
  return buf;
}

/* The true term a fitted term k stands for: every one of its identifiable parameters (all of
 * them with all_params) within tolerance of that term's; -1 if none. */
static int matching_term(const hard_case *hc, const deap_params *p, int k, int all_params,
                         const int *matched) {
  const int ig = g_index(p, k), it = tau_index(p, k);
  for (int j = 0; j < hc->truth.n_prony; j++) {
    if (matched[j]) continue;
    const int g_ok = within(p->material.g[k], hc->truth.g[j], all_params ? 0 : p->std_error[ig], hc->rel);
    const int t_ok = within(p->material.tau[k], hc->truth.tau[j], all_params ? 0 : p->std_error[it], hc->rel);
    if ((g_ok || (!all_params && !p->identifiable[ig])) && (t_ok || (!all_params && !p->identifiable[it])))
      return j;
  }
  return -1;
}

/* The unresolvable rule: the fastest fitted term on its lower bound and named in a warning, no
 * confident fast tau, the slow term's tau (and stress amplitude g_2 C10) recovered. */
static void check_unresolvable(const hard_case *hc, const deap_params *p, double lo) {
  for (int k = 0; k < p->material.n_prony; k++)
    for (int j = 0; j < hc->truth.n_prony; j++)
      if (hc->truth.tau[j] < lo && p->identifiable[tau_index(p, k)] && p->material.tau[k] < 2 * lo)
        fail_msg("%s: tau_%d = %.4g s reported identifiable near the window bound %.4g s while the "
                 "true %.3g s term is unresolvable", hc->name, k + 1, p->material.tau[k], lo, hc->truth.tau[j]);
  const int it1 = tau_index(p, 0), it2 = tau_index(p, 1);
  if (!p->at_bound[it1]) fail_msg("%s: fastest term tau_1 = %.4g s not at its bound", hc->name, p->material.tau[0]);
  if (!strstr(p->warnings, "tau_1")) fail_msg("%s: no warning names tau_1: %s", hc->name, p->warnings);
  /* conditional on the bound: the unresolved term biases the slow one (by 4% behind a ramp, 15%
   * for the step: more than its standard error, which assumes the model holds; the warning says
   * the constants are conditional on the bound) */
  const double tau2 = hc->truth.tau[hc->truth.n_prony - 1];
  if (!p->identifiable[it2] || !(tu_relerr(p->material.tau[1], tau2) < hc->slow_rel))
    fail_msg("%s: slow term tau_2 = %.5g +- %.3g s, truth %.5g s", hc->name, p->material.tau[1],
             p->std_error[it2], tau2);
  if (!hc->omit_stretch) {
    const double amp = p->material.g[1] * p->material.C10;
    const double amp_true = hc->truth.g[hc->truth.n_prony - 1] * hc->truth.C10;
    if (!(tu_relerr(amp, amp_true) < 0.03))
      fail_msg("%s: slow-term stress amplitude g_2 C10 = %.5g Pa, truth %.5g Pa", hc->name, amp, amp_true);
  }
}

/* The outcome rule: rc 0 or DEAP_ENOCONV; every value finite; every tau inside the window; the
 * exact expected set of flagged parameters, each flagged parameter with a warning text; every
 * fitted term's identifiable parameters match one true term's, and an identifiable C10 (records
 * with stretch) the truth's (within the tolerance or 3 standard errors); noise-free data: every
 * true term and C10 recovered to the tolerance, flagged or not. Returns the number of flagged
 * parameters. */
static int check_hard_case(const hard_case *hc, const deap_record *rec, const deap_params *p, int rc) {
  if (rc != 0 && rc != DEAP_ENOCONV) fail_msg("%s: rc %d", hc->name, rc);
  assert_all_finite(p, !hc->omit_stretch, hc->name);
  double lo, hi;
  deap__prony_window(rec, &lo, &hi);
  char flags[512];
  int flagged = 0, matched[DEAP_MAX_PRONY] = {0};
  for (size_t i = 0; i < p->n_fit_params; i++) flagged += !p->identifiable[i];
  if (strcmp(flag_set(p, flags, sizeof flags), hc->flags))
    fail_msg("%s: flagged {%s}, expected {%s}; warnings: %s", hc->name, flags, hc->flags, p->warnings);
  if (flagged && !p->warnings[0]) fail_msg("%s: %d parameters flagged without a warning", hc->name, flagged);
  for (int k = 0; k < p->material.n_prony; k++) {
    const double tau = p->material.tau[k];
    if (!(tau >= lo * (1 - 1e-9) && tau <= hi * (1 + 1e-9)))
      fail_msg("%s: tau_%d = %g outside the window [%g, %g]", hc->name, k + 1, tau, lo, hi);
  }
  if (hc->unresolvable) {
    check_unresolvable(hc, p, lo);
    return flagged;
  }
  for (int k = 0; k < p->material.n_prony; k++) {
    const int ig = g_index(p, k), it = tau_index(p, k);
    if (!p->identifiable[ig] && !p->identifiable[it]) continue;
    const int found = matching_term(hc, p, k, 0, matched);
    if (found < 0)
      fail_msg("%s: term %d (g %.6g +- %.3g, tau %.6g +- %.3g s) reported identifiable but matches no "
               "true term; warnings: %s", hc->name, k + 1, p->material.g[k], p->std_error[ig],
               p->material.tau[k], p->std_error[it], p->warnings);
    matched[found] = 1;
  }
  const int ic = hc->omit_stretch ? -1 : param_index(p, "C10");
  if (!hc->omit_stretch) assert_true(ic >= 0);
  if (ic >= 0 && p->identifiable[ic] && !within(p->material.C10, hc->truth.C10, p->std_error[ic], hc->rel))
    fail_msg("%s: C10 %.6g +- %.3g reported identifiable, truth %.6g", hc->name, p->material.C10,
             p->std_error[ic], hc->truth.C10);
  if (hc->noise == 0) {
    int exact[DEAP_MAX_PRONY] = {0}, n_exact = 0;
    for (int k = 0; k < p->material.n_prony; k++) {
      const int j = matching_term(hc, p, k, 1, exact);
      if (j >= 0) exact[j] = 1, n_exact++;
    }
    if (n_exact != hc->truth.n_prony)
      fail_msg("%s: noise-free data, only %d of %d true terms recovered to %g", hc->name, n_exact,
               hc->truth.n_prony, hc->rel);
    if (ic >= 0 && !(tu_relerr(p->material.C10, hc->truth.C10) <= hc->rel))
      fail_msg("%s: noise-free data, C10 %.8g, truth %.8g", hc->name, p->material.C10, hc->truth.C10);
  }
  return flagged;
}

static void run_hard_case(const hard_case *hc) {
  deap_synth_options so = relaxation_protocol(hc->ramp_time, hc->hold_time, hc->n_points, hc->noise, 42, hc->omit_stretch);
  deap_record *rec = synth_or_fail(&hc->truth, &so);
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = hc->K;
  deap_params *p = params_new();
  deap_error err;
  const deap_record *rs[1] = {rec};
  const int rc = deap_fit(rs, 1, &fo, p, &err);
  double lo, hi;
  deap__prony_window(rec, &lo, &hi);
  printf("%s (window [%.3g, %.3g] s): rc %d", hc->name, lo, hi, rc);
  for (int k = 0; k < p->material.n_prony; k++)
    printf("; g_%d %.5g%s tau_%d %.5g%s", k + 1, p->material.g[k], p->identifiable[g_index(p, k)] ? "" : "(flag)",
           k + 1, p->material.tau[k], p->identifiable[tau_index(p, k)] ? "" : (p->at_bound[tau_index(p, k)] ? "(bound)" : "(flag)"));
  if (!hc->omit_stretch)
    printf("; C10 %.6g%s", p->material.C10, p->identifiable[0] ? "" : "(flag)");
  if (hc->unresolvable && !hc->omit_stretch)
    printf("; slow-term stress amplitude g_2 C10 %.5g (truth %.5g), C10 (1 - g_1) %.5g (truth %.5g)",
           p->material.g[1] * p->material.C10, hc->truth.g[1] * hc->truth.C10,
           (1 - p->material.g[0]) * p->material.C10, (1 - hc->truth.g[0]) * hc->truth.C10);
  const int flagged = check_hard_case(hc, rec, p, rc);
  printf("; %d flagged; warnings: %.300s\n", flagged, p->warnings[0] ? p->warnings : "(none)");
  free(p);
  deap_record_free(rec);
}

/* A 2-term truth fitted with 2 terms in four variants: ramp + hold or ideal step, noise-free or
 * 0.2% noise (1 s ramp, 800 rows). */
static void run_hard_grid(const char *label, const deap_material *m, double hold_time, const char *flags) {
  for (int omit = 0; omit < 2; omit++)
    for (int noisy = 0; noisy < 2; noisy++) {
      char name[96];
      snprintf(name, sizeof name, "%s, %s, %s", label, omit ? "step" : "ramp+hold", noisy ? "0.2% noise" : "noise-free");
      hard_case hc = {.name = name, .truth = *m, .K = 2, .omit_stretch = omit, .ramp_time = 1.0,
                      .hold_time = hold_time, .n_points = 800, .noise = noisy ? 0.002 : 0, .rel = 1e-3,
                      .flags = flags};
      run_hard_case(&hc);
    }
}

static void test_hard_close_time_constants(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.3}, tau[2] = {10.0, 20.0};
  const deap_material m = material_with(2, g, tau);
  run_hard_grid("close taus 10/20 s", &m, 200.0, "g_1 g_2");
}

static void test_hard_one_term_fitted_with_three(void **state) {
  (void)state;
  const double g[1] = {0.5}, tau[1] = {5.0};
  const deap_material m = material_with(1, g, tau);
  for (int omit = 0; omit < 2; omit++) {
    char name[96];
    snprintf(name, sizeof name, "one term (tau 5 s) fitted with three, %s", omit ? "step" : "ramp+hold");
    hard_case hc = {.name = name, .truth = m, .K = 3, .omit_stretch = omit, .ramp_time = 1.0,
                    .hold_time = 100.0, .n_points = 600, .noise = 0.001, .rel = 1e-3,
                    .flags = omit ? "g_2 tau_2 g_3 tau_3" : "g_2 tau_2 g_3 tau_3"};
    run_hard_case(&hc);
  }
}

/* True tau 0.2 s behind a 2 s ramp (window from 2/3 s): the term cannot come back as a confident
 * 0.2 s. Without stretch the same with sampling every 0.5 s (window from 1 s). */
static void test_hard_tau_below_ramp_time(void **state) {
  (void)state;
  const double g[2] = {0.4, 0.2}, tau[2] = {0.2, 20.0};
  const deap_material m = material_with(2, g, tau);
  hard_case hc = {.name = "tau 0.2 s below a 2 s ramp", .truth = m, .K = 2, .ramp_time = 2.0,
                  .hold_time = 200.0, .n_points = 800, .noise = 0.001, .rel = 1e-3, .flags = "tau_1",
                  .unresolvable = 1, .slow_rel = 0.05};
  run_hard_case(&hc);
  hard_case hs = {.name = "tau 0.2 s below the 0.5 s sampling (step)", .truth = m, .K = 2, .omit_stretch = 1,
                  .ramp_time = 2.0, .hold_time = 200.0, .n_points = 401, .noise = 0.001, .rel = 1e-3,
                  .flags = "tau_1", .unresolvable = 1, .slow_rel = 0.2};
  run_hard_case(&hs);
}

static void test_hard_g_inf_zero(void **state) {
  (void)state;
  const double g[2] = {0.45, 0.55}, tau[2] = {3.0, 30.0};
  const deap_material m = material_with(2, g, tau);
  run_hard_grid("g_inf = 0", &m, 300.0, "g_1 g_2");
}

static void test_hard_one_percent_noise(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  for (int omit = 0; omit < 2; omit++) {
    char name[96];
    snprintf(name, sizeof name, "1%% noise, %s", omit ? "step" : "ramp+hold");
    hard_case hc = {.name = name, .truth = m, .K = 2, .omit_stretch = omit, .ramp_time = 1.0,
                    .hold_time = 300.0, .n_points = 800, .noise = 0.01, .rel = 1e-3, .flags = ""};
    run_hard_case(&hc);
  }
}

/* =============================================================================================
 * 3. Automatic term selection: 2-term data with 0.2% noise, 10 seeds, AICc and BIC. */

static void test_auto_terms_picks_two(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  const deap_criterion crit[2] = {DEAP_CRIT_AICC, DEAP_CRIT_BIC};
  const char *crit_name[2] = {"AICc", "BIC"};
  int hits[2] = {0, 0};
  for (int c = 0; c < 2; c++) {
    printf("auto terms, %s, picks per seed:", crit_name[c]);
    for (unsigned long seed = 1; seed <= 10; seed++) {
      deap_synth_options so = relaxation_protocol(1.0, 300.0, 800, 0.002, seed, 0);
      deap_record *rec = synth_or_fail(&m, &so);
      deap_fit_options fo = deap_fit_default_options();
      fo.prony_terms = DEAP_PRONY_AUTO;
      fo.criterion = crit[c];
      deap_params *p = params_new();
      deap_error err;
      const deap_record *rs[1] = {rec};
      const int rc = deap_fit(rs, 1, &fo, p, &err);
      if (rc && rc != DEAP_ENOCONV) fail_msg("seed %lu %s: %s", seed, crit_name[c], err.message);
      assert_all_finite(p, 1, "auto terms");
      printf(" %d", p->material.n_prony);
      if (p->material.n_prony == 2) hits[c]++;
      else printf("(%s)", p->prony_selection);
      free(p);
      deap_record_free(rec);
    }
    printf(" -> %d of 10\n", hits[c]);
  }
  if (hits[0] < 9) fail_msg("AICc picked 2 terms in %d of 10 seeds", hits[0]);
  if (hits[1] < 9) fail_msg("BIC picked 2 terms in %d of 10 seeds", hits[1]);
}

/* The auto search fits several term counts at once on threads; the parameters, the selection
 * text and the log must be the same for 1, 2 and 7 threads (results are taken in K order). */
static void test_auto_terms_thread_count_invariant(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  deap_synth_options so = relaxation_protocol(1.0, 300.0, 800, 0.002, 3, 0);
  deap_record *rec = synth_or_fail(&m, &so);
  const deap_record *rs[1] = {rec};
  const int threads[3] = {1, 2, 7};
  deap_params *p[3];
  char *logs[3];
  size_t log_len[3];
  for (int t = 0; t < 3; t++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = DEAP_PRONY_AUTO;
    fo.threads = threads[t];
    fo.log = open_memstream(&logs[t], &log_len[t]);
    assert_non_null(fo.log);
    p[t] = params_new();
    deap_error err;
    const int rc = deap_fit(rs, 1, &fo, p[t], &err);
    fclose(fo.log);
    if (rc) fail_msg("threads %d: %s", threads[t], err.message);
  }
  for (int t = 1; t < 3; t++) {
    assert_int_equal(p[t]->material.n_prony, p[0]->material.n_prony);
    assert_memory_equal(&p[t]->material, &p[0]->material, sizeof p[0]->material);
    assert_memory_equal(p[t]->covariance, p[0]->covariance, sizeof p[0]->covariance);
    assert_string_equal(p[t]->prony_selection, p[0]->prony_selection);
    assert_int_equal(p[t]->iterations, p[0]->iterations);
    assert_int_equal(log_len[t], log_len[0]);
    assert_memory_equal(logs[t], logs[0], log_len[0]);
  }
  assert_non_null(strstr(logs[0], "K=1:"));
  for (int t = 0; t < 3; t++) {
    free(p[t]);
    free(logs[t]);
  }
  deap_record_free(rec);
}

/* =============================================================================================
 * 4. Rows: by default the term-count search runs on at most DEAP_MAX_ROWS_PRONY rows per file and
 * the chosen count is refitted on every row; --max-rows caps everything. */

static deap_params *fit_rows(const deap_record *rec, int K, size_t max_rows) {
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = K;
  fo.max_rows_per_file = max_rows;
  deap_params *p = params_new();
  deap_error err;
  const deap_record *rs[1] = {rec};
  const int rc = deap_fit(rs, 1, &fo, p, &err);
  if (rc) fail_msg("K=%d, max rows %zu: %s", K, max_rows, err.message);
  return p;
}

/* 10000 rows with 1% noise: the default search's answer is the all-rows optimum of its count (an
 * independent fit from scratch on every row, to 1e-3 of a standard error), not the 4000-row
 * optimum, which lies more than 0.05 standard errors away; the rows of both fits are stated. */
static void test_default_fits_all_rows(void **state) {
  (void)state;
  const double g[2] = {0.3, 0.35}, tau[2] = {2.0, 40.0};
  const deap_material m = material_with(2, g, tau);
  deap_synth_options so = relaxation_protocol(1.0, 300.0, 10000, 0.01, 7, 0);
  deap_record *rec = synth_or_fail(&m, &so);
  deap_params *a = fit_rows(rec, DEAP_PRONY_AUTO, DEAP_MAX_ROWS_AUTO);
  const int K = a->material.n_prony;
  deap_params *all = fit_rows(rec, K, 0), *cap = fit_rows(rec, K, DEAP_MAX_ROWS_PRONY);
  deap_params *fixed = fit_rows(rec, K, DEAP_MAX_ROWS_AUTO);
  assert_int_equal(a->n_observations, 10000);
  assert_int_equal(a->rows.final_used, 10000);
  assert_int_equal(a->rows.final_cap, 0);
  assert_int_equal(a->rows.available, 10000);
  assert_int_equal(a->rows.search_cap, DEAP_MAX_ROWS_PRONY);
  assert_true(a->rows.search_used > 0 && a->rows.search_used <= DEAP_MAX_ROWS_PRONY);
  assert_null(strstr(a->warnings, "rows downsampled"));
  /* the search's optimum at K is the capped fit's */
  assert_true(tu_relerr(a->rows.search_C10, cap->material.C10) < 1e-6);
  /* a fixed term count fits every row with no search */
  assert_int_equal(fixed->rows.final_used, 10000);
  assert_int_equal(fixed->rows.search_used, 0);
  double far = 0;
  for (size_t i = 0; i < all->n_fit_params; i++) {
    const double se = all->std_error[i];
    if (!(fabs(a->value[i] - all->value[i]) < 1e-3 * se))
      fail_msg("%s: default %.9g, all-rows oracle %.9g +- %.3g", all->names[i], a->value[i],
               all->value[i], se);
    assert_true(fabs(fixed->value[i] - all->value[i]) < 1e-3 * se);
    far = fmax(far, fabs(cap->value[i] - all->value[i]) / se);
  }
  print_message("K=%d; the 4000-row optimum is %.3g standard errors from the all-rows one\n", K, far);
  assert_true(far > 0.05); /* the test can tell the two apart */
  /* --max-rows caps the search and the answer alike, and says so */
  deap_params *c = fit_rows(rec, DEAP_PRONY_AUTO, 3000);
  assert_true(c->n_observations <= 3000);
  assert_int_equal(c->rows.final_used, c->n_observations);
  assert_int_equal(c->rows.search_used, c->n_observations);
  assert_int_equal(c->rows.final_cap, 3000);
  assert_non_null(strstr(c->warnings, "rows downsampled to at most 3000 per file"));
  free(a);
  free(all);
  free(cap);
  free(fixed);
  free(c);
  deap_record_free(rec);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_hard_close_time_constants),
      cmocka_unit_test(test_hard_one_term_fitted_with_three),
      cmocka_unit_test(test_hard_tau_below_ramp_time),
      cmocka_unit_test(test_hard_g_inf_zero),
      cmocka_unit_test(test_hard_one_percent_noise),
      cmocka_unit_test(test_auto_terms_picks_two),
      cmocka_unit_test(test_auto_terms_thread_count_invariant),
      cmocka_unit_test(test_default_fits_all_rows),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
