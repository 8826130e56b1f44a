/* Yeoh model: closed-form stresses and analytic derivatives against central differences. */
#include "testutil.h"
#include "deapfit/model.h"
#include <math.h>

static void test_yeoh_closed_form(void **state) {
  (void)state;
  const double C[3] = {2.5e4, -300.0, 12.0};
  const double l = 2.3;
  /* uniaxial: I1 = l^2 + 2/l, P = 2 (l - l^-2) W' */
  double x = l * l + 2 / l - 3;
  double wp = C[0] + 2 * C[1] * x + 3 * C[2] * x * x;
  TU_ASSERT_REL(deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, l, NULL, NULL), 2 * (l - 1 / (l * l)) * wp,
                1e-14, "uniaxial");
  x = 2 * l * l + pow(l, -4) - 3;
  wp = C[0] + 2 * C[1] * x + 3 * C[2] * x * x;
  TU_ASSERT_REL(deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, l, NULL, NULL), 2 * (l - pow(l, -5)) * wp,
                1e-14, "equibiaxial");
  x = l * l + 1 + 1 / (l * l) - 3;
  wp = C[0] + 2 * C[1] * x + 3 * C[2] * x * x;
  TU_ASSERT_REL(deap_yeoh_stress(DEAP_MODE_PURE_SHEAR, C, l, NULL, NULL), 2 * (l - pow(l, -3)) * wp,
                1e-14, "pure shear");
  /* unstretched: zero stress in every mode */
  for (int m = 0; m < DEAP_N_MODES; m++)
    assert_true(fabs(deap_yeoh_stress((deap_mode)m, C, 1.0, NULL, NULL)) < 1e-9);
}

static void test_yeoh_derivatives(void **state) {
  (void)state;
  const double C[3] = {2.5e4, -300.0, 12.0};
  for (int m = 0; m < DEAP_N_MODES; m++) {
    for (double l = 1.1; l < 6.0; l += 0.7) {
      double dC[3], dl;
      deap_yeoh_stress((deap_mode)m, C, l, dC, &dl);
      const double h = 1e-6 * l;
      double num = (deap_yeoh_stress((deap_mode)m, C, l + h, NULL, NULL) -
                    deap_yeoh_stress((deap_mode)m, C, l - h, NULL, NULL)) / (2 * h);
      TU_ASSERT_REL(dl, num, 1e-7, "dP/dl");
      for (int j = 0; j < 3; j++) {
        double Cp[3] = {C[0], C[1], C[2]}, Cm[3] = {C[0], C[1], C[2]};
        double hc = fabs(C[j]) + 1; /* P is linear in C: a large step is exact */
        Cp[j] += hc;
        Cm[j] -= hc;
        double numc = (deap_yeoh_stress((deap_mode)m, Cp, l, NULL, NULL) -
                       deap_yeoh_stress((deap_mode)m, Cm, l, NULL, NULL)) / (2 * hc);
        TU_ASSERT_REL(dC[j], numc, 1e-8, "dP/dC");
      }
    }
  }
}

static void test_drucker_neo_hookean_stable(void **state) {
  (void)state;
  /* neo-Hookean is Drucker stable at every stretch in every mode; a strongly negative C20
   * must lose stability somewhere in tension. */
  const double nh[3] = {1e4, 0, 0}, soft[3] = {1e4, -500, 0};
  for (int m = 0; m < DEAP_N_MODES; m++) {
    int lost = 0;
    for (double l = 1.01; l < 8; l += 0.01) {
      assert_true(deap_drucker_tangent((deap_mode)m, nh, l) > 0);
      if (deap_drucker_tangent((deap_mode)m, soft, l) <= 0) lost = 1;
    }
    assert_true(lost);
  }
}

static void test_mode_parse(void **state) {
  (void)state;
  deap_mode m;
  assert_int_equal(deap_mode_parse("Planar", &m), 0);
  assert_int_equal(m, DEAP_MODE_PURE_SHEAR);
  assert_int_not_equal(deap_mode_parse("torsion", &m), 0);
  assert_string_equal(deap_mode_get(DEAP_MODE_EQUIBIAXIAL)->name, "equibiaxial");
  assert_null(deap_mode_get((deap_mode)7));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_yeoh_closed_form),
      cmocka_unit_test(test_yeoh_derivatives),
      cmocka_unit_test(test_drucker_neo_hookean_stable),
      cmocka_unit_test(test_mode_parse),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
