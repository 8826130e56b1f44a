/* (b) A thermorheologically simple material with a known WLF shift (C1 = 8.86, C2 = 101.6 K at
 * 30 C) and a 4-term Prony series, sampled as DMA sweeps at 8 temperatures (0..70 C, 10
 * frequencies from 0.1 to 100 Hz) with 1 % log-normal noise: the 95 % intervals of C1, C2 and
 * of every g_k, tau_k cover the truth in about 95 % of 50 seeds; the term count by AICc. */
#include "deapfit/deapfit.h"
#include "dma_fixture.h"
#include "dma_internal.h"
#include "testutil.h"

#include <stdlib.h>
#include <string.h>

typedef struct tally {
  int c1, c2, g[DF_TERMS], tau[DF_TERMS], shifts, n_shifts;
  double z2[3]; /* sums of squared standardised errors (est - truth) / se: WLF, Prony, shifts */
  int nz[3];
} tally;

static int covers_z(double est, double se, double truth, tally *t, int group) {
  const double z = (est - truth) / se;
  t->z2[group] += z * z, t->nz[group]++;
  return fabs(z) <= 1.96;
}

static void fit_seed(tu_dir_fixture *fx, uint64_t seed, int terms, int refine, deap_dma_result *r) {
  char path[1100];
  snprintf(path, sizeof path, "%s/sweep.csv", fx->dir);
  assert_int_equal(df_write(path, seed, 0.01), 0);
  deap_dma_sweep *s = NULL;
  deap_error err;
  assert_int_equal(deap_dma_read(path, &s, &err), 0);
  assert_int_equal(s->n_groups, DF_TEMPS);
  deap_dma_options o = deap_dma_default_options();
  o.prony_terms = terms;
  o.refine_shifts = refine;
  const int rc = deap_dma_fit(s, &o, r, &err);
  if (rc) fail_msg("seed %llu: %s", (unsigned long long)seed, err.message);
  deap_dma_sweep_free(s);
}

static void tally_seed(const deap_dma_result *r, tally *t) {
  double e0 = df_e_inf;
  for (int k = 0; k < DF_TERMS; ++k) e0 += df_e[k];
  t->c1 += covers_z(r->wlf_C1, r->wlf_C1_se, df_c1, t, 0);
  t->c2 += covers_z(r->wlf_C2, r->wlf_C2_se, df_c2, t, 0);
  for (int k = 0; k < DF_TERMS; ++k) {
    t->g[k] += covers_z(r->g[k], r->g_se[k], df_e[k] / e0, t, 1);
    t->tau[k] += covers_z(r->tau[k], r->tau_se[k], df_tau[k], t, 1);
  }
  for (size_t i = 0; i < r->n_temps; ++i)
    if (i != r->reference_index)
      t->shifts +=
          covers_z(r->log10_aT[i], r->log10_aT_se[i], df_log10_aT(r->temperature_c[i]), t, 2),
          t->n_shifts++;
}

/* 50 seeds; each coverage at least 42 of 50 (P < 1e-3 for a true 95 % interval; the refined
 * fit's is 92-98 % over 200 seeds). */
static void test_coverage(void **state) {
  tu_dir_fixture *fx = *state;
  const int seeds = 50, floor_ = 42;
  tally t = {0};
  deap_dma_result *r = calloc(1, sizeof *r);
  for (int seed = 1; seed <= seeds; ++seed) {
    fit_seed(fx, (uint64_t)seed, DF_TERMS, 1, r);
    assert_int_equal(r->n_temps, DF_TEMPS);
    assert_true(r->reference_c == df_tref);
    assert_int_equal(r->n_terms, DF_TERMS);
    tally_seed(r, &t);
  }
  print_message("coverage of 50: C1 %d, C2 %d, g %d %d %d %d, tau %d %d %d %d, shifts %d of %d\n",
                t.c1, t.c2, t.g[0], t.g[1], t.g[2], t.g[3], t.tau[0], t.tau[1], t.tau[2], t.tau[3],
                t.shifts, t.n_shifts);
  int bad = t.c1 < floor_ || t.c2 < floor_ || t.shifts < 0.84 * t.n_shifts;
  for (int k = 0; k < DF_TERMS; ++k) bad |= t.g[k] < floor_ || t.tau[k] < floor_;
  if (bad) fail_msg("an interval covers the truth in fewer than %d of %d seeds", floor_, seeds);
  /* and the intervals are not too wide either: the RMS standardised error of each group (WLF,
   * Prony, shifts) near 1 (its sampling error is about 1 / sqrt(2 n), 0.07 for n = 100) */
  static const char *const group[3] = {"C1, C2", "g_k, tau_k", "log10 aT"};
  for (int q = 0; q < 3; ++q) {
    const double zrms = sqrt(t.z2[q] / t.nz[q]);
    print_message("RMS standardised error of %s: %.3f over %d estimates\n", group[q], zrms,
                  t.nz[q]);
    if (!(zrms > 0.7 && zrms < 1.35))
      fail_msg("RMS of (estimate - truth) / stderr of %s = %g", group[q], zrms);
  }
  free(r);
}

