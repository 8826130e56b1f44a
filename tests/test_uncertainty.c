/* Uncertainty propagation: coverage of the intervals over seeded synthetic batches with known
 * parameters (the oracle: the truth's own simulation), delta vs Monte Carlo, thread-count
 * independence, the bootstrap on iid data, and honesty on the shared real files. */
#include "params_internal.h"
#include "deapfit/deapfit.h"
#include "deapfit/uncertainty.h"
#include "testutil.h"
#include "uq_result_internal.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MP DEAP_UQ_MAX_P

/* A small, fast scene: quasi-static, mechanical actuation well inside every limit. */
static void small_scene(deap_scene *s) {
  deap_scene_default(s);
  s->prestretch = 2.0;
  s->stretch_act = 1.5;
  s->voltage_V = 2000;
  s->dynamics = DEAP_DYNAMICS_QUASI_STATIC;
}

static deap_material truth_material(void) {
  deap_material m = {.C10 = 35e3, .C20 = -250, .C30 = 6, .n_prony = 0};
  return m;
}

/* A uniaxial loading test of the truth, 1 -> 5, n rows, iid noise of sd sigma Pa. */
static deap_record *noisy_test(const deap_material *m, size_t n, double sigma, gsl_rng *rng) {
  double *l = malloc(n * sizeof *l), *t = malloc(n * sizeof *t), *P = malloc(n * sizeof *P);
  const double C[3] = {m->C10, m->C20, m->C30};
  for (size_t i = 0; i < n; i++) {
    l[i] = 1 + 4.0 * (double)i / (double)(n - 1);
    t[i] = (double)i;
    P[i] = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, l[i], NULL, NULL) + gsl_ran_gaussian(rng, sigma);
  }
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_record_from_arrays("synthetic", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, n, t,
                                           l, P, &rec, &err), 0);
  free(l);
  free(t);
  free(P);
  return rec;
}

static double energy_of(const deap_material *m, const deap_scene *s) {
  deap_sim_result *r = malloc(sizeof *r);
  deap_error err;
  assert_int_equal(deap_simulate(m, s, NULL, r, &err), 0);
  const double e = r->energy_harvested_J;
  free(r);
  return e;
}

static void fit_batch(const deap_record *rec, deap_params *p) {
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 0;
  deap_error err;
  assert_int_equal(deap_fit(&rec, 1, &fo, p, &err), 0);
}

/* 200 seeded batches: the 95 % interval holds the truth in 90-98 % of them (delta and MC), and
 * its half-width is within 3x the spread of the 200 estimates. */
static void test_coverage(void **state) {
  (void)state;
  const int batches = tu_sanitized() ? 40 : 200;
  deap_scene s;
  small_scene(&s);
  const deap_material truth = truth_material();
  const double e_true = energy_of(&truth, &s);
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 2026);
  deap_params *p = malloc(sizeof *p);
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *r = malloc(sizeof *r);
  deap_uq_options o = deap_uq_default_options();
  o.n_samples = 200;
  int hit_delta = 0, hit_mc = 0;
  double sum = 0, sum2 = 0, half = 0;
  for (int b = 0; b < batches; b++) {
    deap_record *rec = noisy_test(&truth, 80, 2000, rng); /* ~1.5 % of the peak stress */
    fit_batch(rec, p);
    deap_error err;
    assert_int_equal(deap_uq_noise_only(p, d, &err), 0);
    o.seed = (unsigned long)b + 1;
    assert_int_equal(deap_uq_propagate(d, &s, &o, r, &err), 0);
    const deap_uq_output *e = &r->out[DEAP_UQ_ENERGY_HARVESTED];
    hit_delta += fabs(e->value - e_true) <= 1.959964 * e->sd_delta;
    hit_mc += e->ci95_mc[0] <= e_true && e_true <= e->ci95_mc[1];
    sum += e->value;
    sum2 += e->value * e->value;
    half += 1.959964 * e->sd_delta;
    deap_record_free(rec);
  }
  const double spread = sqrt((sum2 - sum * sum / batches) / (batches - 1));
  const double cd = (double)hit_delta / batches, cm = (double)hit_mc / batches;
  printf("coverage over %d batches: delta %.3f, MC %.3f; mean half-width / spread = %.3f\n", batches,
         cd, cm, half / batches / spread);
  const double lo = batches < 200 ? 0.8 : 0.90;
  assert_true(cd >= lo && cd <= 0.98);
  assert_true(cm >= lo && cm <= 0.98);
  assert_true(half / batches <= 3 * spread);
  assert_true(half / batches >= 1.0 * spread); /* not collapsed either: 1.96 expected */
  gsl_rng_free(rng);
  free(p);
  free(d);
  free(r);
}

