/* A batch against published curves (deap_check_against_curves): a synthetic population whose
 * spread is known in closed form (curves k_i f(stretch), ln k_i = -0.1, 0, 0.1: pooled sd 0.1),
 * the coverage rules, and the shipped Hossain 2012 curves against the shared Zhao batch, as
 * measured and scaled by 1.5 and 0.6. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/check.h"
#include "deapfit/record.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define skip_msg(why)                                                                          \
  do {                                                                                         \
    print_message("skipped: %s\n", (why));                                                     \
    skip();                                                                                    \
  } while (0)

/* A constant-rate cycle 1 -> peak -> 1 in steps of 0.01 at rate (1/s), stress
 * k 10 kPa (stretch - 1/stretch^2). */
static deap_record *cycle(double k, double peak, double rate) {
  double t[400], s[400], p[400];
  size_t n = 0;
  const size_t up = (size_t)lround((peak - 1) / 0.01);
  for (size_t i = 0; i <= 2 * up; i++, n++) {
    s[n] = 1 + 0.01 * (double)(i <= up ? i : 2 * up - i);
    t[n] = 0.01 * (double)i / rate;
    p[n] = k * 1e4 * (s[n] - 1 / (s[n] * s[n]));
  }
  deap_record *r = NULL;
  deap_error err;
  if (deap_record_from_arrays("synthetic", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, n, t, s, p, &r,
                              &err))
    fail_msg("%s", err.message);
  return r;
}

static void test_synthetic_population(void **state) {
  (void)state;
  deap_record *pub[3] = {cycle(exp(-0.1), 2, 0.05), cycle(1, 2, 0.05), cycle(exp(0.1), 2, 0.05)};
  deap_curve_check c;
  deap_error err;
  static const struct {
    double log_k;
    deap_verdict v;
  } cases[] = {{0.0, DEAP_PASS}, {0.15, DEAP_PASS}, {-0.25, DEAP_WARN}, {0.25, DEAP_WARN},
               {0.35, DEAP_FAIL}, {-0.35, DEAP_FAIL}};
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    deap_record *b = cycle(exp(cases[i].log_k), 1.8, 0.05);
    assert_int_equal(deap_check_against_curves((const deap_record *const *)pub, 3,
                                               (const deap_record *const *)&b, 1, NULL, &c, &err),
                     0);
    assert_true(c.covered);
    /* closed form: sd of {-0.1, 0, 0.1} = 0.1 at every point, whatever the stretch */
    assert_true(fabs(c.sigma_pub - 0.1) < 1e-9);
    assert_true(fabs(c.median_log_ratio - cases[i].log_k) < 1e-9);
    assert_true(fabs(c.warn - 0.2) < 1e-9 && fabs(c.fail - 0.3) < 1e-9);
    assert_int_equal(c.verdict, cases[i].v);
    /* stretches 1.2 ... 1.8: 7 points, 2 dof each */
    assert_int_equal(c.n_points, 7);
    assert_int_equal(c.dof_pub, 14);
    assert_true(fabs(c.stretch_lo - 1.2) < 1e-9 && fabs(c.stretch_hi - 1.8) < 1e-9);
    deap_record_free(b);
  }
  /* another rate (0.01 /s against 0.05 /s) is not covered; 0.055 /s is (within 15 %) */
  deap_record *slow = cycle(2, 1.8, 0.01), *near = cycle(1, 1.8, 0.055);
  assert_int_equal(deap_check_against_curves((const deap_record *const *)pub, 3,
                                             (const deap_record *const *)&slow, 1, NULL, &c, &err),
                   0);
  assert_false(c.covered);
  assert_int_equal(c.verdict, DEAP_PASS);
  assert_int_equal(c.n_points, 0);
  assert_int_equal(deap_check_against_curves((const deap_record *const *)pub, 3,
                                             (const deap_record *const *)&near, 1, NULL, &c, &err),
                   0);
  assert_true(c.covered);
  /* beyond the stretch two published curves reach (2; a fourth goes to 2.5): only the points up
   * to 2 are compared */
  deap_record *far = cycle(1, 2.5, 0.05);
  deap_record *pub4[4] = {pub[0], pub[1], pub[2], cycle(1, 2.5, 0.05)};
  assert_int_equal(deap_check_against_curves((const deap_record *const *)pub4, 4,
                                             (const deap_record *const *)&far, 1, NULL, &c, &err),
                   0);
  assert_true(fabs(c.stretch_hi - 2.0) < 1e-9);
  assert_int_equal(c.n_points, 9);
  deap_record_free(pub4[3]);
  /* the measure is the median over the points: two curves like the population and one 65 %
   * stiffer PASS, with the stiff one the worst point */
  deap_record *mixed[3] = {cycle(1, 1.8, 0.05), cycle(1, 1.8, 0.05), cycle(exp(0.5), 1.8, 0.05)};
  assert_int_equal(deap_check_against_curves((const deap_record *const *)pub, 3,
                                             (const deap_record *const *)mixed, 3, NULL, &c, &err),
                   0);
  assert_true(fabs(c.median_log_ratio) < 1e-9);
  assert_true(fabs(c.worst_log_ratio - 0.5) < 1e-9);
  assert_int_equal(c.n_batch_curves, 3);
  assert_int_equal(c.verdict, DEAP_PASS);
  for (int i = 0; i < 3; i++) deap_record_free(mixed[i]);
  /* one published curve gives no spread: not covered */
  assert_int_equal(deap_check_against_curves((const deap_record *const *)pub, 1,
                                             (const deap_record *const *)&near, 1, NULL, &c, &err),
                   0);
  assert_false(c.covered);
  deap_curve_check_options bad = deap_curve_check_default_options();
  bad.z_fail = 1;
  assert_int_equal(deap_check_against_curves((const deap_record *const *)pub, 3,
                                             (const deap_record *const *)&near, 1, &bad, &c, &err),
                   DEAP_EINVAL);
  deap_record_free(slow);
  deap_record_free(near);
  deap_record_free(far);
  for (int i = 0; i < 3; i++) deap_record_free(pub[i]);
}

