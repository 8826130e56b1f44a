/* Batch QA against a reference built from replicates (deap_reference_build, deap_check_against,
 * `deapfit reference`, `deapfit check --against REF.json`). Oracles: synthetic specimens made by
 * the model itself times a known factor per specimen (each measure is then ln k exactly, the
 * scatter the sample standard deviation of those logs), and on the shared VHB 4910 files the
 * known factors the test applies to a left-out batch (stress x0.93, x1.07, time x3). */
#include "testutil.h"
#include "deapfit/check.h"
#include "deapfit/error.h"
#include "deapfit/fit.h"
#include "deapfit/io.h"
#include "deapfit/model.h"
#include "deapfit/params.h"
#include "deapfit/record.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define ZHAO "vhb4910-zhao"

/* ---------------------------------------------------------------------------------------------
 * Synthetic specimens: the model's own prediction times k. */

static deap_material synth_material(void) {
  deap_material m = {.C10 = 3.0e4, .C20 = -200.0, .C30 = 5.0, .n_prony = 2, .g = {0.4, 0.3},
                     .tau = {5.0, 200.0}, .slack = DEAP_SLACK_FILM};
  return m;
}

/* Loading-unloading at rate (1/s) to peak, or (relax) a ramp at rate to peak held hold_s; the
 * model's stress times k. */
static deap_record *synth_record_c10(const char *label, int relax, double rate, double peak, double hold_s,
                                     double k, double c10_factor) {
  deap_material m = synth_material();
  m.C10 *= c10_factor;
  /* 397 ramp rows: no row lands exactly on the hold tolerance (peak - 0.1), where
   * record_check.c's "<" and ">" tests disagree by an ulp */
  const size_t n_ramp = 397, n_hold = relax ? 3000 : 0, n = relax ? n_ramp + n_hold : 2 * n_ramp + 1;
  double *t = malloc(n * sizeof *t), *l = malloc(n * sizeof *l), *P = malloc(n * sizeof *P);
  const double t_ramp = (peak - 1) / rate;
  for (size_t i = 0; i < n; i++) {
    if (i <= n_ramp) t[i] = t_ramp * (double)i / n_ramp;
    else if (relax) t[i] = t_ramp + hold_s * (double)(i - n_ramp) / n_hold;
    else t[i] = t_ramp * (double)i / n_ramp;
    l[i] = i <= n_ramp ? 1 + rate * t[i] : relax ? peak : peak - rate * (t[i] - t_ramp);
  }
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, t, l, n, P, NULL), 0);
  for (size_t i = 0; i < n; i++) P[i] = fmax(P[i], 0) * k;
  deap_record *rec = NULL;
  deap_error err;
  const int rc = deap_record_from_arrays(label, relax ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE,
                                         DEAP_MODE_UNIAXIAL, n, t, l, P, &rec, &err);
  if (rc) fail_msg("%s", err.message);
  free(t);
  free(l);
  free(P);
  return rec;
}

static deap_record *synth_record(const char *label, int relax, double rate, double peak, double hold_s,
                                 double k) {
  return synth_record_c10(label, relax, rate, peak, hold_s, k, 1.0);
}

