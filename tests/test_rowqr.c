/* The streaming Householder QR behind linear (purely hyperelastic) fits, src/rowqr.c, against
 * GSL's Householder QR of the whole matrix, direct sums, and a known exact solution of an
 * ill-conditioned system (where the normal equations lose about twice the digits). */
#include "testutil.h"
#include "rowqr.h"
#include "deapfit/error.h"

#include <gsl/gsl_blas.h>
#include <gsl/gsl_linalg.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* Reproducible uniform in (-1, 1) from a counter (splitmix64). */
static double unif(uint64_t *s) {
  uint64_t z = (*s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return 2.0 * ((double)(z >> 11) / 9007199254740992.0) - 1.0;
}

/* Solve the triangular R c = z of a flushed factor with p = cols - 1 unknowns. */
static void back_substitute(const deap_rowqr *q, double *c) {
  const size_t p = q->cols - 1;
  for (size_t k = p; k-- > 0;) {
    double s = q->R[k][p];
    for (size_t j = k + 1; j < p; j++) s -= q->R[k][j] * c[j];
    c[k] = s / q->R[k][k];
  }
}

static void fold(deap_rowqr *q, const double *A, const double *y, size_t n, size_t p) {
  double row[DEAP_ROWQR_MAX_COLS];
  for (size_t i = 0; i < n; i++) {
    memcpy(row, A + i * p, p * sizeof *row);
    row[p] = y[i];
    deap__rowqr_push(q, row);
  }
  deap__rowqr_flush(q);
}

/* The oracle: GSL's Householder QR least squares of the whole n x p matrix (row-major A);
 * the solution into c, the residual norm returned. */
static double gsl_lstsq(const double *A, const double *y, size_t n, size_t p, double *c) {
  gsl_matrix *G = gsl_matrix_alloc(n, p);
  gsl_vector *gy = gsl_vector_alloc(n), *tau = gsl_vector_alloc(p), *x = gsl_vector_alloc(p),
             *res = gsl_vector_alloc(n);
  for (size_t i = 0; i < n; i++) {
    for (size_t j = 0; j < p; j++) gsl_matrix_set(G, i, j, A[i * p + j]);
    gsl_vector_set(gy, i, y[i]);
  }
  assert_int_equal(gsl_linalg_QR_decomp(G, tau), 0);
  assert_int_equal(gsl_linalg_QR_lssolve(G, tau, gy, x, res), 0);
  for (size_t j = 0; j < p; j++) c[j] = gsl_vector_get(x, j);
  const double rn = gsl_blas_dnrm2(res);
  gsl_matrix_free(G);
  gsl_vector_free(gy);
  gsl_vector_free(tau);
  gsl_vector_free(x);
  gsl_vector_free(res);
  return rn;
}

/* Every row count around the chunk size: R^T R = A^T A, the solution and the residual norm
 * equal GSL's QR least squares. */
static void test_matches_gsl_qr(void **state) {
  (void)state;
  const size_t sizes[] = {1, 2, 3, 4, 5, 127, 128, 129, 255, 256, 257, 1000, 4099};
  const size_t p = 3;
  uint64_t seed = 42;
  for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
    const size_t n = sizes[s];
    double *A = malloc(n * p * sizeof *A), *y = malloc(n * sizeof *y);
    for (size_t i = 0; i < n * p; i++) A[i] = unif(&seed);
    for (size_t i = 0; i < n; i++) y[i] = 3.0 * unif(&seed) + 1.0;
    deap_rowqr q;
    deap__rowqr_init(&q, p + 1);
    fold(&q, A, y, n, p);
    assert_int_equal(q.rows, n);
    /* the normal matrix and right-hand side are reproduced (all sizes, even n < p) */
    for (size_t a = 0; a < p; a++)
      for (size_t b = 0; b <= p; b++) {
        double direct = 0, from_r = 0;
        for (size_t i = 0; i < n; i++) direct += A[i * p + a] * (b < p ? A[i * p + b] : y[i]);
        for (size_t k = 0; k <= p; k++) from_r += q.R[k][a] * q.R[k][b];
        assert_true(fabs(from_r - direct) <= 1e-12 * (double)n + 1e-13 * fabs(direct));
      }
    if (n > p) {
      double c[3], cg[3];
      const double rn = gsl_lstsq(A, y, n, p, cg);
      back_substitute(&q, c);
      for (size_t j = 0; j < p; j++) TU_ASSERT_REL(c[j], cg[j], 1e-12, "solution vs GSL QR");
      TU_ASSERT_REL(q.R[p][p], rn, 1e-12, "rho vs GSL residual norm");
      /* ss(c) equals the direct sum of squares at the solution and elsewhere */
      const double c2[3] = {c[0] + 0.1, c[1] - 0.2, c[2] + 0.3};
      const double *cs[2] = {c, c2};
      for (int t = 0; t < 2; t++) {
        double direct = 0;
        for (size_t i = 0; i < n; i++) {
          double e = -y[i];
          for (size_t j = 0; j < p; j++) e += A[i * p + j] * cs[t][j];
          direct += e * e;
        }
        TU_ASSERT_REL(deap__rowqr_ss(&q, cs[t]), direct, 1e-12, "ss vs direct sum");
      }
    }
    free(A);
    free(y);
  }
}