/* One seed in detail: the truth recovered closely, the fit at the noise level (1 % noise in
 * log: RMS 1 %), AICc choosing a series that reproduces it, WLF fitting the shifts far better
 * than Arrhenius, the overlap construction within 0.15 decades of the truth. */
static void test_one_seed(void **state) {
  tu_dir_fixture *fx = *state;
  deap_dma_result *r = calloc(1, sizeof *r);
  fit_seed(fx, 7, 0, 1, r);
  if (!(r->n_terms >= DF_TERMS && r->n_terms <= DF_TERMS + 1))
    fail_msg("AICc chose %d terms (%s)", r->n_terms, r->selection);
  TU_ASSERT_REL(r->wlf_C1, df_c1, 0.03, "C1");
  TU_ASSERT_REL(r->wlf_C2, df_c2, 0.03, "C2");
  assert_true(r->wlf_rms < 0.02 && r->arrhenius_rms > 0.1);
  assert_true(r->storage_rms_pct < 1.3 && r->loss_rms_pct < 1.3);
  for (size_t i = 0; i < r->n_temps; ++i)
    if (fabs(r->overlap_log10_aT[i] - df_log10_aT(r->temperature_c[i])) > 0.15)
      fail_msg("overlap shift at %g C: %g, truth %g", r->temperature_c[i], r->overlap_log10_aT[i],
               df_log10_aT(r->temperature_c[i]));
  double e0 = df_e_inf;
  for (int k = 0; k < DF_TERMS; ++k) e0 += df_e[k];
  TU_ASSERT_REL(r->e0, e0, 0.02, "E_0");
  /* the window: 0.1 Hz at 70 C to 100 Hz at 0 C */
  TU_ASSERT_REL(r->omega_min, 2 * M_PI * 0.1 * pow(10, df_log10_aT(70)), 0.2, "omega_min");
  TU_ASSERT_REL(r->omega_max, 2 * M_PI * 100 * pow(10, df_log10_aT(0)), 0.2, "omega_max");
  /* fixed shifts (the overlap construction) still give C1 and C2 within their wider intervals */
  fit_seed(fx, 7, DF_TERMS, 0, r);
  assert_true(fabs(r->wlf_C1 - df_c1) < 1.96 * r->wlf_C1_se);
  assert_true(fabs(r->wlf_C2 - df_c2) < 1.96 * r->wlf_C2_se);
  free(r);
}

/* The shift functions on exact shifts (an identity covariance): WLF and Arrhenius recovered to
 * rounding from their closed forms. */
static void test_shift_functions_exact(void **state) {
  (void)state;
  deap_dma_result *r = calloc(1, sizeof *r);
  double cov[DF_TEMPS * DF_TEMPS] = {0};
  r->n_temps = DF_TEMPS, r->reference_index = 3, r->reference_c = df_tref;
  for (int i = 0; i < DF_TEMPS; ++i) {
    r->temperature_c[i] = df_temperature(i);
    r->log10_aT[i] = df_log10_aT(r->temperature_c[i]);
    cov[i * DF_TEMPS + i] = i == 3 ? 0 : 1e-4;
  }
  deap_error err;
  assert_int_equal(deap__dma_shift_functions(r, cov, &err), 0);
  TU_ASSERT_REL(r->wlf_C1, df_c1, 1e-9, "C1 of exact WLF shifts");
  TU_ASSERT_REL(r->wlf_C2, df_c2, 1e-9, "C2 of exact WLF shifts");
  assert_true(r->wlf_rms < 1e-9);
  /* Arrhenius, Ea = 80 kJ/mol: log10 aT = Ea / (R ln 10) (1/T - 1/Tref) */
  const double ea = 80e3, tref = df_tref + 273.15;
  for (int i = 0; i < DF_TEMPS; ++i)
    r->log10_aT[i] =
        ea / (8.314462618 * log(10.0)) * (1 / (r->temperature_c[i] + 273.15) - 1 / tref);
  assert_int_equal(deap__dma_shift_functions(r, cov, &err), 0);
  TU_ASSERT_REL(r->arrhenius_Ea, ea, 1e-12, "Ea of exact Arrhenius shifts");
  assert_true(r->arrhenius_rms < 1e-12);
  TU_ASSERT_REL(deap_dma_arrhenius(r, 0), ea / (8.314462618 * log(10.0)) * (1 / 273.15 - 1 / tref),
                1e-12, "deap_dma_arrhenius");
  free(r);
}