/* Every measure is ln k; the scatter is the pooled within-rate sd of the ln k; coverage as made. */
static void test_synthetic_measures_are_log_factors(void **state) {
  (void)state;
  const double k[6] = {1.00, 1.03, 0.98, 1.01, 0.96, 1.02};
  const double rate[6] = {0.03, 0.03, 0.03, 0.05, 0.05, 0.05}, peak[6] = {1.5, 2.0, 2.5, 1.5, 2.0, 2.0};
  deap_record *recs[9];
  char label[32];
  for (int i = 0; i < 6; i++) {
    snprintf(label, sizeof label, "t%d.csv", i);
    recs[i] = synth_record(label, 0, rate[i], peak[i], 0, k[i]);
  }
  const double kr[3] = {1.0, 0.97, 1.04}, level[3] = {1.5, 3.0, 6.0};
  for (int i = 0; i < 3; i++) {
    snprintf(label, sizeof label, "r%d.csv", i);
    recs[6 + i] = synth_record(label, 1, 0.25, level[i], 1800, kr[i]);
  }
  deap_reference *ref = malloc(sizeof *ref);
  deap_error err;
  const deap_material m = synth_material();
  assert_int_equal(deap_reference_build(&m, (const deap_record *const *)recs, 9, NULL, ref, &err), 0);
  for (int i = 0; i < 6; i++) {
    TU_ASSERT_REL(exp(ref->specimen[i].measure[DEAP_MEASURE_LOADING]), k[i], 1e-9, "loading = ln k");
    TU_ASSERT_REL(ref->specimen[i].rate_per_s, rate[i], 1e-9, "rate");
  }
  for (int i = 0; i < 3; i++) {
    TU_ASSERT_REL(exp(ref->specimen[6 + i].measure[DEAP_MEASURE_LOADING]), kr[i], 1e-9, "ramp = ln k");
    assert_true(fabs(ref->specimen[6 + i].measure[DEAP_MEASURE_RATIO]) < 1e-9); /* k cancels */
  }
  /* pooled within-rate sd, by hand: groups 0.03, 0.05 (tensile) and 0.25 /s (the ramps) */
  double ss = 0;
  for (int g = 0; g < 3; g++) {
    const double *kk = g < 2 ? k + 3 * g : kr;
    double mean = 0;
    for (int i = 0; i < 3; i++) mean += log(kk[i]) / 3;
    for (int i = 0; i < 3; i++) ss += (log(kk[i]) - mean) * (log(kk[i]) - mean);
  }
  const deap_ref_scatter *sc = &ref->scatter[DEAP_MEASURE_LOADING];
  assert_int_equal(sc->n_groups, 3);
  assert_int_equal(sc->n, 9);
  assert_false(sc->assumed);
  TU_ASSERT_REL(sc->sd, sqrt(ss / 6), 1e-9, "pooled sd");
  TU_ASSERT_REL(sc->dof, 6, 0, "dof");
  TU_ASSERT_REL(ref->loading_rate_max, 0.25, 1e-9, "loading rates to the ramps'");
  TU_ASSERT_REL(ref->loading_stretch_hi, 1.5, 1e-12, "window = smallest peak");
  TU_ASSERT_REL(ref->relax_stretch_max, 6.0, 1e-12, "hold levels");
  /* a batch at k = 1.2 fails; within the scatter passes; at 0.01 /s not covered */
  deap_record *batch[3] = {synth_record("b0.csv", 0, 0.03, 1.8, 0, 1.2),
                           synth_record("b1.csv", 0, 0.05, 1.8, 0, 1.2),
                           synth_record("b2.csv", 0, 0.01, 1.8, 0, 1.0)};
  deap_qa_report *rep = malloc(sizeof *rep);
  assert_int_equal(deap_check_against(ref, (const deap_record *const *)batch, 3, rep, &err), 0);
  const deap_qa_criterion *c = &rep->crit[DEAP_MEASURE_LOADING];
  assert_int_equal(c->n, 2);
  assert_int_equal(c->n_not_covered, 1);
  assert_int_equal(c->verdict, DEAP_FAIL);
  /* oracle of the band: each specimen against its own rate group's mean of 3 */
  const double mean03 = (log(1.00) + log(1.03) + log(0.98)) / 3, mean05 = (log(1.01) + log(0.96) + log(1.02)) / 3;
  TU_ASSERT_REL(c->batch_mean, log(1.2) - 0.5 * (mean03 + mean05), 1e-9, "batch mean");
  TU_ASSERT_REL(c->band_sd, sc->sd * sqrt(1.0 / 2 + 2 * 0.25 / 3), 1e-9, "band sd");
  assert_false(rep->crit[DEAP_MEASURE_RATIO].covered);
  assert_int_equal(rep->verdict, DEAP_FAIL);
  deap_record_free(batch[0]);
  deap_record_free(batch[1]);
  batch[0] = synth_record("c0.csv", 0, 0.03, 1.8, 0, exp(mean03 + 0.5 * sc->sd));
  batch[1] = synth_record("c1.csv", 0, 0.05, 1.8, 0, exp(mean05 - 0.2 * sc->sd));
  assert_int_equal(deap_check_against(ref, (const deap_record *const *)batch, 2, rep, &err), 0);
  assert_int_equal(rep->verdict, DEAP_PASS);
  /* the reference's own numbers are refused as a batch */
  assert_int_equal(deap_check_against(ref, (const deap_record *const *)recs, 1, rep, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "own reference"));
  /* the detection limit: exp(z sd sqrt(1/n + 1/n_ref)) - 1 */
  TU_ASSERT_REL(deap_reference_detection_limit(ref, DEAP_MEASURE_LOADING, 3, 3.0),
                exp(3 * sc->sd * sqrt(1.0 / 3 + 1.0 / 9)) - 1, 1e-12, "detection limit");
  assert_true(isnan(deap_reference_detection_limit(ref, DEAP_MEASURE_RATIO, 3, 3.0)));
  /* between two rate groups: the means interpolated in ln rate */
  deap_record *mid = synth_record("m.csv", 0, 0.1, 1.8, 0, 1.0);
  assert_int_equal(deap_check_against(ref, (const deap_record *const *)&mid, 1, rep, &err), 0);
  const double w = log(0.1 / 0.05) / log(0.25 / 0.05);
  const double mean25 = (log(kr[0]) + log(kr[1]) + log(kr[2])) / 3;
  TU_ASSERT_REL(rep->crit[DEAP_MEASURE_LOADING].batch_mean, -((1 - w) * mean05 + w * mean25), 1e-9, "interpolated");
  TU_ASSERT_REL(rep->crit[DEAP_MEASURE_LOADING].band_sd, sc->sd * sqrt(1 + ((1 - w) * (1 - w) + w * w) / 3), 1e-9,
                "interpolated band");
  deap_record_free(mid);
  /* three relaxation specimens estimate the ratio's scatter; with min_specimens 4 it is assumed */
  assert_false(ref->scatter[DEAP_MEASURE_RATIO].assumed);
  deap_reference_options o = deap_reference_default_options();
  o.min_specimens = 4;
  assert_int_equal(deap_reference_build(&m, (const deap_record *const *)recs, 9, &o, ref, &err), 0);
  assert_true(ref->scatter[DEAP_MEASURE_RATIO].assumed);
  TU_ASSERT_REL(ref->scatter[DEAP_MEASURE_RATIO].sd, o.assumed_sd, 0, "assumed sd");
  assert_non_null(strstr(ref->scatter[DEAP_MEASURE_RATIO].how, "too few"));
  for (int i = 0; i < 3; i++) deap_record_free(batch[i]);
  for (int i = 0; i < 9; i++) deap_record_free(recs[i]);
  free(rep);
  free(ref);
}