/* A viscoelastic distribution with relative sd `rel` on every parameter, correlations none. */
static void prony_dist(double rel, deap_param_dist *d) {
  memset(d, 0, sizeof *d);
  d->material = (deap_material){.C10 = 35e3, .C20 = -250, .C30 = 6, .n_prony = 2,
                                .g = {0.4, 0.2}, .tau = {4, 40}};
  d->n = deap_material_n_params(&d->material);
  const double v[7] = {35e3, 250, 6, 0.4, 4, 0.2, 40};
  for (size_t i = 0; i < d->n; i++) d->covariance[i * MP + i] = pow(rel * v[i], 2);
  d->tau_window_s[0] = 0.5;
  d->tau_window_s[1] = 500;
  for (int m = 0; m < DEAP_N_MODES; m++) d->fitted_stretch_max[m] = NAN;
  d->fitted_stretch_max[DEAP_MODE_UNIAXIAL] = 3;
}

static void test_delta_vs_mc(void **state) {
  (void)state;
  deap_scene s;
  small_scene(&s);
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *r = malloc(sizeof *r);
  deap_uq_options o = deap_uq_default_options();
  o.n_samples = 1000;
  deap_error err;
  prony_dist(0.005, d);
  assert_int_equal(deap_uq_propagate(d, &s, &o, r, &err), 0);
  const deap_uq_output *e = &r->out[DEAP_UQ_ENERGY_HARVESTED];
  printf("small noise: sd delta %.4g, MC %.4g\n", e->sd_delta, e->sd_mc);
  assert_true(e->sd_delta > 0);
  assert_true(fabs(e->sd_mc / e->sd_delta - 1) < 0.10);
  assert_false(e->nonlinear);
  assert_true(r->extrapolation.extrapolated); /* equibiaxial 3 vs uniaxial 3: no biaxial test */
  prony_dist(0.5, d);
  assert_int_equal(deap_uq_propagate(d, &s, &o, r, &err), 0);
  printf("large noise: sd delta %.4g, MC %.4g, mean %.4g vs %.4g\n", e->sd_delta, e->sd_mc,
         e->mean_mc, e->value);
  assert_true(e->nonlinear);
  char *js = deap_uq_result_to_json(d, r);
  assert_non_null(strstr(js, "\"energy_harvested_J\""));
  assert_non_null(strstr(js, "\"nonlinear\": true"));
  assert_non_null(strstr(js, "\"extrapolated\": true"));
  free(js);
  free(d);
  free(r);
}

