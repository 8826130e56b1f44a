/* Yeoh model: closed-form stresses and analytic derivatives against central differences. */
#include "testutil.h"
#include "deapfit/model.h"
#include "deapfit/error.h"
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

/* The batched basis and Drucker tangents (one pass over a fit's rows) against closed forms
 * written with pow(), and the mode descriptors' kinematics against the same. */
static void test_batched_basis_and_tangents(void **state) {
  (void)state;
  const double C[3] = {2.5e4, -300.0, 12.0};
  enum { N = 37 };
  double l[N], b0[N], b1[N], b2[N], t[N];
  for (int i = 0; i < N; i++) l[i] = 0.4 + 0.17 * i; /* includes compression, l < 1 */
  for (int m = 0; m < DEAP_N_MODES; m++) {
    assert_int_equal(deap_yeoh_basis((deap_mode)m, l, N, b0, b1, b2), 0);
    assert_int_equal(deap_drucker_tangents((deap_mode)m, C, l, N, t), 0);
    const deap_mode_desc *d = deap_mode_get((deap_mode)m);
    for (int i = 0; i < N; i++) {
      double I1, dI1, f, df;
      const double x = l[i];
      if (m == DEAP_MODE_UNIAXIAL) {
        I1 = x * x + 2 * pow(x, -1), dI1 = 2 * x - 2 * pow(x, -2);
        f = 2 * (x - pow(x, -2)), df = 2 * (1 + 2 * pow(x, -3));
      } else if (m == DEAP_MODE_EQUIBIAXIAL) {
        I1 = 2 * x * x + pow(x, -4), dI1 = 4 * x - 4 * pow(x, -5);
        f = 2 * (x - pow(x, -5)), df = 2 * (1 + 5 * pow(x, -6));
      } else {
        I1 = x * x + 1 + pow(x, -2), dI1 = 2 * x - 2 * pow(x, -3);
        f = 2 * (x - pow(x, -3)), df = 2 * (1 + 3 * pow(x, -4));
      }
      TU_ASSERT_REL(d->I1(x), I1, 1e-14, "descriptor I1");
      TU_ASSERT_REL(d->dI1(x), dI1, 1e-13, "descriptor dI1");
      TU_ASSERT_REL(d->factor(x), f, 1e-13, "descriptor factor");
      TU_ASSERT_REL(d->dfactor(x), df, 1e-14, "descriptor dfactor");
      const double q = I1 - 3;
      assert_true(fabs(b0[i] - f) <= 1e-13 * fabs(f) + 1e-15);
      assert_true(fabs(b1[i] - 2 * f * q) <= 1e-12 * fabs(f * q) + 1e-15);
      assert_true(fabs(b2[i] - 3 * f * q * q) <= 1e-12 * fabs(f * q * q) + 1e-15);
      assert_true(t[i] == deap_drucker_tangent((deap_mode)m, C, x));
      /* the tangent is d(l P)/d(ln l) */
      const double h = 1e-6;
      const double num = (x * exp(h) * deap_yeoh_stress((deap_mode)m, C, x * exp(h), NULL, NULL) -
                          x * exp(-h) * deap_yeoh_stress((deap_mode)m, C, x * exp(-h), NULL, NULL)) / (2 * h);
      assert_true(fabs(t[i] - num) <= 1e-6 * fabs(num) + 1e-3);
    }
  }
  assert_int_equal(deap_yeoh_basis((deap_mode)5, l, N, b0, b1, b2), DEAP_EINVAL);
  assert_int_equal(deap_drucker_tangents(DEAP_MODE_UNIAXIAL, C, NULL, N, t), DEAP_EINVAL);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_yeoh_closed_form),
      cmocka_unit_test(test_yeoh_derivatives),
      cmocka_unit_test(test_drucker_neo_hookean_stable),
      cmocka_unit_test(test_mode_parse),
      cmocka_unit_test(test_batched_basis_and_tangents),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