/* The file round trip keeps what the check uses; a file that is not a reference is refused. */
static void test_reference_file_round_trip(void **state) {
  (void)state;
  deap_record *recs[4] = {synth_record("a.csv", 0, 0.03, 1.5, 0, 1.0), synth_record("b.csv", 0, 0.03, 2.0, 0, 1.02),
                          synth_record("c.csv", 0, 0.05, 1.8, 0, 0.99), synth_record("d.csv", 1, 0.25, 3.0, 1800, 1.01)};
  deap_reference *ref = malloc(sizeof *ref);
  deap_error err;
  const deap_material m = synth_material();
  assert_int_equal(deap_reference_build(&m, (const deap_record *const *)recs, 4, NULL, ref, &err), 0);
  char *model = tu_read_file(DEAP_SOURCE_DIR "/fits/vhb4910-synthetic.json"); /* any parameter file */
  assert_non_null(model);
  char *text = deap_reference_to_json(ref, model, "[\"deapfit\", \"reference\"]");
  free(model);
  assert_non_null(text);
  char *dir = tu_tempdir(), path[1024];
  snprintf(path, sizeof path, "%s/ref.json", dir);
  assert_int_equal(deap_atomic_write_string(path, 0, text, &err), 0);
  free(text);
  deap_reference *back = malloc(sizeof *back);
  if (deap_reference_read(path, back, &err)) fail_msg("%s", err.message);
  TU_ASSERT_REL(back->material.C10, 35000.312858041209, 1e-15, "the embedded model's C10");
  for (int mi = 0; mi < DEAP_REF_N_MEASURES; mi++) {
    TU_ASSERT_REL(back->scatter[mi].sd, ref->scatter[mi].sd, 1e-15, "sd read back");
    assert_int_equal(back->scatter[mi].n_groups, ref->scatter[mi].n_groups);
    for (size_t g = 0; g < ref->scatter[mi].n_groups; g++) {
      assert_true(back->scatter[mi].group[g].mean == ref->scatter[mi].group[g].mean);
      assert_int_equal(back->scatter[mi].group[g].n, ref->scatter[mi].group[g].n);
    }
  }
  assert_true(back->loading_stretch_hi == ref->loading_stretch_hi);
  assert_true(back->loading_rate_min == ref->loading_rate_min && back->loading_rate_max == ref->loading_rate_max);
  assert_true(back->relax_hold_min_s == ref->relax_hold_min_s);
  assert_int_equal(back->n_specimens, 4);
  assert_string_equal(back->specimen[3].content_sha256, ref->specimen[3].content_sha256);
  /* not a reference */
  assert_int_equal(deap_atomic_write_string(path, 1, "{\"schema\": \"deapfit.params/1\"}", &err), 0);
  assert_int_equal(deap_reference_read(path, back, &err), DEAP_EPARSE);
  assert_non_null(strstr(err.message, "deapfit reference"));
  tu_rmtree(dir);
  free(dir);
  free(back);
  for (int i = 0; i < 4; i++) deap_record_free(recs[i]);
  free(ref);
}

/* ---------------------------------------------------------------------------------------------
 * Control chart: 12 synthetic batches of 3 specimens, each specimen's stress scattered by a
 * seeded log-normal factor at the shared files' measured specimen scatter (sd 0.0226, the
 * reference's loading sd on vhb4910-zhao), against a reference of 8 such specimens. */

#define SHARED_SCATTER 0.0226

static double gauss(unsigned long long *st) { /* xorshift64* and Box-Muller */
  double u[2];
  for (int i = 0; i < 2; i++) {
    *st ^= *st >> 12, *st ^= *st << 25, *st ^= *st >> 27;
    u[i] = ((double)((*st * 2685821657736338717ULL) >> 11) + 0.5) / 9007199254740992.0;
  }
  return sqrt(-2 * log(u[0])) * cos(6.283185307179586 * u[1]);
}

/* The 1-based batch of the first flag on the loading measure (0: none) of 12 batches whose C10
 * drifts by drift x (batch - 1); *first_drift that of the EWMA's drift flag alone. */
static size_t history_first_flag(unsigned long long seed, double drift, size_t *first_drift) {
  unsigned long long st = 0x9E3779B97F4A7C15ULL ^ (seed * 0xD1B54A32D192ED03ULL);
  const deap_material m = synth_material();
  deap_record *recs[8];
  char label[48];
  for (int i = 0; i < 8; i++) {
    snprintf(label, sizeof label, "ref%d.csv", i);
    recs[i] = synth_record(label, 0, i % 2 ? 0.05 : 0.03, 1.5 + 0.1 * (i / 2), 0, exp(SHARED_SCATTER * gauss(&st)));
  }
  deap_reference *ref = malloc(sizeof *ref);
  deap_error err;
  assert_int_equal(deap_reference_build(&m, (const deap_record *const *)recs, 8, NULL, ref, &err), 0);
  for (int i = 0; i < 8; i++) deap_record_free(recs[i]);
  deap_qa_report *rep[12];
  for (int b = 0; b < 12; b++) {
    deap_record *batch[3];
    for (int j = 0; j < 3; j++) {
      snprintf(label, sizeof label, "b%02d_%d.csv", b, j);
      batch[j] = synth_record_c10(label, 0, j == 1 ? 0.05 : 0.03, 1.6, 0, exp(SHARED_SCATTER * gauss(&st)),
                                  1 + drift * b);
    }
    rep[b] = malloc(sizeof *rep[b]);
    assert_int_equal(deap_check_against(ref, (const deap_record *const *)batch, 3, rep[b], &err), 0);
    for (int j = 0; j < 3; j++) deap_record_free(batch[j]);
  }
  deap_history *h = malloc(sizeof *h);
  assert_int_equal(deap_qa_history(ref, (const deap_qa_report *const *)rep, 12, NULL, h, &err), 0);
  const size_t first = h->first_flag[DEAP_MEASURE_LOADING];
  *first_drift = h->first_drift[DEAP_MEASURE_LOADING];
  for (int b = 0; b < 12; b++) free(rep[b]);
  free(h);
  free(ref);
  return first;
}