static int cmp_dbl(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* The kept Monte Carlo samples (opt.samples) give the result's own statistics back: mean, sd
 * and the 2.5 / 97.5 percentiles of the harvested energy, recomputed here from the buffer. */
static void expect_samples_match(const double *buf, int n, const deap_uq_output *o) {
  double *v = malloc((size_t)n * sizeof *v), mean = 0, ss = 0;
  size_t m = 0;
  for (int i = 0; i < n; i++) {
    const double e = buf[(size_t)i * DEAP_UQ_N_OUTPUTS + DEAP_UQ_ENERGY_HARVESTED];
    if (isfinite(e)) v[m++] = e, mean += e;
  }
  assert_int_equal(m, o->n_valid);
  mean /= (double)m;
  for (size_t i = 0; i < m; i++) ss += (v[i] - mean) * (v[i] - mean);
  assert_true(fabs(mean - o->mean_mc) <= 1e-12 * fabs(o->mean_mc));
  assert_true(fabs(sqrt(ss / (double)(m - 1)) - o->sd_mc) <= 1e-9 * o->sd_mc);
  qsort(v, m, sizeof *v, cmp_dbl);
  const double p = 0.025 * (double)(m - 1), f = p - floor(p);
  const size_t k = (size_t)p;
  assert_true(fabs(v[k] + f * (v[k + 1] - v[k]) - o->ci95_mc[0]) <= 1e-12 * fabs(o->ci95_mc[0]));
  free(v);
}

static void test_threads_identical(void **state) {
  (void)state;
  deap_scene s;
  small_scene(&s);
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *a = malloc(sizeof *a), *b = malloc(sizeof *b);
  deap_uq_options o = deap_uq_default_options();
  o.n_samples = 300;
  deap_error err;
  prony_dist(0.05, d);
  o.threads = 1;
  assert_int_equal(deap_uq_propagate(d, &s, &o, a, &err), 0);
  o.threads = 2;
  double *kept = malloc(300 * DEAP_UQ_N_OUTPUTS * sizeof *kept);
  o.samples = kept; /* keeping the samples changes nothing */
  assert_int_equal(deap_uq_propagate(d, &s, &o, b, &err), 0);
  o.samples = NULL;
  expect_samples_match(kept, 300, &b->out[DEAP_UQ_ENERGY_HARVESTED]);
  free(kept);
  assert_memory_equal(a->out, b->out, sizeof a->out);
  assert_memory_equal(a->limit_fraction, b->limit_fraction, sizeof a->limit_fraction);
  char *ja = deap_uq_result_to_json(d, a), *jb = deap_uq_result_to_json(d, b);
  assert_string_equal(ja, jb);
  o.seed = 2;
  assert_int_equal(deap_uq_propagate(d, &s, &o, b, &err), 0);
  assert_true(a->out[DEAP_UQ_ENERGY_HARVESTED].sd_mc != b->out[DEAP_UQ_ENERGY_HARVESTED].sd_mc);
  free(ja);
  free(jb);
  free(d);
  free(a);
  free(b);
}

/* On iid data the bootstrap agrees with the noise-only covariance to within its conservative
 * two-level factor (between 0.6x and 2.5x in sd). */
static void test_bootstrap_iid(void **state) {
  (void)state;
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 7);
  const deap_material truth = truth_material();
  deap_record *rec = noisy_test(&truth, 400, 2000, rng);
  deap_params *p = malloc(sizeof *p);
  deap_param_dist *a = malloc(sizeof *a), *b = malloc(sizeof *b);
  fit_batch(rec, p);
  deap_error err;
  assert_int_equal(deap_uq_noise_only(p, a, &err), 0);
  assert_int_equal(deap_uq_block_bootstrap(p, (const deap_record *const *)&rec, 1, NULL, b, &err), 0);
  for (int i = 0; i < 3; i++) {
    const double ratio = sqrt(b->covariance[i * MP + i] / a->covariance[i * MP + i]);
    printf("bootstrap / noise-only sd of C%d0: %.3f\n", i + 1, ratio);
    assert_true(ratio > 0.6 && ratio < 2.5);
  }
  assert_int_equal(b->method, DEAP_UQ_BLOCK_BOOTSTRAP);
  /* records that are not the fit's are refused */
  assert_int_equal(deap_uq_block_bootstrap(p, NULL, 0, NULL, b, &err), DEAP_EINVAL);
  deap_record_free(rec);
  gsl_rng_free(rng);
  free(p);
  free(a);
  free(b);
}

/* Two files of the same test whose stiffness differs by a factor 40/30 (batch heterogeneity, tiny
 * noise). The fit's C10 is a weighted mean of the two; the between-file part of an honest spread
 * is the Bayesian bootstrap of a two-group mean: the weight fraction of a file is uniform on
 * [0, 1], so sd(C10) ~ (40 - 30)/sqrt(12) = 2.9 kPa (the blocks add a little). Blocks alone
 * (Beta(8, 8) fractions) would give about 1.2 kPa. */