/* With the overlap shifts held fixed, the series' variance gains the shifts': for a shift
 * variance v at one temperature, var(ln tau_k) grows by (d ln tau_k / d log10 aT)^2 v, the
 * derivative taken here by refitting at the shift +- 1e-4 decades (central difference). The
 * library's is the Gauss-Newton one, -(Jp^T Jp)^-1 Jp^T Js, which leaves out the residuals'
 * curvature (the fixed shifts leave a 2-3 % misfit): compared to 2 % of the largest term's. */
static void test_shift_propagation(void **state) {
  tu_dir_fixture *fx = *state;
  deap_dma_result *r = calloc(1, sizeof *r), *w = calloc(1, sizeof *w);
  fit_seed(fx, 7, DF_TERMS, 0, r);
  char path[1100];
  snprintf(path, sizeof path, "%s/sweep.csv", fx->dir);
  deap_dma_sweep *s = NULL;
  deap_error err;
  assert_int_equal(deap_dma_read(path, &s, &err), 0);
  size_t order[DF_TEMPS];
  for (size_t t = 0; t < DF_TEMPS; ++t) order[t] = t; /* written in ascending temperature */
  deap_dma_options o = deap_dma_default_options();
  o.prony_terms = DF_TERMS, o.refine_shifts = 0;
  double cov[DF_TEMPS * DF_TEMPS] = {0}, se0[DF_TERMS], ltp[DF_TERMS];
  const size_t j = 1; /* 10 C */
  const double v = 1e-3, h = 1e-4;
  *w = *r;
  assert_int_equal(deap__dma_prony(s, order, &o, w, cov, &err), 0);
  for (int k = 0; k < DF_TERMS; ++k) se0[k] = w->tau_se[k] / w->tau[k];
  *w = *r;
  w->overlap_log10_aT[j] += h;
  assert_int_equal(deap__dma_prony(s, order, &o, w, cov, &err), 0);
  for (int k = 0; k < DF_TERMS; ++k) ltp[k] = log(w->tau[k]);
  *w = *r;
  w->overlap_log10_aT[j] -= h;
  assert_int_equal(deap__dma_prony(s, order, &o, w, cov, &err), 0);
  double dlt[DF_TERMS];
  for (int k = 0; k < DF_TERMS; ++k) dlt[k] = (ltp[k] - log(w->tau[k])) / (2 * h);
  cov[j * DF_TEMPS + j] = v;
  *w = *r;
  assert_int_equal(deap__dma_prony(s, order, &o, w, cov, &err), 0);
  double added[DF_TERMS], expect[DF_TERMS], largest = 0;
  for (int k = 0; k < DF_TERMS; ++k) {
    const double se1 = w->tau_se[k] / w->tau[k];
    added[k] = se1 * se1 - se0[k] * se0[k], expect[k] = dlt[k] * dlt[k] * v;
    largest = fmax(largest, expect[k]);
    print_message("term %d: added variance %.4g, from the refits %.4g\n", k, added[k], expect[k]);
  }
  assert_true(largest > 1e-5); /* the 10 C shift matters to the fast terms */
  for (int k = 0; k < DF_TERMS; ++k)
    if (!(fabs(added[k] - expect[k]) <= 0.02 * largest))
      fail_msg("term %d: variance of ln tau grew by %.6g, (d ln tau / d log10 aT)^2 v = %.6g", k,
               added[k], expect[k]);
  deap_dma_sweep_free(s);
  free(r), free(w);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_coverage, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_one_seed, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test(test_shift_functions_exact),
      cmocka_unit_test_setup_teardown(test_shift_propagation, tu_dir_setup, tu_dir_teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