/* 1 % per batch of C10 is flagged before the drift reaches 6 % (batch 6 or earlier) in most
 * seeds, and 12 batches without drift raise no flag in at least 19 of 20 seeds. The rates
 * expected for lambda 0.2, limit 3, batches of 3 at this scatter (a separate simulation of the
 * chart, normal errors, 4000 histories): a flag without drift in 3.4 % of histories, the drift
 * flagged by batch 6 in 76 % of them (the EWMA alone: 58 %; it lags a linear drift, the point
 * rule catches it first, and flags nearly every drifting history by batch 12). */
static void test_history_drift_flagged(void **state) {
  (void)state;
  int clean = 0, early = 0, ewma_by_12 = 0;
  for (unsigned long long seed = 1; seed <= 20; seed++) {
    size_t none_ewma, drift_ewma;
    const size_t none = history_first_flag(seed, 0, &none_ewma), drift = history_first_flag(seed, 0.01, &drift_ewma);
    clean += none == 0;
    early += drift && drift <= 6;
    ewma_by_12 += drift_ewma != 0;
    print_message("  seed %2llu: no drift first flag %zu; 1 %%/batch first flag %zu (EWMA %zu)\n", seed, none,
                  drift, drift_ewma);
  }
  print_message("  no flag without drift: %d of 20; drift flagged by batch 6 (5 %%): %d of 20; EWMA flag "
                "by batch 12: %d of 20\n", clean, early, ewma_by_12);
  assert_true(clean >= 19);
  assert_true(early >= 14);
  assert_true(ewma_by_12 >= 19);
}

/* The EWMA and its limit, by hand for two batches: E_1 = lambda m_1, E_2 = lambda m_2 + (1 -
 * lambda) E_1; Var E_2 = (lambda^2 vb_2 + (lambda (1 - lambda))^2 vb_1) + (lambda sqrt(vr_2) +
 * lambda (1 - lambda) sqrt(vr_1))^2. */
static void test_history_ewma_by_hand(void **state) {
  (void)state;
  deap_reference *ref = calloc(1, sizeof *ref);
  ref->scatter[DEAP_MEASURE_LOADING].sd = 0.02;
  deap_qa_report *r[3];
  const double mean[3] = {0.01, -0.03, 0.2}, band[3] = {0.015, 0.02, 0.015};
  const size_t nb[3] = {3, 2, 3};
  for (int i = 0; i < 3; i++) {
    r[i] = calloc(1, sizeof *r[i]);
    deap_qa_criterion *c = &r[i]->crit[DEAP_MEASURE_LOADING];
    c->covered = 1, c->n = nb[i], c->batch_mean = mean[i], c->band_sd = band[i], c->fail = 3 * band[i];
  }
  r[1]->crit[DEAP_MEASURE_RATIO].covered = 0;
  deap_history h;
  deap_error err;
  const double lam = 0.2;
  assert_int_equal(deap_qa_history(ref, (const deap_qa_report *const *)r, 3, NULL, &h, &err), 0);
  const double vb1 = 0.0004 / 3, vr1 = 0.015 * 0.015 - vb1, vb2 = 0.0004 / 2, vr2 = 0.0004 - vb2;
  const double E2 = lam * mean[1] + (1 - lam) * lam * mean[0];
  const double var2 = lam * lam * vb2 + pow(lam * (1 - lam), 2) * vb1 + pow(lam * sqrt(vr2) + lam * (1 - lam) * sqrt(vr1), 2);
  TU_ASSERT_REL(h.pt[0][0].ewma, lam * mean[0], 1e-14, "E_1");
  TU_ASSERT_REL(h.pt[1][0].ewma, E2, 1e-14, "E_2");
  TU_ASSERT_REL(h.pt[1][0].ewma_limit, 3 * sqrt(var2), 1e-12, "limit_2");
  assert_false(h.pt[1][0].flag_point);
  assert_true(h.pt[2][0].flag_point); /* 0.2 > 3 x 0.015 */
  assert_int_equal(h.first_flag[DEAP_MEASURE_LOADING], 3);
  assert_false(h.pt[1][DEAP_MEASURE_RATIO].covered);
  deap_ewma_options o = {.lambda = 0, .limit = 3};
  assert_int_equal(deap_qa_history(ref, (const deap_qa_report *const *)r, 3, &o, &h, &err), DEAP_EINVAL);
  for (int i = 0; i < 3; i++) free(r[i]);
  free(ref);
}

