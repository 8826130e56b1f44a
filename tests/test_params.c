/* The opaque parameter set through its public getters only (no private header): a parameter file
 * with known numbers is parsed, and every getter must return exactly those numbers. */
#include "testutil.h"
#include "deapfit/params.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Known answer: two Prony terms, a 3 x 3 covariance over C10, g_1, tau_1 with distinct entries
 * (a strided or scaled copy cannot match; symmetric and positive definite, as the reader
 * requires: diagonally dominant). */
static const char *KNOWN =
    "{\"schema\": \"deapfit.params/1\","
    " \"yeoh\": {\"C10\": {\"value\": 35000.5, \"stderr\": 18.25},"
    "          \"C20\": {\"value\": -250.0, \"stderr\": 2.5},"
    "          \"C30\": {\"value\": 3.0, \"stderr\": null}},"
    " \"prony\": {\"g_inf\": {\"value\": 0.3, \"stderr\": 0.001},"
    "           \"terms\": [{\"g\": {\"value\": 0.45, \"stderr\": 0.0125},"
    "                        \"tau\": {\"value\": 4.0, \"stderr\": 0.03}},"
    "                       {\"g\": {\"value\": 0.25, \"stderr\": 0.02},"
    "                        \"tau\": {\"value\": 60.0, \"stderr\": 0.5}}]},"
    " \"covariance\": {\"names\": [\"C10\", \"g_1\", \"tau_1\"],"
    "                \"matrix\": [[9, 2, 3], [2, 8, 1], [3, 1, 7]]},"
    " \"fit\": {\"backend\": \"gsl\", \"converged\": true, \"cost\": 0.0125, \"rms_Pa\": 473.5,"
    "         \"r2\": 0.99975}}";

static void test_empty_set(void **state) {
  (void)state;
  deap_params *p = deap_params_alloc();
  assert_non_null(p);
  assert_int_equal(deap_params_count(p), 0);
  assert_null(deap_params_name(p, 0));
  double buf[4] = {-1, -1, -1, -1}, v = 0;
  size_t needed = 99;
  assert_int_equal(deap_params_covariance(p, buf, 4, &needed), DEAP_EDATA);
  assert_int_equal(needed, 0);
  assert_true(buf[0] == -1);
  assert_int_equal(deap_params_get(p, "C10", &v, NULL, NULL), DEAP_OK);
  assert_true(isnan(v));
  assert_int_equal(deap_params_get(p, "g_1", &v, NULL, NULL), DEAP_EINVAL); /* no terms */
  assert_int_equal(deap_params_get(p, NULL, &v, NULL, NULL), DEAP_EINVAL);
  assert_string_equal(deap_params_backend(p), "");
  assert_string_equal(deap_params_warnings(p), "");
  assert_int_equal(deap_params_n_inputs(p), 0);
  deap_params_free(p);
  deap_params_free(NULL); /* a no-op */
}

static void test_known_file(void **state) {
  (void)state;
  deap_params *p = deap_params_alloc();
  deap_error err;
  assert_int_equal(deap_params_parse(KNOWN, "known", p, &err), DEAP_OK);

  const deap_material *m = deap_params_material(p);
  assert_true(m->C10 == 35000.5 && m->C20 == -250.0 && m->C30 == 3.0);
  assert_int_equal(m->n_prony, 2);
  assert_true(m->g[1] == 0.25 && m->tau[1] == 60.0);

  static const struct {
    const char *name;
    double value, std_error;
  } known[] = {{"C10", 35000.5, 18.25}, {"C20", -250.0, 2.5}, {"g_1", 0.45, 0.0125},
               {"tau_1", 4.0, 0.03},    {"g_2", 0.25, 0.02},  {"tau_2", 60.0, 0.5}};
  for (size_t i = 0; i < sizeof known / sizeof known[0]; i++) {
    double v = NAN, se = NAN;
    int ident = -1;
    if (deap_params_get(p, known[i].name, &v, &se, &ident) != DEAP_OK)
      fail_msg("%s: not found", known[i].name);
    if (v != known[i].value || se != known[i].std_error || ident != 1)
      fail_msg("%s: value %.17g stderr %.17g identifiable %d, expected %.17g %.17g 1",
               known[i].name, v, se, ident, known[i].value, known[i].std_error);
  }
  double v = 0, se = 0;
  assert_int_equal(deap_params_get(p, "C30", &v, &se, NULL), DEAP_OK);
  assert_true(v == 3.0 && isnan(se)); /* null in the file: not estimated */
  assert_int_equal(deap_params_get(p, "g_inf", &v, &se, NULL), DEAP_OK);
  TU_ASSERT_REL(v, 1.0 - 0.45 - 0.25, 1e-15, "g_inf = 1 - sum g_k");
  assert_true(se == 0.001);
  assert_int_equal(deap_params_get(p, "tau_3", &v, &se, NULL), DEAP_EINVAL);
  assert_int_equal(deap_params_get(p, "C1", &v, &se, NULL), DEAP_EINVAL);

  assert_int_equal(deap_params_count(p), 3);
  assert_string_equal(deap_params_name(p, 0), "C10");
  assert_string_equal(deap_params_name(p, 2), "tau_1");
  assert_null(deap_params_name(p, 3));

  double cov[10];
  for (int i = 0; i < 10; i++) cov[i] = -1;
  size_t needed = 0;
  assert_int_equal(deap_params_covariance(p, cov, 8, &needed), DEAP_EINVAL); /* too small */
  assert_int_equal(needed, 9);
  for (int i = 0; i < 10; i++) assert_true(cov[i] == -1); /* untouched */
  assert_int_equal(deap_params_covariance(p, cov, 10, NULL), DEAP_OK);
  static const double want[9] = {9, 2, 3, 2, 8, 1, 3, 1, 7};
  for (int i = 0; i < 9; i++)
    if (cov[i] != want[i]) fail_msg("covariance[%d] = %g, expected %g", i, cov[i], want[i]);
  assert_true(cov[9] == -1); /* only count^2 entries written */

  assert_true(deap_params_cost(p) == 0.0125);
  assert_true(deap_params_rms(p) == 473.5);
  assert_true(deap_params_r2(p) == 0.99975);
  assert_int_equal(deap_params_converged(p), 1);
  assert_string_equal(deap_params_backend(p), "gsl");

  /* reset: back to the empty set */
  deap_params_init(p);
  assert_int_equal(deap_params_count(p), 0);
  assert_int_equal(deap_params_material(p)->n_prony, 0);
  deap_params_free(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_empty_set),
      cmocka_unit_test(test_known_file),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