/* Columns 1, t, t^2 on t in [1, 1.01]: cond(A) ~ 1e6, so the normal equations (cond^2 eps ~
 * 1e-4) could not give the exact solution of a consistent system to 1e-8; the QR must. */
static void test_ill_conditioned_exact_solution(void **state) {
  (void)state;
  const size_t n = 3000, p = 3;
  const double c_true[3] = {2.0, -3.0, 1.5};
  double *A = malloc(n * p * sizeof *A), *y = malloc(n * sizeof *y);
  for (size_t i = 0; i < n; i++) {
    const double t = 1.0 + 0.01 * (double)i / (double)(n - 1);
    A[i * p] = 1.0, A[i * p + 1] = t, A[i * p + 2] = t * t;
    y[i] = c_true[0] + c_true[1] * t + c_true[2] * t * t;
  }
  deap_rowqr q;
  deap__rowqr_init(&q, p + 1);
  fold(&q, A, y, n, p);
  double c[3];
  back_substitute(&q, c);
  for (size_t j = 0; j < p; j++) TU_ASSERT_REL(c[j], c_true[j], 1e-8, "ill-conditioned solution");
  assert_true(q.R[p][p] < 1e-9 * sqrt((double)n)); /* consistent: residual at rounding */
  free(A);
  free(y);
}

/* Merging block factors scaled by weights equals the factor of the stacked weighted rows. */
static void test_merge_scaled(void **state) {
  (void)state;
  const size_t n1 = 300, n2 = 77, p = 3;
  const double w1 = 0.5, w2 = 3.0;
  uint64_t seed = 7;
  double *A = malloc((n1 + n2) * p * sizeof *A), *y = malloc((n1 + n2) * sizeof *y);
  for (size_t i = 0; i < (n1 + n2) * p; i++) A[i] = unif(&seed);
  for (size_t i = 0; i < n1 + n2; i++) y[i] = unif(&seed);
  deap_rowqr b1, b2, merged, direct;
  deap__rowqr_init(&b1, p + 1);
  deap__rowqr_init(&b2, p + 1);
  deap__rowqr_init(&merged, p + 1);
  deap__rowqr_init(&direct, p + 1);
  fold(&b1, A, y, n1, p);
  fold(&b2, A + n1 * p, y + n1, n2, p);
  deap__rowqr_merge(&merged, &b1, w1);
  deap__rowqr_merge(&merged, &b2, w2);
  assert_int_equal(merged.rows, n1 + n2);
  double row[4];
  for (size_t i = 0; i < n1 + n2; i++) {
    const double w = i < n1 ? w1 : w2;
    for (size_t j = 0; j < p; j++) row[j] = w * A[i * p + j];
    row[p] = w * y[i];
    deap__rowqr_push(&direct, row);
  }
  deap__rowqr_flush(&direct);
  double cm[3], cd[3];
  back_substitute(&merged, cm);
  back_substitute(&direct, cd);
  for (size_t j = 0; j < p; j++) TU_ASSERT_REL(cm[j], cd[j], 1e-12, "merged solution");
  TU_ASSERT_REL(merged.R[p][p], direct.R[p][p], 1e-12, "merged rho");
  free(A);
  free(y);
}