/* ---------------------------------------------------------------------------------------------
 * The shared VHB 4910 files. */

static const char *const REF_TENSILE[] = {"0d03_1d5_1", "0d03_2d0_1", "0d05_1d5_1", "0d05_2d0"};
static const char *const REF_RELAX[] = {"1d5", "2d0", "4d0", "6d0"};
static const char *const BATCH_TENSILE[] = {"0d03_2d5", "0d05_2d5_2"};
static const char *const BATCH_RELAX[] = {"3d0"};
#define N_REF 8
#define N_BATCH 3

typedef struct zhao {
  deap_record *ref[N_REF], *batch[N_BATCH];
  deap_reference ref_set;
  char *dir;            /* temporary directory */
  char ref_json[1100];  /* REF.json written by the CLI */
} zhao;

static void zhao_path(const char *name, int relax, char *buf, size_t n);

static deap_record *read_zhao(const char *name, int relax) {
  char buf[1024];
  zhao_path(name, relax, buf, sizeof buf);
  const char *path = buf;
  deap_read_options o = deap_read_default_options();
  o.kind = relax ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE;
  o.gauge_length_m = 0.080;
  o.area_m2 = 22e-6;
  deap_record *rec = NULL;
  deap_error err;
  if (!path || deap_record_read(path, &o, &rec, &err)) return NULL;
  return rec;
}

/* The shared files' paths, as the CLI takes them. */
static void zhao_path(const char *name, int relax, char *buf, size_t n) {
  char rel[256];
  snprintf(rel, sizeof rel, ZHAO "/%s/%s.csv", relax ? "single-step-relaxation" : "uniaxial-loading-unloading", name);
  assert_non_null(tu_shared_data(rel, buf, n));
}

/* The reference is built once by the command (`deapfit reference`, fit on at most 2000 rows per
 * file) and read back through deap_reference_read, so every library test below also covers the
 * file round trip. */
static int zhao_setup(void **state) {
  char buf[1024];
  *state = NULL;
  if (!tu_shared_data(ZHAO, buf, sizeof buf)) return 0;
  zhao *z = calloc(1, sizeof *z);
  for (int i = 0; i < 4; i++) z->ref[i] = read_zhao(REF_TENSILE[i], 0);
  for (int i = 0; i < 4; i++) z->ref[4 + i] = read_zhao(REF_RELAX[i], 1);
  for (int i = 0; i < 2; i++) z->batch[i] = read_zhao(BATCH_TENSILE[i], 0);
  z->batch[2] = read_zhao(BATCH_RELAX[0], 1);
  for (int i = 0; i < N_REF; i++) assert_non_null(z->ref[i]);
  for (int i = 0; i < N_BATCH; i++) assert_non_null(z->batch[i]);
  z->dir = tu_tempdir();
  snprintf(z->ref_json, sizeof z->ref_json, "%s/REF.json", z->dir);
  char cmd[8192], out[16384];
  int len = snprintf(cmd, sizeof cmd, "'%s' reference --gauge-length 80 --area 22 --max-rows 2000 -o '%s'",
                     DEAP_CLI, z->ref_json);
  for (int i = 0; i < N_REF; i++) {
    zhao_path(i < 4 ? REF_TENSILE[i] : REF_RELAX[i - 4], i >= 4, buf, sizeof buf);
    len += snprintf(cmd + len, sizeof cmd - (size_t)len, " %s '%s'", i < 4 ? "--tensile" : "--relax", buf);
  }
  const int rc = tu_run(cmd, out, sizeof out);
  print_message("%s", out);
  assert_int_equal(rc, 0);
  deap_error err;
  assert_int_equal(deap_reference_read(z->ref_json, &z->ref_set, &err), 0);
  *state = z;
  return 0;
}

static int zhao_teardown(void **state) {
  zhao *z = *state;
  if (!z) return 0;
  for (int i = 0; i < N_REF; i++) deap_record_free(z->ref[i]);
  for (int i = 0; i < N_BATCH; i++) deap_record_free(z->batch[i]);
  tu_rmtree(z->dir);
  free(z->dir);
  free(z);
  return 0;
}

#define NEED_ZHAO(z)                                                                  \
  do {                                                                                \
    if (!(z)) {                                                                       \
      print_message("skipped: %s/data/" ZHAO " absent\n", DEAP_SHARED_DIR);           \
      skip();                                                                         \
    }                                                                                 \
  } while (0)

/* A copy of rec with stress x ks and time x kt. */
static deap_record *variant(const deap_record *rec, double ks, double kt) {
  double *t = malloc(rec->n * sizeof *t), *P = malloc(rec->n * sizeof *P);
  for (size_t i = 0; i < rec->n; i++) t[i] = rec->time[i] * kt, P[i] = rec->stress[i] * ks;
  deap_record *out = NULL;
  deap_error err;
  assert_int_equal(deap_record_from_arrays(rec->path, rec->kind, rec->mode, rec->n, t, rec->stretch, P, &out, &err), 0);
  free(t);
  free(P);
  return out;
}