/* The shipped Hossain curves; the shared Zhao loading-unloading files (8, at 0.01-0.05 /s) as
 * the batch: within the published range; the same batch x1.5 and x0.6 is not. */
static void test_hossain_against_zhao(void **state) {
  (void)state;
  char dir[1024];
  if (!tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading", dir, sizeof dir))
    skip_msg("../shared/data absent");
  deap_read_options o = deap_read_default_options();
  o.columns = "skip,stretch,stress[Pa],skip";
  deap_record **pub = NULL;
  size_t n_pub = 0;
  deap_error err;
  if (deap_record_read_set(DEAP_SOURCE_DIR "/datasets/literature/hossain2012-curves/cyclic-loading.csv",
                           &o, &pub, &n_pub, &err))
    fail_msg("%s", err.message);
  assert_int_equal(n_pub, 11);
  deap_record *batch[16];
  size_t nb = 0;
  DIR *d = opendir(dir);
  assert_non_null(d);
  struct dirent *e;
  deap_read_options z = deap_read_default_options();
  z.gauge_length_m = 0.080;
  z.area_m2 = 22e-6;
  while ((e = readdir(d)) && nb < 16) {
    const size_t len = strlen(e->d_name);
    if (len < 5 || strcmp(e->d_name + len - 4, ".csv")) continue;
    char path[2048];
    snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    batch[nb++] = tu_read_record(path, &z);
  }
  closedir(d);
  assert_int_equal(nb, 8);
  deap_curve_check c;
  static const double scale[] = {1.0, 1.5, 0.6};
  for (int s = 0; s < 3; s++) {
    if (s) /* x1.5, then x0.6 of the original */
      for (size_t b = 0; b < nb; b++)
        for (size_t i = 0; i < batch[b]->n; i++)
          batch[b]->stress[i] *= scale[s] / (s == 2 ? scale[1] : 1.0);
    assert_int_equal(deap_check_against_curves((const deap_record *const *)pub, n_pub,
                                               (const deap_record *const *)batch, nb, NULL, &c,
                                               &err),
                     0);
    print_message("scale %.1f: %zu points of %zu curves, median ln ratio %+.4f, sigma_pub %.4f "
                  "(%zu dof), WARN > %.3f, FAIL > %.3f: %s\n",
                  scale[s], c.n_points, c.n_batch_curves, c.median_log_ratio, c.sigma_pub,
                  c.dof_pub, c.warn, c.fail, deap_verdict_name(c.verdict));
    assert_true(c.covered);
    assert_int_equal(c.n_batch_curves, 8);
    assert_int_equal(c.verdict, s == 0 ? DEAP_PASS : DEAP_FAIL);
  }
  for (size_t b = 0; b < nb; b++) deap_record_free(batch[b]);
  deap_record_set_free(pub, n_pub);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_synthetic_population),
      cmocka_unit_test(test_hossain_against_zhao),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