static void test_bootstrap_between_files(void **state) {
  (void)state;
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 11);
  deap_material a = {.C10 = 30e3}, b = {.C10 = 40e3};
  deap_record *recs[2] = {noisy_test(&a, 200, 50, rng), noisy_test(&b, 200, 50, rng)};
  deap_params *p = malloc(sizeof *p);
  deap_param_dist *d = malloc(sizeof *d), *n = malloc(sizeof *n);
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 0;
  deap_error err;
  assert_int_equal(deap_fit((const deap_record *const *)recs, 2, &fo, p, &err), 0);
  assert_int_equal(deap_uq_block_bootstrap(p, (const deap_record *const *)recs, 2, NULL, d, &err), 0);
  assert_int_equal(deap_uq_noise_only(p, n, &err), 0);
  const double sd = sqrt(d->covariance[0]), sd_noise = sqrt(n->covariance[0]);
  printf("two files 30/40 kPa: C10 %.4g kPa, bootstrap sd %.3g kPa, noise-only sd %.3g kPa\n",
         p->material.C10 / 1e3, sd / 1e3, sd_noise / 1e3);
  assert_true(sd > 2.2e3 && sd < 4.5e3);
  assert_true(sd > 2 * sd_noise); /* the residual variance already holds the mismatch */
  deap_record_free(recs[0]);
  deap_record_free(recs[1]);
  gsl_rng_free(rng);
  free(p);
  free(d);
  free(n);
}

/* The file-level weights of the bootstrap, against an independent computation. Two files with
 * the same stretch history whose stresses are the Yeoh curve of one material scaled by c_1 = 1
 * and c_2 = 1.25, no noise, one block per file. Yeoh is linear in C, so a replicate's
 * Gauss-Newton step lands on pi_1 c_1 + pi_2 c_2 times the material, with pi_1 = W_1 m_1 /
 * (W_1 m_1 + W_2 m_2) (W_f the file's weight^2 times its row multiplier, m_f its replicate
 * weight): sd(C10) = C10 |c_1 - c_2| sd(pi_1). With m_f = Exp(1) (file) x Exp(1) (block), sd(pi_1)
 * is 0.342 at W_1 = W_2 (0.289 for one Exp(1) factor: a bootstrap without file weights is 15 %
 * narrow); here it is computed by 10^6 independent draws. 20000 replicates: the bootstrap's sd
 * is known to about 1 %, the tolerance is 5 %. The noise-only sd (the misfit taken as iid noise)
 * is about 4x narrower. */
static void test_bootstrap_file_weights(void **state) {
  (void)state;
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 5);
  const deap_material base = truth_material();
  const double c[2] = {1.0, 1.25};
  deap_record *recs[2];
  for (int f = 0; f < 2; f++) {
    deap_material m = base;
    m.C10 *= c[f], m.C20 *= c[f], m.C30 *= c[f];
    recs[f] = noisy_test(&m, 200, 0, rng);
  }
  deap_params *p = malloc(sizeof *p);
  deap_param_dist *d = malloc(sizeof *d), *n = malloc(sizeof *n);
  deap_fit_options fo = deap_fit_default_options();
  fo.prony_terms = 0;
  deap_error err;
  assert_int_equal(deap_fit((const deap_record *const *)recs, 2, &fo, p, &err), 0);
  deap_bootstrap_options bo = deap_bootstrap_default_options();
  bo.n_replicates = 20000;
  bo.blocks_per_file = 1;
  assert_int_equal(deap_uq_block_bootstrap(p, (const deap_record *const *)recs, 2, &bo, d, &err), 0);
  assert_int_equal(deap_uq_noise_only(p, n, &err), 0);
  double W[2];
  for (int f = 0; f < 2; f++) {
    const double w = p->inputs[f].weight > 0 ? p->inputs[f].weight : 1;
    W[f] = w * w * (double)p->inputs[f].rows_used / (double)(recs[f]->peak_index + 1);
  }
  gsl_rng_set(rng, 99);
  double s1 = 0, s2 = 0;
  const int N = 1000000;
  for (int i = 0; i < N; i++) {
    const double m1 = gsl_ran_exponential(rng, 1) * gsl_ran_exponential(rng, 1);
    const double m2 = gsl_ran_exponential(rng, 1) * gsl_ran_exponential(rng, 1);
    const double pi = W[0] * m1 / (W[0] * m1 + W[1] * m2);
    s1 += pi;
    s2 += pi * pi;
  }
  const double sd_pi = sqrt(s2 / N - (s1 / N) * (s1 / N));
  const double want = base.C10 * fabs(c[1] - c[0]) * sd_pi, sd = sqrt(d->covariance[0]);
  printf("two scaled files: bootstrap sd(C10) %.4g Pa, independent %.4g Pa (sd pi %.4f), "
         "noise-only %.3g Pa\n", sd, want, sd_pi, sqrt(n->covariance[0]));
  assert_true(fabs(sd / want - 1) < 0.05);
  assert_true(sd > 2 * sqrt(n->covariance[0])); /* wider than the noise-only */
  deap_record_free(recs[0]);
  deap_record_free(recs[1]);
  gsl_rng_free(rng);
  free(p);
  free(d);
  free(n);
}