static deap_verdict check_variant(const zhao *z, double ks, double kt, deap_qa_report *rep) {
  deap_record *b[N_BATCH];
  for (int i = 0; i < N_BATCH; i++) b[i] = variant(z->batch[i], ks, kt);
  deap_error err;
  assert_int_equal(deap_check_against(&z->ref_set, (const deap_record *const *)b, N_BATCH, rep, &err), 0);
  for (int i = 0; i < N_BATCH; i++) deap_record_free(b[i]);
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++)
    print_message("  stress x%.2f time x%.0f: %-26s %s n %zu mean %+.4f warn %.4f fail %.4f\n", ks, kt,
                  rep->crit[m].name, rep->crit[m].covered ? deap_verdict_name(rep->crit[m].verdict) : "not covered",
                  rep->crit[m].n, rep->crit[m].batch_mean, rep->crit[m].warn, rep->crit[m].fail);
  return rep->verdict;
}

static void test_zhao_scatter_and_coverage(void **state) {
  zhao *z = *state;
  NEED_ZHAO(z);
  const deap_reference *r = &z->ref_set;
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++)
    print_message("  %d: n %zu groups %zu sd %.4f (%s)\n", m, r->scatter[m].n, r->scatter[m].n_groups,
                  r->scatter[m].sd, r->scatter[m].how);
  for (size_t i = 0; i < r->n_specimens; i++)
    print_message("  %-16s rate %.4f peak %.3f loading %+.4f ratio %+.4f\n", r->specimen[i].label,
                  r->specimen[i].rate_per_s, r->specimen[i].stretch_peak, r->specimen[i].measure[0],
                  r->specimen[i].measure[1]);
  const deap_ref_scatter *sl = &r->scatter[DEAP_MEASURE_LOADING];
  assert_int_equal(sl->n, 8);
  assert_int_equal(sl->n_groups, 3);
  /* the 1.4-3.9 % specimen scatter at one rate */
  assert_true(sl->sd > 0.002 && sl->sd < 0.04);
  TU_ASSERT_REL(r->tensile_rate_min, 0.03, 0.05, "rate 0.03 /s measured");
  TU_ASSERT_REL(r->tensile_rate_max, 0.05, 0.05, "rate 0.05 /s measured");
  TU_ASSERT_REL(r->loading_stretch_hi, 1.5, 0.01, "loading window to stretch 1.5");
  TU_ASSERT_REL(r->ramp_rate_min, 0.25, 0.05, "ramp at 20 mm/s over 80 mm");
  const double d3 = deap_reference_detection_limit(r, DEAP_MEASURE_LOADING, 3, r->options.z_fail);
  print_message("  detection limit, 3 specimens: WARN %.2f %%, FAIL %.2f %%\n",
                100 * deap_reference_detection_limit(r, DEAP_MEASURE_LOADING, 3, r->options.z_warn), 100 * d3);
  assert_true(d3 < 0.05);
}

static void test_zhao_left_out_batch_passes(void **state) {
  zhao *z = *state;
  NEED_ZHAO(z);
  deap_qa_report rep;
  assert_int_equal(check_variant(z, 1.0, 1.0, &rep), DEAP_PASS);
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) assert_true(rep.crit[m].covered);
}

static void test_zhao_scaled_batch_fails(void **state) {
  zhao *z = *state;
  NEED_ZHAO(z);
  deap_qa_report rep;
  assert_int_equal(check_variant(z, 0.93, 1.0, &rep), DEAP_FAIL);
  assert_int_equal(rep.crit[DEAP_MEASURE_LOADING].verdict, DEAP_FAIL);
  assert_true(rep.crit[DEAP_MEASURE_LOADING].batch_mean < 0);
  assert_int_equal(check_variant(z, 1.07, 1.0, &rep), DEAP_FAIL);
  assert_int_equal(rep.crit[DEAP_MEASURE_LOADING].verdict, DEAP_FAIL);
  assert_true(rep.crit[DEAP_MEASURE_LOADING].batch_mean > 0);
  /* a pure stress factor leaves the relaxation ratio where it was */
  assert_int_equal(rep.crit[DEAP_MEASURE_RATIO].verdict, DEAP_PASS);
}

static void test_zhao_slow_time_fails(void **state) {
  zhao *z = *state;
  NEED_ZHAO(z);
  deap_qa_report rep;
  assert_int_equal(check_variant(z, 1.0, 3.0, &rep), DEAP_FAIL);
  /* three times slower: the tensile rates (0.01, 0.017 /s) are outside the reference's
   * 0.03-0.25 /s, not judged; the ramp (0.083 /s) is, between the 0.05 and 0.25 /s groups */
  assert_int_equal(rep.crit[DEAP_MEASURE_LOADING].n, 1);
  assert_int_equal(rep.crit[DEAP_MEASURE_LOADING].n_not_covered, 2);
  assert_int_equal(rep.crit[DEAP_MEASURE_LOADING].verdict, DEAP_FAIL);
}

/* The batch as CSV files (time [s], stretch [-], stress [Pa]) with stress x ks and time x kt, in
 * dir/tag-*.csv; the --tensile/--relax arguments into args. */
static void write_variant(const zhao *z, const char *tag, double ks, double kt, char *args, size_t n) {
  size_t len = 0;
  args[0] = '\0';
  for (int f = 0; f < N_BATCH; f++) {
    const deap_record *r = z->batch[f];
    char path[1200];
    const char *base = strrchr(r->path, '/');
    snprintf(path, sizeof path, "%s/%s-%s", z->dir, tag, base ? base + 1 : r->path);
    FILE *fp = fopen(path, "w");
    assert_non_null(fp);
    fprintf(fp, "time [s],stretch [-],stress [Pa]\n");
    for (size_t i = 0; i < r->n; i++) fprintf(fp, "%.17g,%.17g,%.17g\n", r->time[i] * kt, r->stretch[i], r->stress[i] * ks);
    assert_int_equal(fclose(fp), 0);
    len += (size_t)snprintf(args + len, n - len, " %s '%s'", r->kind == DEAP_TEST_RELAXATION ? "--relax" : "--tensile", path);
  }
}