/* A zero column or an all-zero chunk leaves the factor finite (nothing to eliminate). */
static void test_zero_columns(void **state) {
  (void)state;
  deap_rowqr q;
  deap__rowqr_init(&q, 4);
  for (int i = 0; i < 300; i++) {
    const double row[4] = {0.0, i < 150 ? 0.0 : 1.0, 0.0, 2.0};
    deap__rowqr_push(&q, row);
  }
  deap__rowqr_flush(&q);
  for (int a = 0; a < 4; a++)
    for (int b = 0; b < 4; b++) assert_true(isfinite(q.R[a][b]));
  /* column 1 is 150 ones: |R11| = sqrt(150); y = 2 everywhere, so rho^2 = 4 * 300 - 4 * 150 */
  TU_ASSERT_REL(fabs(q.R[1][1]), sqrt(150.0), 1e-14, "norm of the ones column");
  TU_ASSERT_REL(q.R[3][3] * q.R[3][3], 600.0, 1e-12, "rho^2");
}

/* Other column counts (the generic kernel path): p = 1, 2, 5 and 7 regressors against GSL's
 * QR; invalid counts and mismatched merges are refused. */
static void test_other_widths_and_limits(void **state) {
  (void)state;
  const size_t widths[] = {1, 2, 5, 7}, n = 300;
  uint64_t seed = 99;
  for (size_t w = 0; w < sizeof widths / sizeof widths[0]; w++) {
    const size_t p = widths[w];
    double *A = malloc(n * p * sizeof *A), *y = malloc(n * sizeof *y);
    for (size_t i = 0; i < n * p; i++) A[i] = unif(&seed);
    for (size_t i = 0; i < n; i++) y[i] = unif(&seed) + 0.5;
    deap_rowqr q;
    assert_int_equal(deap__rowqr_init(&q, p + 1), 0);
    fold(&q, A, y, n, p);
    double c[DEAP_ROWQR_MAX_COLS], cg[DEAP_ROWQR_MAX_COLS];
    const double rn = gsl_lstsq(A, y, n, p, cg);
    back_substitute(&q, c);
    for (size_t j = 0; j < p; j++) TU_ASSERT_REL(c[j], cg[j], 1e-12, "solution, other width");
    TU_ASSERT_REL(q.R[p][p], rn, 1e-12, "rho, other width");
    free(A);
    free(y);
  }
  deap_rowqr a, b;
  assert_int_equal(deap__rowqr_init(&a, 1), DEAP_EINVAL);
  assert_int_equal(deap__rowqr_init(&a, DEAP_ROWQR_MAX_COLS + 1), DEAP_EINVAL);
  assert_int_equal(deap__rowqr_init(&a, 4), 0);
  assert_int_equal(deap__rowqr_init(&b, 3), 0);
  assert_int_equal(deap__rowqr_merge(&a, &b, 1.0), DEAP_EINVAL);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_matches_gsl_qr),
      cmocka_unit_test(test_ill_conditioned_exact_solution),
      cmocka_unit_test(test_merge_scaled),
      cmocka_unit_test(test_zero_columns),
      cmocka_unit_test(test_other_widths_and_limits),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