/* The main job stores its block-bootstrap covariance in the parameter file, labelled, and
 * `deapfit simulate PARAMS.json` reports the same intervals from it (the bundled sample data). */
static void test_params_file_carries_bootstrap(void **state) {
  (void)state;
  char *dir = tu_tempdir(), cmd[4096];
  static char main_out[1 << 17], sim_out[1 << 17];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' '%s/datasets/vhb4910-synthetic/tensile.csv' "
           "'%s/datasets/vhb4910-synthetic/relax.csv' -o p.json --json", dir, DEAP_CLI,
           DEAP_SOURCE_DIR, DEAP_SOURCE_DIR);
  assert_int_equal(tu_run(cmd, main_out, sizeof main_out), 0);
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' simulate p.json --json", dir, DEAP_CLI);
  assert_int_equal(tu_run(cmd, sim_out, sizeof sim_out), 0);
  const char *a = strstr(main_out, "\"outputs\""), *b = strstr(sim_out, "\"outputs\"");
  const char *ae = a ? strstr(a, "\"limit_crossing_fraction\"") : NULL;
  const char *be = b ? strstr(b, "\"limit_crossing_fraction\"") : NULL;
  assert_non_null(ae);
  assert_non_null(be);
  if (ae - a != be - b || memcmp(a, b, (size_t)(ae - a)))
    fail_msg("simulate's intervals differ from the main job's:\n%.600s\n---\n%.600s", a, b);
  assert_non_null(strstr(sim_out, "\"method\": \"block-bootstrap\""));
  char path[2048];
  snprintf(path, sizeof path, "%s/p.json", dir);
  deap_param_dist *d = malloc(sizeof *d);
  deap_error err;
  assert_int_equal(deap_uq_dist_read(path, d, &err), 0);
  assert_int_equal(d->method, DEAP_UQ_BLOCK_BOOTSTRAP);
  assert_true(d->tau_window_s[1] > d->tau_window_s[0]);
  /* both covariances are in the file, each labelled */
  snprintf(cmd, sizeof cmd, "grep -c '\"method\": \"noise-only\"\\|\"covariance_bootstrap\"' '%s'", path);
  tu_run(cmd, sim_out, sizeof sim_out);
  assert_int_equal(atoi(sim_out), 2);
  /* a malformed block is refused, naming it */
  snprintf(cmd, sizeof cmd, "cd '%s' && sed 's/\"block-bootstrap\"/\"other\"/' p.json > q.json && "
           "'%s' simulate q.json", dir, DEAP_CLI);
  assert_int_not_equal(tu_run(cmd, sim_out, sizeof sim_out), 0);
  assert_non_null(strstr(sim_out, "covariance_bootstrap"));
  free(d);
  tu_rmtree(dir);
  free(dir);
}

/* The 8 shared files (issue 10's honesty must-show): the main command's 95 % energy interval (the
 * block bootstrap of its fit, Monte Carlo on the default scene) contains the energies of the
 * other row caps' fits, computed here. The row caps are stated, not the default's: the interval
 * is checked for the fit of 4000 rows per file (the default until now) and of all rows (the
 * coming default), each against the energies of the fits of the two other caps (all rows, 4000,
 * 1000 rows per file). */