static int run_check(const zhao *z, const char *args, const char *extra, char *out, size_t n) {
  static char cmd[16384];
  snprintf(cmd, sizeof cmd, "'%s' check --against '%s'%s %s", DEAP_CLI, z->ref_json, args, extra);
  const int rc = tu_run(cmd, out, n);
  print_message("%s", out);
  return rc;
}

/* The command: exit 0 PASS, 8 WARN, 9 FAIL; thresholds, detection limit and coverage printed;
 * the verdict in the JSON. */
static void test_zhao_cli_check_exit_codes(void **state) {
  zhao *z = *state;
  NEED_ZHAO(z);
  static char args[8192], out[65536];
  write_variant(z, "same", 1.0, 1.0, args, sizeof args);
  assert_int_equal(run_check(z, args, "", out, sizeof out), 0);
  assert_non_null(strstr(out, "PASS        loading stress"));
  assert_non_null(strstr(out, "detection limit for this batch"));
  assert_non_null(strstr(out, "two-sided 5 % false alarms"));
  assert_int_equal(run_check(z, args, "--json", out, sizeof out), 0);
  assert_non_null(strstr(out, "\"verdict\": \"PASS\""));
  write_variant(z, "soft", 0.93, 1.0, args, sizeof args);
  assert_int_equal(run_check(z, args, "", out, sizeof out), 9);
  /* the main job carries the same check in its report and keeps its own exit status (0) */
  static char cmd[16384];
  snprintf(cmd, sizeof cmd, "'%s' %s --no-simulate --max-rows 2000 --against '%s'", DEAP_CLI, args,
           z->ref_json);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  if (!strstr(out, "Batch check of these files against the reference") ||
      !strstr(out, "/REF.json: FAIL") || !strstr(out, "FAIL        loading stress"))
    fail_msg("main job --against: no FAIL check in the report:\n%.3000s", out);
  /* --against needs a reference, and the text report */
  snprintf(cmd, sizeof cmd, "'%s' %s --no-simulate --against '%s' --json", DEAP_CLI, args, z->ref_json);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2);
  assert_non_null(strstr(out, "text report only"));
  snprintf(cmd, sizeof cmd, "'%s' %s --no-simulate --against '%s/datasets/literature/wang2016.json'", DEAP_CLI,
           args, DEAP_SOURCE_DIR);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2);
  assert_non_null(strstr(out, "not a reference of deapfit reference"));
  write_variant(z, "stiff", 1.07, 1.0, args, sizeof args);
  assert_int_equal(run_check(z, args, "--json", out, sizeof out), 9);
  assert_non_null(strstr(out, "\"verdict\": \"FAIL\""));
  write_variant(z, "slow", 1.0, 3.0, args, sizeof args);
  assert_int_equal(run_check(z, args, "", out, sizeof out), 9);
  assert_non_null(strstr(out, "outside the reference's 0.03-0.25 /s"));
  /* between the WARN (3.1 %) and FAIL (4.8 %) limits of this batch: +4 % */
  write_variant(z, "warn", 1.04, 1.0, args, sizeof args);
  assert_int_equal(run_check(z, args, "", out, sizeof out), 8);
  assert_non_null(strstr(out, "WARN        loading stress"));
}

/* check --history: batches as subdirectories in name order, the x0.93 one flagged out of limit
 * (exit 9), a history of unchanged batches not (exit 0), a LIST file, a bad batch (exit 3). */
static void test_zhao_cli_history(void **state) {
  zhao *z = *state;
  NEED_ZHAO(z);
  static char args[8192], out[65536], cmd[4096];
  const char *tags[3] = {"h/01-first/x", "h/02-second/x", "h/03-soft/x"};
  const double ks[3] = {1.0, 1.0, 0.93};
  snprintf(cmd, sizeof cmd, "mkdir -p '%s/h/01-first' '%s/h/02-second' '%s/h/03-soft' '%s/bad/01'", z->dir,
           z->dir, z->dir, z->dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  for (int b = 0; b < 3; b++) write_variant(z, tags[b], ks[b], 1.0, args, sizeof args);
  snprintf(cmd, sizeof cmd, "'%s' check --history '%s/h' --against '%s'", DEAP_CLI, z->dir, z->ref_json);
  int rc = tu_run(cmd, out, sizeof out);
  print_message("%s", out);
  assert_int_equal(rc, 9);
  assert_non_null(strstr(out, "OUT OF LIMIT"));
  assert_non_null(strstr(out, "first flag: batch 03-soft"));
  assert_true(strstr(out, "01-first") < strstr(out, "02-second"));
  /* the same with --plot: a chart per measure (PNG, SVG) and index.html naming the first flag;
   * the figures are not replaced without --force (exit 5), and are with it */
  snprintf(cmd, sizeof cmd, "'%s' check --history '%s/h' --against '%s' --plot '%s/charts'", DEAP_CLI, z->dir,
           z->ref_json, z->dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 9);
  static const char *const figs[] = {"chart-loading.png", "chart-loading.svg", "chart-relaxation.png",
                                     "chart-relaxation.svg", "index.html"};
  for (size_t i = 0; i < 5; i++) {
    char fig[1400];
    snprintf(fig, sizeof fig, "%s/charts/%s", z->dir, figs[i]);
    size_t len = 0;
    char *text = tu_read_file_len(fig, &len);
    if (!text || len < 100) fail_msg("%s missing or empty", fig);
    if (i == 4 && !strstr(text, "loading stress: first flag at batch 3"))
      fail_msg("index.html does not name the first flag:\n%.2000s", text);
    free(text);
  }
  assert_int_equal(tu_run(cmd, out, sizeof out), 5);
  snprintf(cmd, sizeof cmd, "'%s' check --history '%s/h' --against '%s' --plot '%s/charts' --force", DEAP_CLI,
           z->dir, z->ref_json, z->dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 9);
  /* the first two only, as a LIST */
  char list[1200];
  snprintf(list, sizeof list, "%s/list.txt", z->dir);
  FILE *fp = fopen(list, "w");
  fprintf(fp, "# two batches\n%s/h/01-first\n%s/h/02-second\n", z->dir, z->dir);
  fclose(fp);
  snprintf(cmd, sizeof cmd, "'%s' check --history '%s' --against '%s' --json", DEAP_CLI, list, z->ref_json);
  rc = tu_run(cmd, out, sizeof out);
  assert_int_equal(rc, 0);
  assert_non_null(strstr(out, "\"flagged\": false"));
  assert_non_null(strstr(out, "deapfit.qa-history/1"));
  /* a batch holding a file that is not a test */
  snprintf(cmd, sizeof cmd, "printf 'a,b\\n1,2\\n' > '%s/bad/01/junk.csv' && '%s' check --history '%s/bad' --against '%s'",
           z->dir, DEAP_CLI, z->dir, z->ref_json);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  assert_non_null(strstr(out, "junk.csv"));
  /* --history without a reference */
  snprintf(cmd, sizeof cmd, "'%s' check --history '%s/h'", DEAP_CLI, z->dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2); /* a usage error, as in every command */
  assert_non_null(strstr(out, "needs --against REF.json"));
}

/* Bad references and batches: a clear message and exit 3 (bad input) or 2 (usage). */
static void test_zhao_cli_errors(void **state) {
  zhao *z = *state;
  NEED_ZHAO(z);
  static char cmd[8192], out[16384], path[1200];
  /* the reference's own files, re-exported as SI numbers, are still its own data */
  char buf[1024];
  zhao_path(REF_TENSILE[0], 0, buf, sizeof buf);
  snprintf(cmd, sizeof cmd, "'%s' check --against '%s' --gauge-length 80 --area 22 --tensile '%s'", DEAP_CLI,
           z->ref_json, buf);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  assert_non_null(strstr(out, "cannot be its own reference"));
  /* a reference without its scatter */
  snprintf(path, sizeof path, "%s/broken.json", z->dir);
  FILE *fp = fopen(path, "w");
  fputs("{\"schema\": \"deapfit.reference/1\", \"model\": {}}\n", fp);
  fclose(fp);
  snprintf(cmd, sizeof cmd, "'%s' check --against '%s' --gauge-length 80 --area 22 --tensile '%s'", DEAP_CLI, path, buf);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  assert_non_null(strstr(out, "broken.json"));
  assert_non_null(strstr(out, "\"scatter\""));
  /* a parameter file is not a batch for a reference */
  snprintf(cmd, sizeof cmd, "'%s' check '%s/fits/vhb4910-synthetic.json' --against '%s'", DEAP_CLI,
           DEAP_SOURCE_DIR, z->ref_json);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2); /* usage */
  assert_non_null(strstr(out, "is a reference of test files"));
  /* reference: no output, an unknown option */
  snprintf(cmd, sizeof cmd, "'%s' reference --tensile '%s'", DEAP_CLI, buf);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2);
  assert_non_null(strstr(out, "-o REF.json"));
  snprintf(cmd, sizeof cmd, "'%s' reference --tensile '%s' --bogus -o '%s/x.json'", DEAP_CLI, buf, z->dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2);
  assert_non_null(strstr(out, "--bogus"));
}

int main(void) {
  const struct CMUnitTest synthetic[] = {cmocka_unit_test(test_synthetic_measures_are_log_factors),
                                         cmocka_unit_test(test_reference_file_round_trip),
                                         cmocka_unit_test(test_history_ewma_by_hand),
                                         cmocka_unit_test(test_history_drift_flagged)};
  const struct CMUnitTest shared[] = {
      cmocka_unit_test(test_zhao_scatter_and_coverage),
      cmocka_unit_test(test_zhao_left_out_batch_passes),
      cmocka_unit_test(test_zhao_scaled_batch_fails),
      cmocka_unit_test(test_zhao_slow_time_fails),
      cmocka_unit_test(test_zhao_cli_check_exit_codes),
      cmocka_unit_test(test_zhao_cli_errors),
      cmocka_unit_test(test_zhao_cli_history),
  };
  int rc = cmocka_run_group_tests(synthetic, NULL, NULL);
  rc |= cmocka_run_group_tests(shared, zhao_setup, zhao_teardown);
  return rc;
}