static void test_real_data_honest(void **state) {
  (void)state;
  static const char *const files[8] = {
      "vhb4910-zhao/uniaxial-loading-unloading/0d01_2d0.csv",
      "vhb4910-zhao/uniaxial-loading-unloading/0d03_2d5.csv",
      "vhb4910-zhao/uniaxial-loading-unloading/0d05_2d0.csv",
      "vhb4910-zhao/single-step-relaxation/1d5.csv", "vhb4910-zhao/single-step-relaxation/2d0.csv",
      "vhb4910-zhao/single-step-relaxation/3d0.csv", "vhb4910-zhao/single-step-relaxation/4d0.csv",
      "vhb4910-zhao/single-step-relaxation/6d0.csv"};
  char path[1024];
  if (!tu_shared_data(files[0], path, sizeof path) || tu_sanitized()) {
    skip(); /* ../shared/data absent (or the slow sanitizer build) */
  }
  deap_record *recs[8];
  deap_error err;
  for (int f = 0; f < 8; f++) {
    deap_read_options ro = deap_read_default_options();
    ro.kind = f < 3 ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
    ro.gauge_length_m = 80e-3;
    ro.area_m2 = 22e-6;
    assert_int_equal(deap_record_read(tu_shared_data(files[f], path, sizeof path), &ro, &recs[f], &err), 0);
  }
  deap_scene s;
  deap_scene_default(&s);
  deap_params *p = malloc(sizeof *p);
  double e[3];
  const size_t rows[3] = {4000, 0, 1000};
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *r = malloc(sizeof *r);
  double ci[2][2];
  for (int k = 0; k < 3; k++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 3;
    fo.max_rows_per_file = rows[k];
    assert_int_equal(deap_fit((const deap_record *const *)recs, 8, &fo, p, &err), 0);
    e[k] = energy_of(&p->material, &s);
    if (k < 2) {
      assert_int_equal(deap_uq_block_bootstrap(p, (const deap_record *const *)recs, 8, NULL, d, &err), 0);
      assert_int_equal(deap_uq_propagate(d, &s, NULL, r, &err), 0);
      ci[k][0] = r->out[DEAP_UQ_ENERGY_HARVESTED].ci95_mc[0];
      ci[k][1] = r->out[DEAP_UQ_ENERGY_HARVESTED].ci95_mc[1];
      assert_true(r->extrapolation.extrapolated);
    }
  }
  printf("energies: 4000 rows %.4g mJ [%.4g, %.4g], all rows %.4g mJ [%.4g, %.4g], 1000 rows %.4g mJ\n",
         e[0] * 1e3, ci[0][0] * 1e3, ci[0][1] * 1e3, e[1] * 1e3, ci[1][0] * 1e3, ci[1][1] * 1e3,
         e[2] * 1e3);
  for (int c = 0; c < 2; c++)
    for (int k = 0; k < 3; k++)
      if (k != c && !(ci[c][0] <= e[k] && e[k] <= ci[c][1]))
        fail_msg("the %s fit's interval [%.4g, %.4g] mJ misses the %s fit's %.4g mJ",
                 c ? "all-rows" : "4000-rows", ci[c][0] * 1e3, ci[c][1] * 1e3,
                 k == 0 ? "4000-rows" : k == 1 ? "all-rows" : "1000-rows", e[k] * 1e3);
  for (int f = 0; f < 8; f++) deap_record_free(recs[f]);
  free(p);
  free(d);
  free(r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_delta_vs_mc),
      cmocka_unit_test(test_threads_identical),
      cmocka_unit_test(test_bootstrap_iid),
      cmocka_unit_test(test_bootstrap_between_files),
      cmocka_unit_test(test_bootstrap_file_weights),
      cmocka_unit_test(test_params_file_carries_bootstrap),
      cmocka_unit_test(test_coverage),
      cmocka_unit_test(test_real_data_honest),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
